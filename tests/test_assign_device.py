"""The JAX solver (``assign.augmenting``) against the reference: scipy's Hungarian and cascade."""

import jax
import numpy as np
import pytest

from mptjax.assign import augmenting, solve_streams
from mptjax.core.costs import INFEASIBLE

solve = jax.jit(augmenting.solve_streams)


def _problems(seed, shape, density, integer=False, low=0.0):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(low, 2.0, shape)
    if integer:           # many ties between optimal matchings
        cost = np.round(cost * 2)
    cost = cost.astype(np.float32)
    cost[rng.uniform(size=shape) > density] = INFEASIBLE
    rows = rng.uniform(size=shape[:2]) < 0.8
    cols = rng.uniform(size=(shape[0], shape[2])) < 0.8
    return cost, rows, cols, rng.integers(1, 5, shape[:2])


def _total(cost, matched):
    """Per stream: (pairs, total cost in float64) of matched [S, T]."""
    s, t = np.nonzero(matched >= 0)
    num = cost.shape[0]
    return np.bincount(s, minlength=num), np.bincount(s, cost[s, t, matched[s, t]].astype(np.float64), minlength=num)


# Problems whose contested parts fit 4 x 4, fit 8 x 8, and fit neither (solved at full size).
@pytest.mark.parametrize("shape, density, low, size", [((300, 32, 16), 0.005, 0.0, (1, 4)),
                                                       ((200, 16, 12), 0.04, -1.0, (5, 8)),
                                                       ((40, 64, 64), 0.9, -1.0, (9, 64))])
@pytest.mark.slow
@pytest.mark.parametrize("cascade", [False, True])
def test_same_matches_as_the_reference_where_the_optimum_is_unique(shape, density, low, size, cascade):
    cost, rows, cols, levels = _problems(0, shape, density, low=low)
    assert size[0] <= int(augmenting.contested_size(cost, rows, cols)) <= size[1]
    levels = levels if cascade else None
    got = np.asarray(solve(cost, rows, cols, levels))
    np.testing.assert_array_equal(got, solve_streams(cost, rows, cols, levels))


@pytest.mark.parametrize("cascade", [False, True])
def test_with_a_price_the_same_matches_as_the_reference(cascade):
    # Each stream its own price for a track and a detection left unmatched (inf: none); the
    # search stops at the first augmenting path that would cost the price or more.
    cost, rows, cols, levels = _problems(2, (200, 16, 12), 0.3)
    price = np.where(np.arange(200) % 5 == 0, np.inf, np.random.default_rng(3).uniform(0.3, 3.0, 200))
    levels = levels if cascade else None
    got = np.asarray(solve(cost, rows, cols, levels, price.astype(np.float32)))
    expected = solve_streams(cost, rows, cols, levels, price)
    np.testing.assert_array_equal(got, expected)
    assert (expected != solve_streams(cost, rows, cols, levels)).any()   # the price changed matches


def test_with_ties_the_same_number_of_pairs_and_the_same_total_cost():
    cost, rows, cols, _ = _problems(1, (300, 10, 14), 0.5, integer=True)
    got = np.asarray(solve(cost, rows, cols))
    expected = solve_streams(cost, rows, cols)
    assert (got != expected).any()            # ties do occur here, and may be broken apart
    for a, b in zip(_total(cost, got), _total(cost, expected)):
        np.testing.assert_allclose(a, b, atol=1e-4)
    feasible = (cost < INFEASIBLE) & rows[..., None] & cols[:, None, :]
    s, t = np.nonzero(got >= 0)
    assert feasible[s, t, got[s, t]].all()    # only candidate, feasible pairs
    assert all(len(set(m[m >= 0])) == (m >= 0).sum() for m in got)   # one to one


def test_nothing_feasible_matches_nothing():
    cost = np.full((3, 4, 5), INFEASIBLE, np.float32)
    cost[1, 2, 3] = 0.5
    got = np.asarray(solve(cost, None, np.zeros((3, 5), bool)))
    assert (got == -1).all()
    assert np.asarray(solve(cost))[1].tolist() == [-1, -1, 3, -1]
