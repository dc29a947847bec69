"""KTL: knowledge transfer learning on the seesaw (paper Sec. III-B, Fig. 11, Eq. 10).

A second Q-learner sits above learned CAQ experiences (flat, uphill, downhill). Its state is
the seesaw stage under the support foot (0 rising, 1 level, 2 falling: Fig. 10, from the sole
pitch as bipedq_core.chain.seesaw_stage), its action picks which experience controls this gait
phase. The chosen experience then acts exactly as the firmware runs it: the greedy action of
its quantised table and that action's bias mean (no exploration inside an experience).

Reward, Eq. 10: -10 on a fall, else e^(-c) - 1, where c counts the ZMP state transitions from
s_t to s_t+1. We define c as the number of grid cells the ZMP moved: the Chebyshev distance
between the two cells of the 9x9 grid (0 when the ZMP stayed in its cell, 8 corner to corner).
A steady ZMP earns 0, a ZMP thrown across the sole earns nearly -1, a fall -10.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from bipedq.errors import UserError
from bipedq_core import profile as P
from bipedq_core import task
from bipedq.learners.common import ACTIONS, ELEMENTS, PHASES, STAGES, STATES, Decision, EpisodeDraws, Policy, checked_array, choose, q_update, row_max


@dataclass
class KTLConfig:
    alpha: float = 0.9
    """Learning rate of Eq. 1 for the stage x experience table (paper Table 1)."""
    gamma: float = 0.9
    """Discount rate of Eq. 1 (paper Table 1)."""
    decay_T: float = 10.0
    """T of eps = 1/(1+e^(-E/T)). KTL has only 3 x E entries to learn and the paper has it walk
    the seesaw within 100 episodes: with T = 10 a choice is random 50% at episode 0, 12% at 20,
    0.7% at 50."""


def cells_moved(state: int, next_state: int) -> int:
    """c of Eq. 10: grid cells between two ZMP states (Chebyshev distance on the 9x9 grid)."""
    cols = P.STATE_GRID_COLS
    r0, c0 = divmod(state, cols)
    r1, c1 = divmod(next_state, cols)
    return max(abs(r1 - r0), abs(c1 - c0))


def ktl_reward(state: int, next_state: int) -> float:
    """Eq. 10: -10 when falling down (the next state is FALLEN), else e^(-c) - 1. An episode
    that ends at the board's far end (crossed) is not a fall."""
    if next_state == P.STATE_FALLEN_STATE:
        return task.FALL_REWARD
    return math.exp(-cells_moved(state, next_state)) - 1.0


@dataclass
class Experience:
    """One learned CAQ (or DAQ) policy as uploaded: its quantised table, read back."""
    source: str
    q: np.ndarray                 # float [7, 82, 16], dequantised
    bias_mean_cdeg: np.ndarray    # int   [7, 16, 7]
    bias_var: np.ndarray          # float [7, 16, 7]
    greedy_actions: np.ndarray    # int   [7, 82]: the table's greedy action per phase, state

    @classmethod
    def constant(cls, action: int) -> "Experience":
        """An experience that takes one paradigm action everywhere, with no bias: a fixed gait
        to switch between (tests, and a baseline for what switching alone can do)."""
        q = np.zeros((PHASES, STATES, ACTIONS))
        q[:, :, action] = 1.0
        return cls(f"constant {P.ACTIONS_NAMES[action]}", q,
                   np.zeros((PHASES, ACTIONS, ELEMENTS), dtype=np.int64), np.zeros((PHASES, ACTIONS, ELEMENTS)),
                   np.full((PHASES, STATES), action, dtype=np.int64))

    def policy(self) -> Policy:
        """This experience alone, as training.export_table writes a single table."""
        return Policy.single(self.q, self.bias_mean_cdeg.astype(float), self.bias_var)

    def env_action(self, phase: int, state: int) -> dict:
        """What this experience does in (phase, state), as the firmware runs its table: the
        greedy action and that action's bias mean."""
        a = int(self.greedy_actions[phase - 1, state])
        return {"action": a, "bias_cdeg": self.bias_mean_cdeg[phase - 1, a].astype(float)}


