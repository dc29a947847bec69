"""The replication report: train the paper's experiments over several seeds (in parallel
processes), judge every table on held-out robots beside the constant gait, then draw Figs.
14-19 and Table 2 and write docs/replication.md.

- runs: the schedules, planning and running the jobs, and loading what the report is drawn from;
- metrics: pure functions of that data, the numbers and the verdicts (a Results);
- figures: matplotlib;
- markdown: the text of docs/replication.md.
"""
from __future__ import annotations

import os
from pathlib import Path

from bipedq import paths

from . import figures as _figures
from . import markdown as _markdown
from . import metrics, runs as _runs
from .markdown import DIFFERENCES, ROBUSTNESS_TITLE
from .metrics import Results, compute, first_episode_reaching, first_episode_reliably
from .runs import (CAQ_EXPERIMENTS, EXPERIENCES, FULL, KTL_EPISODES, LAST_POLICY_EPISODES,
                   PAPER_EPISODES, QUICK, ROBUSTNESS_FAMILY, ROBUSTNESS_ROBOTS, ROBUSTNESS_SEED,
                   TABLE_RUNS, RunData, Schedule, fixed_switches, plan, robustness_plan, run_all)


def write_report(schedule: Schedule, runs: Path, doc: Path, figures: Path, wall_s: float | None,
                 command: str) -> dict:
    """Draw the figures and write the markdown; returns the headline numbers."""
    data = _runs.load(schedule, Path(runs))
    results = compute(data)
    drawn = _figures.draw(results, data, Path(figures))
    rel = os.path.relpath(figures, Path(doc).parent)
    Path(doc).write_text(_markdown.render(results, data, drawn, rel, wall_s, command,
                                          on_robot=on_robot_section(Path(doc))))
    rob = results.robustness
    return {"caq_vs_daq": results.gain, "full": results.full, "verdicts": results.verdicts,
            "robustness": {n: v.met for n, v in rob.verdicts.items()} if rob else {}}


def on_robot_section(doc: Path) -> list[str]:
    """The section on learning on the robot, linking its findings page from `doc`'s folder."""
    page = paths.ROOT / _markdown.ON_ROBOT_PAGE
    return _markdown.on_robot_lines(os.path.relpath(page, Path(doc).resolve().parent))


__all__ = ["CAQ_EXPERIMENTS", "DIFFERENCES", "EXPERIENCES", "FULL", "KTL_EPISODES", "LAST_POLICY_EPISODES",
           "PAPER_EPISODES", "QUICK", "ROBUSTNESS_FAMILY", "ROBUSTNESS_ROBOTS", "ROBUSTNESS_SEED",
           "ROBUSTNESS_TITLE", "Results", "RunData", "Schedule", "TABLE_RUNS", "compute",
           "first_episode_reaching", "first_episode_reliably", "fixed_switches", "metrics", "plan",
           "robustness_plan", "run_all", "write_report"]
