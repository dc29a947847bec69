"""Gymnasium env on sim3d's MuJoCo robot: sim2d's env contract, another robot.

Bioloid3DEnv is sim2d.env.BioloidEnv with sim3d.model.Bioloid3D built at reset instead of
sim2d's pymunk model: the same observation and action spaces, the same Eq. 9 reward, the same
phase clock and fall rule (bipedq_core.chain.perceive on the foot boards' registers), the same
robot families. Everything the learners and the firmware see is defined once, in sim2d.env and
bipedq_core; what differs is only the physics behind the foot boards and the servos.
"""
from __future__ import annotations

from sim2d.env import BioloidEnv
from sim2d.robot import RobotParams


class Bioloid3DEnv(BioloidEnv):
    """The Bioloid humanoid in MuJoCo on flat ground, a slope or the seesaw (docs/sim3d.md).
    See sim2d.env.BioloidEnv for the spaces, reward, robot options and episode end.
    sim2d's `physics=` (pymunk's solver settings) does not apply to MuJoCo: it is refused.
    `disturbances=` draws with the set's sim3d magnitudes."""

    simulator = "sim3d"

    def __init__(self, *args, **kwargs):
        if kwargs.get("physics") is not None:
            raise ValueError("physics= sets sim2d's pymunk solver; sim3d's MuJoCo model has its own "
                             "(sim3d.model), so Bioloid3DEnv takes no physics=")
        super().__init__(*args, **kwargs)

    def _build_model(self, robot: RobotParams):
        from .model import Bioloid3D
        return Bioloid3D(self.terrain, slope_deg=self.slope_deg, robot=robot,
                         pose=self.gait.stand_pose, rng=self.np_random,
                         ground=self.episode_disturbances.ground)

    def render(self):
        if self.render_mode != "rgb_array" or self.model is None:
            return None
        from .render import render_frame
        return render_frame(self.model)
