"""How learnable the open-loop gait is: constant-action walks, random walks, ZMP edge share.

`python -m sim2d.learnability [--lean-deg 6 --action-scale 2 --damping 0.5 ...]` prints one JSON
line for the gait as the robot profile has it, or with trial overrides of the levers that decide
whether the Eq. 9 state tells a learner anything (docs/sim2d.md, "Learnability"):
- const, const_distance_m: phases walked (of 300) and metres with each of the 16 paradigm
  actions held, zero bias;
- random_mean / random_median: phases walked with uniform random actions;
- edge_share: share of phase-end states in the sole's two edge columns of the 9x9 grid
  (an informative state needs the ZMP inside the sole, not on an edge);
- columns: histogram of the phase-end states' grid columns (-x side = 0).
`--state-blind` hides the ZMP state (StateBlind). Nothing is patched: the robot levers become a
sim2d.RobotParams and the gait levers a sim2d.gait.GaitTable (`trial()`), both passed to
BioloidEnv, so the profile and the env class stay as they are; a lever that helps goes into
protocol/robot_profile.toml. Short trainings under the same levers:
scripts/learnability_train.py (sim2d does not import the learners).
"""
from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from bipedq_core import profile as P

from . import gait
from .env import BioloidEnv
from .robot import NOMINAL, RobotParams

FLAT_PHASES = 300


@dataclass(frozen=True)
class Levers:
    """Trial values; None keeps what the profile / the nominal robot has."""
    lean_deg: float | None = None           # sideways lean of every phase (gait.GaitParams)
    step_m: float | None = None             # step length (gait.GaitParams)
    lift_m: float | None = None             # swing foot lift (gait.GaitParams)
    action_scale: float = 1.0               # multiplies every delta_cdeg of [actions]
    damping: float | None = None            # RobotParams velocity_kept_per_s (1.0 = none)
    servo_error_left_per_s: float | None = None  # servos.error_left_per_s (softness)
    servo_speed_rad_s: float | None = None  # servos.no_load_speed_rad_s (moving speed)
    phase_cycles: tuple[int, ...] | None = None  # [gait] phase_cycles, 7 values
    sole_edge_rise_m: float | None = None   # sole.edge_rise_m (rocker sole)
    toe_heel_rise_m: float | None = None    # sole.toe_heel_rise_m
    ankle_error_left_per_s: float | None = None  # sole.ankle_error_left_per_s
    state_blind: bool = False               # diagnostic: the env reports state 0 unless fallen,
                                            # so a learner's Q is per phase only


# Levers that set one RobotParams field each: Levers field -> RobotParams.replace path.
_ROBOT_LEVERS = {
    "damping": "velocity_kept_per_s",
    "servo_error_left_per_s": "servos.error_left_per_s",
    "servo_speed_rad_s": "servos.no_load_speed_rad_s",
    "sole_edge_rise_m": "sole.edge_rise_m",
    "toe_heel_rise_m": "sole.toe_heel_rise_m",
    "ankle_error_left_per_s": "sole.ankle_error_left_per_s",
}


def trial(levers: Levers, base: RobotParams = NOMINAL) -> tuple[RobotParams, gait.GaitTable]:
    """The robot and the gait that `levers` describe (BioloidEnv's robot= and gait=)."""
    robot = base
    for field, path in _ROBOT_LEVERS.items():
        value = getattr(levers, field)
        if value is not None:
            robot = robot.replace(path, value)
    table = gait.GaitTable.profile()
    gait_fields = (("lean_deg", levers.lean_deg), ("start_lean_deg", levers.lean_deg),
                   ("step_m", levers.step_m), ("lift_m", levers.lift_m))
    gait_changes = {k: v for k, v in gait_fields if v is not None}
    if gait_changes:
        frames, stand = gait.keyframes(gait.GaitParams(**gait_changes))
        table = table.replace(keyframes=frames, stand_pose=stand)
    if levers.action_scale != 1.0:
        table = table.replace(action_delta_cdeg=[[int(round(v * levers.action_scale)) for v in row]
                                                 for row in table.action_delta_cdeg])
    if levers.phase_cycles is not None:
        table = table.replace(phase_cycles=levers.phase_cycles)
    return robot, table


