"""The one adapter between sim2d and pymunk's private names.

sim2d steps two small spaces once per 10 ms control period, millions of periods per training
run, and reads every body and every contact after each step. Through pymunk's public API each
of those is a Python wrapper call that rebuilds its arguments; here they are the bare C calls,
and _sensors.c gets the same functions as pointers. This module alone touches pymunk's
private names, so a pymunk release that renames one breaks one file. Each is used for one
reason:
- `pymunk._chipmunk_cffi` `ffi`, `lib`: Chipmunk's and pymunk.batch's C functions, callable
  without pymunk's wrappers and passable to _sensors.c by address;
- `Space._space`: the cpSpace * those functions take;
- `cpSpaceStep`: Space.step without its Python bookkeeping (its checks of newly added bodies
  and its deferred adds and removals; sim2d adds nothing mid-run, and validates once);
- `cpSpaceEachBody` / `cpSpaceEachCachedArbiter` with `pmSpaceBodyGetIteratorFuncBatched` /
  `pmSpaceArbiterIteratorFuncBatched`: what pymunk.batch.get_space_bodies / get_space_arbiters
  run, without allocating a pmBatchedData per call;
- `Buffer._float_arr` / `Buffer._int_arr`: the arrays those iterators fill; a pmBatchedData
  built once points at them, and they are emptied and unpacked in place (Buffer.clear() and
  float_buf() cost two Python calls and a buffer object per read);
- `PivotJoint._constraint` with `cpPivotJointSetAnchorA`: moving a pivot's anchor (the
  lateral leg's length, each period) without the property's wrapper;
- `GearJoint._constraint` / `RotaryLimitJoint._constraint` with `cpGearJointSetPhase` /
  `cpRotaryLimitJointSetMin` and `Max`: a servo's new goal (about 11 servos a gait phase)
  without the properties' wrappers and pymunk's typing __setattr__; _sensors.c's
  sim2d_set_goals calls the same three by address.

- `Space._space`, `Body._body` with `cpSegmentShapeNew`, `cpShapeSetFriction`,
  `cpShapeSetFilter`, `cpSpaceAddShape`, `cpShapeFree`: the floor's segments (StaticSegments),
  the calls pymunk's Segment and Space.add make, without a Python object per segment; and
  `Arbiter._arbiter` with `cpArbiterGetBodies`: which bodies a contact with them touches.

It also holds sim2d's bodies, shapes and joints: pymunk's own classes, without the Python-level
__setattr__ their typing mixin adds to every attribute set (Body, Segment, ... below).
"""
from __future__ import annotations

import pymunk
import pymunk.batch as batch
from pymunk._chipmunk_cffi import ffi, lib

ARBITER_FIELDS = (batch.ArbiterFields.BODY_A_ID | batch.ArbiterFields.BODY_B_ID
                  | batch.ArbiterFields.TOTAL_IMPULSE | batch.ArbiterFields.NORMAL
                  | batch.ArbiterFields.CONTACT_COUNT
                  | batch.ArbiterFields.POINT_A_1 | batch.ArbiterFields.POINT_B_1
                  | batch.ArbiterFields.POINT_A_2 | batch.ArbiterFields.POINT_B_2)
# record: impulse(2) normal(2) point_a_1(2) point_b_1(2) point_a_2(2) point_b_2(2)
ARBITER_FLOAT_STRIDE = batch.get_arbiter_layout(ARBITER_FIELDS).float_stride
ARBITER_INT_STRIDE = batch.get_arbiter_layout(ARBITER_FIELDS).int_stride  # body a, body b, count
BODY_FIELDS = batch.BodyFields.ANGLE | batch.BodyFields.POSITION  # record: angle, x, y

_space_step = lib.cpSpaceStep
_each_body = lib.cpSpaceEachBody
_each_arbiter = lib.cpSpaceEachCachedArbiter
_set_anchor_a = lib.cpPivotJointSetAnchorA
_set_gear_phase = lib.cpGearJointSetPhase
_set_limit_min, _set_limit_max = lib.cpRotaryLimitJointSetMin, lib.cpRotaryLimitJointSetMax
_BODY_ITER = ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched")
_ARB_ITER = ffi.addressof(lib, "pmSpaceArbiterIteratorFuncBatched")


