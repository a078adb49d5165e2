"""Offline tracklet linking: join fragments of one person across gaps, then fill the gaps.

Runs on a finished sequence's result rows (host, NumPy): each track that ends is a
candidate predecessor of each track that starts 1..``max_gap`` frames later. A pair's cost
is how far each end's constant-velocity extrapolation lands from the other end, in box
heights (forward from the first, backward from the second, averaged); pairs above
``max_distance`` or whose heights differ by more than ``max_scale`` (log ratio) are not
allowed. With re-ID features of the fragments' ends, the smallest cosine distance between
the last features of one and the first of the other is added (weighted) and gated. One
Hungarian assignment over all (end, start) pairs picks the links; chains of links get the
first fragment's ID, and the frames in between are linearly interpolated.
"""

from dataclasses import dataclass

import numpy as np

from mptjax.assign import min_cost_matching
from mptjax.core.costs import INFEASIBLE
from mptjax.rows import empty, interpolate


@dataclass(frozen=True)
class LinkingParams:
    """The config's ``linking`` section: offline linking after tracking; off by default."""

    enabled: bool = False
    max_gap: int = 30             # frames between a fragment's end and the next one's start
    max_distance: float = 0.5     # extrapolation error, in box heights
    max_scale: float = 0.3        # |log(height ratio)| at most this
    fill: bool = True             # interpolate the frames between linked fragments
    weight_appearance: float = 1.0   # re-ID distance term, when appearance.reid_weights is set
    max_appearance_distance: float = 0.3  # and its gate (cosine distance of the fragment ends)


@dataclass(frozen=True)
class Fragment:
    track_id: int
    first: np.ndarray    # first row (frame, id, x, y, w, h, score)
    last: np.ndarray     # last row
    v_start: np.ndarray  # centre velocity (px/frame) over the first rows
    v_end: np.ndarray    # centre velocity over the last rows


def _centre(row):
    return row[2:4] + row[4:6] / 2


def _velocity(rows):
    """Least-squares centre velocity of rows [K, 7] (0 for a single row)."""
    if len(rows) < 2:
        return np.zeros(2)
    t = rows[:, 0] - rows[:, 0].mean()
    c = rows[:, 2:4] + rows[:, 4:6] / 2
    return (t[:, None] * (c - c.mean(0))).sum(0) / max((t * t).sum(), 1e-9)


def fragments(rows, window=5):
    """Result rows [N, 7] -> one ``Fragment`` per track ID."""
    out = []
    for tid in np.unique(rows[:, 1]):
        r = rows[rows[:, 1] == tid]
        r = r[np.argsort(r[:, 0], kind="stable")]
        out.append(Fragment(int(tid), r[0], r[-1], _velocity(r[:window]), _velocity(r[-window:])))
    return out


def appearance_distance(a_end, b_start):
    """Smallest cosine distance between unit features [K, F] and [L, F] (1.0 if either is empty)."""
    if len(a_end) == 0 or len(b_start) == 0:
        return 1.0
    return float(1.0 - np.max(a_end @ b_start.T))


def link_costs(frags, max_gap, max_distance, max_scale, appearance=None, weight_appearance=1.0,
               max_appearance_distance=0.3):
    """[F, F] cost of linking the end of fragment i to the start of fragment j.

    appearance: optional {track id: (features of its last rows [K, F], of its first rows [L, F])}.
    """
    n = len(frags)
    cost = np.full((n, n), INFEASIBLE)
    for i, a in enumerate(frags):
        for j, b in enumerate(frags):
            gap = b.first[0] - a.last[0]
            if i == j or not 1 <= gap <= max_gap:
                continue
            if abs(np.log(max(b.first[5], 1e-3) / max(a.last[5], 1e-3))) > max_scale:
                continue
            height = 0.5 * (a.last[5] + b.first[5])
            forward = np.linalg.norm(_centre(a.last) + a.v_end * gap - _centre(b.first))
            backward = np.linalg.norm(_centre(b.first) - b.v_start * gap - _centre(a.last))
            d = 0.5 * (forward + backward) / max(height, 1e-3)
            if d > max_distance:
                continue
            if appearance is not None and a.track_id in appearance and b.track_id in appearance:
                app = appearance_distance(appearance[a.track_id][0], appearance[b.track_id][1])
                if app > max_appearance_distance:
                    continue
                d += weight_appearance * app
            cost[i, j] = d
    return cost


def link(rows: np.ndarray, params: LinkingParams = LinkingParams(), appearance: dict | None = None) -> np.ndarray:
    """Link fragments in result rows [N, 7] of one sequence; returns new rows [M, 7].

    Linked fragments take the ID of the first fragment of their chain; with ``params.fill``
    the frames between two linked fragments get linearly interpolated rows. ``appearance``
    as in ``link_costs``. (``params.enabled`` is the caller's business.)
    """
    rows = np.asarray(rows, float)
    if len(rows) == 0:
        return empty()
    frags = fragments(rows)
    cost = link_costs(frags, params.max_gap, params.max_distance, params.max_scale, appearance,
                      params.weight_appearance, params.max_appearance_distance)
    ends, starts, _, _ = min_cost_matching(cost, np.arange(len(frags)), np.arange(len(frags)))
    successor = dict(zip(ends.tolist(), starts.tolist()))
    has_predecessor = set(starts.tolist())
    new_id, extra = {}, []
    for head in range(len(frags)):
        if head in has_predecessor:
            continue
        i = head
        while True:
            new_id[frags[i].track_id] = frags[head].track_id
            j = successor.get(i)
            if j is None:
                break
            if params.fill:
                between = interpolate(frags[i].last, frags[j].first)
                between[:, 1] = frags[head].track_id
                extra.append(between)
            i = j
    out = rows.copy()
    out[:, 1] = [new_id[int(t)] for t in rows[:, 1]]
    if extra:
        out = np.concatenate([out] + extra)
    return out[np.lexsort((out[:, 1], out[:, 0]))]
