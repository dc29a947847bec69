"""Terrains of the paper's Fig. 12 in the sagittal plane: flat, uphill, downhill, seesaw.

Slopes are modelled by tilting gravity in the sagittal plane (the ground stays the x axis,
so "forward along the terrain" is +x); the lateral plane sees gravity's normal component.
The seesaw is a board on a pivot with a centring torsion spring, so it tilts with the
moment of the robot's weight about the pivot and passes Fig. 10's three stages: rising while
the robot is on the near half, level around the pivot, falling on the far half.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pymunk

from bipedq_core import profile as P
from bipedq_core import task

from . import pymunk_batch as PB

TERRAINS = ("flat", "uphill", "downhill", "seesaw")
# The paper gives "about 5" (Sec. IV, Fig. 12) and "about 2.5" degrees (Sec. IV-A, the two
# slope simulations). We default to 2.5: it is the figure stated with the simulations the
# learning curves come from. slope_deg overrides it.
DEFAULT_SLOPE_DEG = 2.5
GROUND_FRICTION = 1.0
GROUND_X_M = (-3.0, 12.0)
# An uneven floor (RobotParams.floor.unevenness_m) has its bumps from just ahead of the standing
# robot's toes to beyond where 300 flat phases end (about 3.2 m).
BUMPS_START_M = 0.06
BUMPS_END_M = 4.0

# Seesaw: a 0.8 m board (the paper's experiment used a 35 cm x 80 cm board) that rests at
# +/-2.5 degrees on its ends and is level when the robot stands over the pivot. 2.5 deg is the
# slopes' angle (DEFAULT_SLOPE_DEG): KTL crosses the board with what it learned uphill and
# downhill, so each half is one of those slopes (paper Sec. IV-C: "the seesaw in the initial
# stage is similar to the uphill task"). At 5 deg no switch between 2.5-deg experiences crossed it.
SEESAW_LENGTH_M = task.SEESAW_LENGTH_M      # the course, the task's (bipedq_core.task)
SEESAW_THICKNESS_M = 0.02
SEESAW_MASS_KG = 0.5
SEESAW_REST_DEG = 2.5
# Torsion spring: the robot's weight 0.05 m off the pivot tilts the board by the level band
# (1.5 deg), so "level" lasts about 0.1 m of walking; damping keeps the board from ringing.
SEESAW_SPRING_NM_RAD = 36.0
SEESAW_DAMPING_NMS_RAD = 2.0
SEESAW_START_X_M = task.SEESAW_START_X_M
SEESAW_FINISH_M = task.SEESAW_FINISH_M

CAT_GROUND = 0b01
CAT_ROBOT = 0b10


@dataclass
class Terrain:
    name: str
    slope_rad: float            # sagittal tilt of gravity (+ = uphill)
    board: pymunk.Body | None = None

    def pitch_offset_rad(self) -> float:
        """Added to a body's sagittal angle to get its pitch against true gravity."""
        return self.slope_rad

    def board_angle_rad(self) -> float:
        return self.board.angle if self.board is not None else self.slope_rad

    def true_stage(self) -> int:
        """Fig. 10 stage of the ground under the robot: 0 rising, 1 level, 2 falling."""
        band = math.radians(P.SEESAW_LEVEL_BAND_CDEG / 100.0)
        a = self.board_angle_rad()
        return 0 if a > band else (2 if a < -band else 1)


def slope_for(terrain: str, slope_deg: float | None) -> float:
    if terrain not in TERRAINS:
        raise ValueError(f"unknown terrain {terrain!r}: expected one of {', '.join(TERRAINS)}")
    if terrain in ("flat", "seesaw"):
        if slope_deg not in (None, 0, 0.0):
            raise ValueError(f"slope_deg applies to uphill/downhill, not {terrain!r}")
        return 0.0
    deg = DEFAULT_SLOPE_DEG if slope_deg is None else float(slope_deg)
    if not 0.0 <= deg <= 15.0:
        raise ValueError(f"slope_deg must be within 0..15 degrees, got {deg}")
    return math.radians(deg if terrain == "uphill" else -deg)


