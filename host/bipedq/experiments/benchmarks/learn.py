"""Learner speed: episodes per second of CAQ training on flat, and the learner's own cost per step against the sim's."""
from __future__ import annotations

import tempfile
import time

import numpy as np


def _learner_us_per_step(learner, steps: int) -> float:
    """act + learn on a fixed stream of states, no env: the learner's own cost."""
    from bipedq.learners.common import episode_rng
    rng = episode_rng(0, 0)
    states = np.random.default_rng(1).integers(0, 81, steps + 1).tolist()
    obs = [{"phase": 2 + i % 6, "state": s, "stage": i % 3} for i, s in enumerate(states)]
    t0 = time.perf_counter()
    for i in range(steps):
        d = learner.act(obs[i], 200, rng)
        learner.learn(obs[i], d, -0.3, obs[i + 1], False)
    return (time.perf_counter() - t0) / steps * 1e6


def _env_us_per_step(steps: int) -> float:
    """sim2d env.step with a fixed action (resets after falls): the cost the learner adds to."""
    from bipedq.envs import make_env
    env = make_env("flat")
    env.reset(seed=0)
    action = {"action": 4, "bias_cdeg": np.zeros(7)}
    spent, done = 0.0, 0
    while done < steps:
        t0 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        spent += time.perf_counter() - t0
        done += 1
        if terminated or truncated:
            env.reset(seed=done)
    return spent / steps * 1e6


def _walk_learning_us_per_step(steps: int) -> float:
    """The same fixed action through env.walk_learning, as training walks (act and learn do
    nothing here): what the env costs a training phase."""
    from bipedq.envs import make_env
    env = make_env("flat")
    action = {"action": 4, "bias_cdeg": np.zeros(7)}
    spent, done, episode = 0.0, 0, 0
    while done < steps:
        env.reset(seed=episode)
        t0 = time.perf_counter()
        walked, _ = env.walk_learning(lambda *key: action, lambda *outcome: None, steps - done)
        spent += time.perf_counter() - t0
        done, episode = done + walked, episode + 1
    return spent / steps * 1e6


def run(args) -> int:
    from bipedq.learners.caq import CAQ
    from bipedq.learners.daq import DAQ
    from bipedq.learners.ktl import KTL, Experience
    from bipedq.training import RunConfig, read_log, train
    quick = getattr(args, "quick", False)
    n = 5000 if quick else 30000
    experience = Experience.constant(0)
    learner_us = {}
    for name, learner in (("daq", DAQ()), ("caq", CAQ()), ("ktl", KTL([experience] * 3))):
        learner_us[name] = _learner_us_per_step(learner, n)
    env_us = _env_us_per_step(300 if quick else 2000)
    walk_us = _walk_learning_us_per_step(300 if quick else 2000)
    print(f"sim2d env.step (one gait phase): {env_us:8.1f} us")
    print(f"... through walk_learning:       {walk_us:8.1f} us = {walk_us / env_us:.2f} of env.step "
          "(how training walks: the phases in C)")
    for name, us in learner_us.items():
        print(f"{name} learner act+learn:         {us:8.1f} us = {100 * us / env_us:5.1f}% of a step")
    episodes = 20 if quick else 100
    with tempfile.TemporaryDirectory() as out:
        cfg = RunConfig(algo="caq", terrain="flat", episodes=episodes, seed=0)
        t0 = time.perf_counter()
        train(cfg, out, progress=False)
        wall = time.perf_counter() - t0
        steps = read_log(f"{out}/log.csv")["steps"].sum()
    print(f"caq flat training, first {episodes} episodes: {episodes / wall:.2f} episodes/s, "
          f"{steps / wall:.0f} steps/s ({steps:.0f} steps in {wall:.1f} s, one core)")
    return 0
