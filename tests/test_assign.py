"""Hungarian matching and the matching cascade: hand-made cost matrices, and the batched
solver against the Hungarian solver on random ones."""

import numpy as np
import pytest

from mptjax.assign import batched, matching_cascade, min_cost_matching, solve_streams
from mptjax.core.costs import INFEASIBLE

X = INFEASIBLE


def test_min_cost_matching_never_returns_infeasible_pairs():
    cost = np.array([[0.1, X], [X, X], [0.5, 0.2]])
    r, c, ur, uc = min_cost_matching(cost, np.arange(3), np.arange(2))
    assert sorted(zip(r, c)) == [(0, 0), (2, 1)]
    assert list(ur) == [1] and list(uc) == []


def test_all_pairs_gated_gives_no_match():
    cost = np.full((3, 2), X)
    r, c, ur, uc = min_cost_matching(cost, np.arange(3), np.arange(2))
    assert len(r) == 0 and list(ur) == [0, 1, 2] and list(uc) == [0, 1]


def test_cascade_gives_recent_tracks_first_pick():
    # Track 0 was lost 5 frames ago and fits detection 0 best; track 1 was seen last frame.
    cost = np.array([[0.1, X], [0.4, X]])
    r, c, ur, uc = matching_cascade(cost, np.array([0, 1]), np.array([5, 1]), np.arange(2))
    assert list(zip(r, c)) == [(1, 0)]
    assert list(ur) == [0] and list(uc) == [1]
    # One global Hungarian would have given detection 0 to the long-lost track instead.
    r, c, _, _ = min_cost_matching(cost, np.array([0, 1]), np.arange(2))
    assert list(zip(r, c)) == [(0, 0)]


def test_a_detection_goes_to_its_most_recent_track_without_the_solver(monkeypatch):
    # Track 0 coasts (lost 5 frames ago) beside live track 1; both fit detection 0, track 1
    # fits nothing else: the cascade gives it to track 1, and solve_streams sees that alone.
    # Tracks 2 and 3 (both seen last frame) contest detection 1: that needs the solver.
    calls = []
    monkeypatch.setattr(batched, "matching_cascade",
                        lambda cost, rows, *a: calls.append(rows.tolist()) or
                        matching_cascade(cost, rows, *a))
    cost = np.array([[0.1, X], [0.4, X], [X, 0.3], [X, 0.2]])[None]
    levels = np.array([[5, 1, 1, 1]])
    matched = solve_streams(cost, levels=levels)
    assert matched.tolist() == [[-1, 0, -1, 1]]
    assert calls == [[2, 3]]          # only the contested part reached the solver
    r, c, _, _ = matching_cascade(cost[0], np.arange(4), levels[0], np.arange(2))
    assert sorted(zip(r.tolist(), c.tolist())) == [(1, 0), (3, 1)]


def test_a_price_for_leaving_pairs_unmatched_takes_one_close_pair_over_two_poor_ones():
    # Two people part: the widened track 0 overlaps both boxes, the coasting track 1 only box 0.
    # The most pairs (0-1, 1-0: 3.1) beats the close pair alone; a price of 2 for the track and
    # detection left over (0.3 + 2) does not.
    cost = np.array([[0.3, 1.6], [1.5, X]])
    r, c, _, _ = min_cost_matching(cost, np.arange(2), np.arange(2))
    assert sorted(zip(r.tolist(), c.tolist())) == [(0, 1), (1, 0)]
    r, c, ur, uc = min_cost_matching(cost, np.arange(2), np.arange(2), price=2.0)
    assert list(zip(r.tolist(), c.tolist())) == [(0, 0)] and list(ur) == [1] and list(uc) == [1]
    r, c, _, _ = min_cost_matching(cost, np.arange(2), np.arange(2), price=3.0)   # worth more than 2.8
    assert sorted(zip(r.tolist(), c.tolist())) == [(0, 1), (1, 0)]
    r, c, _, _ = min_cost_matching(np.array([[2.5]]), np.arange(1), np.arange(1), price=2.0)
    assert len(r) == 0                       # a pair dearer than leaving it is never taken
    levels = np.array([1, 1])
    r, c, _, _ = matching_cascade(cost, np.arange(2), levels, np.arange(2), 2.0)
    assert list(zip(r.tolist(), c.tolist())) == [(0, 0)]


def test_empty_inputs():
    cost = np.zeros((0, 0))
    r, c, ur, uc = matching_cascade(cost, np.zeros(0, int), np.zeros(0, int), np.zeros(0, int))
    assert len(r) == len(c) == len(ur) == len(uc) == 0


