"""The rig's episode reset draws new sensor noise for each episode, as sim2d does at each reset
(VirtualRobotProcess.reset: the noise seed from the rig's seed and the episode number), and a
run repeated draws the same noise: two episodes of one run differ, the same run twice is
identical, and a noise-free robot's episodes are identical (the reset changes the noise only)."""
from __future__ import annotations

import numpy as np

from hil_support import require_firmware

from bipedq.hil import HilRig, episode_noise_seed
from bipedq.robot_env import RobotEnv
from bipedq.robot_train import rig_reset
from bipedq_core import profile as P
from sim2d.robot import NOMINAL

STEPS = 12
ACTION = {"action": P.ACTIONS_NAMES.index("SE_short"), "bias_cdeg": np.zeros(len(P.ELEMENTS_NAMES))}


def episodes(robot, n: int = 2, seed: int = 0) -> list[list[tuple]]:
    """n host-driven episodes of one rig on the native firmware, the same action every phase:
    per episode, each report's (step, state, ZMP, support foot, fallen)."""
    out = []
    with HilRig("native", terrain="flat", seed=seed, period_ms=1, robot_params=robot) as rig, rig.link() as link:
        env = RobotEnv(link, "flat", wait_ms=250, reset_robot=rig_reset(rig, link), distance_m=rig.robot.distance_after)
        try:
            for _ in range(n):
                obs, info = env.reset()
                seen = [(info["step"], obs["state"], tuple(obs["zmp_dmm"].tolist()), obs["support_foot"], False)]
                for _ in range(STEPS):
                    obs, _, term, trunc, info = env.step(ACTION)
                    assert not info["fallback"], "an answer missed its phase on a lossless link"
                    seen.append((info["step"], obs["state"], tuple(obs["zmp_dmm"].tolist()), obs["support_foot"],
                                 info["fallen"]))
                    if term or trunc:
                        break
                out.append(seen)
        finally:
            env.end_walk()
    return out


def test_episode_noise_seeds_are_per_episode_and_reproducible():
    seeds = [episode_noise_seed(0, e) for e in range(1, 6)]
    assert len(set(seeds)) == len(seeds)
    assert seeds == [episode_noise_seed(0, e) for e in range(1, 6)]
    assert episode_noise_seed(1, 1) != episode_noise_seed(0, 1)


def test_each_episode_draws_new_noise_and_a_repeated_run_the_same():
    require_firmware("native")
    noisy = NOMINAL.replace("sensors.noise_mN", 40.0)
    first = episodes(noisy)
    assert first[0] != first[1], "two episodes of a noisy robot read the same noise"
    assert episodes(noisy) == first, "the same run repeated drew other noise"
    quiet = episodes(NOMINAL)
    assert quiet[0] == quiet[1], "a noise-free robot's episodes differ: the reset changed more than the noise"
