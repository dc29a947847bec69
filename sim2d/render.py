"""Drawing of both planes (sagittal left, lateral right) as an RGB array, with PIL.

Kept apart from stepping: nothing here touches the physics."""
from __future__ import annotations

import math

import numpy as np
from PIL import Image, ImageDraw

WIDTH_PX, HEIGHT_PX = 640, 320
SCALE_PX_PER_M = 650.0
GROUND_Y_PX = 290
BG, GROUND, ROBOT, FOOT, ZMP = (250, 250, 245), (120, 100, 80), (40, 70, 160), (30, 30, 30), (220, 40, 40)


def _panel(plane, centre_x_m: float, title: str, gravity_tilt_rad: float = 0.0) -> Image.Image:
    """Draw one plane on its own half-width image, rotated so true gravity points down,
    centred on the torso."""
    img = Image.new("RGB", (WIDTH_PX // 2, HEIGHT_PX), BG)
    draw = ImageDraw.Draw(img)
    x0_px = 0
    c, s = math.cos(gravity_tilt_rad), math.sin(gravity_tilt_rad)

    def px(p):
        x, y = p[0] - centre_x_m, p[1]
        x, y = x * c - y * s, x * s + y * c
        return x0_px + WIDTH_PX // 4 + x * SCALE_PX_PER_M, GROUND_Y_PX - y * SCALE_PX_PER_M

    draw.text((x0_px + 8, 8), title, fill=(0, 0, 0))
    r = plane.ground.radius
    for a, b in plane.ground.segments:   # the floor: its top surface
        draw.line([px((a[0], a[1] + r)), px((b[0], b[1] + r))], fill=GROUND, width=3)
    for shape in plane.space.shapes:
        if shape.body.body_type == shape.body.DYNAMIC and hasattr(shape, "get_vertices") \
                and shape.body not in plane.bodies.values():
            pts = [px(shape.body.local_to_world(v)) for v in shape.get_vertices()]
            draw.polygon(pts, outline=GROUND)  # the seesaw board
    for body, a, b, width in plane.bones:
        w = max(2, int(width * SCALE_PX_PER_M * 0.5))
        colour = FOOT if body in plane.feet else ROBOT
        draw.line([px(body.local_to_world(a)), px(body.local_to_world(b))], fill=colour, width=w)
    return img


def draw_model(model, perception=None, phase: int = 0) -> np.ndarray:
    """RGB uint8 array (HEIGHT_PX, WIDTH_PX, 3): sagittal plane left, lateral plane right."""
    img = Image.new("RGB", (WIDTH_PX, HEIGHT_PX), BG)
    torso_x = model.sag.bodies["torso"].position.x
    img.paste(_panel(model.sag, torso_x, f"sagittal  {model.terrain_name}  phase {phase}  "
                     f"{model.distance_m:+.3f} m", model.terrain.slope_rad), (0, 0))
    img.paste(_panel(model.lat, model.lat.bodies["torso"].position.x, "lateral"), (WIDTH_PX // 2, 0))
    d = ImageDraw.Draw(img)
    d.line([(WIDTH_PX // 2, 0), (WIDTH_PX // 2, HEIGHT_PX)], fill=(200, 200, 200))
    if perception is not None:
        text = (f"state {perception.state}  foot {'RL'[perception.support_foot]}  "
                f"zmp {perception.zmp_x_dmm},{perception.zmp_y_dmm} dmm"
                + ("  FALLEN" if perception.fallen else ""))
        d.text((8, HEIGHT_PX - 18), text, fill=ZMP if perception.fallen else (0, 0, 0))
    return np.asarray(img, dtype=np.uint8)
