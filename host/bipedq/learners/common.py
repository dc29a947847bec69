"""What DAQ, CAQ and KTL share: terrains, seeding, the paper's exploration rule and the
episode loop.

One learning step is one gait phase (docs/architecture.md): the env runs all the control cycles
of the phase with the action chosen at its first cycle, then returns the state at the start of
the next phase.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from bipedq.errors import UserError
from bipedq_core import profile as P
from bipedq_core.task import EPISODE_STEPS, REWARD_LAMBDA   # shared with sim2d

PHASES = len(P.GAIT_PHASE_CYCLES)          # 7 (paper Fig. 2)
STATES = P.STATE_STATE_COUNT               # 82 = 9x9 ZMP cells + FALLEN (Fig. 4b)
ACTIONS = len(P.ACTIONS_DELTA_CDEG)        # 16 paradigm actions (Fig. 6)
ELEMENTS = len(P.ELEMENTS_NAMES)           # 7 control elements (Fig. 5)
STAGES = P.SEESAW_STAGE_COUNT              # 3 seesaw stages (Fig. 10)

TERRAINS = tuple(EPISODE_STEPS)


def check_terrain(terrain: str, allowed: tuple[str, ...] = TERRAINS) -> str:
    if terrain not in allowed:
        raise UserError(f"unknown terrain {terrain!r}: choose one of {', '.join(allowed)}")
    return terrain


# The simulators a run can train and walk on: sim2d (the model the tables are trained on) and
# sim3d (an independent MuJoCo robot that was never fitted to them: docs/sim3d.md).
SIMS = ("sim2d", "sim3d")


def check_sim(sim: str) -> str:
    """`sim`, or a UserError naming the choices (and what to install when sim3d's MuJoCo is
    missing)."""
    if sim not in SIMS:
        raise UserError(f"unknown simulator {sim!r}: choose one of {', '.join(SIMS)}")
    if sim == "sim3d":
        try:
            import sim3d  # noqa: F401
        except ImportError as e:
            raise UserError(f"sim3d needs MuJoCo (pip install mujoco, or make setup): {e}") from None
    return sim


def make_env(terrain: str, reward_lambda: float = REWARD_LAMBDA, robots=None, sim: str = "sim2d"):
    """The simulator's env without its TimeLimit wrapper: the episode loop caps steps itself.
    robots: a robot family (name, path or sim2d.family.RobotFamily): a new robot each reset.
    sim: "sim2d" (pymunk) or "sim3d" (MuJoCo), the same observations, actions and rewards."""
    check_terrain(terrain)
    check_sim(sim)
    if sim == "sim3d":
        import sim3d.env
        return sim3d.env.Bioloid3DEnv(terrain=terrain, reward_lambda=reward_lambda, robots=robots)
    import sim2d  # heavy (pymunk); imported only when a run starts
    return sim2d.BioloidEnv(terrain=terrain, reward_lambda=reward_lambda, robots=robots)


def load_robot_family(name_or_path):
    """A sim2d robot family, or a UserError naming the file and the field that is wrong."""
    from sim2d.family import FamilyError, load_family
    try:
        return load_family(name_or_path)
    except FamilyError as e:
        raise UserError(str(e)) from None


# ---- seeding: the one place where a run's randomness comes from ---------------------------

class EpisodeDraws:
    """One episode's random stream, drawn in blocks: a learner asks for one uniform number and
    (CAQ) seven normal ones per step, and one numpy call per 64 steps costs far less than one
    per step. Deterministic: the same (seed, episode) gives the same draws in the same order."""

    BLOCK = 64

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self._uniform: list[float] = []
        self._normal = np.empty((0, ELEMENTS))
        self._normal_next = 0

    def random(self) -> float:
        """A uniform draw in [0, 1)."""
        if not self._uniform:
            self._uniform = self.rng.random(self.BLOCK).tolist()[::-1]
        return self._uniform.pop()

    def normal_elements(self) -> np.ndarray:
        """ELEMENTS standard normal draws (a read-only row of the block: copy before changing)."""
        if self._normal_next == len(self._normal):
            self._normal, self._normal_next = self.rng.standard_normal((self.BLOCK, ELEMENTS)), 0
        self._normal_next += 1
        return self._normal[self._normal_next - 1]


def episode_rng(seed: int, episode: int) -> EpisodeDraws:
    """The learner's random stream for one episode. Derived from (seed, episode) rather than
    carried along, so a resumed run draws exactly what an uninterrupted one would."""
    return EpisodeDraws(np.random.default_rng([seed, episode]))


def env_seed(seed: int, episode: int) -> int:
    """The seed passed to env.reset() for one episode (sim2d rebuilds its space from it)."""
    return int(np.random.SeedSequence([seed, episode, 1]).generate_state(1)[0])


# ---- exploration (paper Sec. IV-C) ----------------------------------------------------------

@functools.lru_cache(maxsize=4)      # called every step, changes once per episode
def greedy_probability(episode: int, decay_T: float) -> float:
    """eps = 1 / (1 + e^(-E/T)), as printed; E = episodes done so far.

    The paper acts greedily when delta <= eps (delta ~ U(0, 1)) and randomly otherwise, so eps
    is the probability of the greedy action: 0.5 at E = 0, tending to 1 as E grows."""
    return 1.0 / (1.0 + math.exp(-episode / decay_T))


def explore(rng: EpisodeDraws, episode: int, decay_T: float) -> bool:
    """True when this step takes a random action ("if delta > eps: random action")."""
    return rng.random() > greedy_probability(episode, decay_T)


def greedy(q_row: np.ndarray | list[float], rng: EpisodeDraws | None) -> int:
    """argmax. While learning (rng given) ties are broken at random: a row the robot has not
    learned yet holds q_init in every entry, and reading that as "the lowest index is best"
    would hand an untrained learner one fixed action everywhere (on sim2d's flat ground
    E_short, which happens to walk). Without rng, ties go to the lowest index, as
    bipedq_core.chain.greedy_action and the firmware break them: the evaluated policy is the
    exported table's."""
    values = q_row if isinstance(q_row, list) else q_row.tolist()
    best = max(values)
    if rng is None:
        return values.index(best)       # the first best, as argmax
    ties = [i for i, v in enumerate(values) if v == best]
    return ties[0] if len(ties) == 1 else ties[int(rng.random() * len(ties))]


