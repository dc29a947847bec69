"""RobotEnv: the Gymnasium env of sim2d's BioloidEnv, over the host link of a robot walking in
host-driven mode (docs/protocol.md "Host-driven walk"): the learners run on the robot unchanged.

One env step is one gait phase, as in sim2d. The firmware reports each phase start
(PHASE_REPORT); step(action) answers the report the last observation came from (PHASE_ACTION)
and returns the next report's observation. The gait never waits longer than the walk's
wait_ms: a late or lost answer makes the firmware take its own table's action, and the next
report says so. Such a step carries info["fallback"] = True and the episode loop learns
nothing from it (bipedq.learners.common): the host learns only from steps it chose and whose
outcome it saw.
"""
from __future__ import annotations

import math
import time
from typing import Callable

import gymnasium as gym
import numpy as np

from bipedq_core import chain
from bipedq_core import messages as M
from bipedq_core import profile as P
from bipedq_core import task
from bipedq_core.task import (BIAS_LIMIT_CDEG, SEESAW_FINISH_M, bioloid_spaces,  # imported here, not on
                              reward_eq9)                        # the first step: the gait waits for no import

_HALF_W, _HALF_L = P.FOOT_WIDTH_DMM // 2, P.FOOT_LENGTH_DMM // 2
FIRST_REPORT_TIMEOUT_S = 5.0      # EPISODE_START -> the report of phase 1 (settling: 0.3 s of gait)
START_ATTEMPTS = 3                # a first report lost on the link costs a restart, not the whole run
REPORT_TIMEOUT_S = 2.0            # an answer -> the next report (a phase: 0.1-0.2 s of gait)
SHORTEST_PHASE_CYCLES = min(P.GAIT_PHASE_CYCLES)
# While a report is overdue, HOST_ALIVE every this fraction of the shortest phase: the report
# normally comes a phase after the answer, so one HOST_ALIVE per phase; if the answer or the
# report is lost, one still lands within the phase (docs/protocol.md "Host-driven walk").
ALIVE_FRACTION = 0.6


