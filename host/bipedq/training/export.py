"""table.bin from a learner: its policy quantised so that the firmware's greedy actions are the
learner's (bipedq.tablefile writes it atomically)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bipedq.learners import common

def separate_greedy(q: np.ndarray, margin: float) -> np.ndarray:
    """A copy of q (rows on the last axis) where every action with a lower index than a row's
    greedy action sits at least `margin` below it. Quantising then cannot create a tie that
    hands the firmware's lowest-index tie-break a different action; only non-greedy values
    move, by less than `margin`."""
    q = np.array(q, dtype=float)
    rows = q.reshape(-1, q.shape[-1])
    best = rows.argmax(axis=1)
    for r in np.nonzero(best > 0)[0]:
        g = best[r]
        lower = rows[r, :g]
        np.minimum(lower, rows[r, g] - margin, out=lower)
    return q


def export_table(path: Path, learner, generation: int) -> None:
    """Write the learner's policy (learner.policy(): a common.Policy; a learner or a
    ktl.Experience) as DIR/table.bin (atomic, via bipedq.tablefile) so that the quantised
    table's greedy actions are the learner's."""
    from bipedq import tablefile
    policy: common.Policy = learner.policy()
    q, ktl_q = policy.q, policy.ktl_q
    values = q.ravel() if ktl_q is None else np.concatenate([q.ravel(), ktl_q.ravel()])
    lsb = 2.0 ** -tablefile.fraction_bits(values)        # the resolution encode_table will use
    for attempt in range(4):
        margin = 2.0 * lsb * (4 ** attempt)   # separating may widen the range and cost a bit
        table = tablefile.PolicyTable(
            q=separate_greedy(q, margin), bias_mean_cdeg=policy.bias_mean_cdeg,
            bias_var=policy.bias_var,
            ktl_q=None if ktl_q is None else separate_greedy(ktl_q, margin),
            generation=max(1, generation))
        try:
            tablefile.write_table_file(path, table)
            return
        except tablefile.QuantisationError:
            if attempt == 3:
                raise
