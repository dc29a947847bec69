"""The per-control-period hot path through _sensors.c: the Python path's arithmetic (leg
coupling, physics steps, batch reads, sensor pipeline), compiled, with Chipmunk's and
pymunk.batch's own functions passed in as pointers (pymunk_batch). _accel builds and loads
the library; without it (no compiler, or SIM2D_PURE_PYTHON=1) `AVAILABLE` is False and the
model runs its pure Python path, with bit-identical results."""
from __future__ import annotations

import numpy as np

from bipedq_core import profile as P

from . import _accel
from . import pymunk_batch as PB

_ACCEL = _accel.load()  # (ffi, lib) of the C sensor pipeline, or None
AVAILABLE = _ACCEL is not None


class CHotPath:
    """One model's control period in C. `planes` are (sagittal, lateral), each a
    (BatchedSpace, foot rows in its body floats, foot body ids, sole half-length m);
    `ankle_pivots` the lateral legs' PivotAnchors, `lateral_length_m` their current lengths,
    `leg_rows` the sagittal (thigh, foot, torso) rows per side; `robot` a RobotParams;
    `noise_z` the model's buffer of standard normal draws, float64 (rows, 8): row k is
    period k's of a walk(), row 0 a single period's; read in place."""

    def __init__(self, planes, ankle_pivots, lateral_length_m, leg_rows, robot, noise_z,
                 pitch_offset_rad: float, substeps: int, dt_s: float, cdeg_per_rad: float,
                 servos=(), goals=(), centre_count: float = 512, rad_per_count: float = 0.0):
        self.ffi, self.lib = _ACCEL
        ffi = self.ffi
        ptr = lambda address, kind="void *": ffi.cast(kind, address)  # noqa: E731
        m = ffi.new("sim2d_model *")
        for (space, foot_rows, foot_ids, sole_half_m), c in zip(planes, (m.sag, m.lat)):
            p = space.c_pointers()
            c.space = ptr(p["space"])
            c.body_floats = ptr(p["body_floats"], "pm_floats *")
            c.body_ints = ptr(p["body_ints"], "pm_ints *")
            c.body_data = ptr(p["body_data"])
            c.arb_floats = ptr(p["arb_floats"], "pm_floats *")
            c.arb_ints = ptr(p["arb_ints"], "pm_ints *")
            c.arb_data = ptr(p["arb_data"])
            c.arb_stride, c.arb_int_stride = PB.ARBITER_FLOAT_STRIDE, PB.ARBITER_INT_STRIDE
            c.foot_row = list(foot_rows)
            c.foot_id = list(foot_ids)
            c.sole_half_m = sole_half_m
        f = PB.c_functions()
        m.step = ptr(f["step"], "space_step_fn")
        m.each_body = ptr(f["each_body"], "space_each_fn")
        m.each_arbiter = ptr(f["each_arbiter"], "space_each_fn")
        m.set_anchor_a = ptr(f["set_anchor_a"], "set_anchor_fn")
        m.body_iter = ptr(f["body_iter"])
        m.arb_iter = ptr(f["arb_iter"])
        m.ankle_pivot = [ptr(a.c_pointer) for a in ankle_pivots]
        m.lateral_length = list(lateral_length_m)
        m.leg_rows = [list(r) for r in leg_rows]
        m.thigh_m = robot.thigh.length_m
        m.substeps = substeps
        m.dt = dt_s
        sensors = robot.sensors
        m.noise_scale_mN = [s.noise_mN for s in sensors]
        m.min_support_load_mN = P.STATE_MIN_SUPPORT_LOAD_MN
        m.fall_tilt_cdeg = P.STATE_FALL_TILT_CDEG
        m.gain = [s.gain for s in sensors]
        m.offset_mN = [s.offset_mN for s in sensors]
        m.quantum_mN = robot.force_quantum_mN
        m.saturated_mN = P.BUS_FORCE_SATURATED_MN
        m.pitch_offset_rad = pitch_offset_rad
        m.cdeg_per_rad = cdeg_per_rad
        m.set_gear_phase = ptr(f["set_gear_phase"], "set_angle_fn")
        m.set_limit_min = ptr(f["set_limit_min"], "set_angle_fn")
        m.set_limit_max = ptr(f["set_limit_max"], "set_angle_fn")
        m.centre_count, m.rad_per_count = centre_count, rad_per_count
        # servos: per servo index, its (pymunk_batch.ServoGoal, sign, offset counts) in each
        # plane that has it, sagittal first; goals: the counts the joints were built at
        for i, planes_of_servo in enumerate(servos):
            m.servo_planes[i] = len(planes_of_servo)
            for k, (goal, sign, offset_counts) in enumerate(planes_of_servo):
                c = m.servo[i][k]
                c.joint = ptr(goal.c_pointer)
                c.band = int(goal.band)
                c.sign, c.offset_counts, c.half_play_rad = sign, offset_counts, goal.half_play_rad
        m.goals = list(goals) or [0] * len(m.goals)
        self._goals = ffi.new("int32_t[]", len(m.goals))
        self.m = m
        # the spaces, buffers and joints the struct points into live as long as it
        self.keep = ([pl[0] for pl in planes], list(ankle_pivots),
                     [g for planes_of_servo in servos for g, _, _ in planes_of_servo])
        self.read_noise_from(noise_z)

    def read_noise_from(self, noise_z) -> None:
        """Point the struct at a (new) noise buffer, C-contiguous float64 (rows, 8)."""
        assert noise_z.dtype == "float64" and noise_z.flags.c_contiguous and noise_z.shape[-1] == 8
        self.m.noise_z = self.ffi.cast("double *", noise_z.ctypes.data)
        self.noise_z = noise_z

    def period(self):
        """One control period, its noise scale * noise_z; (forces8_mN, pitch2_cdeg, roll2_cdeg)
        at its end."""
        self.lib.sim2d_period(self.m)
        return self.registers()

    def walk(self, cycles: int, stop_at_fall: bool = True) -> int:
        """Up to `cycles` periods (period k's noise from row k), stopping after a fall unless
        told not to: the periods run."""
        return self.lib.sim2d_walk(self.m, cycles, int(stop_at_fall))

    def set_goals(self, goals: list[int]) -> int:
        """BipedModel.set_goals' loop in one call (sim2d_set_goals): -1, or the index of the
        first changed goal outside 0..1023."""
        self._goals[0:len(goals)] = goals
        return self.lib.sim2d_set_goals(self.m, self._goals)

    def registers(self):
        """(forces8_mN, pitch2_cdeg, roll2_cdeg) as of the last period."""
        m, unpack = self.m, self.ffi.unpack
        return unpack(m.forces_mN, 8), unpack(m.pitch, 2), unpack(m.roll, 2)


