#!/usr/bin/env python3
"""Fine-tuning on the robot, through the real firmware, from the simulator's table
(docs/learning_on_robot.md; the runs: docs/experiments/learning-on-the-robot.md).

For each robot (held-out sim2d family robots, sim3d's nominal robot) and each learner (DAQ,
CAQ): the firmware walks the virtual robot in host-driven mode, the host fine-tunes from the
simulator's run (runs/flat_daq, runs/flat_caq) with bipedq.robot_train.train_on_robot, exactly
as `bipedq train --hil native --init DIR` does. Measured: the curve (phases walked per
episode), the first episode from which the walk reaches its full length steadily (5 episodes
in a row), and the distance after (the final table's greedy walk on that robot, and the mean
of the last 5 training episodes).

    .venv/bin/python scripts/learn_on_robot.py --robots 0 1 --sim3d --episodes 50 --out /tmp/lor
    .venv/bin/python scripts/learn_on_robot.py --firmware qemu --robots 1 --episodes 50 \
        --init-runs 'runs/flat_{algo}_family' --out /tmp/lorq/a   # the QEMU image, in real time
"""
from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

STEADY_EPISODES = 5
MAX_STEPS = 300
# EPISODE_START.wait_ms is a u8 (protocol/messages.toml): 255 ms at most. The virtual robot is
# lock-stepped (a held phase start sends no SYNC_WRITE, so the model does not move while the
# firmware waits): a long wait costs wall time only, never the walk. 250 ms leaves room for a
# loaded host (docs/experiments/on-robot-qemu-and-the-wait.md).
DEFAULT_WAIT_MS = 250


def prepare_init(run_dir: Path, out: Path) -> Path:
    """The sim run as an --init directory: its checkpoint, and its table re-exported with this
    checkout's schema (an older table.bin would be refused by the firmware)."""
    from bipedq import training
    meta, _ = training.read_checkpoint(run_dir / "checkpoint.npz")
    cfg = training.RunConfig(**meta["config"])
    learner = training.make_learner(cfg)
    training.init_learner(learner, run_dir)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy(run_dir / "checkpoint.npz", out / "checkpoint.npz")
    training.export_table(out / "table.bin", learner, generation=1)
    return out


def steady_from(steps: list[int]) -> int | None:
    """The first episode (1-based) from which STEADY_EPISODES in a row walk MAX_STEPS phases."""
    for i in range(len(steps) - STEADY_EPISODES + 1):
        if all(s >= MAX_STEPS for s in steps[i:i + STEADY_EPISODES]):
            return i + 1
    return None


class TimedLink:
    """The RobotLink, timing the host's turnaround: from a PHASE_REPORT taken to the
    PHASE_ACTION sent (the part of the firmware's wait that the host spends)."""

    def __init__(self, link):
        self._link = link
        self._report_s: float | None = None
        self.turnaround_ms: list[float] = []

    def __getattr__(self, name):
        return getattr(self._link, name)

    def phase_report(self, *a, **kw):
        report = self._link.phase_report(*a, **kw)
        if report is not None:
            self._report_s = time.monotonic()
        return report

    def phase_action(self, *a, **kw):
        if self._report_s is not None:
            self.turnaround_ms.append(1000.0 * (time.monotonic() - self._report_s))
        return self._link.phase_action(*a, **kw)


def fine_tune(firmware: str, algo: str, init: Path, robot, sim: str, episodes: int, out: Path,
              hyper_overrides: dict | None = None, wait_ms: int = DEFAULT_WAIT_MS) -> dict:
    from bipedq.evaluate import evaluate_table
    from bipedq.hil import HilRig, wait_active
    from bipedq import training
    from bipedq.robot_train import init_settings, rig_reset, train_on_robot
    from bipedq.tablefile import read_table_file
    hyper, init_episodes = init_settings(init, algo)
    cfg = training.RunConfig(algo=algo, terrain="flat", episodes=episodes, seed=0, max_steps=MAX_STEPS,
                            hyper={**hyper, **(hyper_overrides or {})}, init=str(init),
                            episode_offset=init_episodes)
    before = evaluate_table(read_table_file(init / "table.bin"), "flat", seed=0, max_steps=MAX_STEPS,
                            robot=robot, sim=sim)
    t0 = time.monotonic()
    with HilRig(firmware, terrain="flat", seed=0, period_ms=1 if firmware == "native" else None,
                robot_params=robot, sim=sim) as rig, rig.link() as link:
        ack = link.upload_table((init / "table.bin").read_bytes())
        wait_active(link, ack.active_generation)
        timed = TimedLink(link)
        train_on_robot(cfg, out, timed, rig_reset(rig, link), distance_m=rig.robot.distance_after,
                       progress=False, wait_ms=wait_ms, robot_id=f"hil:{firmware}", generation=2)
    wall_s = time.monotonic() - t0
    log = training.read_log(out / "log.csv")
    after = evaluate_table(read_table_file(out / "table.bin"), "flat", seed=0, max_steps=MAX_STEPS,
                           robot=robot, sim=sim)
    steps = [int(s) for s in log["steps"]]
    return {"algo": algo, "steps": steps, "distance_m": [round(float(d), 4) for d in log["distance_m"]],
            "fallback_steps": int(log["fallback_steps"].sum()), "steady_from": steady_from(steps),
            "fallback_per_episode": [int(f) for f in log["fallback_steps"]], "wait_ms": wait_ms,
            "full_episodes": sum(s >= MAX_STEPS for s in steps),
            "turnaround_ms": turnaround_summary(timed.turnaround_ms, wait_ms),
            "greedy_before": {"steps": before.steps, "distance_m": round(before.distance_m, 4)},
            "greedy_after": {"steps": after.steps, "distance_m": round(after.distance_m, 4)},
            "last5_distance_m": round(float(np.mean(log["distance_m"][-5:])), 4), "wall_s": round(wall_s, 1)}


