"""Robot families: a named, seeded distribution over RobotParams, written in TOML.

A family file (configs/robots/*.toml) names the fields of sim2d.RobotParams that vary from one
build to the next, each with a range and the source or reason for it:

    name = "bioloid"
    description = "..."
    [vary]
    "torso.mass_kg"        = { scale = [0.90, 1.10], why = "..." }   # nominal x U(lo, hi)
    "servos.offset_counts" = { add = [-3, 3], integer = true, why = "..." }  # nominal + U
    "floor.friction"       = { value = [0.6, 1.1], why = "..." }     # U(lo, hi)

Paths are RobotParams.replace()'s ('servos.X' and 'sensors.X' draw each of the 18 servos / 8
sensors on its own; `same = true` draws one value for all of them). Draws are uniform; the
same rng state always draws the same robot, so a seed names a set of robots. Held-out robots
(held_out) come from a stream of their own that no training run draws from.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .datafile import CONFIGS, data_path, read_toml

from .robot import NOMINAL, RobotParams

FAMILY_DIR = CONFIGS / "robots"
KINDS = ("scale", "add", "value")
SPEC_KEYS = set(KINDS) | {"why", "integer", "same"}
# Seed-sequence tags: the robots that judge a table (held_out) and the ones that choose which
# greedy policy becomes table.bin during training (selection, then confirmation) never meet
# the training draws, which come from env.reset(seed=...) alone.
HELD_OUT_TAG = 0x686F6C64     # "hold"
SELECTION_TAG = 0x73656C65    # "sele"
CONFIRMATION_TAG = 0x636F6E66  # "conf"


class FamilyError(ValueError):
    """A family file that cannot be used: the message names the file and the field."""


@dataclass(frozen=True)
class Range:
    path: str                  # a RobotParams path, e.g. "torso.mass_kg"
    kind: str                  # scale | add | value
    low: float
    high: float
    why: str
    integer: bool = False
    same: bool = False         # tuple fields: one draw for every servo / sensor

    def values(self, nominal, u):
        """The field's value for uniform draw(s) u in [0, 1)."""
        def one(base, x):
            v = self.low + (self.high - self.low) * x
            v = base * v if self.kind == "scale" else (base + v if self.kind == "add" else v)
            return int(round(v)) if self.integer else float(v)
        if isinstance(nominal, tuple):
            us = [u[0]] * len(nominal) if self.same else u
            return tuple(one(b, x) for b, x in zip(nominal, us))
        return one(nominal, u[0])

    def count(self) -> int:
        nominal = NOMINAL.get(self.path)
        return len(nominal) if isinstance(nominal, tuple) and not self.same else 1


@dataclass(frozen=True)
class RobotFamily:
    name: str
    description: str
    ranges: tuple[Range, ...]
    source: str = "<inline>"

    def draw(self, rng: np.random.Generator) -> RobotParams:
        """One robot: every range drawn in file order (the same rng state, the same robot)."""
        changes = [(r.path, r.values(NOMINAL.get(r.path), rng.random(r.count()))) for r in self.ranges]
        return NOMINAL.replaced(changes)

    def robot(self, tag: int, seed: int, index: int) -> RobotParams:
        return self.draw(np.random.default_rng([tag, seed, index]))

    def held_out(self, count: int, seed: int = 0) -> list[RobotParams]:
        """`count` robots for judging a table: a stream no training run draws from."""
        return [self.robot(HELD_OUT_TAG, seed, k) for k in range(count)]

    def selection(self, count: int, seed: int = 0) -> list[RobotParams]:
        """`count` robots on which training judges its greedy policies (choosing table.bin)."""
        return [self.robot(SELECTION_TAG, seed, k) for k in range(count)]

    def confirmation(self, count: int, seed: int = 0) -> list[RobotParams]:
        """`count` robots on which training walks its finalist policies again, fresh to them,
        to choose table.bin (training.confirm_finalists): neither selection nor held-out robots."""
        return [self.robot(CONFIRMATION_TAG, seed, k) for k in range(count)]

    def extremes(self) -> list[tuple[Range, str, RobotParams]]:
        """One parameter at a time: (range, 'low' | 'high', the nominal robot with that range
        at that end), for the one-at-a-time sweep."""
        out = []
        for r in self.ranges:
            nominal = NOMINAL.get(r.path)
            for end, u in (("low", 0.0), ("high", 1.0)):
                out.append((r, end, NOMINAL.replace(r.path, r.values(nominal, [u] * r.count()))))
        return out


