"""The reference assignment on one stream: gated Hungarian matching and Deep SORT's cascade.

Both take one stream's NumPy cost matrix [T, D] and index arrays into it. Pairs that cost
``INFEASIBLE`` or more are never returned as matches. Without a price (``price`` inf) the
matching has the most feasible pairs and, among those, the least cost (Deep SORT's); with one,
leaving a track and a detection both unmatched costs ``price``, so the matching has the least
cost counting that price (lapjv's ``cost_limit``, as ByteTrack and BoT-SORT solve): a pair is
taken only where it lowers the total, and one close pair can beat two poor ones. The batched
solvers (``assign.batched``, ``assign.augmenting``) must agree with these.
"""

import numpy as np

from mptjax.core.costs import INFEASIBLE

_NO_INDEX = np.zeros(0, dtype=np.int64)


def linear_sum_assignment(cost, maximize: bool = False):
    """``scipy.optimize.linear_sum_assignment``, imported on first use: importing
    ``scipy.optimize`` takes 0.5-0.7 s, which a command that never matches (``mptjax detect``)
    need not pay."""
    from scipy.optimize import linear_sum_assignment as solve

    return solve(cost, maximize=maximize)


def min_cost_matching(cost, rows, cols, price=np.inf):
    """Hungarian matching of ``rows`` (tracks) to ``cols`` (detections) of ``cost`` [T, D];
    ``price``: what leaving a track and a detection unmatched costs (inf: no price).

    Returns (matched rows [K], matched cols [K], unmatched rows, unmatched cols).
    """
    if len(rows) == 0 or len(cols) == 0:
        return _NO_INDEX, _NO_INDEX, rows, cols
    sub = cost[rows][:, cols]
    limit = min(price, INFEASIBLE)
    # Capped at the price, a pair left unmatched costs what not matching it does: the solver's
    # least total is then the least cost counting the price. The pairs at the cap are dropped.
    r, c = linear_sum_assignment(np.minimum(sub, limit))
    keep = sub[r, c] < limit
    r, c = r[keep], c[keep]
    rows_left = np.ones(len(rows), bool)
    rows_left[r] = False
    cols_left = np.ones(len(cols), bool)
    cols_left[c] = False
    return rows[r], cols[c], rows[rows_left], cols[cols_left]


def matching_cascade(cost, rows, levels, cols, price=np.inf):
    """Deep SORT's matching cascade: tracks seen most recently get first pick.

    rows [K]: candidate tracks; levels [K]: their frames since the last update (>= 1);
    cols: candidate detections; price: as ``min_cost_matching``'s, at each level. Returns
    (matched rows, matched cols, unmatched rows, unmatched cols), as ``min_cost_matching``.
    """
    if len(rows) == 0 or levels.min() == levels.max():   # one level: a single Hungarian
        return min_cost_matching(cost, rows, cols, price)
    order = levels.argsort(kind="stable")
    rows, levels = rows[order], levels[order]
    bounds = [0, *((levels[1:] != levels[:-1]).nonzero()[0] + 1).tolist(), len(rows)]
    matched_r, matched_c, unmatched_r = [_NO_INDEX], [_NO_INDEX], []
    for start, stop in zip(bounds[:-1], bounds[1:]):
        if not len(cols):   # every detection taken: the older tracks stay unmatched
            unmatched_r.append(rows[start:])
            break
        r, c, left_r, cols = min_cost_matching(cost, rows[start:stop], cols, price)
        matched_r.append(r)
        matched_c.append(c)
        unmatched_r.append(left_r)
    return (np.concatenate(matched_r), np.concatenate(matched_c),
            np.concatenate(unmatched_r), cols)