def greedy_draws(table_path: Path, robot, sim: str, draws: int) -> dict:
    """The table's greedy walk on `robot` over `draws` sensor-noise draws (evaluate_table seeds
    0..draws-1): how many walk all MAX_STEPS phases, the phases of each, the mean distance. On a
    robot without noise (sim3d's nominal) every draw walks the same."""
    from bipedq.evaluate import evaluate_table
    from bipedq.tablefile import read_table_file
    table = read_table_file(table_path)
    rs = [evaluate_table(table, "flat", seed=k, max_steps=MAX_STEPS, robot=robot, sim=sim) for k in range(draws)]
    return {"full": sum(r.steps >= MAX_STEPS for r in rs), "of": draws, "steps": [r.steps for r in rs],
            "mean_m": round(float(np.mean([r.distance_m for r in rs])), 4)}


def turnaround_summary(ms: list[float], wait_ms: int) -> dict:
    """The host's turnarounds (report taken -> answer sent): median, 99th percentile, max, and
    how many exceeded the wait (each such one is a fallback)."""
    if not ms:
        return {}
    a = np.asarray(ms)
    return {"n": len(ms), "median": round(float(np.median(a)), 2), "p99": round(float(np.percentile(a, 99)), 2),
            "max": round(float(a.max()), 1), "over_wait": int((a >= wait_ms).sum())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--firmware", default="native", choices=["native", "qemu"])
    ap.add_argument("--robots", type=int, nargs="*", default=[0, 1], help="held-out family robot indices")
    ap.add_argument("--held-out-seed", type=int, default=0)
    ap.add_argument("--sim3d", action="store_true", help="also sim3d's nominal robot")
    ap.add_argument("--algos", nargs="*", default=["daq", "caq"])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--init-runs", default="runs/flat_{algo}", metavar="PATTERN",
                    help="the sim runs to start from (default runs/flat_{algo}; runs/flat_{algo}_family: "
                    "trained over the family)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a learner parameter of the init run (e.g. alpha=0.1)")
    ap.add_argument("--wait-ms", type=int, default=DEFAULT_WAIT_MS,
                    help=f"EPISODE_START.wait_ms: how long a phase start waits for the host's answer "
                    f"(1..255, default {DEFAULT_WAIT_MS})")
    ap.add_argument("--draws", type=int, default=0, metavar="N",
                    help="also walk the init and the final table greedily over N noise draws (in the "
                    "simulator, after the runs; with --evaluate only, of runs already in --out)")
    ap.add_argument("--evaluate", action="store_true",
                    help="no fine-tuning: only the --draws evaluation of the runs in --out")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    if not 1 <= args.wait_ms <= 255:
        ap.error("--wait-ms must be within 1..255 (EPISODE_START.wait_ms is a u8; 0 would mean the 20 ms default)")
    from bipedq.envs import load_robot_family
    family = load_robot_family("bioloid")
    held_out = family.held_out(max(args.robots, default=0) + 1, args.held_out_seed)
    targets = [(f"bioloid held-out {i}", held_out[i], "sim2d") for i in args.robots]
    if args.sim3d:
        targets.append(("sim3d nominal", None, "sim3d"))
    if args.evaluate:
        for name, robot, sim in targets:
            for algo in args.algos:
                run = args.out / f"{name.replace(' ', '_')}_{algo}"
                if not (run / "table.bin").is_file():
                    continue
                print(json.dumps({"robot": name, "algo": algo, "draws": args.draws,
                                  "before": greedy_draws(args.out / f"init_{algo}" / "table.bin", robot, sim, args.draws),
                                  "after": greedy_draws(run / "table.bin", robot, sim, args.draws)}), flush=True)
        return 0
    inits = {algo: prepare_init(Path(args.init_runs.format(algo=algo)), args.out / f"init_{algo}")
             for algo in args.algos}
    overrides = {k: float(v) for k, v in (item.split("=", 1) for item in args.set)}
    results = []
    for name, robot, sim in targets:
        for algo in args.algos:
            tag = f"{name.replace(' ', '_')}_{algo}"
            r = fine_tune(args.firmware, algo, inits[algo], robot, sim, args.episodes, args.out / tag, overrides,
                          args.wait_ms)
            r["robot"] = name
            r["firmware"] = args.firmware
            if args.draws:
                r["greedy_draws"] = {"before": greedy_draws(inits[algo] / "table.bin", robot, sim, args.draws),
                                     "after": greedy_draws(args.out / tag / "table.bin", robot, sim, args.draws)}
            results.append(r)
            print(json.dumps({k: v for k, v in r.items() if k not in ("steps", "distance_m")}), flush=True)
            (args.out / "results.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
