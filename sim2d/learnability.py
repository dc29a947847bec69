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
`--train daq|caq --episodes N --seed S --reward-lambda L` runs a short training under the same
overrides and prints the mean phases of its first and last 50 episodes.
Overrides patch module values for the duration of the measurement only (`overrides()`), so
nothing here changes the profile; a lever that helps goes into protocol/robot_profile.toml.
"""
from __future__ import annotations

import argparse
import contextlib
import json
from dataclasses import dataclass

import numpy as np

from bipedq_core import profile as P

from . import body as B
from . import gait
from . import model as M

FLAT_PHASES = 300


@dataclass(frozen=True)
class Levers:
    """Trial values; None keeps what the profile / model has."""
    lean_deg: float | None = None           # sideways lean of every phase (gait.GaitParams)
    step_m: float | None = None             # step length (gait.GaitParams)
    lift_m: float | None = None             # swing foot lift (gait.GaitParams)
    action_scale: float = 1.0               # multiplies every delta_cdeg of [actions]
    damping: float | None = None            # model.VELOCITY_KEPT_PER_S (1.0 = none)
    servo_error_left_per_s: float | None = None  # body.SERVO_ERROR_LEFT_PER_S (softness)
    servo_speed_rad_s: float | None = None  # body.SERVO_MAX_SPEED_RAD_S (moving speed)
    phase_cycles: tuple[int, ...] | None = None  # [gait] phase_cycles, 7 values
    sole_edge_rise_m: float | None = None   # model.SOLE_EDGE_RISE_M (rocker sole)
    toe_heel_rise_m: float | None = None    # model.SOLE_TOE_HEEL_RISE_M
    ankle_error_left_per_s: float | None = None  # body.ANKLE_SERVO_ERROR_LEFT_PER_S
    state_blind: bool = False               # diagnostic: the env reports state 0 unless fallen,
                                            # so a learner's Q is per phase only


# Levers that set one module constant each: Levers field -> (module, constant).
_MODULE_LEVERS = {
    "damping": (M, "VELOCITY_KEPT_PER_S"),
    "servo_error_left_per_s": (B, "SERVO_ERROR_LEFT_PER_S"),
    "servo_speed_rad_s": (B, "SERVO_MAX_SPEED_RAD_S"),
    "sole_edge_rise_m": (M, "SOLE_EDGE_RISE_M"),
    "toe_heel_rise_m": (M, "SOLE_TOE_HEEL_RISE_M"),
    "ankle_error_left_per_s": (B, "ANKLE_SERVO_ERROR_LEFT_PER_S"),
}


def _scaled_actions(scale: float) -> list[tuple[int, ...]]:
    return [tuple(int(round(v * scale)) for v in row) for row in P.ACTIONS_DELTA_CDEG]


@contextlib.contextmanager
def overrides(levers: Levers):
    """Apply `levers` to the profile / model module values, restoring them afterwards."""
    patches = []
    gait_fields = (("lean_deg", levers.lean_deg), ("start_lean_deg", levers.lean_deg),
                   ("step_m", levers.step_m), ("lift_m", levers.lift_m))
    gait_changes = {k: v for k, v in gait_fields if v is not None}
    if gait_changes:
        frames, stand = gait.keyframes(gait.GaitParams(**gait_changes))
        patches += [(P, "GAIT_KEYFRAMES", [tuple(f) for f in frames]),
                    (P, "GAIT_STAND_POSE", tuple(stand))]
    if levers.action_scale != 1.0:
        patches.append((P, "ACTIONS_DELTA_CDEG", _scaled_actions(levers.action_scale)))
    for field, (module, name) in _MODULE_LEVERS.items():
        value = getattr(levers, field)
        if value is not None:
            patches.append((module, name, value))
    if levers.phase_cycles is not None:
        if len(levers.phase_cycles) != len(P.GAIT_PHASE_CYCLES) or min(levers.phase_cycles) < 1:
            raise ValueError(f"phase_cycles needs {len(P.GAIT_PHASE_CYCLES)} positive counts, "
                             f"got {levers.phase_cycles}")
        patches.append((P, "GAIT_PHASE_CYCLES", list(levers.phase_cycles)))
    if levers.state_blind:
        from . import env as E
        seeing_obs = E.BioloidEnv._obs

        def blind_obs(self):
            obs = seeing_obs(self)
            obs["state"] = P.STATE_FALLEN_STATE if self._fallen else 0
            return obs
        patches.append((E.BioloidEnv, "_obs", blind_obs))
    saved = [(mod, name, getattr(mod, name)) for mod, name, _ in patches]
    try:
        for mod, name, value in patches:
            setattr(mod, name, value)
        yield
    finally:
        for mod, name, value in saved:
            setattr(mod, name, value)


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
    from .env import BioloidEnv
    with overrides(levers):
        env = BioloidEnv("flat")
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


def train_figures(levers: Levers, algo: str, episodes: int, seed: int,
                  reward_lambda: float) -> dict:
    """A short bipedq training under `levers` (T scaled as `bipedq report` does: 300 per 2500
    episodes): mean phases walked over its first and last 50 episodes."""
    import tempfile
    from pathlib import Path

    from bipedq.learners.trainer import RunConfig, read_log, train
    with overrides(levers), tempfile.TemporaryDirectory() as tmp:
        cfg = RunConfig(algo=algo, terrain="flat", episodes=episodes, seed=seed,
                        reward_lambda=reward_lambda, hyper={"decay_T": 300.0 * episodes / 2500})
        train(cfg, Path(tmp), progress=False)
        steps = read_log(Path(tmp) / "log.csv")["steps"]
    first, last = float(steps[:50].mean()), float(steps[-50:].mean())
    return {"algo": algo, "seed": seed, "first50": first, "last50": last,
            "ratio": round(last / first, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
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
    ap.add_argument("--random-episodes", type=int, default=30)
    ap.add_argument("--state-blind", action="store_true", help="diagnostic: hide the ZMP state")
    ap.add_argument("--train", choices=("daq", "caq"), help="run a short training instead")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reward-lambda", type=float, default=0.1)
    args = ap.parse_args(argv)
    cycles = tuple(int(c) for c in args.phase_cycles.split(",")) if args.phase_cycles else None
    levers = Levers(args.lean_deg, args.step_m, args.lift_m, args.action_scale, args.damping,
                    args.servo_error_left_per_s, args.servo_speed_rad_s, cycles, args.sole_edge_rise_m,
                    args.toe_heel_rise_m, args.ankle_error_left_per_s, args.state_blind)
    if args.train:
        figures = train_figures(levers, args.train, args.episodes, args.seed, args.reward_lambda)
        print(json.dumps(figures))
    else:
        print(json.dumps(measure(levers, args.random_episodes)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