class FixedWalk:
    """sim2d_walk_fixed's struct and buffers for one gait (BioloidEnv.walk_fixed's C path):
    `phase_cycles` per variant (GaitTable.start's cycles, then the gait's own). A slot's goals
    are set by fill(); begin() clears them for a new policy. Made once per env, reused."""

    CHUNK_PHASES = 32   # noise is drawn this many phases ahead (a fall rewinds the generator)

    def __init__(self, phase_cycles: list[tuple[int, ...]], keyframes: list, action_delta_cdeg):
        self.ffi, self.lib = _ACCEL
        self.variants = len(phase_cycles)
        self.slots_per_variant = 7 * P.STATE_STATE_COUNT * 3
        self.phase_cycles = np.ascontiguousarray(phase_cycles, dtype=np.int32)
        # the firmware's goal positions take a keyframe of uint16 counts: a gait beyond that,
        # or with deltas near int32's range, has its goals made by the env's own path
        frames, deltas = np.asarray(keyframes, np.int64), np.asarray(action_delta_cdeg, np.int64)
        self.goals_in_c = bool(((frames >= 0) & (frames <= 0xFFFF)).all() and (np.abs(deltas) <= 10**6).all())
        self.keyframes = np.ascontiguousarray(np.clip(frames, 0, 0xFFFF), dtype=np.uint16)   # variants x 7 x 18
        self.action_delta_cdeg = np.ascontiguousarray(np.clip(deltas, -10**6, 10**6), dtype=np.int32)  # 16 x 7
        self.slot_goals = np.zeros((self.variants * self.slots_per_variant, P.ROBOT_SERVO_COUNT), np.int32)
        self.slot_filled = np.zeros(self.variants * self.slots_per_variant, np.uint8)
        self.noise = np.zeros((self.CHUNK_PHASES * int(self.phase_cycles.max()), 8))
        self.records = np.zeros((7, 0), np.int32)
        self.step_goals = np.zeros((0, P.ROBOT_SERVO_COUNT), np.int32)
        w = self.ffi.new("sim2d_fixed_walk *")
        w.variants, w.chunk_phases = self.variants, self.CHUNK_PHASES
        w.phase_cycles = self._ptr(self.phase_cycles, "int32_t *")
        w.slot_goals = self._ptr(self.slot_goals, "int32_t *")
        w.slot_filled = self._ptr(self.slot_filled, "uint8_t *")
        w.keyframes = self._ptr(self.keyframes, "uint16_t *")
        w.action_delta_cdeg = self._ptr(self.action_delta_cdeg, "int32_t *")
        w.noise = self._ptr(self.noise, "double *")
        self.w = w

    def _ptr(self, a, kind: str):
        return self.ffi.cast(kind, a.ctypes.data)

    def begin(self, max_steps: int, env_steps: int, phase: int, cycle_in_phase: int, state: int,
              stage: int, fallen: bool, seesaw: bool, finish_m: float, start_x_m: float,
              every_phase: bool = False) -> None:
        """A new walk (a new policy: no slot filled) from the env's gait clock and perception;
        every_phase: each slot filled serves one phase (the goals are asked for at every phase)."""
        if self.records.shape[1] < max_steps:
            self.records = np.zeros((7, max_steps), np.int32)
            for k, name in enumerate(("step_slot", "step_ran", "step_phase", "step_state",
                                      "step_zmp_x", "step_zmp_y", "step_fallen")):
                setattr(self.w, name, self._ptr(self.records[k], "int32_t *"))
            self.step_goals = np.zeros((max_steps, P.ROBOT_SERVO_COUNT), np.int32)
            self.w.step_goals = self._ptr(self.step_goals, "int32_t *")
        self.slot_filled[:] = 0
        w = self.w
        w.max_steps, w.steps, w.env_steps = max_steps, 0, env_steps
        w.phase, w.cycle_in_phase, w.state, w.stage = phase, cycle_in_phase, state, stage
        w.fallen, w.crossed, w.seesaw = int(fallen), 0, int(seesaw)
        w.every_phase = int(every_phase)
        w.finish_m, w.start_x_m = finish_m, start_x_m

    def slot_key(self, slot: int) -> tuple[int, int, int, int]:
        """(variant, phase, state, stage) of a slot."""
        variant, rest = divmod(slot, self.slots_per_variant)
        phase0, rest = divmod(rest, P.STATE_STATE_COUNT * 3)
        state, stage = divmod(rest, 3)
        return variant, phase0 + 1, state, stage

    def fill(self, slot: int, goals: list[int]) -> None:
        self.slot_goals[slot] = goals
        self.slot_filled[slot] = 1

    def fill_action(self, slot: int, action) -> bool:
        """fill() from an env action in C (sim2d_fill_goals: the gait's action deltas, the
        bias rounded, the firmware's goal positions), when it is {"action": an int 0..15,
        "bias_cdeg": 7 float64s} with a finite bias within 1e6 cdeg: True when filled. Any
        other action is left to the env's own path, which also names what is wrong with it."""
        if not self.goals_in_c:
            return False
        try:
            a, bias = action["action"], action["bias_cdeg"]
        except (KeyError, TypeError, IndexError):
            return False
        if type(a) is not int or not 0 <= a < 16 or type(bias) is not np.ndarray \
                or bias.dtype != np.float64 or bias.shape != (7,) or not bias.flags.c_contiguous:
            return False
        return self.lib.sim2d_fill_goals(self.w, slot, a, self.ffi.from_buffer("double[]", bias)) == 1

    def run(self, c: CHotPath) -> int:
        """sim2d_walk_fixed on the model of `c`: a SIM2D_* status."""
        return self.lib.sim2d_walk_fixed(c.m, self.w)
