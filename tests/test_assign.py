"""Hungarian matching and the matching cascade on hand-made cost matrices."""

import numpy as np

from mptjax.assign import matching_cascade, min_cost_matching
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


def test_empty_inputs():
    cost = np.zeros((0, 0))
    r, c, ur, uc = matching_cascade(cost, np.zeros(0, int), np.zeros(0, int), np.zeros(0, int))
    assert len(r) == len(c) == len(ur) == len(uc) == 0
