"""DAQ: discrete-action Q-learning over the ZMP (paper Algorithm 1, Eq. 1).

Q is kept per gait phase, Q[phase-1][state][action]: 7 x 82 states x 16 paradigm actions. The
chosen paradigm action runs with no bias (Eq. 3 alone), which is what the paper compares CAQ
against (its ref. [23]).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from bipedq_core import task
from bipedq.errors import UserError
from bipedq.learners.common import ACTIONS, ELEMENTS, PHASES, STATES, Decision, EpisodeDraws, Policy, checked_array, choose, q_update


@dataclass
class DAQConfig:
    alpha: float = 0.9
    """Learning rate of Eq. 1 (paper Table 1)."""
    gamma: float = 0.9
    """Discount rate of Eq. 1 (paper Table 1)."""
    decay_T: float = task.FULL_DECAY_T
    """T of the exploration rule eps = 1/(1+e^(-E/T)). The paper gives no value. With T = 300 a
    step is random with probability 1-eps = 50% at episode 0, 12% at 600, 3.4% at 1000 and
    0.02% at 2500: exploration fades over the first ~1500 of the paper's 2500 episodes, which
    fits its curves (slopes reach 100 steps near episode 2100, once exploration is rare). Short
    runs scale it down with their episode count (task.decay_T_for: configs/*.toml, tests)."""
    q_init: float = task.FALL_REWARD
    """Initial Q of every entry (Algorithm 1: "arbitrarily"): the value of a fall
    (task.FALL_REWARD, -10). Rewards are <= 0, so 0 would be optimistic: every untried entry
    looks best and the greedy policy keeps turning off a walking gait to try one of 16 x 82 x 7
    untried entries (measured on sim2d: 300 episodes learn nothing). At -10 an action the robot
    survived beats one never tried; the exploration rule's random steps do the trying."""
    prior_action: int | tuple[int, ...] = -1
    """-1: none. Else a paradigm action whose entries start at prior_q (initial_q) in every gait
    phase, or 7 of them, one per phase (phase 1 first): an open-loop gait of one paradigm action
    per phase, which a DAQ table can hold where no single action walks as many robots
    (scripts/phase_gait.py finds one on a family's selection robots)."""
    prior_q: float = -2.6
    """The prior action's initial Q: about the value of walking on (-lambda x 2.6 cm / (1 - gamma))."""
    prior_margin: float = 0.0
    """With prior_action: the greedy action stays the prior unless another action's Q beats
    the prior's by more than this, while learning, in Eq. 5's bootstrap and in the exported
    table (with_prior_margin). Over a robot family one state is many robots, so Q carries their
    spread, and the argmax over 16 near-tied values picks the luckiest: the table drifts off
    a gait that walks more robots (docs/experiments/prior-margin.md). Keeping a
    baseline policy until the data say otherwise is safe policy improvement (Laroche et al.,
    "Safe Policy Improvement with Baseline Bootstrapping", ICML 2019). 0: the paper's argmax."""


def prior_actions(config: DAQConfig) -> tuple[int, ...] | None:
    """The prior action of each gait phase (PHASES of them, phase 1 first), or None without a
    prior; a UserError names a prior_action that is neither -1, one action nor one per phase."""
    value = config.prior_action
    many = isinstance(value, (list, tuple, np.ndarray))
    actions = list(value) if many else [value]
    try:
        whole = [int(a) for a in actions if float(a) == int(a)]
    except (TypeError, ValueError, OverflowError):
        whole = []
    if not many and whole == [-1]:
        return None
    if len(whole) != len(actions) or len(whole) not in ((PHASES,) if many else (1,)) \
            or not all(0 <= a < ACTIONS for a in whole):
        raise UserError(f"prior_action must be -1, a paradigm action 0..{ACTIONS - 1} or {PHASES} "
                        f"of them (one per gait phase), not {value!r}")
    return tuple(whole) * (1 if many else PHASES)


def initial_q(config: DAQConfig) -> np.ndarray:
    """Q before any step: q_init everywhere, or with a prior that paradigm action (each phase's
    own, with one per phase) at prior_q in every state: the walk starts from a known gait, and
    every row's best next value is that gait's, so an explored action is judged against walking
    on, not against a fall."""
    q = np.full((PHASES, STATES, ACTIONS), config.q_init)
    for p, a in enumerate(prior_actions(config) or ()):
        q[p, :, a] = config.prior_q
    return q


def margin_prior(config: DAQConfig) -> tuple[int, ...] | None:
    """Per gait phase, the prior action whose Q the greedy choice raises by
    DAQConfig.prior_margin, or None where there is no margin."""
    return prior_actions(config) if config.prior_margin != 0.0 else None


def with_prior_margin(q: np.ndarray, config: DAQConfig) -> np.ndarray:
    """The Q values the greedy choice reads, the whole table (the exported one, so the
    firmware's argmax is the same choice): q itself, or with a prior margin a copy whose prior
    entries are raised by it (the prior wins unless beaten by more than the margin)."""
    prior = margin_prior(config)
    if prior is None:
        return q
    q = q.copy()
    for p, a in enumerate(prior):
        q[p, :, a] += config.prior_margin
    return q


class PriorMargin:
    """The greedy choice's reading of Q: per gait phase (index phase - 1) the prior action whose
    entry is raised by the margin, -1 where there is none (with_prior_margin's figures). Worked
    out once per learner, read on every step."""

    def __init__(self, config: DAQConfig):
        prior = margin_prior(config)
        self.action = list(prior) if prior is not None else [-1] * PHASES
        self.margin = float(config.prior_margin)

    def row(self, q_row: np.ndarray, phase: int) -> list[float]:
        """One Q row of gait phase `phase` (1..7) as the greedy choice reads it, as a list (a
        row of 16 is read faster as one, on every step)."""
        values = q_row.tolist()
        prior = self.action[phase - 1]
        if prior >= 0:
            values[prior] += self.margin
        return values

    def value(self, q_row: np.ndarray, phase: int) -> float:
        """Eq. 5's max_a Q(s', a) of a row of gait phase `phase`: the value of the action the
        greedy policy takes in s' (with a prior margin, that action's own Q, not the raised one)."""
        values = q_row.tolist()
        if self.action[phase - 1] < 0:
            return max(values)
        raised = self.row(q_row, phase)
        return values[raised.index(max(raised))]      # the first best, as argmax


class DAQ:
    name = "daq"

    def __init__(self, config: DAQConfig | None = None):
        self.config = config or DAQConfig()
        self.q = initial_q(self.config)
        self._prior = PriorMargin(self.config)
        self._zero_bias = np.zeros(ELEMENTS)

    def act(self, obs: dict, episode: int, rng: EpisodeDraws, greedy_only: bool = False) -> Decision:
        phase, state = int(obs["phase"]), int(obs["state"])
        row = self._prior.row(self.q[phase - 1, state], phase)
        a, explored = choose(row, episode, self.config.decay_T, rng, greedy_only)
        return Decision({"action": a, "bias_cdeg": self._zero_bias}, explored, a)

    def learn(self, obs: dict, decision: Decision, reward: float, next_obs: dict,
              terminal: bool) -> None:
        c = self.config
        index = (int(obs["phase"]) - 1, int(obs["state"]), decision.choice)
        next_phase = int(next_obs["phase"])
        next_max = self._prior.value(self.q[next_phase - 1, int(next_obs["state"])], next_phase)
        q_update(self.q, index, reward, next_max, terminal, c.alpha, c.gamma)   # Eqs. 5, 1

    # ---- state for checkpoints and export ----
    def arrays(self) -> dict[str, np.ndarray]:
        return {"q": self.q}

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        self.q = checked_array(arrays, "q", self.q.shape)

    def policy(self) -> Policy:
        """The table file's one experience: Q with no bias (Eq. 3 alone)."""
        zeros = np.zeros((PHASES, ACTIONS, ELEMENTS))
        return Policy.single(with_prior_margin(self.q, self.config), zeros, zeros)

    def hyper(self) -> dict:
        return asdict(self.config)
