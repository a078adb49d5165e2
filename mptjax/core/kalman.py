"""Constant-velocity Kalman filter in image space, batched over streams and tracks.

State (8): (cx, cy, a, h, vcx, vcy, va, vh) -- box centre, aspect w/h, height, and their
velocities per frame. Measurement (4): (cx, cy, a, h). Pixels and frames throughout.

Every function is pure and jittable and broadcasts over any leading axes; the tracker calls
them on padded arrays: means [S, T, 8], covariances [S, T, 8, 8], masks [S, T]. Padding
slots are passed through unchanged (``mask`` False), so they never produce NaN.

Noise follows Deep SORT: standard deviations proportional to the box height, weights
``std_weight_position`` (1/20) and ``std_weight_velocity`` (1/160). Heights are floored at
``min_height`` inside the noise model, and covariances are re-symmetrised after every step
and the innovation covariance gets a small jitter, so a Cholesky never sees a singular or
asymmetric matrix, even for zero-height boxes.
"""

from dataclasses import dataclass

import jax.numpy as jnp

# chi2.ppf(0.95, df) for df = 1..9 (as in Deep SORT); index by degrees of freedom.
CHI2INV95 = {1: 3.8415, 2: 5.9915, 3: 7.8147, 4: 9.4877, 5: 11.070, 6: 12.592, 7: 14.067,
             8: 15.507, 9: 16.919}


@dataclass(frozen=True)
class KalmanParams:
    """Noise model. Hashable, so it is a static argument of the jitted functions."""

    std_weight_position: float = 1.0 / 20
    std_weight_velocity: float = 1.0 / 160
    std_aspect: float = 1e-2          # process noise of the aspect ratio
    std_aspect_velocity: float = 1e-5
    std_aspect_measurement: float = 1e-1
    min_height: float = 1.0           # px; floor for the height in the noise model
    jitter: float = 1e-6              # added to the innovation covariance's diagonal


# The motion matrix F = [[I, I], [0, I]] (dt = 1 frame) and the observation matrix
# H = [I 0] never appear as matrices: they are applied by slicing 4x4 blocks, which
# XLA:CPU runs much faster than small batched matmuls.


def _cholesky(a, floor=1e-12):
    """Lower Cholesky factor of small SPD matrices [..., k, k], unrolled for a static k.

    Written out element by element because XLA's batched LAPACK call is slow for the many
    tiny (4x4) matrices a tracker has; this fuses into a few elementwise loops. Pivots are
    floored at ``floor`` so the result is always finite.
    """
    k = a.shape[-1]
    low = [[None] * k for _ in range(k)]
    for j in range(k):
        pivot = a[..., j, j] - sum(low[j][m] ** 2 for m in range(j))
        low[j][j] = jnp.sqrt(jnp.maximum(pivot, floor))
        for i in range(j + 1, k):
            low[i][j] = (a[..., i, j] - sum(low[i][m] * low[j][m] for m in range(j))) / low[j][j]
    return low


def _solve_lower(low, b):
    """Solve L x = b. low: ``_cholesky`` factor, b [..., k, n] -> x [..., k, n]."""
    k = len(low)
    x = []
    for i in range(k):
        acc = b[..., i, :] - sum(low[i][m][..., None] * x[m] for m in range(i))
        x.append(acc / low[i][i][..., None])
    return jnp.stack(x, axis=-2)


def _symmetrise(cov):
    return 0.5 * (cov + jnp.swapaxes(cov, -1, -2))


def _diag(std):
    """[..., n] standard deviations -> [..., n, n] diagonal covariance."""
    return std[..., :, None] * jnp.eye(std.shape[-1]) * std[..., None, :]


def _height(x, p):
    return jnp.maximum(x[..., 3], p.min_height)


