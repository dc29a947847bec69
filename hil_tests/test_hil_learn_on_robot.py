"""Learning on the robot (issue 14): the host learns while the real firmware walks the virtual
robot in host-driven mode, through RobotEnv, with the learners unchanged.

Lock-step makes the firmware's host-driven walk the simulator's episode: as long as every
answer arrives within the walk's wait, training on the firmware writes exactly the log and the
Q table of training in sim2d. A step the host did not choose (the firmware's own fallback) or
whose outcome it did not see is flagged and not learned from; a killed host leaves the robot
standing within a phase, and --resume continues the run."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hil_support import require_firmware

from bipedq_rigs.faultproxy import FaultSpec
from bipedq_rigs.rig import FaultRig
from bipedq.hil import HilRig, wait_active
from bipedq import training
from bipedq.link.client import RobotLink
from bipedq.robot_env import RobotEnv
from bipedq.robot_train import rig_reset
from bipedq.tablefile import read_table_file
from bipedq_core import messages as M
from bipedq_core import profile as P

WAIT_MS = 250          # the longest wait: a loaded machine's host still answers in time
MAX_STEPS = 60


def sim_table(tmp_path: Path) -> Path:
    """A short DAQ run in sim2d: the --init of the on-robot runs."""
    cfg = training.RunConfig(algo="daq", terrain="flat", episodes=30, seed=3, max_steps=MAX_STEPS,
                            hyper={"decay_T": 10.0})
    training.train(cfg, tmp_path / "sim", progress=False, generation=1)
    return tmp_path / "sim"


def fine_tune_config(init: Path, algo: str) -> training.RunConfig:
    return training.RunConfig(algo=algo, terrain="flat", episodes=4, seed=5, max_steps=MAX_STEPS,
                             init=str(init), episode_offset=5, hyper={"decay_T": 10.0})


def hil_train(kind: str, cfg: training.RunConfig, out: Path, init: Path, period_ms: int | None = 2,
              faults: FaultSpec | None = None, wrap_env=None) -> RobotEnv:
    """cfg trained on `kind` firmware against the virtual robot (as bipedq.robot_train does: a
    checkpoint every episode, no greedy evaluations), the --init table uploaded first (the
    firmware's fallback policy); returns the RobotEnv it trained on. wrap_env: an env wrapper."""
    envs: list[RobotEnv] = []
    with FaultRig(kind, terrain="flat", seed=cfg.seed, period_ms=period_ms) as rig, rig.link() as link:
        ack = link.upload_table((init / "table.bin").read_bytes())
        wait_active(link, ack.active_generation)
        if faults is not None:
            rig.set_faults(to_firmware=faults, to_host=faults)

        def factory(terrain, reward_lambda):
            env = RobotEnv(link, terrain, reward_lambda, wait_ms=WAIT_MS, reset_robot=rig_reset(rig, link),
                           distance_m=rig.robot.distance_after, robot_id="hil")
            envs.append(env)
            return env if wrap_env is None else wrap_env(env)

        cfg.checkpoint_every = 1
        try:
            training.train(cfg, out, progress=False, env_factory=factory, generation=2, greedy_evals=False)
        finally:
            rig.set_faults()
            for env in envs:
                env.end_walk()
    return envs[0]


def logs_equal(a: Path, b: Path, keys=("steps", "distance_m", "fallen", "return", "random_steps")):
    la, lb = training.read_log(a / "log.csv"), training.read_log(b / "log.csv")
    return {k: (la[k].tolist(), lb[k].tolist()) for k in keys if la[k].tolist() != lb[k].tolist()}


@pytest.mark.parametrize("algo", ["caq"])
def test_training_on_the_firmware_is_training_in_the_simulator(tmp_path, algo):
    # The learner sees every phase: the same episodes, steps, returns and distances, and the
    # same learned arrays, as the same run (from the same --init) in sim2d.
    require_firmware("native")
    init = sim_table(tmp_path)
    cfg = fine_tune_config(init, algo)
    t0 = time.monotonic()
    env = hil_train("native", cfg, tmp_path / "hil", init)
    hil_s = time.monotonic() - t0
    training.train(fine_tune_config(init, algo), tmp_path / "py", progress=False, generation=2, greedy_evals=False)
    log = training.read_log(tmp_path / "hil" / "log.csv")
    print(f"\nnative, {algo} from a sim table: {len(log['steps'])} episodes, steps {log['steps'].tolist()}, "
          f"{env.reports_seen} reports, {hil_s:.1f} s")
    assert log["fallback_steps"].sum() == 0, "an answer missed its phase on a lossless link"
    assert env.reports_seen == log["steps"].sum() + len(log["steps"]), \
        "every phase's report (and each episode's last) reaches the learner once"
    assert not logs_equal(tmp_path / "hil", tmp_path / "py"), logs_equal(tmp_path / "hil", tmp_path / "py")
    _, hil_arrays = training.read_checkpoint(tmp_path / "hil" / "checkpoint.npz")
    _, py_arrays = training.read_checkpoint(tmp_path / "py" / "checkpoint.npz")
    for k in py_arrays:
        assert np.array_equal(hil_arrays[k], py_arrays[k]), f"learned {k} differs from sim2d's"
    assert (tmp_path / "hil" / "table.bin").is_file()


class _Spy:
    """RobotEnv wrapper: drops the host's answer on chosen steps (a host too slow for its phase)
    and records, per step, what was sent, what the firmware says ran, and the fallback flag."""

    def __init__(self, env: RobotEnv, skip_every: int):
        self.env, self.skip_every, self.steps = env, skip_every, []
        self._send = env.link.phase_action

    def __getattr__(self, name):
        return getattr(self.env, name)

    def reset(self, **kw):
        return self.env.reset(**kw)

    def step(self, action):
        asked = self.env.report
        skip = self.skip_every and asked.step % self.skip_every == 0
        self.env.link.phase_action = (lambda *a: None) if skip else self._send
        obs, r, term, trunc, info = self.env.step(action)
        self.env.link.phase_action = self._send
        self.steps.append({"skip": skip, "action": int(action["action"]), "ran": info["prev_action"],
                           "fallback": info["fallback"], "phase": asked.phase, "state": asked.state,
                           "step": asked.step, "next_step": info["step"]})
        return obs, r, term, trunc, info


def test_fallback_actions_are_flagged_and_not_learned_from(tmp_path, monkeypatch):
    # Every third answer is withheld; the link also drops and corrupts 0.1% of its bytes.
    require_firmware("native")
    from bipedq.learners.daq import DAQ
    init = sim_table(tmp_path)
    table = read_table_file(init / "table.bin")
    cfg = fine_tune_config(init, "daq")
    cfg.episodes = 3
    spies: list[_Spy] = []
    learned = []
    daq_learn = DAQ.learn

    def recording_learn(self, obs, decision, reward, next_obs, terminal):
        learned.append((int(obs["phase"]), int(obs["state"]), decision.choice))
        return daq_learn(self, obs, decision, reward, next_obs, terminal)

    monkeypatch.setattr(DAQ, "learn", recording_learn)
    hil_train("native", cfg, tmp_path / "hil", init, faults=FaultSpec(drop=0.001, corrupt=0.001),
              wrap_env=lambda env: spies.append(_Spy(env, skip_every=3)) or spies[-1])
    steps = spies[0].steps
    skipped = [s for s in steps if s["skip"]]
    print(f"\n{len(steps)} steps, {len(skipped)} answers withheld, "
          f"{sum(s['fallback'] for s in steps)} flagged fallback, {len(learned)} learned")
    assert skipped, "no answer was withheld: the episodes were too short"
    for s in skipped:
        assert s["fallback"], f"step {s['step']}: the host did not answer, yet it was not flagged"
        if s["next_step"] == s["step"] + 1 and s["ran"] != P.ACTIONS_NO_ACTION:
            assert s["ran"] == table.greedy_action(0, s["phase"], s["state"]), \
                "the fallback is not the firmware table's greedy action"
    for s in steps:
        if not s["fallback"]:
            assert s["ran"] == s["action"], f"step {s['step']}: learned from an action that did not run"
    taught = [(s["phase"], s["state"], s["action"]) for s in steps if not s["fallback"]]
    assert learned == taught, "the learner learned from exactly the steps the host chose and saw"


def _read_prompts(proc, rig, prompts: list, done: threading.Event, lines: list) -> None:
    """Answer each reset prompt of `bipedq train --port`: the virtual robot rebuilt, Enter."""
    for line in proc.stderr:
        lines.append(line)
        if "press Enter" in line:
            prompts.append(time.monotonic())
            rig.robot.reset()
            try:
                proc.stdin.write("\n")
                proc.stdin.flush()
            except (BrokenPipeError, ValueError):
                break
    done.set()


def _train_cli(rig, out: Path, episodes: int, init: Path | None = None, resume: bool = False):
    cmd = [sys.executable, "-m", "bipedq.cli", "train", "--port", rig.host_url, "--out", str(out),
           "--episodes", str(episodes), "--wait-ms", "40", "--quiet"]
    cmd += ["--resume"] if resume else ["--algo", "daq", "--terrain", "flat", "--max-steps", "40",
                                        "--seed", "1", "--init", str(init), "--upload-init"]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    prompts: list[float] = []
    proc.stderr_lines = []
    done = threading.Event()
    threading.Thread(target=_read_prompts, args=(proc, rig, prompts, done, proc.stderr_lines), daemon=True).start()
    return proc, prompts, done


def test_a_killed_host_leaves_the_robot_standing_and_resume_continues(tmp_path):
    require_firmware("native")
    init = sim_table(tmp_path)
    out = tmp_path / "run"
    with HilRig("native", terrain="flat", seed=1, period_ms=2) as rig:
        proc, prompts, _ = _train_cli(rig, out, episodes=50, init=init)
        deadline = time.monotonic() + 60
        while len(prompts) < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(prompts) >= 3, f"the run did not reach its third episode (exit {proc.poll()})"
        walking_by = time.monotonic() + 10    # mid-episode: the virtual robot has moved
        while rig.robot.distance_after(10 ** 9) < 0.01 and time.monotonic() < walking_by:
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        finished = len(prompts) - 1             # a prompt comes after the last episode's checkpoint
        meta, _ = training.read_checkpoint(out / "checkpoint.npz")
        assert meta["episodes_done"] >= finished, "the checkpoint is older than the last finished episode"

        # The walk goes on for at most the rest of its phase and one fallback phase (+ the wait),
        # then the firmware stands (or holds the safe pose after a fall), driving its servos.
        with RobotLink(rig.host_url) as link:
            link.set_telemetry(1)
            frames = [t for t, _ in zip(link.telemetry(timeout_s=2.0), range(150))]
            link.set_telemetry(0)
        safe_at = next((i for i, t in enumerate(frames) if t.mode in (M.Mode.STAND, M.Mode.SAFE)), None)
        print(f"\nkilled after {finished} episodes (checkpoint {meta['episodes_done']}); "
              f"{safe_at} host-driven cycles seen after the kill, then {M.Mode(frames[-1].mode).name}")
        assert safe_at is not None, f"still {set(t.mode for t in frames)} {len(frames)} cycles after the kill"
        assert safe_at <= 2 * max(P.GAIT_PHASE_CYCLES), "the walk outlived the host by more than a phase"
        after = frames[safe_at:]     # standing; a robot already tipping may still fall: safe pose
        assert {t.mode for t in after} <= {M.Mode.STAND, M.Mode.SAFE}, [M.Mode(t.mode).name for t in after]
        last = frames[-20:]
        assert len(after) >= 20 and len({t.mode for t in last}) == 1
        pose = P.GAIT_STAND_POSE if last[0].mode == M.Mode.STAND else P.GAIT_SAFE_POSE
        assert all(list(t.goal_position) == list(pose) for t in last)

        proc, prompts, done = _train_cli(rig, out, episodes=meta["episodes_done"] + 2, resume=True)
        stdout = proc.stdout.read()
        proc.wait(90)
        done.wait(5)
        assert proc.returncode == 0, stdout + "".join(proc.stderr_lines[-5:])
    log = training.read_log(out / "log.csv")
    meta2, _ = training.read_checkpoint(out / "checkpoint.npz")
    assert meta2["episodes_done"] == meta["episodes_done"] + 2 == len(log["steps"])
    assert read_table_file(out / "table.bin").generation > 0


def test_qemu_trains_on_the_robot_as_in_the_simulator(tmp_path):
    # The cross-compiled image (its SysTick clock and the stm32f1 main loop's hold) does the
    # same: two short episodes, no fallback, sim2d's log.
    require_firmware("qemu")
    init = sim_table(tmp_path)
    cfg = fine_tune_config(init, "caq")
    cfg.episodes, cfg.max_steps = 2, 25
    hil_train("qemu", cfg, tmp_path / "hil", init, period_ms=None)
    py = fine_tune_config(init, "caq")
    py.episodes, py.max_steps = 2, 25
    training.train(py, tmp_path / "py", progress=False, generation=2, greedy_evals=False)
    log = training.read_log(tmp_path / "hil" / "log.csv")
    print(f"\nqemu: steps {log['steps'].tolist()}, fallbacks {log['fallback_steps'].tolist()}")
    assert log["fallback_steps"].sum() == 0
    assert not logs_equal(tmp_path / "hil", tmp_path / "py"), logs_equal(tmp_path / "hil", tmp_path / "py")