def _bump_points(floor) -> tuple[tuple[float, float], ...]:
    """The uneven floor's surface points (x, height) from BUMPS_START_M on: one every
    floor.bump_spacing_m, heights uniform within +/- unevenness_m / 2, from floor.bumps_seed."""
    return _bumps(floor.bump_spacing_m, floor.unevenness_m, floor.bumps_seed)


@functools.lru_cache(maxsize=256)     # a family run walks the same robots' floors again and again
def _bumps(spacing_m: float, unevenness_m: float, seed: int) -> tuple[tuple[float, float], ...]:
    n = int((BUMPS_END_M - BUMPS_START_M) / spacing_m) + 1
    heights = np.random.default_rng(seed).uniform(-0.5, 0.5, n) * unevenness_m
    heights[0] = 0.0            # the floor under the standing robot is level
    return tuple((BUMPS_START_M + k * spacing_m, float(h)) for k, h in enumerate(heights))


def ground_segments(floor=None, lateral: bool = False) -> tuple[list, float, float]:
    """The floor as (segments ((x, y) ends), radius m, friction): one segment whose top is
    y = 0, or in the sagittal plane of an uneven floor (floor.unevenness_m > 0) a chain of
    segments through _bump_points. Its friction is the floor's (multiplying the sole's, as
    pymunk combines them)."""
    friction = GROUND_FRICTION * (floor.friction if floor is not None else 1.0)
    r = 0.01
    if floor is None or floor.unevenness_m <= 0 or lateral:
        points = [(GROUND_X_M[0], 0.0), (GROUND_X_M[1], 0.0)]
    else:
        points = [(GROUND_X_M[0], 0.0), *_bump_points(floor), (BUMPS_END_M + 0.5, 0.0), (GROUND_X_M[1], 0.0)]
    return [((x0, h0 - r), (x1, h1 - r)) for (x0, h0), (x1, h1) in zip(points, points[1:])], r, friction


def add_ground(space: pymunk.Space, floor=None, lateral: bool = False, changes=()):
    """ground_segments' floor in `space`, or with ground changes (sim2d.disturbances.GroundChange,
    the sagittal plane only) ground_pieces' floor. Keep what it returns as long as the space
    (pymunk_batch.StaticSegments, or a Ground of several)."""
    if changes and not lateral:
        segments, radius, frictions = ground_pieces(floor, changes)
        return Ground(space, segments, radius, frictions)
    segments, radius, friction = ground_segments(floor, lateral)
    return PB.StaticSegments(space, segments, radius, friction, pymunk.ShapeFilter(categories=CAT_GROUND))


def surface_profile(floor=None, changes=()) -> list[tuple[tuple[float, float], tuple[float, float], float]]:
    """The floor's top surface along the walk with ground changes (sim2d.disturbances.GroundChange:
    kind, at_m, height_m, length_m, friction_scale, grade_deg): pieces ((x0, h0), (x1, h1),
    friction scale) in x order, from the floor's own points (flat, or the bumps of an uneven
    floor) with each change's rise added from where it begins (a step at once: a vertical piece;
    a slope over its length) and each friction patch's scale on the pieces within it. sim2d's
    sagittal floor (ground_pieces) and sim3d's floor boxes are built from it."""
    if floor is None or floor.unevenness_m <= 0:
        base = [(GROUND_X_M[0], 0.0), (GROUND_X_M[1], 0.0)]
    else:
        base = [(GROUND_X_M[0], 0.0), *_bump_points(floor), (BUMPS_END_M + 0.5, 0.0), (GROUND_X_M[1], 0.0)]
    knots = set()
    for c in changes:
        if not GROUND_X_M[0] < c.at_m < GROUND_X_M[1]:
            raise ValueError(f"a ground change at {c.at_m} m lies outside the floor {GROUND_X_M}")
        knots.add(c.at_m)
        if c.kind != "step":
            knots.add(min(c.at_m + c.length_m, GROUND_X_M[1]))
    xs = sorted({x for x, _ in base} | knots)
    bx, bh = [x for x, _ in base], [h for _, h in base]
    steps = sorted(c.at_m for c in changes if c.kind == "step")

    def offset(x: float, after_step: bool) -> float:
        total = 0.0
        for c in changes:
            if c.kind == "step":
                if x > c.at_m or (after_step and x == c.at_m):
                    total += c.height_m
            elif c.kind == "slope":
                total += c.rise_m * min(1.0, max(0.0, (x - c.at_m) / c.length_m))
        return total

    points = []
    for x in xs:
        h = float(np.interp(x, bx, bh))
        points.append((x, h + offset(x, False)))
        if x in steps:
            points.append((x, h + offset(x, True)))
    pieces = []
    for a, b in zip(points, points[1:]):
        if a == b:
            continue
        mid = 0.5 * (a[0] + b[0])
        scale = 1.0
        for c in changes:
            if c.kind == "friction" and c.at_m <= mid <= c.at_m + c.length_m:
                scale *= c.friction_scale
        last = pieces[-1] if pieces else None
        if last is not None and last[2] == scale and last[0][1] == last[1][1] == a[1] == b[1]:
            # level floor on both sides of a knot that changes nothing there (a step of 0 mm, a
            # friction patch of scale 1): one segment, no seam (pymunk's segment ends are round,
            # and a sole's corner at a seam between two meets a tilted contact normal)
            pieces[-1] = (last[0], b, scale)
        else:
            pieces.append((a, b, scale))
    return pieces


