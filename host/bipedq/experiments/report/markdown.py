"""docs/replication.md from the report's Results (metrics) and RunData (runs): text only."""
from __future__ import annotations

from pathlib import Path

import os

import numpy as np

from bipedq_core.task import crossing_task

from .metrics import PAPER_TABLE2, Results, RobustnessResults, fmt_episodes
from .runs import CAQ_EXPERIMENTS, LAST_POLICY_EPISODES, TABLE_RUNS, RunData

DIFFERENCES = [
    "- Simulator: sim2d is two coupled planar pymunk models (sagittal and lateral), not Webots' 3-D "
    "model; absolute distances and step counts are not comparable, only the shape of the curves.",
    "- One learning step is one gait phase (10-20 control cycles of 10 ms); an episode is up to 300 "
    "phases on flat and 100 on slopes and the seesaw, as the paper's step limits.",
    "- T, beta_v, the bias limits and lambda are not given by the paper; ours and their reasons are in "
    "docs/learners.md. Eq. 6's step beta_m*|dQ| is capped at 1 (as printed, a fall would throw Bm far "
    "past the sampled bias); B (hence Bm) is clipped to +-300 cdeg and Bv to [0.01, 4] deg^2.",
    "- lambda = 0.1: falling must stay worse than any walk. Walking on forever with the ZMP d cm off "
    "is worth -lambda*d/(1-gamma) against -10 for a fall, and d reaches 6 cm on this sole; at the "
    "paper's upper values a walk near the sole's edge would be worth less than falling at once.",
    "- Q starts at -10 (a fall), and ties between equal Q values are broken at random while "
    "learning: 0 made the greedy policy keep trying untried entries, and lowest-index ties handed "
    "an untrained learner E_short, which walks on flat ground (docs/learners.md).",
    "- table.bin is the best of the greedy evaluations the trainer runs every 25 episodes "
    "(eval.csv), not the last policy: with alpha = 0.9 one fall rewrites a Q entry the walk "
    "passes every gait cycle. Over a robot family the 5 best, the untrained policy among them, "
    "walk again on fresh robots and the best there is table.bin (finalists.csv; "
    "docs/experiments/finalists.md). The section 'The final tables' shows these.",
    "- sim2d's soles are 4 mm rockers and its bodies are damped (30% of velocity kept per second), "
    "standing in for rubber soles and servo friction; without the damping a wrong action made the "
    "robot fall up to 160 phases later and nothing could be learned (docs/sim2d.md, Learnability).",
    "- The seesaw board rests at 2.5 deg, the slopes' angle, so its halves are the uphill and "
    "downhill the experiences learned; at 5 deg no switch between them crossed it (docs/experiments/seesaw-board-and-crossing.md).",
    "- KTL's c of Eq. 10 is our reading: the number of grid cells the ZMP moved between s_t and s_t+1.",
    "- 'Finishing' the seesaw is an episode whose distance reaches the board's far end "
    "(sim2d.terrain.SEESAW_FINISH_M from the robot's start on the near half). The seesaw episode "
    "ends there, crossed, not fallen: stepping 2 cm down off the board made every crossing a fall, "
    "so Eq. 10 gave crossing the board the same -10 as falling on it, and KTL learned to stop short.",
    "- The paper shows one run per curve; we show the mean and spread of several seeds.",
]
ROBUSTNESS_TITLE = "Robustness: robots that are not the model"
# Learning on the robot is not trained by `bipedq report` (it walks the firmware in QEMU, in real
# time: hours); the report links the findings page that holds its measurements.
ON_ROBOT_TITLE = "Learning on the robot"
ON_ROBOT_PAGE = "docs/experiments/learning-on-the-robot.md"


def _met(ok) -> str:
    return ok if isinstance(ok, str) else ("yes" if ok else "**no**")


def _walk(w) -> str:
    """A nominal walk: phases, distance, and how it ended."""
    return f"{w.steps} phases, {w.distance_m:.2f} m" + (", crossed" if w.crossed else (", fell" if w.fallen else ""))


