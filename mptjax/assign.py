"""Host-side assignment: Hungarian matching on gated cost matrices, and Deep SORT's cascade.

Everything here works on one stream's NumPy cost matrix [T, D] and index arrays into it;
pairs that cost ``INFEASIBLE`` or more are never returned as matches. These functions run
once per stream and frame, so they avoid NumPy calls that cost more than they save
(set operations, ``np.delete``) on the tiny index arrays a frame has.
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
    sub = cost[rows[:, None], cols[None, :]]
    feasible = sub < INFEASIBLE
    if not feasible.any():
        return _NO_INDEX, _NO_INDEX, rows, cols
    r, c = linear_sum_assignment(sub)
    keep = feasible[r, c]
    r, c = r[keep], c[keep]
    rows_left = np.ones(len(rows), bool)
    rows_left[r] = False
    cols_left = np.ones(len(cols), bool)
    cols_left[c] = False
    return rows[r], cols[c], rows[rows_left], cols[cols_left]


def matching_cascade(cost, rows, levels, cols):
    """Deep SORT's matching cascade: tracks seen most recently get first pick.

    rows [K]: candidate tracks; levels [K]: their frames since the last update (>= 1);
    cols: candidate detections. Returns (matched rows, matched cols, unmatched rows,
    unmatched cols), the same as ``min_cost_matching``.
    """
    if len(rows) == 0 or levels.min() == levels.max():   # one level: a single Hungarian
        return min_cost_matching(cost, rows, cols)
    order = np.argsort(levels, kind="stable")
    rows, levels = rows[order], levels[order]
    bounds = np.flatnonzero(np.diff(levels)) + 1
    matched_r, matched_c, unmatched_r = [], [], []
    for group in np.split(rows, bounds):
        r, c, left_r, cols = min_cost_matching(cost, group, cols)
        matched_r.append(r)
        matched_c.append(c)
        unmatched_r.append(left_r)
    return (np.concatenate(matched_r), np.concatenate(matched_c),
            np.concatenate(unmatched_r), cols)


def solve_streams(cost, rows, cols, levels=None):
    """Gated assignment for all streams at once.

    cost [S, T, D]; rows [S, T] and cols [S, D]: candidate tracks and detections (bool);
    levels [S, T]: frames since update, for the matching cascade (None: one Hungarian).
    Returns matched [S, T]: the detection matched to each track, or -1.

    Pairs that are the only feasible pair of both their track and their detection are
    matched directly, vectorised over every stream: the optimal assignment (and the
    cascade) always takes them, since they compete with nothing. Only the rest -- the
    tracks and detections with more than one feasible partner -- goes to the Hungarian
    solver, stream by stream. In a typical frame that is a small part, or nothing.
    """
    feasible = (cost < INFEASIBLE) & rows[:, :, None] & cols[:, None, :]
    lone = (feasible & (feasible.sum(2) == 1)[:, :, None]
            & (feasible.sum(1) == 1)[:, None, :])
    matched = np.full(rows.shape, -1, np.int64)
    s, t, d = np.nonzero(lone)
    matched[s, t] = d
    contested = feasible & ~lone
    for s in np.flatnonzero(contested.any(axis=(1, 2))):
        r = np.flatnonzero(contested[s].any(axis=1))
        c = np.flatnonzero(contested[s].any(axis=0))
        if levels is None:
            mr, mc, _, _ = min_cost_matching(cost[s], r, c)
        else:
            mr, mc, _, _ = matching_cascade(cost[s], r, levels[s, r], c)
        matched[s, mr] = mc
    return matched
