"""sim3d chooses MuJoCo's GL backend (OSMesa without a display) when it is imported, and MuJoCo
reads it once, when it is first imported: import sim3d before any test module imports mujoco."""
import sim3d  # noqa: F401
