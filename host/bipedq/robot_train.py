"""Training on the robot (`bipedq train --port URL`, `--hil native|qemu`): the trainer's run
(log.csv, a checkpoint after every episode, --resume, table.bin) with RobotEnv as its env, so
DAQ, CAQ and KTL learn from the firmware's host-driven walk (docs/hardware.md, "Learning on the
robot").

Between episodes the robot must be put back at its start: on the virtual robot of a HIL rig
through its control channel (VirtualRobotProcess.reset: its model rebuilt in the start pose,
terrain unchanged), on a real robot by a person (a prompt, Enter on stdin) or a script
(--reset-command).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Callable, TextIO

from bipedq.errors import UserError
from bipedq import training
from bipedq.robot_env import RobotEnv
from bipedq_core import messages as M

ON_HOST_LOST = {"stand": M.HostLostAction.STAND, "table": M.HostLostAction.WALK_TABLE}


def person_reset(ask: TextIO = sys.stderr, answer: TextIO = sys.stdin) -> Callable[[], None]:
    """Ask the person to stand the robot at its start, and wait for Enter (a line on `answer`:
    a script can feed it)."""
    episode = [0]

    def reset() -> None:
        episode[0] += 1
        print(f"episode {episode[0]}: stand the robot at its start pose, then press Enter", file=ask, flush=True)
        if not answer.readline():
            raise UserError("stdin closed while waiting for the robot to be stood at its start")
    return reset


def command_reset(command: str) -> Callable[[], None]:
    """Run `command` (a shell command) before each episode; it must exit 0 once the robot
    stands at its start."""
    def reset() -> None:
        run = subprocess.run(command, shell=True)
        if run.returncode != 0:
            raise UserError(f"--reset-command {command!r} exited {run.returncode}: the robot is not at its start")
    return reset


def rig_reset(rig, link) -> Callable[[], None]:
    """The virtual robot of a HIL rig back in its start pose: the firmware idle (no SYNC_WRITE
    advances the model meanwhile), then the model rebuilt through the rig's control channel."""
    def reset() -> None:
        link.set_mode(M.Mode.IDLE)
        rig.robot.reset()
    return reset


def train_on_robot(cfg: training.RunConfig, out: str | Path, link, reset_robot: Callable[[], None],
                   distance_m: Callable[[int], float] | None = None, resume: bool = False,
                   progress: bool = True, wait_ms: int = 0, on_host_lost: str = "stand",
                   robot_id: str = "robot", generation: int | None = None) -> training.TrainSummary:
    """training.train on the robot behind `link`: a checkpoint after every episode, no greedy
    evaluations (each would be an episode on the robot), table.bin = the last policy. The walk
    is ended (the robot stands) however the run ends."""
    if on_host_lost not in ON_HOST_LOST:
        raise UserError(f"--on-host-lost {on_host_lost!r}: choose one of {', '.join(ON_HOST_LOST)}")
    cfg.checkpoint_every = 1
    envs: list[RobotEnv] = []

    def factory(terrain: str, reward_lambda: float) -> RobotEnv:
        env = RobotEnv(link, terrain, reward_lambda, wait_ms=wait_ms, on_host_lost=ON_HOST_LOST[on_host_lost],
                       reset_robot=reset_robot, distance_m=distance_m, robot_id=robot_id)
        envs.append(env)
        return env

    try:
        return training.train(cfg, out, resume=resume, progress=progress, env_factory=factory,
                             generation=generation, greedy_evals=False)
    finally:
        for env in envs:
            env.end_walk()


def init_settings(init_dir: str | Path, algo: str) -> tuple[dict, int]:
    """What a fine-tuning run of `algo` takes from the run in init_dir (its checkpoint; ({}, 0)
    for a table alone): the run's learner parameters that algo's learner has, so fine-tuning goes
    on with its alpha, prior and margin, not Table 1's (--config and --set override them); and
    the episodes it trained, where exploration continues from."""
    ckpt = Path(init_dir) / "checkpoint.npz"
    if not ckpt.exists():
        return {}, 0
    meta = training.read_checkpoint(ckpt)[0]
    known = training.hyper_fields(algo) if algo in training.HYPER_CLASSES else set()  # RunConfig names a bad algo
    hyper = {k: v for k, v in meta["config"].get("hyper", {}).items() if k in known}
    return hyper, int(meta.get("episodes_done", 0))


def upload_init_table(link, init_dir: str | Path, progress=None) -> int | None:
    """Upload init_dir/table.bin (the firmware's fallback policy is then the one the host starts
    from) unless the robot already holds it; returns the generation in force, None without a
    table there."""
    from bipedq.hil import wait_active
    from bipedq.link.client import table_generation
    path = Path(init_dir) / "table.bin"
    if not path.is_file():
        return None
    data = path.read_bytes()
    info = link.hello()
    if info.active_generation == table_generation(data):
        return info.active_generation
    ack = link.upload_table(data, progress=progress)
    wait_active(link, ack.active_generation)
    return ack.active_generation
