"""`bipedq bench NAME`: print benchmark figures. Each benchmark is a module in
bipedq/experiments/benchmarks/ with a docstring (its help line) and `run(args) -> int`."""
from __future__ import annotations

import importlib
import pkgutil

from bipedq.experiments import benchmarks


def _names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__))


def register(sub) -> None:
    from bipedq.commands import add_command
    p = add_command(
        sub, "bench", help="measure speed and size figures (make bench runs `all`)",
        description="Run one benchmark (a module of bipedq/experiments/benchmarks/), or all of them, and print "
        "its figures: simulator and learner speed, firmware size and step cost, link and upload "
        "throughput. Writes nothing.",
        examples=["bipedq bench sim                  # sim2d and sim3d against real time",
                  "bipedq bench firmware_size        # flash, RAM and stack per board",
                  "bipedq bench all --quick"])
    p.add_argument("name", choices=_names() + ["all"], help="which benchmark (all: each in turn)")
    p.add_argument("--quick", action="store_true", help="shorter runs, noisier figures")
    p.set_defaults(func=run)


def run(args) -> int:
    names = _names() if args.name == "all" else [args.name]
    status = 0
    for name in names:
        module = importlib.import_module(f"bipedq.experiments.benchmarks.{name}")
        print(f"== bench {name}: {(module.__doc__ or '').strip().splitlines()[0]}")
        status |= int(module.run(args) or 0)
    return status