def choose(q_row: np.ndarray | list[float], episode: int, decay_T: float, rng: EpisodeDraws,
           greedy_only: bool = False) -> tuple[int, bool]:
    """The paper's policy over one Q row: (index, explored). Learning: a random index when
    explore() says so, else greedy with random ties. greedy_only (evaluating, as the firmware
    runs a table): greedy with lowest-index ties, no exploration. A row of one choice (KTL with
    one experience) leaves nothing to explore, and draws nothing."""
    n = len(q_row)
    if not greedy_only and n > 1 and explore(rng, episode, decay_T):
        return random_index(rng, n), True
    return greedy(q_row, None if greedy_only else rng), False


def row_max(q_row: np.ndarray) -> float:
    """max over one Q row (via a list: faster than ndarray.max on 16 values)."""
    return max(q_row.tolist())


def random_index(rng: EpisodeDraws, n: int) -> int:
    """A uniform index in 0..n-1."""
    return int(rng.random() * n)


# ---- what a learner exports ----------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Policy:
    """A learner's policy as training.export_table writes it to table.bin, in floats. E is the
    number of experiences: 1 for DAQ and CAQ (Policy.single), one per CAQ table for KTL.

    q: [E, 7, 82, 16] Q[experience][phase-1][state][action];
    bias_mean_cdeg: [E, 7, 16, 7] Bm of Eq. 4 per action and control element (cdeg);
    bias_var: [E, 7, 16, 7] its variance Bv (deg^2; zeros for DAQ);
    ktl_q: [3, E] KTL's Q[stage][experience], or None for a single DAQ/CAQ table."""
    q: np.ndarray
    bias_mean_cdeg: np.ndarray
    bias_var: np.ndarray
    ktl_q: np.ndarray | None = None

    def __post_init__(self):
        e = np.shape(self.q)[0]
        shapes = {"q": (e, PHASES, STATES, ACTIONS), "bias_mean_cdeg": (e, PHASES, ACTIONS, ELEMENTS),
                  "bias_var": (e, PHASES, ACTIONS, ELEMENTS)}
        if self.ktl_q is not None:
            shapes["ktl_q"] = (STAGES, e)
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"Policy.{name} has shape {np.shape(getattr(self, name))}, expected {shape}")

    @classmethod
    def single(cls, q, bias_mean_cdeg, bias_var) -> "Policy":
        """One experience (DAQ, CAQ): q [7, 82, 16], bias arrays [7, 16, 7]."""
        return cls(np.asarray(q)[None], np.asarray(bias_mean_cdeg)[None], np.asarray(bias_var)[None])

    @property
    def experiences(self) -> int:
        return self.q.shape[0]


