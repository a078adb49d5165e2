"""Host-side assignment: Hungarian matching on gated cost matrices, and Deep SORT's cascade.

Everything here works on one stream's NumPy cost matrix [T, D] and index arrays into it;
pairs that cost ``INFEASIBLE`` or more are never returned as matches.
"""

import numpy as np
from scipy.optimize import linear_sum_assignment

from mptjax.core.costs import INFEASIBLE

_NO_INDEX = np.zeros(0, dtype=np.int64)


def min_cost_matching(cost, rows, cols):
    """Hungarian matching of ``rows`` (tracks) to ``cols`` (detections) of ``cost`` [T, D].

    Returns (matched rows [K], matched cols [K], unmatched rows, unmatched cols).
    """
    if len(rows) == 0 or len(cols) == 0:
        return _NO_INDEX, _NO_INDEX, rows, cols
    sub = cost[np.ix_(rows, cols)]
    r, c = linear_sum_assignment(sub)
    keep = sub[r, c] < INFEASIBLE
    r, c = r[keep], c[keep]
    return (rows[r], cols[c],
            np.delete(rows, r), np.delete(cols, c))


def matching_cascade(cost, rows, levels, cols):
    """Deep SORT's matching cascade: tracks seen most recently get first pick.

    rows [K]: candidate tracks; levels [K]: their frames since the last update (>= 1);
    cols: candidate detections. Returns (matched rows, matched cols, unmatched rows,
    unmatched cols), the same as ``min_cost_matching``.
    """
    matched_r, matched_c, left = [], [], cols
    for level in np.unique(levels):
        r, c, _, left = min_cost_matching(cost, rows[levels == level], left)
        matched_r.append(r)
        matched_c.append(c)
    matched_r = np.concatenate(matched_r) if matched_r else _NO_INDEX
    matched_c = np.concatenate(matched_c) if matched_c else _NO_INDEX
    return matched_r, matched_c, np.setdiff1d(rows, matched_r), left
