"""Kalman filter against a float64 NumPy reference written from the equations, in both box
layouts ("xyah": Deep SORT's, "xywh": BoT-SORT's)."""

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mptjax.core import kalman
from mptjax.core.boxes import tlwh_to_cxywh, tlwh_to_xyah
from mptjax.core.kalman import KalmanParams

P = KalmanParams()
# Jitted once per layout here, so the loops below do not dispatch op by op.
FILTERS = {box: (jax.jit(partial(kalman.initiate, box=box)), jax.jit(partial(kalman.predict, box=box)),
                 jax.jit(partial(kalman.update, box=box)), partial(kalman.gating_distance, box=box))
           for box in kalman.BOXES}
initiate, predict, update, _ = FILTERS["xyah"]
WP, WV = P.std_weight_position, P.std_weight_velocity
F = np.eye(8)
F[:4, 4:] = np.eye(4)
H = np.eye(4, 8)


def ref_std(x, weight, aspect_std, box):
    """The reference's per-axis standard deviations [4], written out for each layout."""
    w, h = x[2], x[3]
    if box == "xyah":
        return [weight * h, weight * h, aspect_std, weight * h]
    return [weight * w, weight * h, weight * w, weight * h]


def ref_initiate(z, box="xyah"):
    std = ref_std(z, 2 * WP, 1e-2, box) + ref_std(z, 10 * WV, 1e-5, box)
    return np.r_[z, np.zeros(4)], np.diag(np.square(std))


def ref_predict(x, p, box="xyah"):
    q = np.diag(np.square(ref_std(x, WP, 1e-2, box) + ref_std(x, WV, 1e-5, box)))
    return F @ x, F @ p @ F.T + q


def ref_project(x, p, box="xyah"):
    r = np.diag(np.square(ref_std(x, WP, 1e-1, box)))
    return H @ x, H @ p @ H.T + r


def ref_update(x, p, z, box="xyah"):
    zp, s = ref_project(x, p, box)
    k = p @ H.T @ np.linalg.inv(s)
    return x + k @ (z - zp), p - k @ s @ k.T


def ref_gating(x, p, zs, box="xyah"):
    zp, s = ref_project(x, p, box)
    d = zs - zp
    return np.einsum("di,ij,dj->d", d, np.linalg.inv(s), d)


def random_measurements(rng, shape, box="xyah"):
    cx = rng.uniform(50, 600, shape)
    cy = rng.uniform(50, 400, shape)
    a = rng.uniform(0.3, 0.6, shape)
    h = rng.uniform(40, 250, shape)
    return np.stack([cx, cy, a if box == "xyah" else a * h, h], -1)


def batched_track(rng, s=2, t=5, steps=3, box="xyah"):
    """Run a few predict/update cycles in JAX and the reference; returns both."""
    initiate, predict, update, _ = FILTERS[box]
    z0 = random_measurements(rng, (s, t), box)
    mean, cov = initiate(jnp.asarray(z0, jnp.float32))
    mask = jnp.ones((s, t), bool)
    ref = [[ref_initiate(z0[i, j], box) for j in range(t)] for i in range(s)]
    for _ in range(steps):
        z = z0 + rng.normal(0, 3, z0.shape) * [1, 1, 0.01 if box == "xyah" else 1, 1]
        mean, cov = predict(mean, cov, mask)
        mean, cov = update(mean, cov, jnp.asarray(z, jnp.float32), mask)
        for i in range(s):
            for j in range(t):
                x, p = ref_predict(*ref[i][j], box)
                ref[i][j] = ref_update(x, p, z[i, j], box)
    return mean, cov, ref


@pytest.mark.parametrize("box", kalman.BOXES)
def test_initiate_predict_update_match_reference(box):
    rng = np.random.default_rng(0)
    mean, cov, ref = batched_track(rng, box=box)
    full_cov = kalman.full_covariance(cov)
    for i in range(mean.shape[0]):
        for j in range(mean.shape[1]):
            x, p = ref[i][j]
            np.testing.assert_allclose(mean[i, j], x, rtol=1e-4, atol=1e-3)
            np.testing.assert_allclose(full_cov[i, j], p, rtol=2e-3, atol=1e-5)


@pytest.mark.parametrize("box", kalman.BOXES)
def test_gating_distance_matches_reference(box):
    _, predict, _, gating_distance = FILTERS[box]
    rng = np.random.default_rng(1)
    mean, cov, ref = batched_track(rng, s=2, t=4, box=box)
    mean, cov = predict(mean, cov, jnp.ones(mean.shape[:2], bool))
    dets = random_measurements(rng, (2, 6), box)
    d2 = np.asarray(gating_distance(mean, cov, jnp.asarray(dets, jnp.float32)))
    assert d2.shape == (2, 4, 6)
    for i in range(2):
        for j in range(4):
            x, p = ref_predict(*ref[i][j], box)
            np.testing.assert_allclose(d2[i, j], ref_gating(x, p, dets[i], box), rtol=2e-3)


