"""CAQ: continuous-action Q-learning (paper Algorithm 2, Eqs. 1 and 4-8).

The first layer is DAQ's Q[phase-1][state][action]. The second gives every paradigm action a
Gaussian bias per control element, B ~ N(Bm, Bv) (Eq. 4), added to the action's element angles
(Eq. 3). The TD error dQ of Eq. 5 judges the sampled bias: Bm moves toward B at rate beta_p when
dQ >= 0 and beta_n when dQ < 0 (Eqs. 6-7, step scaled by |dQ|), and Bv follows |dQ| (Eq. 8), so
exploration narrows where Q has settled.

Units: Bm and B in centidegrees (cdeg); Bv is a variance in the paper's own angle unit, deg^2
(its Eq. 3 example writes element angles in degrees), so the sampled spread is 100*sqrt(Bv) cdeg.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from bipedq.errors import UserError
from bipedq.learners.common import ACTIONS, ELEMENTS, PHASES, Decision, EpisodeDraws, Policy, checked_array, choose, q_update
from bipedq.learners.daq import DAQConfig, PriorMargin, initial_q, prior_actions, with_prior_margin


@dataclass
class CAQConfig(DAQConfig):
    """DAQ's alpha, gamma and T (the first layer is DAQ's Q), plus the bias layer's rates."""
    beta_p: float = 0.6
    """Bias-mean rate when dQ >= 0, the sampled bias did better than expected (Eq. 7, Table 1)."""
    beta_n: float = 0.4
    """Bias-mean rate when dQ < 0 (Eq. 7, Table 1). The paper asks beta_p > beta_n > 0, so Eq. 6
    moves Bm toward every sampled B: beta_m |dQ| = (beta_p + beta_n)/2 |dQ| + (beta_p - beta_n)/2 dQ,
    and only the second part follows dQ's sign; the first adds the sampled noise to Bm. A
    negative beta_n moves Bm away from a B that did worse: with beta_n = -beta_p, Eq. 6 becomes
    Bm += beta_p dQ (B - Bm), a step along the sampled gradient of Q (Gullapalli's SRV unit,
    REINFORCE with Q as the baseline). docs/experiments/signed-bias-rule-on-the-robot.md measures
    both on the robot."""
    beta_v: float = 0.1
    """Rate of the variance update, Eq. 8 (no value in the paper). 0.1 averages |dQ| over the
    last ~10 visits of an action, so one surprising step does not reopen exploration."""
    bv_init_deg2: float = 1.0
    """Initial Bv (deg^2): a spread of 1 deg (3.4 AX-12 counts), half the shortest paradigm
    step (2 deg on the hip), so early biases stay within the action's own direction."""
    bv_min_deg2: float = 0.01
    """Floor of Bv: a spread of 0.1 deg, below one AX-12 count (0.29 deg); less is no motion."""
    bv_max_deg2: float = 4.0
    """Ceiling of Bv. Eq. 8 drives Bv toward |dQ|, which reaches 10 or more after a fall (the
    -10 reward), i.e. a spread of 3+ deg; 4 deg^2 (2 deg spread) keeps B physical, no wider
    than the short paradigm step."""
    bm_limit_cdeg: float = 300.0
    """The sampled B is clipped to +-this per element (3 deg, 10 AX-12 counts), and so Bm, which
    Eq. 6 moves at most onto B: the bias adjusts a paradigm action (Fig. 9) without turning it
    into another one; it is also well inside the table's i16."""
    prior_bias_cdeg: tuple[float, ...] | None = None
    """With prior_action: the bias mean Bm the prior action starts from in every phase (7
    values, cdeg, within +-bm_limit_cdeg), so the walk starts from that action plus this bias,
    an open-loop gait between paradigm actions (bipedq.training.priors.best_family_blend finds one
    on a family's selection robots). None: Bm starts at 0, as in the paper."""
    max_mean_step: float = 1.0
    """Cap on |beta_m dQ| in Eq. 6. As printed, a fall (|dQ| ~ 10) times beta_p = 0.6 would move
    Bm six times past the sampled B; capping the factor at 1 makes Eq. 6 move Bm at most onto B."""


