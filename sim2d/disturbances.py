"""Disturbance sets: a named, seeded distribution of what happens to a walk, written in TOML.

A set file (configs/disturbances/*.toml) holds pushes (an impulse on the torso at the start of
a gait phase) and ground changes (the floor built at reset: a step up or down, a patch of lower
friction, a short slope), each entry a range per field and the reason for it:

    name = "pushes"
    description = "..."
    [push]                                               # or [[push]]: several kinds
    count     = { value = 1, why = "..." }               # pushes per episode (an int range)
    step      = { value = [20, 200], why = "..." }       # phases walked before it (an int range)
    direction = { value = "both", why = "..." }          # see DIRECTIONS
    [push.sim2d]
    impulse_Ns = { value = [0.5, 1.0], why = "..." }     # per simulator: calibrated on each
    [push.sim3d]
    impulse_Ns = { value = [0.4, 0.9], why = "..." }

    [[ground]]
    kind     = "step"                                    # step | friction | slope
    at_m     = { value = [0.4, 1.8], why = "..." }       # where along the walk, from the ankles
    height_m = { value = [-0.005, 0.005], why = "..." }

Any field can be given for all simulators in the entry or per simulator in its [X.sim2d] /
[X.sim3d] table (which wins). Draws are uniform (ints inclusive) and consume the same random
numbers on either simulator, so one draw is the same episode on both, each with its own
magnitudes. Training episodes are drawn from the env's generator (reset(seed=...)); held_out,
selection and confirmation episodes come from streams of their own (tags unlike the robot
families', so episode k's pushes are not tied to robot k's build).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .datafile import CONFIGS, data_path, read_toml

DISTURBANCE_DIR = CONFIGS / "disturbances"
SIMULATORS = ("sim2d", "sim3d")
# Seed-sequence tags of the judged (held_out), choosing (selection, confirmation) streams: none is
# a training draw, and none is a robot family's tag (sim2d.family), so the k-th held-out episode's
# disturbances are drawn apart from the k-th held-out robot.
HELD_OUT_TAG = 0x64686F6C      # "dhol"
SELECTION_TAG = 0x6473656C     # "dsel"
CONFIRMATION_TAG = 0x64636F6E  # "dcon"
# A push's direction: 0 deg forward (along the terrain), 90 deg to the robot's left.
# sagittal / lateral: one plane, either way at random; both: a random direction in the two.
DIRECTIONS = ("both", "sagittal", "lateral", "forward", "backward", "left", "right")
GROUND_KINDS = ("step", "friction", "slope")
# field -> (integer, lowest allowed, highest allowed, what it is)
_FIELDS = {
    "count": (True, 0, 20, "how many per episode"),
    "step": (True, 0, 100_000, "phases walked before the push (0: before the first)"),
    "impulse_Ns": (False, 0.0, 10.0, "the impulse on the torso, N s"),
    # the floor under the standing robot (its toes 5 cm ahead of the ankles) is never changed;
    # the floor's bumps end at 4 m (sim2d.terrain.BUMPS_END_M), 300 flat phases about 3.2 m
    "at_m": (False, 0.1, 4.0, "where along the walk, m from the standing robot's ankles"),
    "height_m": (False, -0.02, 0.02, "the step's height, m (+ up)"),
    "length_m": (False, 0.01, 2.0, "the patch's or the slope's length along the walk, m"),
    "friction_scale": (False, 0.05, 1.5, "the floor's friction there, times its own"),
    "grade_deg": (False, -15.0, 15.0, "the slope's angle, deg (+ up)"),
}
_PUSH_FIELDS = ("count", "step", "direction", "impulse_Ns")
_GROUND_FIELDS = {"step": ("count", "at_m", "height_m"),
                  "friction": ("count", "at_m", "length_m", "friction_scale"),
                  "slope": ("count", "at_m", "length_m", "grade_deg")}
_OPTIONAL = {"count": 1}   # a field that may be left out: its value then (no range, no why)


class DisturbanceError(ValueError):
    """A disturbance file that cannot be used: the message names the file and the field."""


# ---- one episode's disturbances ----
@dataclass(frozen=True)
class Push:
    """An impulse on the torso at its centre of mass, applied at the start of the phase walked
    after `step` phases (before that phase's goals), horizontal along the terrain:
    sagittal_Ns forward (+) or back, lateral_Ns to the robot's left (+) or right."""
    step: int
    impulse_Ns: float
    direction_deg: float
    sagittal_Ns: float
    lateral_Ns: float

    @classmethod
    def toward(cls, step: int, impulse_Ns: float, direction: str | float) -> Push:
        """A push of impulse_Ns at `step`: direction a name (forward, backward, left, right) or
        an angle in deg (0 forward, 90 left)."""
        fixed = {"forward": 0.0, "left": 90.0, "backward": 180.0, "right": 270.0}
        if isinstance(direction, str):
            if direction not in fixed:
                raise ValueError(f"push direction must be one of {', '.join(fixed)} or an angle, got {direction!r}")
            return _axis_push(step, impulse_Ns, fixed[direction])
        phi = math.radians(direction)
        return cls(int(step), float(impulse_Ns), float(direction) % 360.0,
                   impulse_Ns * math.cos(phi), impulse_Ns * math.sin(phi))

    def __post_init__(self):
        if isinstance(self.step, bool) or not isinstance(self.step, int) or self.step < 0:
            raise ValueError(f"Push.step must be an int >= 0 (phases walked before it), got {self.step!r}")
        for name in ("impulse_Ns", "direction_deg", "sagittal_Ns", "lateral_Ns"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"Push.{name} must be a finite number, got {v!r}")
        if self.impulse_Ns < 0:
            raise ValueError(f"Push.impulse_Ns must be >= 0 (its direction says which way), got {self.impulse_Ns}")

    def at_impulse(self, impulse_Ns: float) -> Push:
        """The same push (step, direction) at another magnitude."""
        if not self.impulse_Ns:
            return Push.toward(self.step, impulse_Ns, self.direction_deg)
        j = float(impulse_Ns)     # (c / J) * j: an axis push's components stay exactly +/-j and 0
        return replace(self, impulse_Ns=j, sagittal_Ns=self.sagittal_Ns / self.impulse_Ns * j,
                       lateral_Ns=self.lateral_Ns / self.impulse_Ns * j)

    def record(self, phase: int, cycles: int) -> dict:
        """What info['disturbances'] says of it once applied: when (step, gait phase 1..7, the
        control cycles since reset) and what."""
        return {"kind": "push", "step": self.step, "phase": int(phase), "cycles": int(cycles),
                "impulse_Ns": self.impulse_Ns, "direction_deg": self.direction_deg,
                "sagittal_Ns": self.sagittal_Ns, "lateral_Ns": self.lateral_Ns}


def _axis_push(step: int, impulse_Ns: float, direction_deg: float) -> Push:
    """A push along one axis, its other component exactly 0 (cos 90 deg is not)."""
    j = float(impulse_Ns)
    sag, lat = {0.0: (j, 0.0), 90.0: (0.0, j), 180.0: (-j, 0.0), 270.0: (0.0, -j)}[direction_deg]
    return Push(int(step), j, direction_deg, sag, lat)


@dataclass(frozen=True)
class GroundChange:
    """A change of the floor from at_m (m along the walk from the standing robot's ankles):
    step: the floor height_m higher (or lower) from there on;
    friction: the floor's friction times friction_scale over length_m;
    slope: the floor rising (grade_deg > 0) or falling over length_m, then level at its new height.
    Changes add up (heights) and multiply (friction) where they meet."""
    kind: str
    at_m: float
    height_m: float = 0.0
    length_m: float = 0.0
    friction_scale: float = 1.0
    grade_deg: float = 0.0

    def __post_init__(self):
        if self.kind not in GROUND_KINDS:
            raise ValueError(f"GroundChange.kind must be one of {', '.join(GROUND_KINDS)}, got {self.kind!r}")
        for name in ("at_m", "height_m", "length_m", "friction_scale", "grade_deg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"GroundChange.{name} must be a finite number, got {v!r}")
        if self.kind != "step" and self.length_m <= 0:
            raise ValueError(f"GroundChange: a {self.kind} needs length_m > 0, got {self.length_m}")
        if self.friction_scale <= 0:
            raise ValueError(f"GroundChange.friction_scale must be > 0, got {self.friction_scale}")

    @property
    def rise_m(self) -> float:
        """How much higher the floor is after it than before it."""
        if self.kind == "step":
            return self.height_m
        if self.kind == "slope":
            return self.length_m * math.tan(math.radians(self.grade_deg))
        return 0.0

    def record(self) -> dict:
        """What info['disturbances'] says of it: built at reset, where and what."""
        out = {"kind": self.kind, "at_m": self.at_m}
        for name in _GROUND_FIELDS[self.kind][2:]:
            out[name] = getattr(self, name)
        return out


@dataclass(frozen=True)
class EpisodeDisturbances:
    """One episode's draw: pushes (sorted by step) and ground changes. `simulator` is the one
    whose magnitudes it was drawn with (None: made by hand, walks on either).
    EpisodeDisturbances() is an episode without any."""
    pushes: tuple[Push, ...] = ()
    ground: tuple[GroundChange, ...] = ()
    set_name: str = "custom"
    simulator: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "pushes", tuple(sorted(self.pushes, key=lambda p: p.step)))
        object.__setattr__(self, "ground", tuple(self.ground))
        if not all(isinstance(p, Push) for p in self.pushes):
            raise ValueError("EpisodeDisturbances.pushes must be sim2d.disturbances.Push values")
        if not all(isinstance(g, GroundChange) for g in self.ground):
            raise ValueError("EpisodeDisturbances.ground must be sim2d.disturbances.GroundChange values")
        if self.simulator not in (None, *SIMULATORS):
            raise ValueError(f"EpisodeDisturbances.simulator must be None or one of {', '.join(SIMULATORS)}")

    def at_impulse(self, impulse_Ns: float) -> EpisodeDisturbances:
        """The same episode with every push at impulse_Ns (same steps and directions):
        calibration walks the same draws at each magnitude."""
        return replace(self, pushes=tuple(p.at_impulse(impulse_Ns) for p in self.pushes))


# ---- a set: the distribution ----
@dataclass(frozen=True)
class Range:
    """A field's uniform range (ints: low..high inclusive) or, for direction, its one value."""
    low: float
    high: float
    why: str
    integer: bool = False
    choice: str | None = None

    def value(self, u: float):
        if self.choice is not None:
            return self.choice
        if self.integer:
            return int(self.low) + min(int(u * (int(self.high) - int(self.low) + 1)), int(self.high) - int(self.low))
        return self.low + (self.high - self.low) * u


@dataclass(frozen=True)
class Entry:
    """One [push] or [[ground]] entry: its kind and, per simulator, its fields' ranges."""
    kind: str                                   # "push" or a ground kind
    where: str                                  # its name in the file, for messages: push, ground[1]
    fields: dict = field(hash=False)            # simulator -> {field: Range}

    def ranges(self, simulator: str) -> dict:
        return self.fields[simulator]


def _direction_push(step: int, impulse_Ns: float, direction: str, u: float) -> Push:
    if direction == "both":
        phi = 2.0 * math.pi * u
        return Push(step, float(impulse_Ns), math.degrees(phi), impulse_Ns * math.cos(phi), impulse_Ns * math.sin(phi))
    if direction == "sagittal":
        return _axis_push(step, impulse_Ns, 0.0 if u < 0.5 else 180.0)
    if direction == "lateral":
        return _axis_push(step, impulse_Ns, 90.0 if u < 0.5 else 270.0)
    return Push.toward(step, impulse_Ns, direction)


@dataclass(frozen=True)
class DisturbanceSet:
    name: str
    description: str
    entries: tuple[Entry, ...]
    source: str = "<inline>"

    @property
    def has_ground(self) -> bool:
        return any(e.kind != "push" for e in self.entries)

    def draw(self, rng: np.random.Generator, simulator: str = "sim2d") -> EpisodeDisturbances:
        """One episode: every entry in file order, its count and then each one's fields (the same
        rng state, the same episode; the same random numbers on either simulator)."""
        if simulator not in SIMULATORS:
            raise ValueError(f"simulator must be one of {', '.join(SIMULATORS)}, got {simulator!r}")
        pushes, ground = [], []
        for e in self.entries:
            r = e.ranges(simulator)
            for _ in range(r["count"].value(rng.random())):
                if e.kind == "push":
                    u_step, u_impulse, u_direction = rng.random(3).tolist()
                    pushes.append(_direction_push(r["step"].value(u_step), r["impulse_Ns"].value(u_impulse),
                                                  r["direction"].choice, u_direction))
                else:
                    names = _GROUND_FIELDS[e.kind][1:]
                    us = rng.random(len(names)).tolist()
                    ground.append(GroundChange(e.kind, **{n: float(r[n].value(u)) for n, u in zip(names, us)}))
        return EpisodeDisturbances(tuple(pushes), tuple(ground), self.name, simulator)

    def episode(self, tag: int, seed: int, index: int, simulator: str = "sim2d") -> EpisodeDisturbances:
        return self.draw(np.random.default_rng([tag, seed, index]), simulator)

    def held_out(self, count: int, seed: int = 0, simulator: str = "sim2d") -> list[EpisodeDisturbances]:
        """`count` episodes for judging a table: a stream no training run draws from."""
        return [self.episode(HELD_OUT_TAG, seed, k, simulator) for k in range(count)]

    def selection(self, count: int, seed: int = 0, simulator: str = "sim2d") -> list[EpisodeDisturbances]:
        """`count` episodes on which training may judge its greedy policies."""
        return [self.episode(SELECTION_TAG, seed, k, simulator) for k in range(count)]

    def confirmation(self, count: int, seed: int = 0, simulator: str = "sim2d") -> list[EpisodeDisturbances]:
        """`count` episodes for walking finalists again: neither selection nor held-out ones."""
        return [self.episode(CONFIRMATION_TAG, seed, k, simulator) for k in range(count)]

    def whys(self) -> list[tuple[str, str]]:
        """(field as named in the file, why) of every range: each says where it comes from."""
        out = []
        for e in self.entries:
            for sim in SIMULATORS:
                for name, r in e.fields[sim].items():
                    if r.why and (f"{e.where}.{name}", r.why) not in out:
                        out.append((f"{e.where}.{name}", r.why))
        return out


# ---- files ----
def disturbance_path(name_or_path: str | Path) -> Path:
    """A name in configs/disturbances/ ('pushes' -> configs/disturbances/pushes.toml), or the path
    of a file of one's own (sim2d.datafile's rule, as robot families are named)."""
    return data_path(name_or_path, DISTURBANCE_DIR)


def load_disturbances(disturbances) -> DisturbanceSet:
    """A DisturbanceSet from a DisturbanceSet (returned as is), a name or a path;
    DisturbanceError naming the file and the field for anything wrong in it."""
    if isinstance(disturbances, DisturbanceSet):
        return disturbances
    if not isinstance(disturbances, (str, os.PathLike)):
        raise DisturbanceError(f"disturbances must be a set's name, a path or a DisturbanceSet, "
                               f"got {type(disturbances).__name__}")
    path, data = read_toml(disturbances, DISTURBANCE_DIR, "disturbance set", "sets", DisturbanceError)
    return parse_disturbances(data, str(path))


def parse_disturbances(data: dict, source: str) -> DisturbanceSet:
    unknown = sorted(set(data) - {"name", "description", "push", "ground"})
    if unknown:
        raise DisturbanceError(f"{source}: unknown key(s) {', '.join(unknown)}: a disturbance set has "
                               "name, description, [push] / [[push]] and [[ground]]")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise DisturbanceError(f"{source}: 'name' (a string) is required")
    entries = []
    for key in ("push", "ground"):
        value = data.get(key, [])
        tables = [value] if isinstance(value, dict) else value
        if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
            raise DisturbanceError(f"{source}: '{key}' must be a table ([{key}]) or tables ([[{key}]])")
        for k, table in enumerate(tables):
            where = key if isinstance(value, dict) else f"{key}[{k}]"
            entries.append(_parse_entry(key, table, f"{source}: {where}", where))
    if not entries:
        raise DisturbanceError(f"{source}: give at least one [push] or [[ground]]")
    return DisturbanceSet(name, str(data.get("description", "")), tuple(entries), source)


def _parse_entry(key: str, table: dict, at: str, where: str) -> Entry:
    if key == "push":
        kind, names = "push", _PUSH_FIELDS
        if "kind" in table:
            raise DisturbanceError(f"{at}.kind: a push has no kind (only [[ground]] entries do)")
    else:
        kind = table.get("kind")
        if kind not in GROUND_KINDS:
            raise DisturbanceError(f"{at}.kind: must be one of {', '.join(GROUND_KINDS)}, got {kind!r}")
        names = _GROUND_FIELDS[kind]
    common = {k: v for k, v in table.items() if k not in ("kind", *SIMULATORS)}
    _refuse_unknown(common, names, at, kind)
    shared = {n: _parse_field(n, spec, f"{at}.{n}") for n, spec in common.items()}
    fields = {}
    for sim in SIMULATORS:
        own = table.get(sim, {})
        if not isinstance(own, dict):
            raise DisturbanceError(f"{at}.{sim}: must be a table of fields ([{where}.{sim}])")
        _refuse_unknown(own, names, f"{at}.{sim}", kind)
        fields[sim] = dict(shared)
        fields[sim].update({n: _parse_field(n, spec, f"{at}.{sim}.{n}") for n, spec in own.items()})
    for sim, ranges in fields.items():
        for n in names:
            if n not in ranges:
                if n in _OPTIONAL:
                    v = _OPTIONAL[n]
                    ranges[n] = Range(v, v, "", integer=True)
                else:
                    raise DisturbanceError(f"{at}.{n}: required (for {sim}: give it in the entry or in "
                                           f"[{where}.{sim}])")
    return Entry(kind, where, fields)


def _refuse_unknown(table: dict, names, at: str, kind: str) -> None:
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise DisturbanceError(f"{at}: unknown key(s) {', '.join(unknown)} (a {kind} has "
                               f"{', '.join(names)}, and [..sim2d] / [..sim3d] tables of them)")


def _parse_field(name: str, spec, at: str) -> Range:
    if not isinstance(spec, dict):
        raise DisturbanceError(f"{at}: expected a table like {{ value = [min, max], why = \"...\" }}")
    unknown = sorted(set(spec) - {"value", "why"})
    if unknown:
        raise DisturbanceError(f"{at}: unknown key(s) {', '.join(unknown)} (known: value, why)")
    why = spec.get("why")
    if not isinstance(why, str) or not why.strip():
        raise DisturbanceError(f"{at}: 'why' is required: the source or the reason for the range")
    if "value" not in spec:
        raise DisturbanceError(f"{at}: 'value' is required")
    value = spec["value"]
    if name == "direction":
        if value not in DIRECTIONS:
            raise DisturbanceError(f"{at}: must be one of {', '.join(DIRECTIONS)}, got {value!r}")
        return Range(0, 0, why.strip(), choice=value)
    integer, lowest, highest, what = _FIELDS[name]
    bounds = value if isinstance(value, list) else [value, value]
    if (len(bounds) != 2 or not all(isinstance(b, (int, float)) and not isinstance(b, bool)
                                    and math.isfinite(b) for b in bounds)):
        raise DisturbanceError(f"{at}: value must be a number or [min, max], two numbers")
    if integer and not all(isinstance(b, int) for b in bounds):
        raise DisturbanceError(f"{at}: {name} is a whole number: value must be ints, got {value!r}")
    low, high = bounds
    if low > high:
        raise DisturbanceError(f"{at}: min {low} > max {high}")
    if low < lowest or high > highest:
        raise DisturbanceError(f"{at}: {what} must lie within [{lowest}, {highest}], got [{low}, {high}]")
    return Range(low if integer else float(low), high if integer else float(high), why.strip(), integer)