def test_a_box_cut_by_the_border_is_followed_faster_in_width_height():
    """A person walking out of the frame: the box's width shrinks by 8 px a frame, its height
    stays. The xywh filter follows the width within a few frames; the xyah filter's aspect
    state (small fixed noise) lags, so its box stays too wide."""
    def width_error(box):
        initiate, predict, update, _ = FILTERS[box]
        tlwh = np.array([[100.0 + 4 * k, 100.0, 80.0 - 8 * k, 200.0] for k in range(8)])
        z = (tlwh_to_xyah if box == "xyah" else tlwh_to_cxywh)(jnp.asarray(tlwh, jnp.float32))
        mask = jnp.ones((1, 1), bool)
        mean, cov = initiate(z[None, :1])
        for k in range(1, len(tlwh)):
            mean, cov = update(*predict(mean, cov, mask), z[None, k:k + 1], mask)
        width = float(mean[0, 0, 2] * (mean[0, 0, 3] if box == "xyah" else 1.0))
        return abs(width - tlwh[-1, 2])

    assert width_error("xywh") < 4.0 < width_error("xyah")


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


@pytest.mark.parametrize("box", kalman.BOXES)
def test_a_coasting_track_keeps_at_most_the_size_change_asked(box):
    """A person half hidden: the box shrinks from 90 to 58 px in two frames, then no detection.
    Coasting, the filter's height velocity is limited to 1% of the height a frame where asked;
    updated tracks, and every track by default, keep the velocity the filter estimates."""
    initiate, predict, update, _ = FILTERS[box]
    measure = tlwh_to_xyah if box == "xyah" else tlwh_to_cxywh
    z = measure(jnp.asarray([[100.0, 100.0, 36.0, 90.0], [100.0, 110.0, 34.0, 74.0],
                             [100.0, 126.0, 26.0, 58.0]], jnp.float32))
    seen, missed = jnp.ones((1, 2), bool), jnp.array([[True, False]])
    mean, cov = initiate(jnp.stack([z[:1], z[:1]], 1))
    for k in (1, 2):
        mean, cov = update(*predict(mean, cov, seen), jnp.stack([z[k:k + 1]] * 2, 1), seen)
    assert float(mean[0, 0, 7]) < -0.03 * float(mean[0, 0, 3])           # shrinking fast: -3%+ a frame
    limited = KalmanParams(coast_size_change=0.01)
    default, _ = update(*predict(mean, cov, seen), jnp.stack([z[2:]] * 2, 1), missed)
    coasted, _ = update(*predict(mean, cov, seen, limited), jnp.stack([z[2:]] * 2, 1), missed, limited)
    assert float(default[0, 1, 7]) == pytest.approx(float(mean[0, 1, 7]))   # off by default: as estimated
    np.testing.assert_allclose(coasted[0, 1, 6:], np.clip(mean[0, 1, 6:], -0.01 * np.abs(coasted[0, 1, 2:4]),
                                                          0.01 * np.abs(coasted[0, 1, 2:4])), rtol=1e-6)
    assert float(coasted[0, 1, 7]) == pytest.approx(-0.01 * float(coasted[0, 1, 3]))
    np.testing.assert_array_equal(coasted[0, 0], default[0, 0])              # the updated track: unchanged
    free, _ = update(*kalman.empty((1, 1)), jnp.zeros((1, 1, 4)), jnp.zeros((1, 1), bool), limited)
    np.testing.assert_array_equal(free, jnp.zeros((1, 1, 8)))                # free slots stay zero


def _seen_for_ten_frames(box, z):
    """Moments of a track started on the measurement z [1, 1, 4] and matched to it ten frames."""
    initiate, predict, update, _ = FILTERS[box]
    seen = jnp.ones((1, 1), bool)
    mean, cov = initiate(z)
    for _ in range(10):
        mean, cov = update(*predict(mean, cov, seen), z, seen)
    return mean, cov


