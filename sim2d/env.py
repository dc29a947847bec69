"""Gymnasium env: the Bioloid walking the paper's 7-phase gait, one env step per gait phase."""
from __future__ import annotations

import gymnasium as gym
import numpy as np

from bipedq_core import chain
from bipedq_core import profile as P
from bipedq_core import task
# the task every env shares; in_stable_region and reward_eq9 are also sim2d.env's, as always
from bipedq_core.task import BIAS_LIMIT_CDEG, bioloid_spaces, in_stable_region, reward_eq9, reward_eq9_of  # noqa: F401

from . import hotpath
from . import terrain as T
from .disturbances import EpisodeDisturbances, load_disturbances
from .gait import GaitTable
from .model import DEFAULT_PHYSICS, BipedModel, PhysicsSettings, hold_cycles, walk_cycles
from .robot import NOMINAL, RobotParams

_HALF_W, _HALF_L = P.FOOT_WIDTH_DMM // 2, P.FOOT_LENGTH_DMM // 2


class BioloidEnv(gym.Env):
    """The Bioloid humanoid on flat ground, a slope or a seesaw (sim2d's coupled planar model).

    ## Action Space
    Dict(action=Discrete(16), bias_cdeg=Box(-3000, 3000, (7,))): a paradigm action of Fig. 6
    and the action bias B of Eq. 4 over the 7 elements (cdeg, rounded to int). The 18 goals
    are bipedq_core.chain.goal_positions(keyframe[phase-1], element_angles_cdeg(action, bias)),
    held for the whole phase.

    ## The gait
    `gait=` (a sim2d.gait.GaitTable: keyframes, stand pose, phase cycles, action deltas) sets
    the gait walked; default the robot profile's [gait] and [actions].

    ## The physics
    `physics=` (a sim2d.PhysicsSettings: substeps, solver iterations, collision slop and bias)
    sets how pymunk integrates the model; default PhysicsSettings(), the documented model.

    ## Observation Space
    Dict: forces_mN (8 ints: right f1..f4, left f1..f4), zmp_dmm (x, y under the support foot,
    0.1 mm), state (0..80 grid cell, 81 fallen), phase (1..7, the phase about to run),
    stage (seesaw stage of the support sole's pitch: 0 rising, 1 level, 2 falling),
    support_foot (0 right, 1 left): what the firmware perceives after the last cycle.

    ## Rewards
    Paper Eq. 9 at the end of the phase: -10 on a fall; 0 when the state lies within
    stable_region_half_cells of the centre cell; else -lambda times the distance (cm) of the
    ZMP from the phase's ideal ZMP (robot profile [gait] ideal_zmp_dmm). lambda defaults to
    bipedq_core.task.REWARD_LAMBDA, the learners' (0.1).

    ## The robot
    `robot=` (a sim2d.RobotParams) fixes the robot; `robots=` (a sim2d.family.RobotFamily, or
    the name or path of a configs/robots/*.toml) draws a new one from the family at each reset.
    reset(options={"robot": RobotParams}) walks that robot for one episode (held-out
    evaluation). Default: the nominal robot.

    ## Disturbances
    `disturbances=` (a sim2d.disturbances.DisturbanceSet, or the name or path of a
    configs/disturbances/*.toml) draws an episode's pushes and ground changes at each reset, after
    the robot, from np_random, with this simulator's magnitudes (`simulator`);
    reset(options={"disturbances": EpisodeDisturbances}) walks that draw (held-out evaluation).
    A push is an impulse on the torso applied at the start of its phase, before the phase's goals
    (BipedModel.apply_torso_impulse); ground changes are in the floor built at reset. The walks
    (step, walk_fixed, walk_learning) apply them alike. Default: none.

    ## Starting State
    reset(seed) rebuilds the pymunk spaces (deterministic replay), draws the robot (with
    `robots=`), places it in stand_pose and runs settle_cycles control cycles with stand_pose
    goals. All randomness (the robot drawn, sensor noise) comes from self.np_random.

    ## Episode End
    Terminated when bipedq_core.chain.perceive() says fallen after any control cycle (the rest of
    the phase is not run), or on the seesaw when a phase ends with the robot at the board's far
    end (terrain.SEESAW_FINISH_M walked: crossed, the task done). Truncation is left to the
    TimeLimit wrapper of the registered ids.

    info: distance_m (forward progress along the terrain since reset), fallen, crossed (the
    seesaw's far end reached), cycles (control cycles since reset), board_stage (the
    terrain's true stage), perception, robot (the RobotParams walking), robot_id (a short
    label: "nominal", or the family's name and the draw's fingerprint), disturbances (what was
    applied so far: the floor's changes, {kind, at_m, ...}, then each push applied,
    {kind: "push", step, phase, cycles, impulse_Ns, direction_deg, sagittal_Ns, lateral_Ns}).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    simulator = "sim2d"     # whose magnitudes a disturbance set's draws take

    def __init__(self, terrain: str = "flat", slope_deg: float | None = None,
                 reward_lambda: float = task.REWARD_LAMBDA, sensor_noise_mN: float = 0.0,
                 render_mode: str | None = None, robot: RobotParams | None = None,
                 robots=None, gait: GaitTable | None = None,
                 physics: PhysicsSettings | None = None, disturbances=None):
        T.slope_for(terrain, slope_deg)  # validates terrain and slope
        if physics is not None and not isinstance(physics, PhysicsSettings):
            raise ValueError(f"physics must be a sim2d.PhysicsSettings, got {type(physics).__name__}")
        if robot is not None and robots is not None:
            raise ValueError("give robot= (one robot) or robots= (a family), not both")
        if robot is not None and not isinstance(robot, RobotParams):
            raise ValueError(f"robot must be a sim2d.RobotParams, got {type(robot).__name__}")
        if gait is not None and not isinstance(gait, GaitTable):
            raise ValueError(f"gait must be a sim2d.gait.GaitTable, got {type(gait).__name__}")
        if not 0.0 <= reward_lambda <= 0.5:
            raise ValueError(f"reward_lambda must be within [0, 0.5] (paper Eq. 9), got {reward_lambda}")
        if sensor_noise_mN < 0:
            raise ValueError(f"sensor_noise_mN must be >= 0, got {sensor_noise_mN}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.terrain = terrain
        self.slope_deg = slope_deg
        self.reward_lambda = float(reward_lambda)
        self.sensor_noise_mN = float(sensor_noise_mN)
        self.render_mode = render_mode
        self.robot = robot or NOMINAL
        self.gait = gait if gait is not None else GaitTable.profile()
        self.physics = physics if physics is not None else DEFAULT_PHYSICS
        if robots is not None:
            from .family import load_family
            robots = load_family(robots)
        self.robots = robots
        if disturbances is not None:
            disturbances = load_disturbances(disturbances)
            if disturbances.has_ground and terrain == "seesaw":
                raise ValueError(f"disturbance set {disturbances.name!r} changes the ground: it applies to "
                                 "flat ground and the slopes, not the seesaw")
        self.disturbances = disturbances
        self.episode_disturbances = EpisodeDisturbances()
        self._pushes: list = []           # the episode's pushes still to come, by step
        self._next_push_step = -1         # the step of the first of them (-1: none)
        self._disturbance_log: list[dict] = []
        self.robot_id = "nominal"
        self.observation_space, self.action_space = bioloid_spaces()
        self.model: BipedModel | None = None
        self._goal_cache: dict = {}
        self._fixed_walk: tuple | None = None   # the C walks' buffers and gait variants, made on first use

    # ---- gym API ----
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        robot = (options or {}).get("robot")
        if robot is not None:
            if not isinstance(robot, RobotParams):
                raise ValueError(f"options['robot'] must be a sim2d.RobotParams, got {type(robot).__name__}")
        elif self.robots is not None:
            robot = self.robots.draw(self.np_random)
        else:
            robot = self.robot
        if self.sensor_noise_mN:
            robot = robot.replace("sensors.noise_mN", self.sensor_noise_mN)
        self.robot_id = robot_label(robot, self.robots)
        self._draw_disturbances((options or {}).get("disturbances"))
        self.model = self._build_model(robot)
        self.clock = chain.GaitClock(self.gait.phase_cycles)
        self._fallen = self._crossed = False
        self._steps = 0
        # settle in the stand pose (longer by GaitTable.start's extra cycles), however it goes
        settle = self.gait.extra_settle_cycles + P.GAIT_SETTLE_CYCLES
        registers = hold_cycles(self.model, self.gait.stand_pose, settle)
        while self.clock.phase == 0:
            self.clock.tick()
        self._perceive(registers)
        return self._obs(), self._info()

    def step(self, action):
        if self.model is None:
            raise RuntimeError("call reset() before step()")
        if self._fallen or self._crossed:
            raise RuntimeError(f"the episode has ended ({'fallen' if self._fallen else 'crossed'}): call reset()")
        a, bias = self._parse_action(action)
        phase = self._walk_phase(a, bias)
        reward = reward_eq9(self.perception, phase, self.reward_lambda)
        return self._obs(), reward, self._fallen or self._crossed, False, self._info()

    def _draw_disturbances(self, given) -> None:
        """This episode's disturbances: `given` (reset's options), else a draw of the set."""
        if given is not None:
            if not isinstance(given, EpisodeDisturbances):
                raise ValueError(f"options['disturbances'] must be a sim2d.disturbances.EpisodeDisturbances, "
                                 f"got {type(given).__name__}")
            if given.simulator not in (None, self.simulator):
                raise ValueError(f"options['disturbances'] was drawn with {given.simulator}'s magnitudes; "
                                 f"this env is {self.simulator}: draw it with simulator={self.simulator!r}")
            if given.ground and self.terrain == "seesaw":
                raise ValueError("options['disturbances'] changes the ground: not on the seesaw")
            episode = given
        elif self.disturbances is not None:
            episode = self.disturbances.draw(self.np_random, self.simulator)
        else:
            episode = EpisodeDisturbances()
        self.episode_disturbances = episode
        self._pushes = list(episode.pushes)
        self._next_push_step = self._pushes[0].step if self._pushes else -1
        self._disturbance_log = [g.record() for g in episode.ground]

    def _apply_pushes(self) -> None:
        """The pushes due at the start of this phase (step self._steps), before its goals."""
        while self._pushes and self._pushes[0].step == self._steps:
            push = self._pushes.pop(0)
            self.model.apply_torso_impulse(push.sagittal_Ns, push.lateral_Ns)
            self._disturbance_log.append(push.record(self.clock.phase, self.model.cycles))
        self._next_push_step = self._pushes[0].step if self._pushes else -1

    @property
    def fallen(self) -> bool:
        """The episode ended in a fall (info's 'fallen')."""
        return bool(self._fallen)

    @property
    def crossed(self) -> bool:
        """The episode ended at the seesaw's far end (info's 'crossed')."""
        return bool(self._crossed)

    def walk_fixed(self, policy, max_steps: int, keys: list | None = None) -> tuple[int, float]:
        """Walk on from reset() with a policy that is fixed for the walk and reads only the
        phase, the state and the stage: policy(phase, state, stage) -> env action, asked once
        per (phase, state, stage) the walk meets, until a fall, the seesaw crossed or max_steps
        phases. The walk step() calls would make, bit for bit, without each phase's observation
        and info (a greedy evaluation walks millions of phases): (phases walked, Eq. 9 return).
        `keys`, if given, gets each phase's (phase, state, stage). Afterwards fallen, crossed
        and the distance are the env's and its model's. On the C path the phases are walked in
        C (sim2d_walk_fixed), the policy asked from Python."""
        if self.model is None:
            raise RuntimeError("call reset() before walk_fixed()")
        # the C walk is sim2d's model's; another simulator's model (sim3d's) walks the loop
        if isinstance(self.model, BipedModel) and self.model.accelerated:
            return self._walk_fixed_c(policy, max_steps, keys)
        return self._walk_fixed_python(policy, max_steps, keys)

    def walk_learning(self, act, learn, max_steps: int) -> tuple[int, float]:
        """Walk on from reset() with a policy that may change at every phase (a learner's
        episode): act(phase, state, stage) -> env action, asked at every phase; after each
        phase learn(reward, phase, state, stage, terminal) with its Eq. 9 reward and the
        (phase, state, stage) the next phase starts from, terminal on a fall or the seesaw
        crossed; until then or max_steps phases. The walk step() calls would make, bit for bit,
        in the same order (act, the phase, learn), without each phase's observation and info:
        (phases walked, Eq. 9 return). On the C path the phases are walked in C, act and
        learn called from Python between them."""
        if self.model is None:
            raise RuntimeError("call reset() before walk_learning()")
        if isinstance(self.model, BipedModel) and self.model.accelerated:
            return self._walk_learning_c(act, learn, max_steps)
        return self._walk_learning_python(act, learn, max_steps)

    def _walk_fixed_python(self, policy, max_steps: int, keys: list | None = None) -> tuple[int, float]:
        """walk_fixed phase by phase through _walk_phase, as step() walks."""
        chosen, steps, total = {}, 0, 0.0
        while steps < max_steps and not (self._fallen or self._crossed):
            key = self._phase_key()
            choice = self._fixed_choice(policy, chosen, key)
            if keys is not None:
                keys.append(key)
            phase = self._walk_phase(*choice)
            total += reward_eq9(self.perception, phase, self.reward_lambda)
            steps += 1
        return steps, total

    def _walk_learning_python(self, act, learn, max_steps: int) -> tuple[int, float]:
        """walk_learning phase by phase through _walk_phase, as step() walks."""
        steps, total = 0, 0.0
        while steps < max_steps and not (self._fallen or self._crossed):
            phase = self._walk_phase(*self._parse_action(act(*self._phase_key())))
            reward = reward_eq9(self.perception, phase, self.reward_lambda)
            learn(reward, *self._phase_key(), self._fallen or self._crossed)
            total += reward
            steps += 1
        return steps, total

    def _phase_key(self) -> tuple[int, int, int]:
        """(phase, state, stage) of the phase about to run: what a fixed policy reads."""
        p = self.perception
        return self.clock.phase, p.state, chain.seesaw_stage(self.registers[1][p.support_foot])

    def _fixed_choice(self, policy, chosen: dict, key: tuple[int, int, int]) -> tuple[int, tuple[int, ...]]:
        """The fixed policy's (action, rounded bias) for (phase, state, stage), asked once a walk."""
        choice = chosen.get(key)
        if choice is None:
            choice = chosen[key] = self._parse_action(policy(*key))
        return choice

    def _walk_fixed_c(self, policy, max_steps: int, keys: list | None = None) -> tuple[int, float]:
        """walk_fixed's loop in C: the same phases, choices and state afterwards."""
        walk, variants = self._c_walk()
        chosen = {}

        def fill_goals(slot: int) -> None:
            variant, phase, state, stage = walk.slot_key(slot)
            choice = self._fixed_choice(policy, chosen, (phase, state, stage))
            frames, _, start = variants[variant]
            walk.fill(slot, self._goals(phase, *choice, frames, start))

        totals = [0, 0.0]     # phases walked, Eq. 9 return: over the walk's segments, in order
        lam = self.reward_lambda

        def segment_done(walk: hotpath.FixedWalk) -> None:
            steps, total = walk.w.steps, totals[1]
            r = walk.records[:, :steps].tolist()
            if keys is not None:
                keys.extend(walk.slot_key(slot)[1:] for slot in r[0])
            for phase, state, x, y, fallen in zip(r[2], r[3], r[4], r[5], r[6]):
                total += reward_eq9_of(fallen, state, x, y, phase, lam)
            totals[0], totals[1] = totals[0] + steps, total

        self._run_c_walk(walk, fill_goals, max_steps, every_phase=False, segment_done=segment_done)
        return totals[0], totals[1]

    def _walk_learning_c(self, act, learn, max_steps: int) -> tuple[int, float]:
        """walk_learning's loop in C: the goals asked for at every phase, learn() told each
        phase's outcome before act() is asked for the next."""
        walk, variants = self._c_walk()
        w, lam, rewards = walk.w, self.reward_lambda, []

        def learn_walked(phase: int, state: int, stage: int, terminal: bool) -> None:
            i = w.steps - 1          # the phase last walked
            reward = reward_eq9_of(w.step_fallen[i], w.step_state[i], w.step_zmp_x[i], w.step_zmp_y[i],
                                 w.step_phase[i], lam)
            rewards.append(reward)
            learn(reward, phase, state, stage, terminal)

        def fill_goals(slot: int) -> None:
            variant, phase, state, stage = walk.slot_key(slot)
            if w.steps:
                learn_walked(phase, state, stage, False)
            action = act(phase, state, stage)
            if not walk.fill_action(slot, action):
                frames, _, start = variants[variant]
                walk.fill(slot, self._goals(phase, *self._parse_action(action), frames, start))

        walked = [0]

        def segment_done(walk: hotpath.FixedWalk) -> None:
            if w.steps:
                learn_walked(w.phase, w.state, w.stage, bool(w.fallen or w.crossed))
            walked[0] += w.steps

        self._run_c_walk(walk, fill_goals, max_steps, every_phase=True, segment_done=segment_done)
        total = 0.0
        for reward in rewards:
            total += reward
        return walked[0], total

    def _c_walk(self) -> tuple[hotpath.FixedWalk, list]:
        """The C walk's buffers and, per gait variant (GaitTable.start's cycles, then the
        gait's own), gait.cycle of a step in that cycle: (frames, phase cycles, start)."""
        if self._fixed_walk is None:
            variants = [self.gait.cycle(1 + 6 * k) for k in range(len(self.gait.start) + 1)]
            walk = hotpath.FixedWalk([cycles for _, cycles, _ in variants],
                                     [frames or self.gait.keyframes for frames, _, _ in variants],
                                     self.gait.action_delta_cdeg)
            self._fixed_walk = walk, variants
        return self._fixed_walk

    def _run_c_walk(self, walk: hotpath.FixedWalk, fill_goals, max_steps: int, every_phase: bool,
                    segment_done) -> None:
        """Walk `walk` from the env's clock and perception to its end, fill_goals(slot)
        setting each empty slot's goals, and leave the env as the phases walked leave it.
        With pushes to come the walk is cut at each push's step: the phases up to it walked in
        C, the push applied (as _walk_phase applies it, before the phase's goals), and on from
        there. segment_done(walk) reads each piece's records before the next overwrites them."""
        walked = 0
        while True:
            if self._next_push_step == self._steps and walked < max_steps and not (self._fallen or self._crossed):
                self._apply_pushes()
            n = max_steps - walked
            if self._next_push_step > self._steps:
                n = min(n, self._next_push_step - self._steps)
            phase, state, stage = self._phase_key()
            walk.begin(n, self._steps, phase, self.clock.cycle_in_phase, state, stage,
                       self._fallen or self._crossed, self.terrain == "seesaw", T.SEESAW_FINISH_M,
                       self.model.start_x_m, every_phase)
            try:
                self.model.walk_fixed(walk, fill_goals)
            finally:       # the phases walked, also when the policy raised: as the Python loop leaves them
                self._after_fixed_walk(walk)
            segment_done(walk)
            walked += walk.w.steps
            if walk.w.steps < n or walked >= max_steps or self._fallen or self._crossed:
                return

    def _after_fixed_walk(self, walk: hotpath.FixedWalk) -> None:
        steps = walk.w.steps
        if not steps:
            return
        self.clock.phase, self.clock.cycle_in_phase = walk.w.phase, walk.w.cycle_in_phase
        self.clock.phase_cycles = self.gait.cycle(self._steps + steps - 1)[1]
        self._steps += steps
        self._perceive(self.model.foot_registers())
        self._crossed = self._at_far_end()

    def _at_far_end(self) -> bool:
        """Standing at the seesaw's far end: the episode ends there (info's 'crossed')."""
        return self.terrain == "seesaw" and not self._fallen and self.model.distance_m >= T.SEESAW_FINISH_M

    def _walk_phase(self, a: int, bias: tuple[int, ...]) -> int:
        """One gait phase of paradigm action a and bias (cdeg, rounded): returns the phase."""
        if self._steps == self._next_push_step:
            self._apply_pushes()
        phase = self.clock.phase
        # the gait's frames and cycles, or a start cycle's (GaitTable.start) early in the walk
        frames, phase_cycles, start = self.gait.cycle(self._steps)
        self.clock.phase_cycles = phase_cycles
        goals = self._goals(phase, a, bias, frames, start)
        self._steps += 1
        registers, ran = walk_cycles(self.model, goals, phase_cycles[phase - 1])  # stops at a fall
        for _ in range(ran):
            self.clock.tick()
        self._perceive(registers)
        self._crossed = self._at_far_end()
        return phase

    def render(self):
        if self.render_mode != "rgb_array" or self.model is None:
            return None
        from .render import draw_model
        return draw_model(self.model, self.perception, phase=self.clock.phase)

    # ---- helpers ----
    def _build_model(self, robot: RobotParams):
        """The robot on the terrain in the stand pose, its sensor noise drawn from np_random.
        Another simulator behind the same env (sim3d.env) builds its own model here."""
        return BipedModel(self.terrain, slope_deg=self.slope_deg, robot=robot,
                          pose=self.gait.stand_pose, rng=self.np_random, physics=self.physics,
                          ground=self.episode_disturbances.ground)

    def _goals(self, phase: int, a: int, bias: tuple[int, ...], frames=None, start: int | None = None) -> list[int]:
        """chain.goal_positions of the phase's keyframe in `frames` (GaitTable.cycle's: start
        cycle `start`'s, or the gait's when None) and the action, memoised: a table policy
        repeats the same (phase, action, bias) often, and the chain costs ~50 us."""
        key = (phase, a, bias, start)
        goals = self._goal_cache.get(key)
        if goals is None:
            if len(self._goal_cache) >= 4096:
                self._goal_cache.clear()
            # chain.element_angles_cdeg with the gait's own action deltas
            theta = [d + b for d, b in zip(self.gait.action_delta_cdeg[a], bias)]
            frames = frames or self.gait.keyframes
            goals = chain.goal_positions(frames[phase - 1], theta)
            self._goal_cache[key] = goals
        return goals

    def _parse_action(self, action) -> tuple[int, tuple[int, ...]]:
        try:
            a = int(action["action"])
            raw = action["bias_cdeg"]
            bias = raw.tolist() if isinstance(raw, np.ndarray) and raw.ndim == 1 else \
                np.asarray(raw, dtype=np.float64).reshape(-1).tolist()
        except (KeyError, TypeError, IndexError, ValueError, AttributeError) as e:
            raise ValueError("action must be {'action': int 0..15, 'bias_cdeg': 7 floats}") from e
        if not 0 <= a < len(P.ACTIONS_NAMES):
            raise ValueError(f"action index must be within 0..{len(P.ACTIONS_NAMES) - 1}, got {a}")
        try:
            rounded = tuple(map(round, bias))   # half to even, as np.rint; refuses inf and nan
        except (OverflowError, ValueError):
            rounded = ()
        if len(rounded) != len(P.ELEMENTS_NAMES):
            raise ValueError(f"bias_cdeg must be {len(P.ELEMENTS_NAMES)} finite numbers, got {raw!r}")
        return a, rounded

    def _perceive(self, registers) -> chain.Perception:
        forces, pitch, roll = registers
        self.registers = registers
        self.perception = chain.perceive(forces, pitch, roll)
        self._fallen = self.perception.fallen
        return self.perception

    def _obs(self) -> dict:
        forces, pitch, _ = self.registers
        p = self.perception
        return {
            "forces_mN": np.asarray(forces, dtype=np.int32),
            # Eq. 2 keeps a loaded foot's ZMP on its sole; the clamp is for the fallen case
            "zmp_dmm": np.array([min(_HALF_W, max(-_HALF_W, p.zmp_x_dmm)),
                                 min(_HALF_L, max(-_HALF_L, p.zmp_y_dmm))], np.int32),
            "state": int(p.state),
            "phase": int(self.clock.phase),
            "stage": chain.seesaw_stage(pitch[p.support_foot]),
            "support_foot": int(p.support_foot),
        }

    def _info(self) -> dict:
        m = self.model
        return {"distance_m": float(m.distance_m), "fallen": bool(self._fallen),
                "crossed": bool(self._crossed),
                "cycles": int(m.cycles), "board_stage": int(m.board_stage),
                "perception": self.perception, "robot": m.robot, "robot_id": self.robot_id,
                "disturbances": list(self._disturbance_log)}


def robot_label(robot: RobotParams, family=None) -> str:
    """'nominal', or '<family or custom>-<8 hex digits of the parameters>'."""
    if robot == NOMINAL:
        return "nominal"
    return f"{family.name if family is not None else 'custom'}-{robot.digest}"
