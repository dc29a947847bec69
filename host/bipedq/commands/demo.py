"""`bipedq demo --out out` (what `make demo` runs): train CAQ on flat ground with a short schedule,
build and boot the real firmware in QEMU, upload the table over its serial link, walk in closed
loop against the virtual robot, print the results, and write plots and a GIF to out/."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path


def register(sub) -> None:
    from bipedq.commands import add_command
    p = add_command(
        sub, "demo", help="train, boot the firmware in QEMU, upload, walk; plots and a GIF in --out",
        description="The whole loop in one go (what `make demo` runs): train CAQ on flat ground with "
        "a short schedule, build and boot the real firmware, upload the table over its serial link and "
        "walk it in closed loop on the virtual robot.\nWrites OUT/train/ (the run), results.md, "
        "results.json, hil_telemetry.csv, learning_curve.png, zmp_trace.png, walk.gif and walk.png.",
        examples=["bipedq demo --out out",
                  "bipedq demo --out out --episodes 100 --no-gif       # quicker, no GIF",
                  "bipedq demo --out out --firmware native --no-build  # the host build, already built"])
    p.add_argument("--out", type=Path, default=Path("out"), help="output directory")
    p.add_argument("--episodes", type=int, default=300, help="CAQ training episodes; the paper trains 2500")
    p.add_argument("--steps", type=int, default=300, help="gait phases to walk in the loop")
    p.add_argument("--seed", type=int, default=0, help="seed of the training run and of the walk's simulator")
    p.add_argument("--firmware", choices=("qemu", "native"), default="qemu", help="which build to boot")
    p.add_argument("--no-build", action="store_true", help="use the firmware already built")
    p.add_argument("--no-gif", action="store_true", help="skip the GIF (the slowest figure)")
    p.set_defaults(func=run)


def _step(title: str) -> float:
    print(f"\n== {title}", flush=True)
    return time.monotonic()


class TrainingRefused(Exception):
    """bipedq train exited with status 2, having printed its one-line error (on a rerun with
    other settings, its --resume check's): demo exits 2 and adds no line of its own."""


def train(out: Path, episodes: int, seed: int) -> Path:
    """`bipedq train --algo caq --terrain flat` into out/train; returns the table file."""
    from bipedq.errors import UserError
    from bipedq_core.task import decay_T_for

    run_dir = out / "train"
    decay_T = decay_T_for(episodes)      # exploration fades as over the paper's schedule
    cmd = [sys.executable, "-m", "bipedq.cli", "train", "--algo", "caq", "--terrain", "flat",
           "--episodes", str(episodes), "--seed", str(seed), "--set", f"decay_T={decay_T:g}",
           "--out", str(run_dir)]
    if (run_dir / "checkpoint.npz").exists():
        cmd.append("--resume")  # a rerun continues (or finds it finished) instead of refusing the dir
    with subprocess.Popen(cmd) as child:
        while True:
            try:
                status = child.wait()
                break
            except KeyboardInterrupt:   # the child got the same Ctrl-C: let it checkpoint and stop
                continue
    if status == 130:
        raise KeyboardInterrupt
    if status == 2:         # bipedq train refused (a user error), and has said why in one line
        raise TrainingRefused(status)
    if status != 0:
        raise UserError(f"training failed (exit status {status}): {' '.join(cmd)}")
    table = run_dir / "table.bin"
    if not table.is_file():
        raise UserError(f"training finished without writing {table}")
    return table


def build_firmware() -> None:
    """PlatformIO build of the boards (incremental: about a second when nothing changed)."""
    from bipedq import paths
    from bipedq.errors import UserError

    env = dict(os.environ)
    env.setdefault("PLATFORMIO_CORE_DIR", str(paths.FIRMWARE / ".pio-core"))
    env.setdefault("PLATFORMIO_DISABLE_UPGRADE_CHECK", "true")
    env.setdefault("PLATFORMIO_SETTING_ENABLE_TELEMETRY", "No")
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    cmd = ["make", "-C", str(paths.FIRMWARE), "-f", "pio.mk", "build"]
    done = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if done.returncode != 0:
        print(done.stdout[-3000:])
        raise UserError(f"firmware build failed: {' '.join(cmd)}")


def plot_learning_curve(log_csv: Path, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from bipedq.training import read_log

    log = read_log(log_csv)
    episodes = log["episode"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for ax, key, label in ((ax1, "steps", "gait phases before a fall (max 300)"), (ax2, "distance_m", "distance (m)")):
        y = log[key]
        ax.plot(episodes, y, lw=0.5, alpha=0.4)
        k = max(1, min(25, len(y) // 10))
        if len(y) >= k:
            ax.plot(episodes[k - 1:], np.convolve(y, np.ones(k) / k, mode="valid"), lw=1.5,
                    label=f"mean of {k} episodes")
            ax.legend(loc="upper left")
        ax.set_ylabel(label)
    ax2.set_xlabel("episode")
    fig.suptitle("CAQ on flat ground (sim2d)")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def plot_zmp_trace(zmp_dmm: list[tuple[int, int]], png: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bipedq_core import profile as P

    xs = [x / 10 for x, _ in zmp_dmm]
    ys = [y / 10 for _, y in zmp_dmm]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 4.5), gridspec_kw={"width_ratios": [1, 2]})
    half_w, half_l = P.FOOT_WIDTH_DMM / 20, P.FOOT_LENGTH_DMM / 20
    ax1.add_patch(plt.Rectangle((-half_w, -half_l), 2 * half_w, 2 * half_l, fill=False))
    for k in range(1, P.STATE_GRID_COLS):
        ax1.axvline(-half_w + 2 * half_w * k / P.STATE_GRID_COLS, lw=0.3, color="0.8")
    for k in range(1, P.STATE_GRID_ROWS):
        ax1.axhline(-half_l + 2 * half_l * k / P.STATE_GRID_ROWS, lw=0.3, color="0.8")
    ax1.plot(xs, ys, ".", ms=3, alpha=0.25)
    ax1.set_aspect("equal")
    ax1.set_xlabel("x (mm)")
    ax1.set_ylabel("y (mm, toe +)")
    ax1.set_title("ZMP on the support sole")
    shown = min(len(xs), 600)  # the first 6 s: settling, phase 1, then the repeating gait
    t_s = [k * P.ROBOT_CONTROL_PERIOD_MS / 1000 for k in range(shown)]
    ax2.plot(t_s, xs[:shown], lw=0.9, label="x (lateral)")
    ax2.plot(t_s, ys[:shown], lw=0.9, label="y (forward)")
    ax2.set_xlabel("time (s of control cycles)")
    ax2.set_ylabel("ZMP (mm)")
    ax2.legend()
    ax2.set_title("ZMP per control cycle (first 6 s), from telemetry")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


def write_gif(table_path: Path, gif: Path, steps: int, seed: int) -> bool:
    """A GIF of the table's greedy walk (as the firmware runs it), drawn by sim2d's renderer."""
    from bipedq.evaluate import greedy_env_action
    from bipedq.tablefile import read_table_file
    from sim2d.gif import record

    table = read_table_file(table_path)
    record("flat", gif, phases=steps, seed=seed, every=2, policy=lambda obs: greedy_env_action(table, obs)[1])
    from PIL import Image

    with Image.open(gif) as im:  # a still from the middle of the walk, for pages that show no GIF
        im.seek(im.n_frames // 2)
        im.convert("RGB").save(gif.with_suffix(".png"))
    return True


def run(args) -> int:
    from bipedq import options, runlock

    options.at_least("--episodes", args.episodes, 1)      # before anything is written
    options.at_least("--steps", args.steps, 1)
    options.seed("--seed", args.seed)
    with runlock.hold(args.out, runlock.argv_command()):   # makes OUT; a file there is refused
        try:
            return _run(args)
        except TrainingRefused:
            return 2


def _run(args) -> int:
    from bipedq.commands.hil import report_lines
    from bipedq.hil import run_hil
    from bipedq.monitor import Recorder

    out = args.out
    t_all = _step(f"1/4 train CAQ on flat, {args.episodes} episodes (seed {args.seed})")
    table = train(out, args.episodes, args.seed)
    t_train = time.monotonic() - t_all

    t = _step(f"2/4 build the firmware ({args.firmware})")
    if not args.no_build:
        build_firmware()
    print(f"built in {time.monotonic() - t:.1f} s")

    t = _step(f"3/4 boot it, upload {table} over its serial link, walk {args.steps} gait phases in closed loop")
    cmp, facts = run_hil(args.firmware, table, "flat", args.steps, seed=args.seed, keep_telemetry=True)
    lines = report_lines(cmp, facts, "flat")
    print("\n".join(lines))
    with Recorder(out / "hil_telemetry.csv") as rec:
        for frame in cmp.hil.telemetry:
            rec.write(frame, host_time_s=0.0)

    t = _step("4/4 figures")
    plot_learning_curve(table.parent / "log.csv", out / "learning_curve.png")
    plot_zmp_trace(cmp.hil.zmp_dmm, out / "zmp_trace.png",
                   f"{args.firmware} firmware walking the learned table on the virtual robot")
    wrote_gif = not args.no_gif and write_gif(table, out / "walk.gif", args.steps, args.seed)
    summary = {
        "episodes": args.episodes, "seed": args.seed, "train_s": round(t_train, 1), "firmware": args.firmware,
        "hil": {"steps": cmp.hil.steps, "distance_m": cmp.hil.distance_m, "fallen": cmp.hil.fallen,
                "cycles": cmp.hil.cycles, "max_cycle_us": max(cmp.hil.cycle_us, default=0),
                "max_compute_us": max(cmp.hil.compute_us, default=0)},
        "python": {"steps": cmp.python.steps, "distance_m": cmp.python.distance_m, "fallen": cmp.python.fallen},
        "action_agreement": cmp.action_agreement, "distance_error": cmp.distance_error,
        "upload_s": round(facts["upload_s"], 3), "table_bytes": facts["table_bytes"],
    }
    (out / "results.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "results.md").write_text("# bipedq demo\n\n```\n" + "\n".join(lines) + "\n```\n")
    files = ["results.md", "results.json", "hil_telemetry.csv", "learning_curve.png", "zmp_trace.png"]
    files += ["walk.gif", "walk.png"] if wrote_gif else []
    print(f"wrote {', '.join(str(out / f) for f in files)}")
    print(f"demo done in {time.monotonic() - t_all:.0f} s")
    if cmp.action_agreement < 0.999:
        print("WARNING: the firmware's actions differ from the Python evaluation's", file=sys.stderr)
        return 1
    return 0