@pytest.mark.parametrize("box", kalman.BOXES)
def test_a_jump_in_height_updates_the_position_only_until_the_filter_is_unsure(box):
    """A 56 px person tracked for 10 frames, then a box around them and the person behind (77 px,
    38% taller): with ``max_size_change`` 0.2 the track's centre follows the box and its size axes
    coast (moments as a missed track's), so its next box still fits; a 10% change, and every
    change by default, updates all four axes. Boxes that stay 38% taller are taken once the
    coasting height's sd passes half the limit (here the third), so no track keeps a wrong size."""
    _, predict, update, _ = FILTERS[box]
    measure = tlwh_to_xyah if box == "xyah" else tlwh_to_cxywh
    z = measure(jnp.asarray([[611.0, 63.0, 22.0, 56.0], [614.0, 57.0, 26.0, 77.0],
                             [612.0, 61.0, 23.0, 61.6]], jnp.float32))[None]
    seen, missed = jnp.ones((1, 1), bool), jnp.zeros((1, 1), bool)
    guarded = KalmanParams(max_size_change=0.2)
    mean, cov = predict(*_seen_for_ten_frames(box, z[:, :1]), seen)
    merged, merged_cov = update(mean, cov, z[:, 1:2], seen, guarded)
    coasted, coasted_cov = update(mean, cov, z[:, 1:2], missed, guarded)
    plain, plain_cov = update(mean, cov, z[:, 1:2], seen)
    size = np.array([2, 3, 6, 7])
    np.testing.assert_array_equal(merged[..., size], coasted[..., size])
    np.testing.assert_array_equal(merged_cov[..., 2:], coasted_cov[..., 2:])
    # the same arithmetic in another program: equal to float32 rounding (XLA fuses each its own way)
    np.testing.assert_allclose(merged[..., [0, 1, 4, 5]], plain[..., [0, 1, 4, 5]], rtol=1e-6)
    np.testing.assert_allclose(merged_cov[..., :2], plain_cov[..., :2], rtol=1e-6)
    assert float(plain[0, 0, 3]) > 65.0 > float(merged[0, 0, 3])      # the plain update grows onto the pair
    small, _ = update(mean, cov, z[:, 2:], seen, guarded)                    # 10% taller: measured
    np.testing.assert_allclose(small, update(mean, cov, z[:, 2:], seen)[0], rtol=1e-6)
    heights = []
    for _ in range(6):
        mean, cov = update(*predict(mean, cov, seen, guarded), z[:, 1:2], seen, guarded)
        heights.append(float(mean[0, 0, 3]))
    assert heights[0] < 58.0 < 65.0 < heights[1]            # held twice, then taken


@pytest.mark.parametrize("box", kalman.BOXES)
def test_a_jump_once_taken_counts_as_a_noisier_box(box):
    """A track missed for five frames is unsure of its height, so a box 38% taller is taken; with
    ``jump_noise`` 16 its size axes update as a box of 16x the measurement variance (the Kalman
    gain pp / (pp + 16 r) where a plain update has pp / (pp + r)): the height moves less and stays
    less sure, the position axes as in a plain update; 1 is the plain update itself."""
    _, predict, update, _ = FILTERS[box]
    measure = tlwh_to_xyah if box == "xyah" else tlwh_to_cxywh
    z = measure(jnp.asarray([[611.0, 63.0, 22.0, 56.0], [614.0, 57.0, 26.0, 77.0]], jnp.float32))[None]
    seen, missed = jnp.ones((1, 1), bool), jnp.zeros((1, 1), bool)
    guarded, noisy = KalmanParams(max_size_change=0.2), KalmanParams(max_size_change=0.2, jump_noise=16.0)
    mean, cov = _seen_for_ten_frames(box, z[:, :1])
    for _ in range(5):
        mean, cov = update(*predict(mean, cov, seen), z[:, :1], missed)
    mean, cov = predict(mean, cov, seen)
    taken, taken_cov = update(mean, cov, z[:, 1:], seen, guarded)
    soft, soft_cov = update(mean, cov, z[:, 1:], seen, noisy)
    np.testing.assert_array_equal(taken, update(mean, cov, z[:, 1:], seen)[0])   # unsure: taken whole
    np.testing.assert_allclose(soft[..., [0, 1, 4, 5]], taken[..., [0, 1, 4, 5]], rtol=1e-6)
    innovation = float(z[0, 1, 3] - mean[0, 0, 3])
    gain, soft_gain = (float(m[0, 0, 3] - mean[0, 0, 3]) / innovation for m in (taken, soft))
    np.testing.assert_allclose(soft_gain, 1 / (1 + 16 * (1 / gain - 1)), rtol=1e-4)   # r / pp from the plain gain
    assert 0 < soft_gain < gain and float(soft_cov[0, 0, 0, 3]) > float(taken_cov[0, 0, 0, 3])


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
@pytest.mark.parametrize("layout", kalman.BOXES)
def test_degenerate_boxes_never_give_nan(box, layout):
    initiate, predict, update, _ = FILTERS[layout]
    z = jnp.asarray([[box]], jnp.float32)
    mask = jnp.ones((1, 1), bool)
    mean, cov = initiate(z)
    for _ in range(50):
        mean, cov = predict(mean, cov, mask)
        mean, cov = update(mean, cov, z, mask)
    d2 = kalman.gating_distance(mean, cov, z, box=layout)
    assert np.isfinite(mean).all() and np.isfinite(cov).all() and np.isfinite(d2).all()


@pytest.mark.parametrize("box", kalman.BOXES)
def test_covariance_stays_symmetric_positive_definite(box):
    initiate, predict, update, _ = FILTERS[box]
    rng = np.random.default_rng(5)
    z = jnp.asarray(random_measurements(rng, (2, 8), box), jnp.float32)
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
