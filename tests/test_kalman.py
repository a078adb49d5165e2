"""Kalman filter against a float64 NumPy reference written from the equations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mptjax.core import kalman
from mptjax.core.kalman import KalmanParams

P = KalmanParams()
# Jitted once here, so the loops below do not dispatch op by op.
initiate = jax.jit(kalman.initiate)
predict = jax.jit(kalman.predict)
update = jax.jit(kalman.update)
WP, WV = P.std_weight_position, P.std_weight_velocity
F = np.eye(8)
F[:4, 4:] = np.eye(4)
H = np.eye(4, 8)


def ref_initiate(z):
    h = z[3]
    std = [2 * WP * h, 2 * WP * h, 1e-2, 2 * WP * h, 10 * WV * h, 10 * WV * h, 1e-5, 10 * WV * h]
    return np.r_[z, np.zeros(4)], np.diag(np.square(std))


def ref_predict(x, p):
    h = x[3]
    q = np.diag(np.square([WP * h, WP * h, 1e-2, WP * h, WV * h, WV * h, 1e-5, WV * h]))
    return F @ x, F @ p @ F.T + q


def ref_project(x, p):
    h = x[3]
    r = np.diag(np.square([WP * h, WP * h, 1e-1, WP * h]))
    return H @ x, H @ p @ H.T + r


def ref_update(x, p, z):
    zp, s = ref_project(x, p)
    k = p @ H.T @ np.linalg.inv(s)
    return x + k @ (z - zp), p - k @ s @ k.T


def ref_gating(x, p, zs):
    zp, s = ref_project(x, p)
    d = zs - zp
    return np.einsum("di,ij,dj->d", d, np.linalg.inv(s), d)


def random_measurements(rng, shape):
    cx = rng.uniform(50, 600, shape)
    cy = rng.uniform(50, 400, shape)
    a = rng.uniform(0.3, 0.6, shape)
    h = rng.uniform(40, 250, shape)
    return np.stack([cx, cy, a, h], -1)


def batched_track(rng, s=2, t=5, steps=3):
    """Run a few predict/update cycles in JAX and the reference; returns both."""
    z0 = random_measurements(rng, (s, t))
    mean, cov = initiate(jnp.asarray(z0, jnp.float32))
    mask = jnp.ones((s, t), bool)
    ref = [[ref_initiate(z0[i, j]) for j in range(t)] for i in range(s)]
    for _ in range(steps):
        z = z0 + rng.normal(0, 3, z0.shape) * [1, 1, 0.01, 1]
        mean, cov = predict(mean, cov, mask)
        mean, cov = update(mean, cov, jnp.asarray(z, jnp.float32), mask)
        for i in range(s):
            for j in range(t):
                x, p = ref_predict(*ref[i][j])
                ref[i][j] = ref_update(x, p, z[i, j])
    return mean, cov, ref


def test_initiate_predict_update_match_reference():
    rng = np.random.default_rng(0)
    mean, cov, ref = batched_track(rng)
    full_cov = kalman.full_covariance(cov)
    for i in range(mean.shape[0]):
        for j in range(mean.shape[1]):
            x, p = ref[i][j]
            np.testing.assert_allclose(mean[i, j], x, rtol=1e-4, atol=1e-3)
            np.testing.assert_allclose(full_cov[i, j], p, rtol=2e-3, atol=1e-5)


def test_gating_distance_matches_reference():
    rng = np.random.default_rng(1)
    mean, cov, ref = batched_track(rng, s=2, t=4)
    mean, cov = predict(mean, cov, jnp.ones(mean.shape[:2], bool))
    dets = random_measurements(rng, (2, 6))
    d2 = np.asarray(kalman.gating_distance(mean, cov, jnp.asarray(dets, jnp.float32)))
    assert d2.shape == (2, 4, 6)
    for i in range(2):
        for j in range(4):
            x, p = ref_predict(*ref[i][j])
            np.testing.assert_allclose(d2[i, j], ref_gating(x, p, dets[i]), rtol=2e-3)


def test_masked_slots_are_untouched():
    z = jnp.asarray(random_measurements(np.random.default_rng(2), (1, 3)), jnp.float32)
    mean, cov = initiate(z)
    mask = jnp.array([[True, False, True]])
    pm, pc = predict(mean, cov, mask)
    np.testing.assert_array_equal(pm[0, 1], mean[0, 1])
    np.testing.assert_array_equal(pc[0, 1], cov[0, 1])
    um, uc = update(pm, pc, z + 5.0, mask)
    np.testing.assert_array_equal(um[0, 1], mean[0, 1])
    assert not np.allclose(um[0, 0], pm[0, 0])


@pytest.mark.slow
def test_batched_equals_per_stream():
    z = jnp.asarray(random_measurements(np.random.default_rng(3), (3, 4)), jnp.float32)
    mean, cov = predict(*initiate(z), jnp.ones((3, 4), bool))
    dets = jnp.asarray(random_measurements(np.random.default_rng(4), (3, 5)), jnp.float32)
    together = kalman.gating_distance(mean, cov, dets)
    for s in range(3):
        alone = kalman.gating_distance(mean[s:s + 1], cov[s:s + 1], dets[s:s + 1])
        np.testing.assert_allclose(together[s], alone[0], rtol=1e-6)


@pytest.mark.parametrize("box", [[10.0, 10.0, 0.0, 0.0], [10.0, 10.0, 0.5, 0.0],
                                 [0.0, 0.0, 1e-8, 1e-8], [1e4, 1e4, 100.0, 1e4]])
def test_degenerate_boxes_never_give_nan(box):
    z = jnp.asarray([[box]], jnp.float32)
    mask = jnp.ones((1, 1), bool)
    mean, cov = initiate(z)
    for _ in range(50):
        mean, cov = predict(mean, cov, mask)
        mean, cov = update(mean, cov, z, mask)
    d2 = kalman.gating_distance(mean, cov, z)
    assert np.isfinite(mean).all() and np.isfinite(cov).all() and np.isfinite(d2).all()


def test_covariance_stays_symmetric_positive_definite():
    rng = np.random.default_rng(5)
    z = jnp.asarray(random_measurements(rng, (2, 8)), jnp.float32)
    mask = jnp.ones((2, 8), bool)
    mean, cov = initiate(z)
    for k in range(200):
        mean, cov = predict(mean, cov, mask)
        if k % 3:   # misses in between: covariance grows, then shrinks again
            mean, cov = update(mean, cov, z, mask)
    cov = np.asarray(kalman.full_covariance(cov), np.float64)
    np.testing.assert_array_equal(cov, np.swapaxes(cov, -1, -2))
    assert np.linalg.eigvalsh(cov).min() > 0


def test_jit_compiles_over_padded_batch():
    fn = jax.jit(kalman.gating_distance)
    mean, cov = initiate(jnp.ones((4, 16, 4)))
    assert fn(mean, cov, jnp.ones((4, 32, 4))).shape == (4, 16, 32)
