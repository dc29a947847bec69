"""sim2d: a fast sagittal + lateral pymunk model of the Bioloid humanoid, its foot sensors,
four terrains, Gymnasium envs and a virtual Dynamixel robot (docs/sim2d.md).

sim2d.RobotParams is one robot as data (default: the nominal one); sim2d.load_family("bioloid")
a robot family from configs/robots/ (docs/sim2d.md, "Robots that are not the model");
sim2d.PhysicsSettings the solver's settings (substeps, iterations, collision slop and bias).

Importing sim2d registers sim2d/BioloidFlat-v0, BioloidUphill-v0, BioloidDownhill-v0 and
BioloidSeesaw-v0 (TimeLimit: bipedq_core.task.EPISODE_STEPS, 300 phases on flat ground, 100 on
slopes and the seesaw, as in the paper's Sec. IV).
"""
from __future__ import annotations

import gymnasium as gym

from bipedq_core.task import EPISODE_STEPS

from .env import BioloidEnv
from .family import RobotFamily, load_family
from .model import PhysicsSettings
from .robot import NOMINAL, RobotParams

__all__ = ["BioloidEnv", "ENV_IDS", "NOMINAL", "PhysicsSettings", "RobotFamily", "RobotParams",
           "load_family"]

# terrain -> (registered id, TimeLimit in phases: bipedq_core.task.EPISODE_STEPS).
ENV_IDS = {
    "flat": ("sim2d/BioloidFlat-v0", EPISODE_STEPS["flat"]),
    "uphill": ("sim2d/BioloidUphill-v0", EPISODE_STEPS["uphill"]),
    "downhill": ("sim2d/BioloidDownhill-v0", EPISODE_STEPS["downhill"]),
    "seesaw": ("sim2d/BioloidSeesaw-v0", EPISODE_STEPS["seesaw"]),
}

for _terrain, (_id, _steps) in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="sim2d.env:BioloidEnv", max_episode_steps=_steps,
                     kwargs={"terrain": _terrain})