def family_path(name_or_path: str | Path) -> Path:
    """A name in configs/robots/ ('bioloid' -> configs/robots/bioloid.toml), or a path to a file
    of one's own, relative to the current folder (sim2d.datafile's rule)."""
    return data_path(name_or_path, FAMILY_DIR)


def load_family(family) -> RobotFamily:
    """A RobotFamily from a RobotFamily (returned as is), a name or a path; FamilyError naming
    the file and the field for anything wrong in it."""
    if isinstance(family, RobotFamily):
        return family
    path, data = read_toml(family, FAMILY_DIR, "robot family", "families", FamilyError)
    return parse_family(data, str(path))


def parse_family(data: dict, source: str) -> RobotFamily:
    unknown = sorted(set(data) - {"name", "description", "vary"})
    if unknown:
        raise FamilyError(f"{source}: unknown key(s) {', '.join(unknown)}: a family has name, "
                          "description and [vary]")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise FamilyError(f"{source}: 'name' (a string) is required")
    vary = data.get("vary", {})
    if not isinstance(vary, dict) or not vary:
        raise FamilyError(f"{source}: [vary] must name at least one field")
    ranges = tuple(_parse_range(path, spec, source) for path, spec in vary.items())
    return RobotFamily(name, str(data.get("description", "")), ranges, source)


def _parse_range(path: str, spec, source: str) -> Range:
    where = f"{source}: vary.{path!r}"
    try:
        nominal = NOMINAL.get(path)
    except (AttributeError, KeyError):
        raise FamilyError(f"{where}: RobotParams has no field {path!r}") from None
    if not isinstance(spec, dict):
        raise FamilyError(f"{where}: expected a table like {{ scale = [0.9, 1.1], why = \"...\" }}")
    unknown = sorted(set(spec) - SPEC_KEYS)
    if unknown:
        raise FamilyError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(SPEC_KEYS))})")
    kinds = [k for k in KINDS if k in spec]
    if len(kinds) != 1:
        raise FamilyError(f"{where}: give exactly one of scale, add, value (got {', '.join(kinds) or 'none'})")
    kind = kinds[0]
    bounds = spec[kind]
    if (not isinstance(bounds, list) or len(bounds) != 2
            or not all(isinstance(b, (int, float)) and not isinstance(b, bool) and math.isfinite(b) for b in bounds)):
        raise FamilyError(f"{where}: {kind} must be [min, max], two numbers")
    low, high = float(bounds[0]), float(bounds[1])
    if low > high:
        raise FamilyError(f"{where}: min {low} > max {high}")
    why = spec.get("why")
    if not isinstance(why, str) or not why.strip():
        raise FamilyError(f"{where}: 'why' is required: the source or the reason for the range")
    numbers = nominal if isinstance(nominal, tuple) else (nominal,)
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in numbers):
        raise FamilyError(f"{where}: {path} is not a number that can vary")
    r = Range(path, kind, low, high, why.strip(), bool(spec.get("integer", False)), bool(spec.get("same", False)))
    for end, u in (("min", 0.0), ("max", 1.0)):
        try:
            NOMINAL.replace(path, r.values(nominal, [u] * r.count()))
        except ValueError as e:
            raise FamilyError(f"{where}: at its {end} the robot is impossible: "
                              f"{str(e).removeprefix('RobotParams: ')}") from None
    return r