class _SetsDirectly:
    """pymunk's bodies, shapes and constraints take TypingAttrMixing (there for mypy), which
    routes every attribute set through a Python __setattr__ that only calls object's: building
    a model makes some 850 of them, a fifth of its time. sim2d's own set them directly; they
    are pymunk's objects otherwise."""
    __setattr__ = object.__setattr__


class Body(_SetsDirectly, pymunk.Body):
    pass


class Segment(_SetsDirectly, pymunk.Segment):
    pass


class Poly(_SetsDirectly, pymunk.Poly):
    pass


class Circle(_SetsDirectly, pymunk.Circle):
    pass


class PivotJoint(_SetsDirectly, pymunk.PivotJoint):
    pass


class GearJoint(_SetsDirectly, pymunk.GearJoint):
    pass


class RotaryLimitJoint(_SetsDirectly, pymunk.RotaryLimitJoint):
    pass


class DampedRotarySpring(_SetsDirectly, pymunk.DampedRotarySpring):
    pass


def _free_shapes(shapes) -> None:
    """As pymunk frees each of its shapes: out of the space it is still in, then freed."""
    for shape in shapes:
        space = lib.cpShapeGetSpace(shape)
        if space != ffi.NULL:
            lib.cpSpaceRemoveShape(space, shape)
        lib.cpShapeFree(shape)


class StaticSegments:
    """Segments on a space's static body (the floor), made and added by the Chipmunk calls
    pymunk's Segment and Space.add make, in the same order, so Chipmunk holds the same floor;
    but with no pymunk Shape per segment. An uneven floor is some 80 segments, built at every
    reset, and pymunk's Python around each cost a quarter of a reset. Pymunk's own views
    (Space.shapes, Arbiter.shapes) do not see them: sim2d reads contacts through the batch
    calls, and draws the floor from `segments`. The shapes live as long as this object: keep
    it with the space (BatchedSpace(keep=...))."""

    def __init__(self, space: pymunk.Space, segments: list, radius: float, friction: float,
                 shape_filter: pymunk.ShapeFilter):
        self.segments = [(tuple(a), tuple(b)) for a, b in segments]
        self.radius = radius
        body, cp_space = space.static_body._body, space._space
        shapes = []
        for a, b in self.segments:
            shape = lib.cpSegmentShapeNew(body, a, b, radius)
            lib.cpShapeSetFriction(shape, friction)
            lib.cpShapeSetFilter(shape, shape_filter)
            lib.cpSpaceAddShape(cp_space, shape)
            shapes.append(shape)
        # freed together when this goes (one finalizer: ffi.gc costs about 1 us a call)
        self._shapes = ffi.gc(ffi.new("cpShape *[]", shapes), _free_shapes)


def arbiter_body_types(arbiter: pymunk.Arbiter) -> tuple[int, int]:
    """The body types (pymunk.Body.DYNAMIC, STATIC, ...) of an arbiter's two bodies, read
    through `Arbiter._arbiter` and cpArbiterGetBodies: Arbiter.shapes needs a pymunk Shape for
    each of its shapes, and the floor's (StaticSegments) have none."""
    a, b = ffi.new("cpBody *[1]"), ffi.new("cpBody *[1]")
    lib.cpArbiterGetBodies(arbiter._arbiter, a, b)
    return lib.cpBodyGetType(a[0]), lib.cpBodyGetType(b[0])


def address(cdata) -> int:
    """A pointer of pymunk's ffi as an integer (another ffi casts it back)."""
    return int(ffi.cast("uintptr_t", cdata))


def _batched_data(fields, buf: batch.Buffer):
    data = ffi.new("pmBatchedData *")
    data.fields = fields.value
    data.floatArray = buf._float_arr
    data.intArray = buf._int_arr
    return data


