"""The report's figures (matplotlib, Agg): Figs. 14-19 from the training logs and the greedy
evaluations of eval.csv. draw() returns {file name: title} in the order the markdown shows them."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .metrics import Results, smooth
from bipedq.training import mean_steps_ceiling
from bipedq_core import task

from .runs import CAQ_EXPERIMENTS, RunData

GREEDY_FIGURE = "greedy_evaluations.png"
GREEDY_RUNS = {"flat_caq": "CAQ flat", "flat_daq": "DAQ flat", "uphill_caq": "CAQ uphill",
               "downhill_caq": "CAQ downhill"}


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _plot_curves(ax, curves: dict[str, np.ndarray], window: int, ylabel: str):
    for label, runs in curves.items():
        x = np.arange(1, runs.shape[1] + 1)
        smoothed = np.stack([smooth(r, window) for r in runs])
        ax.plot(x, smoothed.mean(axis=0), label=f"{label} (mean of {runs.shape[0]} seeds)")
        ax.fill_between(x, smoothed.min(axis=0), smoothed.max(axis=0), alpha=0.2)
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend()


def _figure(path: Path, title: str, curves: dict, window: int, ylabel: str) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    _plot_curves(ax, curves, window, ylabel)
    ax.set_title(title + (f" (moving average over {window} episodes)" if window > 1 else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _eval_figure(path: Path, eval_logs: dict[str, list[dict]], names: dict[str, str]) -> None:
    """The greedy evaluations of eval.csv (every 25 episodes): each seed's mean steps. An
    evaluation that stopped early, once it could no longer become a finalist, is drawn as a
    triangle at the most it could have reached: every robot left walked in full."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.6 * len(names)), sharex=True)
    for ax, (name, label) in zip(np.atleast_1d(axes), names.items()):
        max_steps = task.EPISODE_STEPS[CAQ_EXPERIMENTS[name][1]]
        for s, ev in enumerate(eval_logs[name]):
            if not len(ev["episode"]):
                continue
            robots = ev["robots"]
            everyone = robots.max()
            full = (robots == 0) | (robots == everyone)
            line, = ax.plot(ev["episode"][full], ev["steps"][full], ".", alpha=0.6, label=f"seed {s}")
            ceiling = mean_steps_ceiling(ev["steps"] * robots, robots, max(everyone, 1), max_steps)
            ax.plot(ev["episode"][~full], ceiling[~full], "v", ms=3, alpha=0.4, color=line.get_color())
        ax.set_ylabel(f"{label}\nsteps")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("episode")
    fig.suptitle("Greedy policy evaluated every 25 episodes (eval.csv); table.bin is the best\n"
                 "(triangles: stopped early, unable to become a finalist; the most it could reach)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def draw(results: Results, data: RunData, figures: Path) -> dict[str, str]:
    figures.mkdir(parents=True, exist_ok=True)
    st, dist, window = results.steps, results.distance, results.window
    figs = {
        "fig14_flat_steps.png": ("Fig. 14: steps per episode on flat ground",
                                 {"CAQ": st["flat_caq"], "DAQ": st["flat_daq"]}, window, "steps (gait phases)"),
        "fig15_flat_distance.png": ("Fig. 15: distance per episode on flat ground",
                                    {"CAQ": dist["flat_caq"], "DAQ": dist["flat_daq"]}, window, "distance (m)"),
        "fig16_uphill_steps.png": ("Fig. 16: CAQ uphill", {"CAQ uphill": st["uphill_caq"]}, window, "steps"),
        "fig17_downhill_steps.png": ("Fig. 17: CAQ downhill", {"CAQ downhill": st["downhill_caq"]}, window, "steps"),
        "fig18_seesaw_ktl.png": ("Fig. 18: KTL on the seesaw", {"KTL": dist["seesaw_ktl"]}, 1, "distance (m)"),
        "fig19_seesaw_experiences.png": (
            "Fig. 19: the seesaw with KTL vs each experience alone",
            {"KTL": dist["seesaw_ktl"], "flat only": dist["seesaw_only_flat"],
             "uphill only": dist["seesaw_only_uphill"], "downhill only": dist["seesaw_only_downhill"]},
            1, "distance (m)"),
    }
    for fname, (title, curves, w, ylabel) in figs.items():
        _figure(figures / fname, title, curves, w, ylabel)
    _eval_figure(figures / GREEDY_FIGURE, data.eval_logs, GREEDY_RUNS)
    return {fname: title for fname, (title, *_rest) in figs.items()}