def fixed_switch(experiences: list[Experience], switch: tuple[int, ...]):
    """The policy of a KTL table that always picks experience switch[stage] (what any KTL
    table's greedy choice is), for bipedq.evaluate.walk: obs -> (experience, env action)."""
    from bipedq.evaluate import FixedPolicy

    def choose(phase: int, state: int, stage: int):
        e = switch[stage]
        return e, experiences[e].env_action(phase, state)
    return FixedPolicy(choose)


def load_experience(directory: str | Path) -> Experience:
    """Read DIR/table.bin (what `bipedq train` wrote) as one experience; clear errors if it is
    missing, corrupt, from another profile, or itself a KTL table."""
    path = Path(directory) / "table.bin"
    if not path.is_file():
        # An experience is a run folder of the user's: a path, from the current folder.
        folder = Path(directory)
        there = ("no table.bin there" if folder.is_dir() else "no such folder, so no table.bin"
                 + ("" if folder.is_absolute() else f" (a path is from the current folder, {Path.cwd()})"))
        raise UserError(f"experience {directory}: {there}: an experience must be the folder of a "
                        f"trained CAQ run (train one first: bipedq train --algo caq --terrain uphill "
                        f"--out {directory})")
    from bipedq import tablefile
    try:
        table = tablefile.read_table_file(path)
    except UserError as e:
        raise UserError(f"experience {path}: {e}") from None
    if table.is_ktl or table.experiences != 1:
        raise UserError(f"experience {path}: is a KTL table with {table.experiences} experiences; "
                        "an experience must be a single DAQ/CAQ table")
    greedy_actions = np.array([[table.greedy_action(0, phase, s) for s in range(STATES)]
                               for phase in range(1, PHASES + 1)], dtype=np.int64)
    q = np.asarray(table.q[0], dtype=float)
    bias_mean = np.asarray(table.bias_mean_cdeg[0], dtype=np.int64)
    bias_var = np.asarray(table.bias_var[0], dtype=float)
    return Experience(str(directory), q, bias_mean, bias_var, greedy_actions)


class KTL:
    name = "ktl"

    def __init__(self, experiences: list[Experience], config: KTLConfig | None = None):
        if not experiences:
            raise UserError("KTL needs at least one --experience DIR")
        self.config = config or KTLConfig()
        self.experiences = experiences
        self.ktl_q = np.zeros((STAGES, len(experiences)))    # Q[stage][experience]

    @property
    def greedy_is_fixed(self) -> bool:
        """With one experience every stage picks it, whatever KTL learns: the greedy policy is
        that experience's table, the same at every episode, so there is nothing for greedy
        evaluations to choose between (training.train runs none)."""
        return len(self.experiences) == 1

    def act(self, obs: dict, episode: int, rng: EpisodeDraws, greedy_only: bool = False) -> Decision:
        phase, state, stage = int(obs["phase"]), int(obs["state"]), int(obs["stage"])
        e, explored = choose(self.ktl_q[stage], episode, self.config.decay_T, rng, greedy_only)
        return Decision(self.experiences[e].env_action(phase, state), explored, e)

    def learn(self, obs: dict, decision: Decision, reward: float, next_obs: dict,
              terminal: bool) -> None:
        # KTL ignores the env's Eq. 9 reward: it is judged by Eq. 10.
        c = self.config
        r = ktl_reward(int(obs["state"]), int(next_obs["state"]))
        next_max = row_max(self.ktl_q[int(next_obs["stage"])])
        q_update(self.ktl_q, (int(obs["stage"]), decision.choice), r, next_max, terminal,
                 c.alpha, c.gamma)                                              # Eqs. 10, 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {"ktl_q": self.ktl_q}

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        self.ktl_q = checked_array(arrays, "ktl_q", self.ktl_q.shape)

    def policy(self) -> Policy:
        """The KTL table file: every experience's Q, Bm and Bv, and KTL's Q over them."""
        q = np.stack([e.q for e in self.experiences])
        bm = np.stack([e.bias_mean_cdeg for e in self.experiences]).astype(float)
        bv = np.stack([e.bias_var for e in self.experiences])
        return Policy(q, bm, bv, self.ktl_q)

    def hyper(self) -> dict:
        return asdict(self.config)