class RobotEnv(gym.Env):
    """The Bioloid on the other end of a RobotLink, walking in host-driven mode.

    ## Action Space
    As sim2d.BioloidEnv: Dict(action=Discrete(16), bias_cdeg=Box(-3000, 3000, (7,))). The bias
    is rounded to int cdeg (half to even, as sim2d) and sent with the action; the firmware
    computes the goals exactly as for its own table (Eq. 3, Eq. 4 with B = the host's bias).

    ## Observation Space
    As sim2d.BioloidEnv. From the PHASE_REPORT: state, phase, stage, support_foot, zmp_dmm
    (clamped to the sole, as sim2d). forces_mN is all zeros: the report does not carry the
    forces (bandwidth, docs/protocol.md); TELEMETRY and `bipedq monitor` do.

    ## Rewards
    Eq. 9 from the next report's ZMP and state (bipedq_core.task.reward_eq9), -10 on a fall.

    ## Starting State
    reset() ends a walk in progress (EPISODE_STOP: the robot stands), calls `reset_robot`
    (the virtual robot rebuilt in its start pose; on a real robot a person stands it at the
    start), then EPISODE_START, and returns the report of phase 1 (after settling).

    ## Episode End
    Terminated on a fall (the firmware's report: flags fallen; never guessed by the host), or
    on the seesaw at its far end when a distance is measured. Truncated when the walk ended
    otherwise (a bus fault) or no report came within report_timeout_s (the link is lost; the
    firmware then stands within a phase).

    info: fallback (the step ran the firmware's own action, or its outcome was not seen: not
    to be learned from), fallen, crossed, distance_m (from `distance_m(cycles)` when given:
    the virtual robot's; NaN on a real robot), step, cycles, prev_action, link_lost, robot_id.
    """

    metadata = {"render_modes": []}

    def __init__(self, link, terrain: str = "flat", reward_lambda: float = task.REWARD_LAMBDA,
                 wait_ms: int = 0, on_host_lost: M.HostLostAction | int = M.HostLostAction.STAND,
                 reset_robot: Callable[[], None] | None = None,
                 distance_m: Callable[[int], float] | None = None,
                 report_timeout_s: float = REPORT_TIMEOUT_S, robot_id: str = "robot"):
        self.link = link
        self.terrain = terrain
        self.reward_lambda = float(reward_lambda)
        self.wait_ms = wait_ms
        self.on_host_lost = on_host_lost
        self.reset_robot = reset_robot
        self.distance_probe = distance_m
        self.report_timeout_s = report_timeout_s
        self.robot_id = robot_id
        self.observation_space, self.action_space = bioloid_spaces()   # every env's (bipedq_core.task)
        self.report: M.PhaseReport | None = None   # the report the last observation came from
        self.walking = False
        self.reports_seen = 0                      # every PHASE_REPORT taken (tests, logs)
        # The shortest phase measured (s): while a report is overdue, HOST_ALIVE goes out every
        # ALIVE_FRACTION of it, so the firmware hears the host within every phase.
        self.shortest_phase_s: float | None = None
        self._last_report_s = 0.0

    # ---- gym API ----
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        for attempt in range(1, START_ATTEMPTS + 1):
            report, started_s = self._start_walk()
            if report is not None and not report.flags & M.PhaseFlags.ENDED:
                break
            # The first report was lost on the link, or the walk ended at once because an
            # answer was (the firmware stood): stand the robot at the start and begin again.
            if attempt == START_ATTEMPTS and report is None:
                raise RobotEnvError(f"no PHASE_REPORT of phase 1 within {FIRST_REPORT_TIMEOUT_S:g} s of "
                                    f"EPISODE_START, {START_ATTEMPTS} times: is the firmware of this "
                                    "checkout (bipedq status)?")
            if attempt == START_ATTEMPTS:
                raise RobotEnvError(f"the walk ended at its first phase {START_ATTEMPTS} times (flags "
                                    f"{M.PhaseFlags(report.flags)!r}): is the robot standing at the start?")
        self.report = report
        if self.shortest_phase_s is None:   # settling is SETTLE_CYCLES control periods
            self.shortest_phase_s = (self._last_report_s - started_s) * SHORTEST_PHASE_CYCLES / P.GAIT_SETTLE_CYCLES
        return self._obs(report), self._info(report, fallback=False, link_lost=False)

    def step(self, action):
        if self.report is None or not self.walking:
            raise RuntimeError("call reset() before step(): the episode has ended")
        a, bias = parse_action(action)
        asked = self.report
        asked_s = self._last_report_s
        self.link.phase_action(asked.step, a, bias)
        report = self._next_report(asked.step, self.report_timeout_s)
        if report is not None and report.step == asked.step + 1:
            self.shortest_phase_s = min(self.shortest_phase_s, self._last_report_s - asked_s)
        if report is None:     # the link is lost: the firmware stands within a phase
            self.walking = False
            return self._obs(asked), 0.0, False, True, self._info(asked, fallback=True, link_lost=True)
        # The outcome of the host's action is this report only if it is the very next one and
        # the firmware says it ran the host's action.
        fallen = bool(report.flags & M.PhaseFlags.FALLEN)
        ended = bool(report.flags & M.PhaseFlags.ENDED)
        fallback = (report.step != asked.step + 1 or bool(report.flags & M.PhaseFlags.FALLBACK)
                    or (ended and not fallen))   # a bus fault: what it reports is no outcome
        reward = reward_of(report, asked.phase, self.reward_lambda)
        info = self._info(report, fallback=fallback, link_lost=False)
        self.report = report
        self.walking = not (ended or info["crossed"])
        return self._obs(report), reward, fallen or info["crossed"], ended and not fallen, info

    def close(self) -> None:
        self.end_walk()

    # ---- helpers ----
    def _start_walk(self) -> tuple[M.PhaseReport | None, float]:
        """Stand the robot at the start and begin a host-driven walk: (the first report or None,
        when the walk was asked for)."""
        self.end_walk()
        if self.reset_robot is not None:
            self.reset_robot()
        started_s = time.monotonic()
        self.link.episode_start(self.wait_ms, self.on_host_lost)
        self.walking = True
        return self._next_report(0, FIRST_REPORT_TIMEOUT_S, alive=False), started_s

    def end_walk(self) -> None:
        """EPISODE_STOP if a walk is in progress (the robot stands at once)."""
        if self.walking:
            self.link.episode_stop()
            self.walking = False

    def _next_report(self, after_step: int, timeout_s: float, alive: bool = True) -> M.PhaseReport | None:
        """The first report of a step after `after_step` (older ones, of steps already
        answered, are dropped), or None within timeout_s. With `alive`, HOST_ALIVE every
        ALIVE_FRACTION of the shortest phase while waiting: a lost answer or report then costs
        steps, not the walk."""
        now = time.monotonic()
        deadline = now + timeout_s
        alive_every_s = ALIVE_FRACTION * self.shortest_phase_s if alive and self.shortest_phase_s else timeout_s
        next_alive = now + alive_every_s
        while True:
            report = self.link.phase_report(max(0.0, min(deadline, next_alive) - time.monotonic()))
            now = time.monotonic()
            if report is None:
                if now >= deadline:
                    return None
                if now >= next_alive:
                    self.link.host_alive()
                    next_alive = now + alive_every_s
                continue
            self.reports_seen += 1
            if report.step > after_step:
                self._last_report_s = now
                return report

    def _obs(self, r: M.PhaseReport) -> dict:
        return {
            "forces_mN": np.zeros(8, np.int32),
            "zmp_dmm": np.array([min(_HALF_W, max(-_HALF_W, r.zmp_x_dmm)),
                                 min(_HALF_L, max(-_HALF_L, r.zmp_y_dmm))], np.int32),
            "state": int(r.state), "phase": int(r.phase), "stage": int(r.stage),
            "support_foot": int(r.support_foot),
        }

    def _info(self, r: M.PhaseReport, fallback: bool, link_lost: bool) -> dict:
        distance = float(self.distance_probe(r.cycles)) if self.distance_probe else math.nan
        crossed = (self.terrain == "seesaw" and not r.flags & M.PhaseFlags.FALLEN
                   and distance >= SEESAW_FINISH_M)
        return {"fallback": fallback, "fallen": bool(r.flags & M.PhaseFlags.FALLEN), "crossed": bool(crossed),
                "distance_m": distance, "step": r.step, "cycles": r.cycles, "prev_action": r.prev_action,
                "link_lost": link_lost, "robot_id": self.robot_id}


