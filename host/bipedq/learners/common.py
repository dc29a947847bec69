"""What DAQ, CAQ and KTL share: the table's dimensions, seeding, the paper's exploration rule,
the policy a learner exports and the Q update (Eqs. 5 and 1). The episode loop that runs them
is bipedq.training.episode_loop; the envs they learn in, bipedq.envs."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from bipedq.errors import UserError
from bipedq_core import profile as P

PHASES = len(P.GAIT_PHASE_CYCLES)          # 7 (paper Fig. 2)
STATES = P.STATE_STATE_COUNT               # 82 = 9x9 ZMP cells + FALLEN (Fig. 4b)
ACTIONS = len(P.ACTIONS_DELTA_CDEG)        # 16 paradigm actions (Fig. 6)
ELEMENTS = len(P.ELEMENTS_NAMES)           # 7 control elements (Fig. 5)
STAGES = P.SEESAW_STAGE_COUNT              # 3 seesaw stages (Fig. 10)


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