class BatchedSpace:
    """A built pymunk.Space stepped and read through the bare C calls. Build it once every
    body, shape and constraint is in: nothing may be added or removed afterwards."""

    def __init__(self, space: pymunk.Space, keep=()):
        self.space = space  # also keeps the cpSpace alive as long as this
        self.keep = tuple(keep)     # and what must live as long as it (StaticSegments)
        self._body_buf = batch.Buffer()
        self._arb_buf = batch.Buffer()
        self._body_data = _batched_data(BODY_FIELDS, self._body_buf)
        self._arb_data = _batched_data(ARBITER_FIELDS, self._arb_buf)
        space.step(0.0)  # the public step validates the bodies once; later steps go raw
        self._ptr = space._space
        self._body_floats = self._body_buf._float_arr
        self._body_ints = self._body_buf._int_arr
        self._arb_floats = self._arb_buf._float_arr
        self._arb_ints = self._arb_buf._int_arr

    def body_ids(self) -> list[int]:
        """Body ids in the space's iteration order: the order of read_bodies()' records."""
        buf = batch.Buffer()
        batch.get_space_bodies(self.space, batch.BodyFields.BODY_ID, buf)
        return list(memoryview(buf.int_buf()).cast("P"))

    def step(self, dt: float) -> None:
        _space_step(self._ptr, dt)

    def read_bodies(self) -> None:
        """Refill the body records (BODY_FIELDS, one per body) from the space as it is now."""
        self._body_floats.num = 0
        self._body_ints.num = 0
        _each_body(self._ptr, _BODY_ITER, self._body_data)

    def body_floats(self) -> list[float]:
        """The last read_bodies()' records, flat: [angle, x, y] per body."""
        fa = self._body_floats
        return ffi.unpack(fa.arr, fa.num)

    def read_arbiters(self) -> tuple[list[int], list[float]]:
        """The last step's contacts (ARBITER_FIELDS): (int records, float records), flat."""
        fa, ia = self._arb_floats, self._arb_ints
        fa.num = ia.num = 0
        _each_arbiter(self._ptr, _ARB_ITER, self._arb_data)
        return ffi.unpack(ia.arr, ia.num), ffi.unpack(fa.arr, fa.num)

    def c_pointers(self) -> dict[str, int]:
        """Addresses of the space, its buffers' arrays and batch descriptors (for _sensors.c)."""
        return {"space": address(self._ptr),
                "body_floats": address(self._body_floats), "body_ints": address(self._body_ints),
                "body_data": address(self._body_data),
                "arb_floats": address(self._arb_floats), "arb_ints": address(self._arb_ints),
                "arb_data": address(self._arb_data)}


class PivotAnchor:
    """A PivotJoint's anchor on its first body, set through the bare C call."""

    def __init__(self, joint: pymunk.PivotJoint):
        self.joint = joint  # keeps the cpConstraint alive
        self._ptr = joint._constraint

    def set(self, anchor_a: tuple[float, float]) -> None:
        _set_anchor_a(self._ptr, anchor_a)

    @property
    def c_pointer(self) -> int:
        return address(self._ptr)


class ServoGoal:
    """A servo's goal angle on its joint through the bare C calls: a GearJoint's phase, or a
    RotaryLimitJoint's band of the goal -+ half_play_rad (the gear train's free play)."""

    def __init__(self, joint: pymunk.GearJoint | pymunk.RotaryLimitJoint, half_play_rad: float = 0.0):
        self.joint = joint  # keeps the cpConstraint alive
        self._ptr = joint._constraint
        self.half_play_rad = half_play_rad
        self.set = self._set_phase if isinstance(joint, pymunk.GearJoint) else self._set_band

    @property
    def band(self) -> bool:
        """True for a RotaryLimitJoint's band, False for a GearJoint's phase."""
        return self.set == self._set_band

    @property
    def c_pointer(self) -> int:
        return address(self._ptr)

    def _set_phase(self, goal_rad: float) -> None:
        _set_gear_phase(self._ptr, goal_rad)

    def _set_band(self, goal_rad: float) -> None:
        _set_limit_min(self._ptr, goal_rad - self.half_play_rad)
        _set_limit_max(self._ptr, goal_rad + self.half_play_rad)


def c_functions() -> dict[str, int]:
    """Addresses of the Chipmunk and pymunk.batch functions _sensors.c calls."""
    return {"step": address(ffi.addressof(lib, "cpSpaceStep")),
            "each_body": address(ffi.addressof(lib, "cpSpaceEachBody")),
            "each_arbiter": address(ffi.addressof(lib, "cpSpaceEachCachedArbiter")),
            "set_anchor_a": address(ffi.addressof(lib, "cpPivotJointSetAnchorA")),
            "set_gear_phase": address(ffi.addressof(lib, "cpGearJointSetPhase")),
            "set_limit_min": address(ffi.addressof(lib, "cpRotaryLimitJointSetMin")),
            "set_limit_max": address(ffi.addressof(lib, "cpRotaryLimitJointSetMax")),
            "body_iter": address(_BODY_ITER), "arb_iter": address(_ARB_ITER)}