class StateBlind(gym.ObservationWrapper):
    """Diagnostic: the env's observation with state 0 unless fallen, so a learner's Q is per
    phase only."""

    def observation(self, obs: dict) -> dict:
        return {**obs, "state": P.STATE_FALLEN_STATE if obs["state"] == P.STATE_FALLEN_STATE else 0}


def make_env(levers: Levers = Levers(), terrain: str = "flat", **env_kwargs) -> gym.Env:
    """BioloidEnv walking the levers' robot and gait (StateBlind around it with state_blind)."""
    robot, table = trial(levers)
    env = BioloidEnv(terrain, robot=robot, gait=table, **env_kwargs)
    return StateBlind(env) if levers.state_blind else env


def walk(env, policy, seed: int, max_phases: int = FLAT_PHASES) -> tuple[int, list[int], float]:
    """Phases walked before a fall (or max_phases), the grid column of each phase-end state and
    the distance walked (m)."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    zero_bias = np.zeros(len(P.ELEMENTS_NAMES))
    columns = []
    for t in range(max_phases):
        obs, _, fallen, _, info = env.step({"action": policy(t, rng), "bias_cdeg": zero_bias})
        if fallen:
            return t, columns, info["distance_m"]
        columns.append(int(obs["state"]) % P.STATE_GRID_COLS)
    return max_phases, columns, info["distance_m"]


def measure(levers: Levers = Levers(), random_episodes: int = 30, constant: bool = True) -> dict:
    """The figures of the module docstring, on flat ground."""
    env = make_env(levers)
    result: dict = {}
    if constant:
        walks = [walk(env, lambda t, r, a=a: a, seed=0) for a in range(len(P.ACTIONS_NAMES))]
        result["const"] = [n for n, _, _ in walks]
        result["const_distance_m"] = [round(d, 2) for _, _, d in walks]
    lengths, columns = [], []
    for seed in range(random_episodes):
        n, cols, _ = walk(env, lambda t, r: int(r.integers(len(P.ACTIONS_NAMES))), seed)
        lengths.append(n)
        columns += cols
    cols = np.asarray(columns, dtype=int)
    edge = (cols == 0) | (cols == P.STATE_GRID_COLS - 1)
    result.update(random_mean=float(np.mean(lengths)) if lengths else None,
                  random_median=float(np.median(lengths)) if lengths else None,
                  edge_share=float(edge.mean()) if len(cols) else None,
                  columns=np.bincount(cols, minlength=P.STATE_GRID_COLS).tolist())
    return result


def add_lever_arguments(ap: argparse.ArgumentParser) -> None:
    """The levers' flags (scripts/learnability_train.py has the same)."""
    ap.add_argument("--lean-deg", type=float)
    ap.add_argument("--step-m", type=float)
    ap.add_argument("--lift-m", type=float)
    ap.add_argument("--action-scale", type=float, default=1.0)
    ap.add_argument("--damping", type=float, help="velocity kept per second, 1.0 = none")
    ap.add_argument("--servo-error-left-per-s", type=float)
    ap.add_argument("--servo-speed-rad-s", type=float)
    ap.add_argument("--phase-cycles", help="7 comma-separated cycle counts")
    ap.add_argument("--sole-edge-rise-m", type=float, help="rocker sole: edge rise (m), 0 = flat")
    ap.add_argument("--toe-heel-rise-m", type=float, help="rocker sole, sagittal plane")
    ap.add_argument("--ankle-error-left-per-s", type=float, help="ankle servos' softness")
    ap.add_argument("--state-blind", action="store_true", help="diagnostic: hide the ZMP state")


def levers_of(args: argparse.Namespace) -> Levers:
    cycles = tuple(int(c) for c in args.phase_cycles.split(",")) if args.phase_cycles else None
    return Levers(args.lean_deg, args.step_m, args.lift_m, args.action_scale, args.damping,
                  args.servo_error_left_per_s, args.servo_speed_rad_s, cycles, args.sole_edge_rise_m,
                  args.toe_heel_rise_m, args.ankle_error_left_per_s, args.state_blind)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_lever_arguments(ap)
    ap.add_argument("--random-episodes", type=int, default=30)
    args = ap.parse_args(argv)   # training under the levers: scripts/learnability_train.py
    print(json.dumps(measure(levers_of(args), args.random_episodes)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
