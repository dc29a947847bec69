"""Validation plots for docs/sim2d.md: `python -m sim2d.figures [--out docs/figures]`.

sim2d_zmp.png: the ZMP (Eq. 2 on the virtual sensors) under the support foot over 60 phases
of the open-loop gait on flat ground, drawn on the sole with its 9x9 state grid;
sim2d_forces.png: the eight sensor forces over the same run, with the phase boundaries.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bipedq_core import chain
from bipedq_core import profile as P


def trace(terrain: str = "flat", action: int = 5, phases: int = 60):
    from .model import BipedModel, control_cycle
    m = BipedModel(terrain)
    clock = chain.GaitClock()
    goals = [chain.goal_positions(P.GAIT_KEYFRAMES[k], chain.element_angles_cdeg(action, [0] * 7))
             for k in range(7)]
    rows = []
    while clock.phase == 0 or len(rows) < P.GAIT_SETTLE_CYCLES + phases * 10:
        g = P.GAIT_STAND_POSE if clock.phase == 0 else goals[clock.phase - 1]
        phase = clock.phase
        registers = control_cycle(m, g)
        clock.tick()
        per = chain.perceive(*registers)
        rows.append((phase, registers[0], per))
        if per.fallen:
            break
    return rows


def main(argv=None) -> int:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = trace()
    t = np.arange(len(rows)) * P.ROBOT_CONTROL_PERIOD_MS / 1000.0
    forces = np.array([r[1] for r in rows]) / 1000.0
    zmp = np.array([(r[2].zmp_x_dmm, r[2].zmp_y_dmm, r[2].support_foot) for r in rows], float)
    hw, hl = P.FOOT_WIDTH_DMM / 20, P.FOOT_LENGTH_DMM / 20    # mm
    fig, ax = plt.subplots(figsize=(4, 5.5))
    for k in range(P.STATE_GRID_COLS + 1):
        x = -hw + 2 * hw * k / P.STATE_GRID_COLS
        ax.plot([x, x], [-hl, hl], color="0.85", lw=0.6)
    for k in range(P.STATE_GRID_ROWS + 1):
        y = -hl + 2 * hl * k / P.STATE_GRID_ROWS
        ax.plot([-hw, hw], [y, y], color="0.85", lw=0.6)
    for foot, colour, name in ((0, "tab:blue", "right foot support"), (1, "tab:red", "left foot support")):
        sel = zmp[:, 2] == foot
        ax.plot(zmp[sel, 0] / 10, zmp[sel, 1] / 10, ".", ms=3, color=colour, label=name)
    ax.set_xlim(-hw * 1.1, hw * 1.1), ax.set_ylim(-hl * 1.1, hl * 1.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm, + = robot's left)"), ax.set_ylabel("y (mm, + = toe)")
    ax.set_title("ZMP under the support foot (Eq. 2)")
    ax.legend(loc="lower center", fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out / "sim2d_zmp.png", dpi=120)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    labels = ["f1 toe -x", "f2 toe +x", "f3 heel -x", "f4 heel +x"]
    for side, ax in enumerate(axes):
        for k in range(4):
            ax.plot(t, forces[:, 4 * side + k], lw=0.8, label=labels[k])
        starts = [i for i in range(1, len(rows)) if rows[i][0] != rows[i - 1][0]]
        for i in starts:
            ax.axvline(t[i], color="0.85", lw=0.5)
        ax.set_ylabel(f"{'right' if side == 0 else 'left'} foot (N)")
    axes[0].legend(ncol=4, fontsize=7, loc="upper right")
    axes[1].set_xlabel("time (s): 0.3 s settling, then the gait phases (grey lines)")
    fig.suptitle("virtual foot sensors, open-loop gait on flat ground")
    fig.tight_layout()
    fig.savefig(args.out / "sim2d_forces.png", dpi=120)
    print(f"wrote {args.out / 'sim2d_zmp.png'} and {args.out / 'sim2d_forces.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
