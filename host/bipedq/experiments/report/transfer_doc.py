"""The generated part of docs/sim3d.md (`bipedq transfer`): tables and figures from what
bipedq.experiments.sim_transfer measured."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from bipedq_core import profile as P
from bipedq_core import task

from bipedq.experiments.sim_transfer import _shown

from .figures import _pyplot
from .metrics import smooth

CONSTANTS_FIGURE = "sim3d_constants.png"
ZMP_FIGURE = "sim3d_zmp_traces.png"
TRAINING_FIGURE = "sim3d_training.png"


def write_between(doc: Path, begin: str, end: str, body: str) -> None:
    """Replace what lies between the markers (appending them if the document lacks them)."""
    text = doc.read_text() if doc.exists() else ""
    block = f"{begin}\n\n{body.rstrip()}\n\n{end}"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = head + block + tail
    else:
        text = text.rstrip() + ("\n\n" if text else "") + block + "\n"
    doc.write_text(text)


def _walk(r, crossed: bool | None = None) -> str:
    """'phases (distance, how it ended)'; a HIL walk (bipedq.hil.WalkResult) is told `crossed`."""
    crossed = r.crossed if crossed is None else crossed
    end = "crossed" if crossed else ("fell" if r.fallen else "no fall")
    return f"{r.steps} ({r.distance_m:.2f} m, {end})"


def constants_figure(path: Path, consts: dict) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    x = np.arange(len(P.ACTIONS_NAMES))
    for ax, terrain in zip(axes.flat, ("flat", "uphill", "downhill", "seesaw")):
        for k, (sim, color) in enumerate((("sim2d", "tab:blue"), ("sim3d", "tab:orange"))):
            steps = [r.steps for r in consts[terrain, sim]]
            ax.bar(x + (k - 0.5) * 0.4, steps, 0.4, label=sim, color=color)
        ax.axhline(task.EPISODE_STEPS[terrain], color="grey", lw=0.8, ls="--")
        ax.set_title(f"{terrain}: phases walked, constant action")
        ax.set_xticks(x, P.ACTIONS_NAMES, rotation=60, fontsize=7)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def zmp_figure(path: Path, traces: dict, action: int) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for sim, tr in traces.items():
        t_s = np.arange(len(tr.x_mm)) * P.ROBOT_CONTROL_PERIOD_MS / 1000.0
        axes[0].plot(t_s, tr.x_mm, label=sim + (" (fell)" if tr.fallen else ""))
        axes[1].plot(t_s, tr.y_mm, label=sim + (" (fell)" if tr.fallen else ""))
    half_w, half_l = P.FOOT_WIDTH_DMM / 20.0, P.FOOT_LENGTH_DMM / 20.0
    for ax, half, name in ((axes[0], half_w, "lateral x (mm, + = robot's left)"),
                           (axes[1], half_l, "sagittal y (mm, + = toe)")):
        ax.axhline(half, color="grey", lw=0.8, ls="--")
        ax.axhline(-half, color="grey", lw=0.8, ls="--")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("time (s): phase 1, then two gait cycles (phases 2-7)")
    axes[0].set_title(f"ZMP under the support foot, constant action {P.ACTIONS_NAMES[action]}, "
                      "flat ground (dashed: the sole's edges)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def training_figure(path: Path, curves: dict[str, np.ndarray]) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, steps in curves.items():
        ax.plot(np.arange(1, len(steps) + 1), smooth(steps, 50), label=label)
    ax.set_xlabel("episode")
    ax.set_ylabel("phases walked (moving average, 50 episodes)")
    ax.set_title("DAQ and CAQ on flat ground: trained on sim2d, and on sim3d from scratch")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def render(consts, best, traces, rows, rob, scratch, runs: Path, figures: Path, doc_dir: Path,
           firmware, wall_s: float, args) -> str:
    from bipedq.training import read_log
    rel = os.path.relpath(figures, doc_dir)
    # The command as typed where it ran: `--doc docs/sim3d.md` updates the checkout's document.
    command = "bipedq transfer" + (f" --doc {args.doc}" if getattr(args, "doc", None) else "")
    out = [f"_Written by `{command}` ({wall_s / 60:.1f} min on this machine); "
           f"sim2d tables from `{_shown(runs)}/`._", ""]

    out += ["### The 16 constant paradigm actions", "",
            "Each action held constant with zero bias from the stand pose, nominal robot, env seed 0: "
            "phases walked (of 300 on flat, 100 elsewhere), distance and how the walk ended. The "
            "best of each simulator is in bold.", "",
            "| action | " + " | ".join(f"{t} sim2d | {t} sim3d" for t in ("flat", "uphill", "downhill", "seesaw")) + " |",
            "|---|" + "---|" * 8]
    for a, name in enumerate(P.ACTIONS_NAMES):
        cells = []
        for t in ("flat", "uphill", "downhill", "seesaw"):
            for s in ("sim2d", "sim3d"):
                c = _walk(consts[t, s][a])
                cells.append(f"**{c}**" if best[t, s] == a else c)
        out.append(f"| {a} {name} | " + " | ".join(cells) + " |")
    constants_figure(figures / CONSTANTS_FIGURE, consts)
    out += ["", f"![constant gaits]({rel}/{CONSTANTS_FIGURE})", ""]

    action = best["flat", "sim2d"]
    zmp_figure(figures / ZMP_FIGURE, traces, action)
    out += ["### ZMP over a gait cycle", "",
            f"The ZMP under the support foot after every control cycle, as the firmware computes it "
            f"from the foot boards (Eq. 2), walking sim2d's best constant gait "
            f"({P.ACTIONS_NAMES[action]}) on flat ground.", "",
            f"![ZMP traces]({rel}/{ZMP_FIGURE})", ""]

    out += ["### Zero-shot transfer: the sim2d tables on sim3d", "",
            ("Each table trained on sim2d, uploaded to the firmware "
             f"({firmware}, the real build) and walked on sim3d's nominal robot through the virtual "
             "Dynamixel bus, lock-stepped. Beside it: the Python evaluation of the same table on "
             "both simulators, and each simulator's best constant gait on that terrain."
             if firmware else "Each table trained on sim2d, evaluated in Python on both simulators."), "",
            "| table | on sim2d | on sim3d (Python) | on sim3d (firmware) | actions agree | "
            "best constant, sim3d | command |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        b = best[r.terrain, "sim3d"]
        hil = _walk(r.hil, r.hil_crossed) if r.hil is not None else "-"
        out.append(f"| {r.label} | {_walk(r.sim2d)} | {_walk(r.sim3d)} | {hil} | {r.actions_agree or '-'} | "
                   f"{P.ACTIONS_NAMES[b]}: {_walk(consts[r.terrain, 'sim3d'][b])} | `{r.command}` |")
    out.append("")

    if rob:
        out += ["### The robot family on both simulators", "",
                f"Family-trained tables on {args.count} held-out robots of the {args.robots} family "
                "(held-out seed 0), on each simulator, beside that simulator's best constant gait "
                "of the nominal robot and of the family's selection robots.", ""]
        for (name, sim), r in rob.items():
            out.append(f"- **{name} on {sim}**:")
            out += [f"  - `{line.strip()}`" for line in r.lines()[1:]]
        out += ["", f"Command: `bipedq evaluate runs/NAME --robots {args.robots} --sim SIM`.", ""]

    if scratch:
        curves = {}
        for name in ("flat_daq", "flat_caq"):
            two = runs / name / "log.csv"
            if two.exists():
                curves[f"{name} on sim2d"] = read_log(two)["steps"]
            three = scratch[name] / "log.csv"
            if three.exists():
                curves[f"{name} on sim3d"] = read_log(three)["steps"]
        training_figure(figures / TRAINING_FIGURE, curves)
        out += ["### Training on sim3d from scratch", "",
                "DAQ and CAQ with the paper's settings (configs/flat_daq.toml, flat_caq.toml), "
                f"{args.train_episodes} episodes, trained on sim3d (`bipedq train --config "
                "configs/flat_daq.toml --sim sim3d --out DIR`), beside the same runs on sim2d.", "",
                "| run | episodes | last 250: mean phases | falls | train time |", "|---|---|---|---|---|"]
        for label, steps in curves.items():
            name, _, sim = label.partition(" on ")
            d = (runs / name) if sim == "sim2d" else scratch[name]
            log = read_log(d / "log.csv")
            from bipedq.training import read_checkpoint
            meta = read_checkpoint(d / "checkpoint.npz")[0] if (d / "checkpoint.npz").exists() else {}
            out.append(f"| {label} | {len(steps)} | {np.mean(steps[-250:]):.1f} | "
                       f"{int(log['fallen'].sum())} | {meta.get('train_s', 0.0):.0f} s |")
        out += ["", f"![training]({rel}/{TRAINING_FIGURE})", ""]
    return "\n".join(out)