def per_stream_reference(cost, rows, cols, levels, price=None):
    """One Hungarian (or cascade) per stream over all its candidates: no shortcuts.
    (Calls the functions imported here, not the module's, which the test counts.)"""
    out = np.full(rows.shape, -1)
    price = np.full(cost.shape[0], np.inf) if price is None else price
    for s in range(cost.shape[0]):
        r, c = np.flatnonzero(rows[s]), np.flatnonzero(cols[s])
        if levels is None:
            mr, mc, _, _ = min_cost_matching(cost[s], r, c, price[s])
        else:
            mr, mc, _, _ = matching_cascade(cost[s], r, levels[s, r], c, price[s])
        out[s, mr] = mc
    return out


@pytest.mark.parametrize("priced", [False, True])
@pytest.mark.parametrize("cascade", [False, True])
def test_solve_streams_equals_the_hungarian_stream_by_stream(cascade, priced, monkeypatch):
    # Random gated problems, sparse to dense: lone pairs, small components (enumerated)
    # and large ones (Hungarian) all occur; the matches must be the solver's exactly.
    rng = np.random.default_rng(7)
    paths = {"enumerated": 0, "hungarian": 0}

    def counting(name, fn):
        def wrapped(*args):
            paths[name] += 1
            return fn(*args)
        return wrapped

    monkeypatch.setattr(batched, "_solve_small", counting("enumerated", batched._solve_small))
    large = "matching_cascade" if cascade else "min_cost_matching"
    monkeypatch.setattr(batched, large, counting("hungarian", getattr(batched, large)))
    for trial in range(150):
        s, t, d = rng.integers(1, 12), rng.integers(1, 10), rng.integers(1, 10)
        cost = rng.uniform(0, 2, (s, t, d)).astype(np.float32)
        cost[rng.random((s, t, d)) > rng.uniform(0.05, 0.9)] = X
        rows, cols = rng.random((s, t)) < 0.8, rng.random((s, d)) < 0.8
        levels = rng.integers(1, 4, (s, t)) if cascade else None
        # Prices below, among and above the costs (some pairs dearer than the price), or none.
        price = np.where(rng.random(s) < 0.2, np.inf, rng.uniform(0.5, 3.0, s)) if priced else None
        expected = per_stream_reference(cost, rows, cols, levels, price)
        np.testing.assert_array_equal(solve_streams(cost, rows, cols, levels, price), expected)
    assert paths["enumerated"] > 50 and paths["hungarian"] > 10


def test_batched_streams_match_like_single_streams(monkeypatch):
    # Eight streams (enumerated together) against each alone (Hungarian), with exact ties:
    # duplicated detection columns and track rows in half the streams.
    tied = []

    def solve_components(*args):
        streams = enumerate_components(*args)
        tied.extend(streams.tolist())
        return streams

    enumerate_components = batched._solve_components
    monkeypatch.setattr(batched, "_solve_components", solve_components)
    rng = np.random.default_rng(8)
    cost = rng.uniform(0, 2, (8, 8, 7)).astype(np.float32)
    cost[rng.random(cost.shape) > 0.35] = X
    cost[::2, :, 5] = cost[::2, :, 4]
    cost[::2, 3] = cost[::2, 2]
    rows, cols = np.ones((8, 8), bool), np.ones((8, 7), bool)
    for levels in (None, rng.integers(1, 3, (8, 8))):
        together = solve_streams(cost, rows, cols, levels)
        for s in range(8):
            one = slice(s, s + 1)
            alone = solve_streams(cost[one], rows[one], cols[one],
                                  None if levels is None else levels[one])
            np.testing.assert_array_equal(together[s], alone[0])
    assert tied      # some ties were found by the enumeration and left to the solver


def test_a_stale_cost_lets_the_track_seen_last_frame_win_a_contested_detection():
    # Track 0 was seen last frame, track 1 missed 5 frames of a 10-frame life; one detection,
    # closer to track 1. Without the cost track 1 takes it; with it, track 1 pays 0.5 x 2 more
    # and yields. (An extra cost per track changes nothing where every track is matched
    # either way: it acts where some are left out, by numbers or by the price.)
    from mptjax.tracker.matching import Candidates, MatchPolicy, match, stale

    cascade = np.array([[[0.5], [0.2]]])
    who = Candidates(np.zeros((1, 2), bool), np.ones((1, 2), bool), np.array([[1, 6]]), np.ones((1, 1), bool))
    plain = MatchPolicy(cascade_levels=False)
    priced = plain._replace(stale_cost=2.0)
    np.testing.assert_allclose(stale(who.time_since_update, None, priced, 10), [[0.0, 1.0]])
    # Three frames since the last step: a track matched then has missed none; at most one life.
    np.testing.assert_allclose(stale(np.array([[3, 40]]), np.array([3]), priced, 10), [[0.0, 2.0]])
    assert match(cascade, np.full_like(cascade, X), who, plain, max_age=10)[0].tolist() == [[-1, 0]]
    assert match(cascade, np.full_like(cascade, X), who, priced, max_age=10)[0].tolist() == [[0, -1]]