class RobotEnvError(RuntimeError):
    """The robot did not start a host-driven walk as asked."""


def parse_action(action) -> tuple[int, tuple[int, ...]]:
    """{'action': 0..15, 'bias_cdeg': 7 numbers} -> (action, 7 int cdeg), rounded as sim2d does."""
    try:
        a = int(action["action"])
        bias = np.asarray(action["bias_cdeg"], dtype=np.float64).reshape(-1)
    except (KeyError, TypeError, IndexError, ValueError) as e:
        raise ValueError("action must be {'action': int 0..15, 'bias_cdeg': 7 floats}") from e
    if not 0 <= a < len(P.ACTIONS_NAMES):
        raise ValueError(f"action index must be within 0..{len(P.ACTIONS_NAMES) - 1}, got {a}")
    if len(bias) != len(P.ELEMENTS_NAMES) or not np.all(np.isfinite(bias)):
        raise ValueError(f"bias_cdeg must be {len(P.ELEMENTS_NAMES)} finite numbers, got {bias!r}")
    bias = np.clip(bias, -BIAS_LIMIT_CDEG, BIAS_LIMIT_CDEG)
    return a, tuple(int(round(v)) for v in bias.tolist())   # half to even, as sim2d


def reward_of(report: M.PhaseReport, phase: int, reward_lambda: float) -> float:
    """Eq. 9 of the phase that ran (bipedq_core.task.reward_eq9), from the report that followed it."""
    perception = chain.Perception(support_foot=report.support_foot, state=report.state,
                                  zmp_x_dmm=report.zmp_x_dmm, zmp_y_dmm=report.zmp_y_dmm,
                                  fallen=bool(report.flags & M.PhaseFlags.FALLEN))
    return reward_eq9(perception, phase, reward_lambda)
