"""The episode loop of Algorithms 1 and 2 (perceive s, act, observe r and s', update, s <- s'),
and the greedy walk that judges a learner as the firmware would run it: through the env's
walk_learning and walk_fixed (sim2d's and sim3d's envs walk them in C), or step by step for
any other Gymnasium env (the real robot's, bipedq.robot_env).

One learning step is one gait phase (docs/architecture.md): the env runs all the control cycles
of the phase with the action chosen at its first cycle, then returns the state at the start of
the next phase.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipedq.envs import reset
from bipedq.learners.common import EpisodeDraws, Learner, env_seed, episode_rng

@dataclass
class EpisodeResult:
    episode: int
    steps: int
    distance_m: float
    fallen: bool
    return_: float
    random_steps: int
    crossed: bool = False      # the seesaw's far end reached (the episode ended there)
    robot_id: str = "nominal"  # the robot walked (info["robot_id"])
    fallback_steps: int = 0    # steps not learned from: info["fallback"] (RobotEnv)


def run_episode(env, learner: Learner, episode: int, seed: int, max_steps: int,
                learn: bool = True) -> EpisodeResult:
    """Algorithms 1 and 2's inner loop: perceive s, act, observe r and s', update, s <- s',
    until the episode ends (a fall, or the seesaw crossed) or max_steps phases."""
    rng = episode_rng(seed, episode)
    if hasattr(env, "walk_learning"):     # sim2d's and sim3d's env: the same episode, leaner
        return _learning_walk(env, learner, episode, seed, max_steps, rng, learn)
    return _episode(env, learner, episode, seed, max_steps, rng, learn, False)


def evaluate_greedy(env, learner: Learner, episode: int, seed: int, max_steps: int,
                    robot=None, disturbances=None) -> EpisodeResult:
    """One episode of the learner's policy as the firmware runs it: the greedy action (the
    experience's, for KTL) with its bias mean, no exploration and no learning. Its own random
    stream (ties between equal Q values), so evaluating never changes the training run.
    robot: a sim2d.RobotParams to walk (default: the env's own robot, or its family's draw);
    disturbances: a sim2d.disturbances.EpisodeDisturbances to walk under (default: the env's
    own draw, none without a set)."""
    rng = EpisodeDraws(np.random.default_rng([seed, episode, 2]))
    if hasattr(env, "walk_fixed"):       # sim2d's and sim3d's env: the same walk, leaner
        return _greedy_walk(env, learner, episode, seed, max_steps, rng, robot, disturbances)
    return _episode(env, learner, episode, seed, max_steps, rng, False, True, robot, disturbances)


def _greedy_walk(env, learner: Learner, episode: int, seed: int, max_steps: int, rng: EpisodeDraws,
                 robot=None, disturbances=None) -> EpisodeResult:
    """_episode's greedy walk through the env's walk_fixed: the greedy policy of DAQ, CAQ and
    KTL reads only the phase, the state and the stage, draws nothing and does not change within
    an episode, so it is asked once per (phase, state, stage) the walk meets."""
    fell = _reset_to_walk(env, episode, seed, robot, disturbances)
    if fell is not None:
        return fell

    def policy(phase, state, stage):
        return learner.act({"phase": phase, "state": state, "stage": stage}, episode, rng, True).env_action
    steps, total, distance = walk_fixed(env, policy, max_steps)
    return EpisodeResult(episode, steps, distance, env.fallen, total, 0, env.crossed, env.robot_id, 0)


def _learning_walk(env, learner: Learner, episode: int, seed: int, max_steps: int, rng: EpisodeDraws,
                   learn: bool) -> EpisodeResult:
    """_episode's loop through the env's walk_learning: DAQ, CAQ and KTL read only an
    observation's phase, state and stage, so each phase's observation is just those."""
    fell = _reset_to_walk(env, episode, seed)
    if fell is not None:
        return fell
    walking = [None, None]               # the phase being walked: its observation and decision
    randoms = 0

    def act(phase: int, state: int, stage: int) -> dict:
        nonlocal randoms
        obs = {"phase": phase, "state": state, "stage": stage}
        decision = learner.act(obs, episode, rng, False)
        randoms += decision.explored
        walking[0], walking[1] = obs, decision
        return decision.env_action

    def learned(reward: float, phase: int, state: int, stage: int, terminal: bool) -> None:
        if learn:
            learner.learn(walking[0], walking[1], reward, {"phase": phase, "state": state, "stage": stage},
                          terminal)

    steps, total = env.walk_learning(act, learned, max_steps)
    return EpisodeResult(episode, steps, _distance_walked(env, steps), env.fallen, total, randoms, env.crossed,
                         env.robot_id, 0)


def _reset_to_walk(env, episode: int, seed: int, robot=None, disturbances=None) -> EpisodeResult | None:
    """reset() for a walk through walk_fixed or walk_learning: None, or the episode's result
    when the robot fell while settling (it walks nothing), as _episode gives it."""
    _, info = reset(env, env_seed(seed, episode), robot, disturbances)
    if info.get("fallen", False):
        return EpisodeResult(episode, 0, 0.0, True, 0.0, 0, False, env.robot_id, 0)
    return None


def _distance_walked(env, steps: int) -> float:
    """The distance a step-by-step walk reports after `steps` phases: 0 when none was walked."""
    return float(env.model.distance_m) if steps else 0.0


def walk_fixed(env, policy, max_steps: int, keys: list | None = None) -> tuple[int, float, float]:
    """env.walk_fixed (sim2d's and sim3d's env) and the distance a step-by-step walk reports:
    (phases, Eq. 9 return, distance in m)."""
    steps, total = env.walk_fixed(policy, max_steps, keys)
    return steps, total, _distance_walked(env, steps)


def _episode(env, learner: Learner, episode: int, seed: int, max_steps: int, rng: EpisodeDraws,
             learn: bool, greedy_only: bool, robot=None, disturbances=None) -> EpisodeResult:
    obs, info = reset(env, env_seed(seed, episode), robot, disturbances)
    total, randoms, steps, distance, fallbacks = 0.0, 0, 0, 0.0, 0
    fallen = bool(info.get("fallen", False))   # a robot that fell while settling walks nothing
    while steps < max_steps and not fallen:
        decision = learner.act(obs, episode, rng, greedy_only)
        next_obs, reward, terminated, truncated, info = env.step(decision.env_action)
        steps += 1
        fallen = bool(info.get("fallen", terminated))
        # A step the env did not run as chosen (RobotEnv: the firmware's own fallback action, or
        # an outcome lost on the link) teaches nothing about the learner's choice.
        fallback = bool(info.get("fallback", False))
        if learn and not fallback:
            learner.learn(obs, decision, float(reward), next_obs, bool(terminated))
        fallbacks += fallback
        total += float(reward)
        randoms += decision.explored
        distance = float(info.get("distance_m", 0.0))
        obs = next_obs
        if terminated or truncated:
            break
    return EpisodeResult(episode, steps, distance, fallen, total, randoms,
                         bool(info.get("crossed", False)), str(info.get("robot_id", "nominal")), fallbacks)
