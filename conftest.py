"""MuJoCo reads its GL backend (MUJOCO_GL) once, when it is first imported, and a test anywhere in
the run may be the first to import it: sim3d's choice (OSMesa without a display) is made here,
before any test module is collected."""
from sim3d.render import choose_gl_backend

choose_gl_backend()
