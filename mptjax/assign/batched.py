"""The batched assignment: all streams' gated matchings [S, T, D] at once, agreeing with
the reference (``assign.hungarian``).

Pairs every solution takes (lone ones, and in the cascade a detection's most recent track
when it has no other choice) are matched directly; then the solver stream by stream when
few streams are contested, else the small connected components (nearly all) by
vectorised enumeration. Pairs that cost ``INFEASIBLE`` or more are never matched; with a
price (``assign.hungarian``), nor those that cost the price or more.
"""

import functools
import itertools

import numpy as np

from mptjax.assign.hungarian import matching_cascade, min_cost_matching
from mptjax.core.costs import INFEASIBLE

_NO_LEVEL = np.iinfo(np.int64).max   # above every level


def solve_streams(cost, rows=None, cols=None, levels=None, price=None):
    """Gated assignment (or the matching cascade) for all streams at once.

    cost [S, T, D]; rows [S, T] and cols [S, D]: candidate tracks and detections (bool;
    None: every one, the cost's gating alone decides);
    levels [S, T]: frames since update, for the matching cascade (None: one Hungarian);
    price [S]: what leaving a track and a detection unmatched costs in each stream
    (``assign.hungarian``; inf, or None for all: no price).
    Returns matched [S, T]: the detection matched to each track, or -1.

    Pairs that every optimal assignment (and the cascade) takes are matched directly, for
    all streams at once (``_forced_pairs``). The rest of a stream -- its contested part --
    gets its optimum one of two ways, which give the same matches:

    * few streams contested (``FEW_STREAMS``, e.g. a single stream): the Hungarian solver
      (or cascade) on each stream's contested part;
    * many: the optimum splits over connected components, and those of at most ``SMALL``
      tracks and detections (nearly all: most are 2x1, 3x1 or 2x2) are solved by
      vectorised enumeration of their matchings, all streams at once (``_solve_small``).
      A stream with a larger component, or with a tie between optimal matchings, is
      handed to the Hungarian solver as a whole instead, so that ties are always broken
      the solver's way.

    So a stream gets the same matches alone or in a batch (up to costs equal within the
    solver's float64 rounding, ~1e-11, which float32 costs do not produce in practice).
    """
    num_streams, num_tracks, num_dets = cost.shape
    matched = np.full(rows.shape if rows is not None else cost.shape[:2], -1, np.int64)
    price = np.full(num_streams, np.inf) if price is None else np.asarray(price, np.float64)
    feasible = cost < np.minimum(price, INFEASIBLE)[:, None, None]   # a pair at the price is never worth it
    if rows is not None:
        feasible &= rows[:, :, None]
    if cols is not None:
        feasible &= cols[:, None, :]
    # Feasible pairs as edges between track nodes (stream * T + slot) and detection nodes
    # (stream * D + index): a flat nonzero is several times faster than a 3-d one.
    flat = feasible.ravel().nonzero()[0]
    if not len(flat):
        return matched
    track, index = np.divmod(flat, num_dets)
    det = track // num_tracks * num_dets + index
    lone = _forced_pairs(track, det, None if levels is None else levels.ravel()[track],
                         num_streams * num_tracks, num_streams * num_dets)
    if lone.all():
        matched.ravel()[track] = index
        return matched
    matched.ravel()[track[lone]] = index[lone]
    taken = np.zeros(num_streams * num_dets, bool)
    taken[det[lone]] = True
    rest = ~taken[det]                # the taken tracks had no other pair
    track, det = track[rest], det[rest]
    if not len(track):
        return matched
    contested = _present(track // num_tracks, num_streams)
    if len(contested) > FEW_STREAMS:
        contested = _solve_enumerated(cost, levels, price, matched, track, det)
    if len(contested):
        _solve_hungarian(cost, levels, price, matched, contested, track, det)
    return matched


def _forced_pairs(track, det, level, num_track_nodes, num_det_nodes):
    """Edges [E] (track and detection node ids; levels [E] of their tracks for the cascade,
    or None) -> [E] bool: the pairs every solution takes.

    A pair is forced when it is its track's only feasible pair and its detection's only
    one -- or, in the cascade, when its track is the detection's most recently seen one,
    strictly: the cascade offers the detection to that track first, at a level where the
    pair is lone, and no track seen more recently wants the detection. (An old track that
    lost its person, coasting beside a live one, makes such pairs common.)
    """
    sole = np.bincount(track, minlength=num_track_nodes)[track] == 1
    if level is None:
        return sole & (np.bincount(det, minlength=num_det_nodes)[det] == 1)
    lowest = np.full(num_det_nodes, _NO_LEVEL)
    np.minimum.at(lowest, det, level)
    first = level == lowest[det]
    return sole & first & (np.bincount(det[first], minlength=num_det_nodes)[det] == 1)


# At most this many contested streams go to the Hungarian solver directly (its per-call
# cost is lower than the enumeration's fixed cost for a few small problems).
FEW_STREAMS = 4
# Components with at most this many tracks and detections are solved by enumeration
# (at most 209 partial matchings each); larger ones by the Hungarian solver.
SMALL = 4


def _solve_enumerated(cost, levels, price, matched, track, det):
    """Enumerate the small components of the contested edges (track, det node ids) and
    write their matches; returns the streams left for the Hungarian solver."""
    num_streams, num_tracks, num_dets = cost.shape
    stream, tracks, dets = _components(track, det, num_streams, num_tracks, num_dets)
    size_t, size_d = (tracks >= 0).sum(1), (dets >= 0).sum(1)
    small = (size_t <= SMALL) & (size_d <= SMALL)
    left = [stream[~small]]
    # Small components in classes by shape rounded up to 1, 2 or 4: little padding, few calls.
    shape_class = np.where(small, _round_up(size_t) * (SMALL + 1) + _round_up(size_d), -1)
    for group in np.unique(shape_class[small]):
        k = np.flatnonzero(shape_class == group)
        left.append(_solve_components(cost, levels, price, stream[k], tracks[k, :size_t[k].max()],
                                      dets[k, :size_d[k].max()], matched))
    return np.unique(np.concatenate(left))


def _solve_hungarian(cost, levels, price, matched, streams, track, det):
    """The Hungarian solver (or cascade) on each stream's contested part (the contested
    edges' track and det node ids), replacing whatever ``matched`` held there."""
    num_streams, num_tracks, num_dets = cost.shape
    is_track = np.zeros(num_streams * num_tracks, bool)
    is_track[track] = True
    is_det = np.zeros(num_streams * num_dets, bool)
    is_det[det] = True
    is_track = is_track.reshape(num_streams, num_tracks)
    is_det = is_det.reshape(num_streams, num_dets)
    for s in streams:
        r, c = is_track[s].nonzero()[0], is_det[s].nonzero()[0]
        matched[s, r] = -1
        if levels is None:
            mr, mc, _, _ = min_cost_matching(cost[s], r, c, price[s])
        else:
            mr, mc, _, _ = matching_cascade(cost[s], r, levels[s, r], c, price[s])
        matched[s, mr] = mc


def _round_up(n):
    """1, 2 or 4: the smallest of them >= n (n <= 4)."""
    return np.where(n <= 2, n, 4)


def _solve_components(cost, levels, price, stream, tracks, dets, matched):
    """Solve components stream [K], tracks [K, r], dets [K, c] (-1: padding) exactly, all
    at once, and write their matches into matched [S, T]; returns the streams of those
    with more than one optimal matching (left to the Hungarian solver)."""
    real_t, real_d = tracks >= 0, dets >= 0
    index = (stream[:, None, None], np.maximum(tracks, 0)[:, :, None],
             np.maximum(dets, 0)[:, None, :])
    sub = cost[index]
    allowed = (sub < np.minimum(price[stream], INFEASIBLE)[:, None, None]) & real_t[:, :, None] & real_d[:, None, :]
    if levels is not None:   # padding rows last (they match nothing either way)
        levels = np.where(real_t, levels[index[0][..., 0], index[1][..., 0]],
                          _NO_LEVEL)
    choice, tied = _solve_small(sub, allowed, levels, price[stream])
    k, i = np.nonzero(choice >= 0)
    matched[stream[k], tracks[k, i]] = dets[k, choice[k, i]]
    return stream[tied]


def _components(track, det, num_streams, num_tracks, num_dets):
    """Independent sub-problems of a bipartite graph given as edges between track nodes
    (stream * num_tracks + slot) and detection nodes (stream * num_dets + index).

    Returns (stream [K], tracks [K, R], detections [K, C]): each sub-problem's track and
    detection slots in increasing order, padded with -1. When every stream's part of the
    graph fits ``SMALL`` x ``SMALL``, a sub-problem is a stream's whole part: its optimal
    matchings are its components' optimal ones combined (unique exactly when theirs are),
    and finding them costs less than finding the components. Otherwise it is a connected
    component: labels spread by repeated min over neighbours of neighbours (components
    are small, so a few rounds).
    """
    track_node = _present(track, num_streams * num_tracks)
    det_node = _present(det, num_streams * num_dets)
    track_stream, det_stream = track_node // num_tracks, det_node // num_dets
    if (np.bincount(track_stream).max() <= SMALL) and (np.bincount(det_stream).max() <= SMALL):
        streams = _present(track_stream, num_streams)
        track_comp = np.searchsorted(streams, track_stream)
        det_comp = np.searchsorted(streams, det_stream)
        return (streams, _members(track_comp, track_node % num_tracks, len(streams)),
                _members(det_comp, det_node % num_dets, len(streams)))
    label = np.arange(num_streams * num_tracks)   # the smallest track node in its component
    while True:
        det_label = np.full(num_streams * num_dets, len(label))
        np.minimum.at(det_label, det, label[track])
        spread = label.copy()
        np.minimum.at(spread, track, det_label[det])
        if (spread[track] == label[track]).all():
            break
        label = spread
    roots = track_node[label[track_node] == track_node]            # sorted: one per component
    track_comp = np.searchsorted(roots, label[track_node])
    det_comp = np.searchsorted(roots, det_label[det_node])
    tracks = _members(track_comp, track_node % num_tracks, len(roots))
    dets = _members(det_comp, det_node % num_dets, len(roots))
    return roots // num_tracks, tracks, dets


def _present(nodes, size):
    """The distinct values of nodes [N] (ints < size), sorted (cheaper than np.unique here)."""
    seen = np.zeros(size, bool)
    seen[nodes] = True
    return np.flatnonzero(seen)


def _members(comp, index, num_comps):
    """Node indices [N] grouped by component comp [N] (nodes in increasing order within)
    -> [K, max size], padded with -1."""
    size = np.bincount(comp, minlength=num_comps)
    order = np.argsort(comp, kind="stable")
    position = np.empty(len(comp), np.int64)
    position[order] = np.arange(len(comp)) - (np.cumsum(size) - size)[comp[order]]
    out = np.full((num_comps, size.max()), -1, np.int64)
    out[comp, position] = index
    return out


@functools.cache
def _matchings(r, c):
    """All partial one-to-one matchings of r rows to c columns: [M, r], -1 = unmatched."""
    table = [m for m in itertools.product(range(-1, c), repeat=r)
             if len({j for j in m if j >= 0}) == sum(j >= 0 for j in m)]
    return np.asarray(table, np.int64).reshape(len(table), r)


def _solve_small(cost, feasible, levels=None, price=None):
    """Exact assignment (or cascade) of K small problems by enumeration.

    cost, feasible [K, r, c]; levels [K, r] (None: one level); price [K] (None, or inf: no
    price). Returns ([K, r]: the column matched to each row, or -1; [K] bool: more than one
    matching was optimal).

    The Hungarian solver on a gated matrix picks, among all matchings of feasible pairs,
    one with the most pairs, then the least cost; with a price, one with the least cost
    less the price for each pair; the cascade does that level by level (most recent tracks
    first) on the columns left. Ranking every matching by that key, level by level, gives
    the same matches.
    """
    k, r, c = cost.shape
    table = _matchings(r, c)                                          # [M, r]
    assigned = table >= 0
    column = np.maximum(table, 0)
    rows = np.arange(r)
    alive = (feasible[:, rows, column] | ~assigned).all(axis=2)       # [K, M]
    price = np.full(k, np.inf) if price is None else price
    priced = np.isfinite(price)                                       # [K]: rank by cost less the price
    paid = np.where(priced, price, 0.0)[:, None, None]
    pair_cost = np.where(assigned, cost[:, rows, column] - paid, 0.0)  # [K, M, r]
    if levels is None:
        rank = np.zeros((k, r), np.int64)
    else:   # rank of each row's level within its problem (equal levels, equal rank)
        rank = (levels[:, None, :] < levels[:, :, None]).sum(axis=2)
    pairs = assigned.T.astype(np.float64)                             # [r, M]
    for level in range(int(rank.max()) + 1):
        in_level = (rank == level).astype(np.float64)                 # [K, r]
        count = np.where(alive, np.where(priced[:, None], 0.0, in_level @ pairs), -1.0)  # [K, M]
        alive &= count == count.max(axis=1, keepdims=True)
        total = np.where(alive, (pair_cost @ in_level[:, :, None])[..., 0], np.inf)
        alive &= total == total.min(axis=1, keepdims=True)
    return table[alive.argmax(axis=1)], alive.sum(axis=1) > 1
