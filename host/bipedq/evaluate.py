"""Run a table's greedy policy in the simulator (sim2d or sim3d) exactly as the firmware runs it.

Per gait phase: s = the obs state, e = table.experience_for_stage(obs stage) for a KTL table
(else 0), a = table.greedy_action(e, phase, s), bias = table.bias_mean(e, phase, a) as the env's
bias_cdeg. Everything comes from the quantised table (DIR/table.bin as read back), never from
the learner's floats, so a HIL walk of the same table can be compared action by action.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bipedq.errors import UserError
from bipedq.learners import common
from bipedq_core import task


@dataclass
class EvalResult:
    actions: list[int] = field(default_factory=list)       # one per gait phase run
    experiences: list[int] = field(default_factory=list)   # one per gait phase run
    distance_m: float = 0.0
    steps: int = 0
    fallen: bool = False
    crossed: bool = False     # the seesaw's far end reached: the episode ended there


def table_path(path: str | Path) -> Path:
    """DIR (a run folder) or DIR/table.bin -> the table file's path, with a clear error if there
    is none (a run not finished yet says how to continue it)."""
    path = Path(path)
    if path.is_dir():
        if not (path / "table.bin").exists() and (path / "checkpoint.npz").is_file():
            raise UserError(f"{path} holds a run not finished yet (checkpoint.npz, no table.bin: "
                            f"interrupted, or still training): continue it with `bipedq train "
                            f"--resume --out {path}`")
        path = path / "table.bin"
    if not path.is_file():
        raise UserError(f"{path}: no such table (train first: bipedq train ... --out DIR)")
    return path


def load_table(path: str | Path):
    """DIR or DIR/table.bin -> QuantisedTable, with a clear error if it is missing or bad."""
    from bipedq import tablefile
    return tablefile.read_table_file(table_path(path))


class FixedPolicy:
    """A policy that reads only the phase, the state and the seesaw stage and is the same for a
    whole walk (a table's greedy lookup, a constant or per-phase gait): obs -> (experience, env
    action) like any walk() policy, from choose(phase, state, stage). walk() walks it through
    the env's walk_fixed (the same phases, asked once per (phase, state, stage))."""

    def __init__(self, choose):
        self.choose = choose

    def __call__(self, obs: dict) -> tuple[int, dict]:
        return self.choose(int(obs["phase"]), int(obs["state"]), int(obs["stage"]))


def greedy_choice(table, phase: int, state: int, stage: int) -> tuple[int, dict]:
    """(experience, env action) the firmware takes with `table`: the stage's experience for a
    KTL table (else 0), its greedy action for the phase and state, and that action's bias mean."""
    e = table.experience_for_stage(stage) if table.is_ktl else 0
    a = table.greedy_action(e, phase, state)
    return e, {"action": a, "bias_cdeg": np.asarray(table.bias_mean(e, phase, a), dtype=float)}


def greedy_env_action(table, obs: dict) -> tuple[int, dict]:
    """greedy_choice on an observation."""
    return greedy_choice(table, int(obs["phase"]), int(obs["state"]), int(obs["stage"]))


def table_policy(table) -> FixedPolicy:
    """obs -> (experience, env action): the firmware's greedy lookup in `table`."""
    return FixedPolicy(lambda phase, state, stage: greedy_choice(table, phase, state, stage))


def constant_policy(action: int, bias_cdeg=None):
    """obs -> (0, env action): one paradigm action, zero bias (or `bias_cdeg`, 7 values),
    whatever the robot feels (the open-loop gait every table is judged against)."""
    return phase_gait_policy((action,) * common.PHASES, bias_cdeg)


def phase_gait_policy(actions, bias_cdeg=None):
    """obs -> (0, env action): actions[phase - 1] (one paradigm action per gait phase, phase 1
    first), zero bias (or `bias_cdeg`, 7 values, for every phase), whatever the robot feels: an
    open-loop gait a DAQ table can hold (DAQConfig.prior_action with one action per phase)."""
    bias = np.zeros(common.ELEMENTS) if bias_cdeg is None else np.asarray(bias_cdeg, dtype=float)
    env_actions = [{"action": int(a), "bias_cdeg": bias} for a in actions]
    return FixedPolicy(lambda phase, state, stage: (0, env_actions[phase - 1]))


def evaluate_table(table, terrain: str, seed: int = 0, max_steps: int | None = None,
                   env=None, reward_lambda: float = task.REWARD_LAMBDA, robot=None,
                   sim: str = "sim2d") -> EvalResult:
    """One greedy episode of `table` on `terrain` (max_steps defaults to the terrain's episode
    length: 300 flat, 100 otherwise), on `robot` (a sim2d.RobotParams) or the env's robot, in
    `sim` (sim2d or sim3d) unless an env is given."""
    return walk(table_policy(table), env or common.make_env(terrain, reward_lambda, sim=sim), terrain,
                seed, max_steps, robot)


def walk(policy, env, terrain: str, seed: int = 0, max_steps: int | None = None,
         robot=None) -> EvalResult:
    """One episode of `policy` (obs -> (experience, env action)) until a fall, the seesaw
    crossed or max_steps phases."""
    common.check_terrain(terrain)
    max_steps = max_steps or task.EPISODE_STEPS[terrain]
    obs, info = common.reset(env, seed, robot)
    result = EvalResult(fallen=bool(info.get("fallen", False)))  # fell while settling: walks nothing
    if isinstance(policy, FixedPolicy) and hasattr(env, "walk_fixed") and not result.fallen:
        return _walk_fixed(policy, env, max_steps, result)
    while result.steps < max_steps and not result.fallen:
        e, action = policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        result.actions.append(action["action"])
        result.experiences.append(e)
        result.steps += 1
        result.distance_m = float(info.get("distance_m", 0.0))
        result.fallen = bool(info.get("fallen", terminated))
        result.crossed = bool(info.get("crossed", False))
        if terminated or truncated:
            break
    return result


def _walk_fixed(policy: FixedPolicy, env, max_steps: int, result: EvalResult) -> EvalResult:
    """walk()'s loop through env.walk_fixed (sim2d's and sim3d's env): the same phases."""
    chosen = {}

    def act(phase: int, state: int, stage: int) -> dict:
        e, action = policy.choose(phase, state, stage)
        chosen[phase, state, stage] = (e, action["action"])
        return action
    keys = []
    result.steps, _, result.distance_m = common.walk_fixed(env, act, max_steps, keys)
    result.experiences = [chosen[k][0] for k in keys]
    result.actions = [chosen[k][1] for k in keys]
    result.fallen, result.crossed = env.fallen, env.crossed
    return result