def _value(v) -> str:
    if isinstance(v, tuple):
        return f"{_value(v[0])} (each)" if len(set(v)) == 1 else ", ".join(map(_value, v))
    return str(v) if isinstance(v, (int, np.integer)) else f"{v:.4g}"


def _cell(steps: int, crossed: bool) -> str:
    """One sweep walk: its phases, 'c' after them where it crossed the seesaw."""
    return f"{steps}c" if crossed else str(steps)


def _cells(steps: list[int], crossed: list[bool]) -> str:
    return ", ".join(_cell(s, c) for s, c in zip(steps, crossed))


def robustness_lines(rob: RobustnessResults) -> list[str]:
    """The section 'Robustness: robots that are not the model'."""
    from bipedq.robustness import BEST_FAMILY_CONSTANT_ROBOTS
    from bipedq.training.priors import FAMILY_PRIOR_MARGIN
    trained = (f"Every run trained over family {rob.trained_over!r}, a new robot each episode "
               "(`bipedq report --robots`), with alpha 0.1 and, for CAQ and DAQ, Q starting from the "
               "family's best constant gait on its selection robots, kept greedy unless another action "
               f"beats it by a Q margin of {FAMILY_PRIOR_MARGIN} (bipedq.training.priors.family_settings; "
               "docs/learners.md, 'Learning over a robot family')."
               if rob.trained_over else
               "Every run trained on the nominal robot alone (`bipedq report --robots FAMILY` trains the "
               "runs over a family instead, with the family settings).")
    lines = [
        f"## {ROBUSTNESS_TITLE}", "",
        f"Each table (table.bin, greedy as the firmware runs it) on the nominal robot, on {rob.count} "
        f"held-out robots of family {rob.family!r} (held-out seed {rob.seed}: a stream no training run "
        "draws from) and one parameter at a time, always beside the constant gait: the best of the 16 "
        "paradigm actions held constant with zero bias on the nominal robot (crossing first, then "
        "phases, then distance), walked on the same robots (bipedq.robustness, as `bipedq evaluate DIR "
        f"--robots {rob.family} --count {rob.count} --one-at-a-time`). {trained} 'Full' is the whole "
        "episode (300 phases on flat, 100 on the slopes) or, on the seesaw, the board crossed. The "
        "last two columns are the stronger baseline: the constant action that does best on "
        f"{BEST_FAMILY_CONSTANT_ROBOTS} of the family's selection robots (never the held-out ones), the "
        "open-loop gait a builder would pick after trying all 16 on a few robots.",
        "",
        "| run | seed | constant action | nominal robot: table | nominal robot: constant "
        "| held-out full: table | held-out full: constant | held-out mean distance: table "
        "| held-out mean distance: constant | family's constant action | its full | its mean distance |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n, per_seed in rob.runs.items():
        for k, (r, c, f) in enumerate(zip(per_seed, rob.comparisons[n], rob.family_comparisons[n])):
            lines.append(f"| {n} | {k} | {r.constant_action} | {_walk(r.nominal_table)} | {_walk(r.nominal_baseline)} "
                         f"| {c.table_full}/{c.count} ({100 * c.table_full / c.count:.0f}%) "
                         f"| {c.baseline_full}/{c.count} ({100 * c.baseline_full / c.count:.0f}%) "
                         f"| {c.table_mean_m:.2f} m | {c.baseline_mean_m:.2f} m "
                         f"| {r.held.family_action} | {f.baseline_full}/{f.count} | {f.baseline_mean_m:.2f} m |")
    lines += ["", "Does the table beat the constant gait on the held-out robots (the full episode on at "
              "least as many robots, and farther on average)?", ""]
    lines += [f"- **{n}**: {v.text}; against the family's constant gait, {rob.family_verdicts[n].text}"
              for n, v in rob.verdicts.items()]
    lines += ["", "### One parameter at a time", "",
              "Each range of the family at its low and at its high end, the robot otherwise nominal: "
              "phases walked by the table (one figure per seed) and by the constant gait.", ""]
    for n, rows in rob.sweeps.items():
        table_full, base_full = rob.sweep_full[n]
        per_seed = rob.runs[n]
        lines += [f"#### {n} ({TABLE_RUNS[n]}, {rob.max_steps[n]} phases; constant action "
                  f"{per_seed[0].constant_action})", "",
                  "| parameter | low | table | constant | high | table | constant |",
                  "|---|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r.path} | {_value(r.low)} | {_cells(r.table_low, r.table_low_crossed)} "
                         f"| {_cell(r.baseline_low, r.baseline_low_crossed)} | {_value(r.high)} "
                         f"| {_cells(r.table_high, r.table_high_crossed)} | {_cell(r.baseline_high, r.baseline_high_crossed)} |")
        ends = f"{', '.join(map(str, table_full))} of {2 * len(rows)} ends (table, per seed), {base_full} (constant gait)"
        if crossing_task(TABLE_RUNS[n]):
            lines += ["", f"c: crossed the board, which ends the episode before 100 phases. Crossed at {ends}.", ""]
        else:
            lines += ["", f"Full episode at {ends}.", ""]
    return lines


def on_robot_lines(link: str) -> list[str]:
    """The section on learning on the robot: a link to its findings page (ON_ROBOT_PAGE, `link`
    relative to the report), whose runs `bipedq report` does not make."""
    return [f"## {ON_ROBOT_TITLE}", "",
            f"Fine-tuning on the robot, through the firmware, is measured apart from this report (it walks "
            f"the firmware in real time): [{Path(link).name}]({link}).", ""]


def render(results: Results, data: RunData, figures: dict[str, str], rel_figures: str,
           wall_s: float | None, command: str, on_robot: list[str] | None = None) -> str:
    """on_robot: the lines of the section on learning on the robot (on_robot_lines), placed
    before the figures; None leaves it out."""
    from sim2d.terrain import SEESAW_FINISH_M as finish_m
    schedule, seeds = data.schedule, data.seeds
    dist, full = results.distance, results.full
    n_eps = dist["flat_caq"].shape[1]
    lines = [
        "# Replication report",
        "",
        f"Written by `{command}` ({schedule.name} schedule: {schedule.flat_episodes} episodes on flat, "
        f"{schedule.slope_episodes} on each slope, {schedule.seesaw_episodes} on the seesaw; "
        f"{seeds} seeds, exploration T = {schedule.decay_T:g}"
        + (f"; every run trained over robot family {schedule.robots!r}" if schedule.robots else "")
        + (f"; this invocation took {wall_s / 60:.1f} min of wall time, training every run not already "
           "in its runs folder" if wall_s else "")
        + ").",
        f"Training time per run, one process each ({os.cpu_count()} cores shared): "
        + ", ".join(f"{name} {np.mean(t):.0f} s" for name, t in data.train_seconds.items()) + ".",
        "Paper: Lin et al., IEEE Access 4 (2016); its numbers come from Webots, ours from sim2d.",
        "Curves show the mean over seeds; the band spans the seeds' min..max.",
        "",
        "## Table 2: distance over the last five episodes (flat)",
        "",
        "| episode | CAQ (m), mean ± sd over seeds | DAQ (m), mean ± sd | paper CAQ | paper DAQ |",
        "|---|---|---|---|---|",
    ]
    for i in range(5):
        c, d = results.last5_caq[:, i], results.last5_daq[:, i]
        lines.append(f"| {n_eps - 4 + i} | {c.mean():.3f} ± {c.std():.3f} | {d.mean():.3f} ± {d.std():.3f} "
                     f"| {PAPER_TABLE2[i][0]:.4f} | {PAPER_TABLE2[i][1]:.4f} |")
    lines += [
        "",
        f"CAQ walks **{100 * results.gain:+.0f}%** as far as DAQ over the last five episodes "
        "(paper: +24%; target ≥ +20%).",
        "",
        "## Headline results",
        "",
        "| result | ours | paper |",
        "|---|---|---|",
        f"| first full 300-step flat episode, CAQ | {fmt_episodes(full['flat_caq'])} | (fewer episodes than DAQ) |",
        f"| first full 300-step flat episode, DAQ | {fmt_episodes(full['flat_daq'])} | |",
        f"| first 100-step uphill episode (CAQ) | {fmt_episodes(full['uphill_caq'])} | 2100 |",
        f"| first 100-step downhill episode (CAQ) | {fmt_episodes(full['downhill_caq'])} | 2105 |",
        f"| first seesaw episode walked off the board's far end ({finish_m:.2f} m), KTL "
        f"| {fmt_episodes(full['seesaw_ktl'])} | within 100 |",
    ]
    for e in ("flat", "uphill", "downhill"):
        lines.append(f"| ... {e} experience alone | {fmt_episodes(full[f'seesaw_only_{e}'])} | never |")
    names = ("flat", "uphill", "downhill")
    lines.append("| fixed stage -> experience switches that cross the board, of 27 (rising, level, falling) | "
                 + "; ".join(f"seed {k}: {len(c)} (" + (", ".join("/".join(names[i] for i in a) for a in c)
                                                        or "none") + ")"
                             for k, c in enumerate(data.switches)) + " | |")
    lines += ["", "## Targets (issue 5)", "", "| target | met | ours |", "|---|---|---|"]
    lines += [f"| {t} | {_met(ok)} | {how} |" for t, ok, how in results.verdicts]
    lines += [""]
    if any(isinstance(ok, str) for _, ok, _ in results.verdicts):
        lines.append("'Partly' means met in part: for the slopes, training episodes reach 100 steps and "
                     "every final table walks 100 but the training episodes do not stay there; for KTL, "
                     "some seeds, not all.")
    lines += [
        f"'Steadily from' is the first episode after which 9 in 10 of the next {results.reliable_window} "
        f"({results.ktl_window} on the seesaw) reach the limit; a single early episode at the limit is "
        "exploration's luck, not learning (the next table shows whether episodes grow).",
        "",
        "## Does learning improve the walk?",
        "",
        "Mean steps per episode over the first and the last tenth of each run (mean over seeds).",
        "",
        "| run | first tenth | last tenth | change |",
        "|---|---|---|---|",
    ]
    for n, (a, b) in results.improvement.items():
        lines.append(f"| {n} | {a:.1f} | {b:.1f} | {100 * (b / a - 1):+.0f}% |")
    lines += [
        "",
        "## The final tables, greedy (as the firmware runs them: `bipedq evaluate`)",
        "",
        "| run | terrain | distance (m) per seed | steps per seed | falls |",
        "|---|---|---|---|---|",
    ]
    for n, rs in data.greedy.items():
        terrain = CAQ_EXPERIMENTS[n][1] if n in CAQ_EXPERIMENTS else "seesaw"
        lines.append(f"| {n} | {terrain} | {', '.join(f'{r.distance_m:.2f}' for r in rs)} | "
                     f"{', '.join(str(r.steps) for r in rs)} | {sum(r.fallen for r in rs)}/{len(rs)} |")
    lines += [
        "",
        "## The last policy of each run, frozen",
        "",
        f"Mean steps over {LAST_POLICY_EPISODES} fresh episodes of the learner as the run left it "
        "(its checkpoint, not the best table above): greedy as the firmware runs it (CAQ: B = Bm), "
        "and exploring as in training (the last epsilon; CAQ: B sampled around Bm).",
        "",
        "| run | greedy, per seed | exploring, per seed |",
        "|---|---|---|",
    ]
    for n, last in data.last_policy.items():
        lines.append(f"| {n} | {', '.join(f'{g:.0f}' for g, _ in last)} | "
                     f"{', '.join(f'{t:.0f}' for _, t in last)} |")
    lines += [""]
    if results.robustness is not None:
        lines += robustness_lines(results.robustness)
    lines += on_robot or []
    lines += ["## Figures", ""]
    for fname, title in figures.items():
        lines += [f"### {title}", "", f"![{title}]({rel_figures}/{fname})", ""]
    lines += ["### The greedy policy during training", "",
              "With alpha = 0.9 one fall rewrites a Q entry the walk passes every gait cycle, so the "
              "greedy policy jumps between walking the whole episode and falling within a cycle; the "
              "trainer keeps the best evaluation as table.bin.", "",
              f"![greedy evaluations]({rel_figures}/greedy_evaluations.png)", ""]
    lines += ["## Where we differ from the paper", ""] + DIFFERENCES + [""]
    return "\n".join(lines)
