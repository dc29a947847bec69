"""The figures sim3d is judged by, from the command line (nice it: it is CPU-bound).

    python -m sim3d.measure speed [TERRAIN ...]      # us per 10 ms control period, x real time
    python -m sim3d.measure constant [TERRAIN] [PHASES]  # the 16 paradigm actions held constant
"""
from __future__ import annotations

import argparse
import os
import sys

from bipedq_core import profile as P
from sim2d.terrain import TERRAINS

from .model import CONTROL_PERIOD_S, periods_per_second, walk_constant


def speed(terrains=("flat",), n: int = 3000, repeats: int = 3) -> None:
    """CPU time per control period, standing and walking N_long's constant gait (best of
    `repeats`: the least disturbed by other processes sharing the core's caches)."""
    walking = P.ACTIONS_NAMES.index("N_long")
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores: CPU time still "
          "counts the caches and the core other processes share)")
    for terrain in terrains:
        for label, action in (("standing", None), ("walking N_long", walking)):
            pps = max(periods_per_second(terrain, n, action=action) for _ in range(repeats))
            print(f"{terrain}, {label}: {1e6 / pps:.1f} us per control period, "
                  f"{pps * CONTROL_PERIOD_S:.0f}x real time")


def constant(terrain: str = "flat", phases: int = 300) -> None:
    print(f"{terrain}: the 16 paradigm actions held constant, up to {phases} phases")
    for a in range(len(P.ACTIONS_NAMES)):
        r = walk_constant(a, terrain, phases)
        end = "fell" if r["fallen"] else ("crossed" if r["crossed"] else "walked all")
        print(f"  {a:2d} {r['name']:9s} phases {r['phases']:3d}  distance {r['distance_m']:6.3f} m  "
              f"heading {r['heading_deg']:+6.0f} deg  ({end})", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim3d.measure", description=__doc__.splitlines()[0])
    ap.set_defaults(what="speed", terrains=["flat"])     # no subcommand: speed on flat ground
    sub = ap.add_subparsers(dest="what")
    sp = sub.add_parser("speed", help="us per 10 ms control period, and x real time")
    sp.add_argument("terrains", nargs="*", choices=TERRAINS, default=["flat"], metavar="TERRAIN",
                    help=f"one or more of {', '.join(TERRAINS)} (default flat)")
    cp = sub.add_parser("constant", help="the 16 paradigm actions held constant")
    cp.add_argument("terrain", nargs="?", choices=TERRAINS, default="flat", metavar="TERRAIN",
                    help=f"one of {', '.join(TERRAINS)} (default flat)")
    cp.add_argument("phases", nargs="?", type=int, default=300, help="gait phases per walk (default 300)")
    args = ap.parse_args(argv)
    if args.what == "constant":
        if args.phases < 1:
            ap.error(f"phases must be at least 1, not {args.phases}")
        constant(args.terrain, args.phases)
    else:
        speed(tuple(args.terrains))
    return 0


if __name__ == "__main__":
    sys.exit(main())
