"""Every input of a run checked before its first episode: the type each RunConfig and learner
field declares, and the range it must lie in, with one message per problem that says where the
value came from (a config file and its key, a command-line flag, a --set) and what is allowed.

A run that would fail later (a Q value that cannot fit the table's i16 at export, a 0-step
episode) fails here instead, before anything is written.
"""
from __future__ import annotations

import math
import types
import typing
from dataclasses import dataclass

from bipedq.errors import UserError
from bipedq.tablefile import I16_MAX, U16_MAX
from bipedq_core import task


@dataclass(frozen=True)
class Range:
    """low..high; an open end excludes its bound; None is unbounded."""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    why: str = ""

    def __contains__(self, v: float) -> bool:
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            return False
        return not (self.high is not None and (v > self.high or (self.high_open and v == self.high)))

    def text(self) -> str:
        if self.low is not None and self.high is not None:
            return f"in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        return f"{'<' if self.high_open else '<='} {self.high:g}"


AT_LEAST_1 = Range(1)
POSITIVE = Range(0, low_open=True)

# RunConfig's fields (training.config.RunConfig has what each means).
RUN_RANGES = {
    "episodes": AT_LEAST_1, "max_steps": AT_LEAST_1, "eval_every": AT_LEAST_1,
    "selection_robots": AT_LEAST_1, "finalists": AT_LEAST_1, "checkpoint_every": AT_LEAST_1,
    "seed": Range(0, why="numpy seeds are non-negative"), "episode_offset": Range(0),
    "reward_lambda": Range(0, 0.5, why="the paper's range for Eq. 9"),
    "sim3d_share": Range(0, 1, why="the share of the episodes walked on sim3d"),
}
# The learners' fields (bipedq.learners.daq/caq/ktl: each config dataclass says what it means).
HYPER_RANGES = {
    "alpha": Range(0, 1, low_open=True, why="Eq. 1's learning rate"),
    "gamma": Range(0, 1, high_open=True, why="Eq. 1's discount; at 1 Q has no bound"),
    "decay_T": Range(0, low_open=True, why="T of the exploration rule 1/(1+e^(-E/T))"),
    "prior_margin": Range(0),
    "beta_v": Range(0, 1, why="Eq. 8's rate"),
    "bv_init_deg2": Range(0, U16_MAX / 100, low_open=True, why="a variance, stored as u16 x 100"),
    "bv_min_deg2": Range(0, U16_MAX / 100, low_open=True, why="a variance, stored as u16 x 100"),
    "bv_max_deg2": Range(0, U16_MAX / 100, low_open=True, why="a variance, stored as u16 x 100"),
    "bm_limit_cdeg": Range(0, I16_MAX, low_open=True, why="a bias, stored as i16 cdeg"),
    "max_mean_step": Range(0, low_open=True),
}
# Every reward is in [FALL_REWARD, 0] (Eqs. 9 and 10), so with alpha in (0, 1] a Q value stays
# within max(|initial Q|, |FALL_REWARD| / (1 - gamma)); table.bin stores Q as i16.
Q_LIMIT = I16_MAX


def _kind(annotation) -> str:
    """A field's annotation in words, for a message."""
    names = {int: "a whole number", float: "a number", str: "text", bool: "true or false",
             dict: "a table of NAME = VALUE", list: "a list", tuple: "a list"}
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_kind(a) for a in args)
    if origin in (list, tuple):
        return f"a list of {_kind(args[0]).removeprefix('a ')}s" if args else "a list"
    return names.get(origin or annotation, str(annotation))


def _fits(value, annotation) -> bool:
    if annotation is type(None):
        return value is None
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_fits(value, a) for a in typing.get_args(annotation))
    if origin in (list, tuple):
        item = typing.get_args(annotation)[0] if typing.get_args(annotation) else object
        return isinstance(value, (list, tuple)) and all(_fits(v, item) for v in value)
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:     # a whole float from --set (all its values are numbers) counts
        return (isinstance(value, int) and not isinstance(value, bool)) or (
            isinstance(value, float) and value.is_integer())
    if annotation is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if annotation is object:
        return True
    return isinstance(value, origin or annotation)


def _numbers(value) -> list[float]:
    if isinstance(value, (list, tuple)):
        return [v for v in value if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else []


def check_field(name: str, value, annotation, where: str, limits: Range | None) -> None:
    """A UserError `where: name = value: must be ...` unless `value` is of `annotation`'s type,
    finite, and within `limits`."""
    def refuse(need: str):
        raise UserError(f"{where}: {name} = {value!r}: must be {need}")
    if not _fits(value, annotation):
        refuse(_kind(annotation) + (f" {limits.text()}" if limits else ""))
    for v in _numbers(value):
        if not math.isfinite(v):
            refuse("a finite number")
        if limits is not None and v not in limits:
            refuse(f"{limits.text()}" + (f" ({limits.why})" if limits.why else ""))


def check_fields(values: dict, cls, ranges: dict, where) -> None:
    """Each of `values` against `cls`'s field of that name; `where(name)` says where it came from.
    Unknown names are left to the caller, which knows what they may be."""
    hints = typing.get_type_hints(cls)
    for name, value in values.items():
        if name in hints:
            check_field(name, value, hints[name], where(name), ranges.get(name))


def check_q_bound(hyper, where) -> None:
    """Refuse learner settings under which Q could leave table.bin's i16 (found at export, after
    the whole run, otherwise)."""
    gamma = getattr(hyper, "gamma")
    bound = abs(task.FALL_REWARD) / (1.0 - gamma)
    starts = [abs(getattr(hyper, n)) for n in ("q_init", "prior_q") if hasattr(hyper, n)]
    for name, limit in (("gamma", bound), *zip(("q_init", "prior_q"), starts)):
        if limit > Q_LIMIT:
            raise UserError(f"{where(name)}: {name} = {getattr(hyper, name)!r}: Q could reach "
                            f"{limit:.4g}, beyond the table's i16 ({Q_LIMIT}); "
                            + ("keep gamma <= 0.9996" if name == "gamma" else f"keep |{name}| <= {Q_LIMIT}"))
    if hasattr(hyper, "bv_min_deg2") and not hyper.bv_min_deg2 <= hyper.bv_init_deg2 <= hyper.bv_max_deg2:
        raise UserError(f"{where('bv_init_deg2')}: bv_min_deg2 <= bv_init_deg2 <= bv_max_deg2 is "
                        f"needed, not {hyper.bv_min_deg2:g}, {hyper.bv_init_deg2:g}, {hyper.bv_max_deg2:g}")