def ground_pieces(floor=None, changes=()) -> tuple[list, float, list[float]]:
    """surface_profile's floor as ground_segments gives a floor: (segments, radius, friction of
    each segment). A step's riser is a vertical segment: the floor's 1 cm radius rounds its edge."""
    friction = GROUND_FRICTION * (floor.friction if floor is not None else 1.0)
    r = 0.01
    pieces = surface_profile(floor, changes)
    return ([((x0, h0 - r), (x1, h1 - r)) for (x0, h0), (x1, h1), _ in pieces], r,
            [friction * scale for _, _, scale in pieces])


class Ground:
    """A floor of segments with their own frictions: one pymunk_batch.StaticSegments per run of
    equal friction, added in x order. `segments` and `radius` as StaticSegments' (for drawing)."""

    def __init__(self, space: pymunk.Space, segments: list, radius: float, frictions: list[float]):
        self.segments = [(tuple(a), tuple(b)) for a, b in segments]
        self.radius = radius
        self.frictions = list(frictions)
        self.parts = []
        shape_filter = pymunk.ShapeFilter(categories=CAT_GROUND)
        start = 0
        for k in range(1, len(segments) + 1):
            if k == len(segments) or frictions[k] != frictions[start]:
                self.parts.append(PB.StaticSegments(space, segments[start:k], radius, frictions[start], shape_filter))
                start = k


def add_seesaw(space: pymunk.Space) -> tuple[pymunk.Body, float, float]:
    """Add the board resting on its near end. Returns (board, rest angle, pivot height)."""
    rest = math.radians(SEESAW_REST_DEG)
    half, t = SEESAW_LENGTH_M / 2, SEESAW_THICKNESS_M
    pivot_y = half * math.sin(rest) + t / 2 * math.cos(rest)
    board = PB.Body(SEESAW_MASS_KG, pymunk.moment_for_box(SEESAW_MASS_KG, (2 * half, t)))
    board.position = (0.0, pivot_y)
    board.angle = rest
    box = pymunk.Poly.create_box(board, (2 * half, t))
    box.friction = GROUND_FRICTION
    box.filter = pymunk.ShapeFilter(categories=CAT_GROUND)
    pivot = PB.PivotJoint(space.static_body, board, (0.0, pivot_y), (0.0, 0.0))
    spring = PB.DampedRotarySpring(space.static_body, board, 0.0,
                                       SEESAW_SPRING_NM_RAD, SEESAW_DAMPING_NMS_RAD)
    space.add(board, box, pivot, spring)
    return board, rest, pivot_y


def seesaw_surface_point(board: pymunk.Body, along_m: float, above_m: float) -> tuple[float, float]:
    """World point `above_m` over the board's top surface, `along_m` from the pivot."""
    return board.local_to_world((along_m, SEESAW_THICKNESS_M / 2 + above_m))
