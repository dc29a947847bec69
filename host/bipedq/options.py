"""Range checks of numeric command-line options, for a command's run() to make before anything
starts (a port opened, a folder written, a firmware booted): a value out of range is one
UserError naming the option, the allowed range and the value given ("--seed must be >= 0, not
-1"), where it would otherwise fail deep inside (a simulator's seeding) or be taken at its word
(a negative timeout). An option left unset (None) passes: its default applies.

Not argparse `type=` functions, so that a command's register() stays a list of its options."""
from __future__ import annotations

from bipedq.errors import UserError


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def at_least(option: str, value, low, unit: str = "") -> None:
    """`value` >= low (a count, an index, a seed)."""
    if value is not None and value < low:
        raise UserError(f"{option} must be >= {_shown(low)}{unit and ' ' + unit}, not {_shown(value)}")


def above(option: str, value, low=0, unit: str = "") -> None:
    """`value` > low (a time, a rate)."""
    if value is not None and not value > low:       # `not >`: a NaN is refused too
        raise UserError(f"{option} must be > {_shown(low)}{unit and ' ' + unit}, not {_shown(value)}")


def seed(option: str, value) -> None:
    """A seed: a whole number >= 0 (numpy's and gymnasium's seeding refuse a negative one)."""
    at_least(option, value, 0)