# ---- the episode loop -----------------------------------------------------------------------

class Learner(Protocol):
    """What the episode loop needs from a learner."""

    def act(self, obs: dict, episode: int, rng: EpisodeDraws,
            greedy_only: bool = False) -> "Decision": ...

    def learn(self, obs: dict, decision: "Decision", reward: float, next_obs: dict,
              terminal: bool) -> None: ...


@dataclass(slots=True)
class Decision:
    """One step's choice: what goes to the env, plus what the learner needs to update."""
    env_action: dict[str, Any]     # {"action": 0..15, "bias_cdeg": float[7]}
    explored: bool                 # chosen at random (exploration), not greedily
    choice: int                    # the learner's own action index (paradigm action, or KTL experience)
    bias_cdeg: np.ndarray | None = None   # CAQ: the sampled bias B of Eq. 4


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
                    robot=None) -> EpisodeResult:
    """One episode of the learner's policy as the firmware runs it: the greedy action (the
    experience's, for KTL) with its bias mean, no exploration and no learning. Its own random
    stream (ties between equal Q values), so evaluating never changes the training run.
    robot: a sim2d.RobotParams to walk (default: the env's own robot, or its family's draw)."""
    rng = EpisodeDraws(np.random.default_rng([seed, episode, 2]))
    if hasattr(env, "walk_fixed"):       # sim2d's and sim3d's env: the same walk, leaner
        return _greedy_walk(env, learner, episode, seed, max_steps, rng, robot)
    return _episode(env, learner, episode, seed, max_steps, rng, False, True, robot)


def _greedy_walk(env, learner: Learner, episode: int, seed: int, max_steps: int, rng: EpisodeDraws,
                 robot=None) -> EpisodeResult:
    """_episode's greedy walk through the env's walk_fixed: the greedy policy of DAQ, CAQ and
    KTL reads only the phase, the state and the stage, draws nothing and does not change within
    an episode, so it is asked once per (phase, state, stage) the walk meets."""
    fell = _reset_to_walk(env, episode, seed, robot)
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


def _reset_to_walk(env, episode: int, seed: int, robot=None) -> EpisodeResult | None:
    """reset() for a walk through walk_fixed or walk_learning: None, or the episode's result
    when the robot fell while settling (it walks nothing), as _episode gives it."""
    _, info = reset(env, env_seed(seed, episode), robot)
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
             learn: bool, greedy_only: bool, robot=None) -> EpisodeResult:
    obs, info = reset(env, env_seed(seed, episode), robot)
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


def reset(env, seed: int, robot=None):
    """env.reset(seed=...), walking `robot` (a sim2d.RobotParams) this episode when given: any
    Gymnasium env works, and only a sim2d env need know the robot option."""
    if robot is None:
        return env.reset(seed=seed)
    return env.reset(seed=seed, options={"robot": robot})


def checked_array(arrays: dict, name: str, shape: tuple) -> np.ndarray:
    """arrays[name] as floats of the given shape, or a UserError naming what is wrong."""
    if name not in arrays:
        raise UserError(f"checkpoint has no {name!r} array: not a checkpoint of this learner")
    a = np.array(arrays[name], dtype=float)
    if a.shape != shape:
        raise UserError(f"checkpoint's {name} has shape {a.shape}, this learner's is {shape}: "
                        "from another robot profile or learner")
    return a


def q_update(q: np.ndarray, index: tuple, reward: float, next_max: float, terminal: bool,
             alpha: float, gamma: float) -> float:
    """Eq. 5 then Eq. 1 on one entry; returns dQ (the TD error, before the update).

    A terminal step (a fall, or the seesaw's far end reached) has no bootstrap term."""
    target = reward if terminal else reward + gamma * next_max
    dq = target - q[index]                   # Eq. 5: dQ = r + gamma * max Q(s', a') - Q(s, a)_old
    q[index] += alpha * dq                   # Eq. 1
    return float(dq)