def initiate(measurement, p=KalmanParams()):
    """New tracks from measurements [..., 4] (xyah) -> mean [..., 8], cov [..., 8, 8]."""
    h = _height(measurement, p)
    pos, vel = p.std_weight_position * h, p.std_weight_velocity * h
    std = jnp.stack([2 * pos, 2 * pos, jnp.full_like(h, p.std_aspect), 2 * pos,
                     10 * vel, 10 * vel, jnp.full_like(h, p.std_aspect_velocity), 10 * vel], -1)
    mean = jnp.concatenate([measurement, jnp.zeros_like(measurement)], axis=-1)
    return mean, _diag(std)


def predict(mean, cov, mask, p=KalmanParams()):
    """One frame ahead. mean [..., 8], cov [..., 8, 8], mask [...] -> (mean, cov)."""
    h = _height(mean, p)
    pos, vel = p.std_weight_position * h, p.std_weight_velocity * h
    std = jnp.stack([pos, pos, jnp.full_like(h, p.std_aspect), pos,
                     vel, vel, jnp.full_like(h, p.std_aspect_velocity), vel], -1)
    new_mean = jnp.concatenate([mean[..., :4] + mean[..., 4:], mean[..., 4:]], axis=-1)
    # F P F^T for F = [[I, I], [0, I]], written out on 4x4 blocks (no matmul needed).
    a, b, c, d = cov[..., :4, :4], cov[..., :4, 4:], cov[..., 4:, :4], cov[..., 4:, 4:]
    top = jnp.concatenate([a + b + c + d, b + d], axis=-1)
    bottom = jnp.concatenate([c + d, d], axis=-1)
    new_cov = _symmetrise(jnp.concatenate([top, bottom], axis=-2) + _diag(std))
    return (jnp.where(mask[..., None], new_mean, mean),
            jnp.where(mask[..., None, None], new_cov, cov))


def project(mean, cov, p=KalmanParams()):
    """State -> measurement space. Returns (mean [..., 4], innovation covariance [..., 4, 4])."""
    h = _height(mean, p)
    pos = p.std_weight_position * h
    std = jnp.stack([pos, pos, jnp.full_like(h, p.std_aspect_measurement), pos], -1)
    s = cov[..., :4, :4] + _diag(std) + p.jitter * jnp.eye(4)      # H P H^T + R
    return mean[..., :4], _symmetrise(s)


def update(mean, cov, measurement, mask, p=KalmanParams()):
    """Correct with measurements [..., 4] (xyah) where mask [...] is True.

    With S = L L^T (Cholesky) and W = L^-1 H P, the gain is K = W^T L^-1, so
    x' = x + W^T L^-1 (z - H x) and P' = P - K S K^T = P - W^T W. W^T W is a sum of four
    outer products: exactly symmetric, and elementwise work that XLA fuses, where batched
    8x8 matmuls are slow on CPU.
    """
    proj_mean, s = project(mean, cov, p)
    low = _cholesky(s)
    w = _solve_lower(low, cov[..., :4, :])                                  # [..., 4, 8]
    v = _solve_lower(low, (measurement - proj_mean)[..., :, None])[..., 0]  # [..., 4]
    new_mean = mean + jnp.sum(w * v[..., :, None], axis=-2)
    new_cov = _symmetrise(cov - sum(w[..., i, :, None] * w[..., i, None, :] for i in range(4)))
    return (jnp.where(mask[..., None], new_mean, mean),
            jnp.where(mask[..., None, None], new_cov, cov))


def gating_distance(mean, cov, measurements, p=KalmanParams(), only_position=False):
    """Squared Mahalanobis distance of every measurement to every track.

    mean [..., T, 8], cov [..., T, 8, 8], measurements [..., D, 4] (xyah) -> [..., T, D].
    With ``only_position`` only (cx, cy) count (compare against the 2-dof quantile).
    """
    proj_mean, s = project(mean, cov, p)
    if only_position:
        proj_mean, s, measurements = proj_mean[..., :2], s[..., :2, :2], measurements[..., :2]
    low = _cholesky(s)                                                 # per track
    diff = measurements[..., None, :, :] - proj_mean[..., :, None, :]  # [..., T, D, k]
    z = _solve_lower(low, jnp.swapaxes(diff, -1, -2))                  # [..., T, k, D]
    return jnp.sum(z * z, axis=-2)