def checked_prior_bias(config: CAQConfig) -> np.ndarray:
    """config.prior_bias_cdeg as 7 floats; UserError naming what is wrong with it."""
    try:
        bias = np.asarray(config.prior_bias_cdeg, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        bias = np.array([])
    if bias.shape != (ELEMENTS,) or not np.all(np.isfinite(bias)):
        raise UserError(f"prior_bias_cdeg must be {ELEMENTS} numbers (cdeg, one per control "
                        f"element), not {config.prior_bias_cdeg!r}")
    if prior_actions(config) is None:
        raise UserError("prior_bias_cdeg needs prior_action: it is the prior action's bias mean")
    if np.any(np.abs(bias) > config.bm_limit_cdeg):
        raise UserError(f"prior_bias_cdeg {bias.tolist()} is outside +-bm_limit_cdeg "
                        f"({config.bm_limit_cdeg:g}), which Eq. 4's samples are clipped to")
    return bias


class CAQ:
    name = "caq"

    def __init__(self, config: CAQConfig | None = None):
        self.config = config or CAQConfig()
        self.q = initial_q(self.config)
        self.bias_mean_cdeg = np.zeros((PHASES, ACTIONS, ELEMENTS))
        if self.config.prior_bias_cdeg is not None:
            bias = checked_prior_bias(self.config)
            for p, a in enumerate(prior_actions(self.config)):
                self.bias_mean_cdeg[p, a] = bias
        self._prior = PriorMargin(self.config)
        # Eq. 8 moves every element of Bv[p][a] by the same |dQ|, so the 7 stay equal: Bv is held
        # as one float per (phase, action), with the spread of B (cdeg) beside it.
        self._bv = [[self.config.bv_init_deg2] * ACTIONS for _ in range(PHASES)]
        self._spread_cdeg = [[100.0 * math.sqrt(v) for v in row] for row in self._bv]

    @property
    def bias_var_deg2(self) -> np.ndarray:
        """Bv [phase-1][action][element] in deg^2 (Eq. 8), the table file's layout."""
        return np.repeat(np.array(self._bv)[:, :, None], ELEMENTS, axis=2)

    def act(self, obs: dict, episode: int, rng: EpisodeDraws, greedy_only: bool = False) -> Decision:
        phase, state = int(obs["phase"]), int(obs["state"])
        row = self._prior.row(self.q[phase - 1, state], phase)
        a, explored = choose(row, episode, self.config.decay_T, rng, greedy_only)
        if greedy_only:            # as the firmware runs it: B = Bm (Eq. 4 without the noise)
            bias = self.bias_mean_cdeg[phase - 1, a].copy()
            return Decision({"action": a, "bias_cdeg": bias}, False, a, bias)
        # Eq. 4: B ~ N(Bm, Bv) per element, drawn for the chosen action on every step, and kept
        # within the bias limit (so Eq. 6, a step of at most 1 toward B, keeps Bm within it too).
        limit = self.config.bm_limit_cdeg
        bias = rng.normal_elements() * self._spread_cdeg[phase - 1][a]
        bias += self.bias_mean_cdeg[phase - 1, a]
        np.minimum(bias, limit, out=bias)               # (np.clip costs 3x more per call)
        np.maximum(bias, -limit, out=bias)
        return Decision({"action": a, "bias_cdeg": bias}, explored, a, bias)

    def learn(self, obs: dict, decision: Decision, reward: float, next_obs: dict,
              terminal: bool) -> None:
        c = self.config
        p, s, a = int(obs["phase"]) - 1, int(obs["state"]), decision.choice
        next_phase = int(next_obs["phase"])
        next_max = self._prior.value(self.q[next_phase - 1, int(next_obs["state"])], next_phase)
        dq = q_update(self.q, (p, s, a), reward, next_max, terminal, c.alpha, c.gamma)  # Eqs. 5, 1
        beta_m = c.beta_p if dq >= 0 else c.beta_n                                     # Eq. 7
        step = max(-c.max_mean_step, min(beta_m * abs(dq), c.max_mean_step))
        bm = self.bias_mean_cdeg[p, a]
        bm += step * (decision.bias_cdeg - bm)                                         # Eq. 6
        if step < 0:     # beta_n < 0 moved Bm away from B, which may cross the bias limit
            np.clip(bm, -c.bm_limit_cdeg, c.bm_limit_cdeg, out=bm)
        bv = self._bv[p][a]
        bv += c.beta_v * (abs(dq) - bv)                 # Eq. 8: Bv <- Bv + beta_v (|dQ| - Bv)
        bv = min(max(bv, c.bv_min_deg2), c.bv_max_deg2)
        self._bv[p][a] = bv
        self._spread_cdeg[p][a] = 100.0 * math.sqrt(bv)  # deg -> cdeg

    # ---- state for checkpoints and export ----
    def arrays(self) -> dict[str, np.ndarray]:
        return {"q": self.q, "bias_mean_cdeg": self.bias_mean_cdeg,
                "bias_var_deg2": self.bias_var_deg2}

    def load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        self.q = checked_array(arrays, "q", self.q.shape)
        self.bias_mean_cdeg = checked_array(arrays, "bias_mean_cdeg", self.bias_mean_cdeg.shape)
        bv = checked_array(arrays, "bias_var_deg2", (PHASES, ACTIONS, ELEMENTS))
        if not np.all(bv == bv[..., :1]):
            raise UserError("checkpoint's Bv differs between the elements of one action, which "
                            "Eq. 8 never does: not a CAQ checkpoint of this version")
        self._bv = bv[..., 0].tolist()
        self._spread_cdeg = [[100.0 * math.sqrt(v) for v in row] for row in self._bv]

    def policy(self) -> Policy:
        """The table file's one experience: Q, Bm and Bv (Eqs. 4, 7, 8)."""
        return Policy.single(with_prior_margin(self.q, self.config), self.bias_mean_cdeg, self.bias_var_deg2)

    def hyper(self) -> dict:
        return asdict(self.config)


