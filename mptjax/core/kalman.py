"""Constant-velocity Kalman filter in image space, batched over streams and tracks.

State (8): a box (4) and its velocities per frame (4), in one of two layouts (``box``, a static
argument of every function):
  "xyah": (cx, cy, a, h) -- box centre, aspect w/h, height (Deep SORT's filter);
  "xywh": (cx, cy, w, h) -- box centre, width, height (BoT-SORT's filter).
Measurements are boxes in the same layout. Pixels and frames throughout.

Every function is pure and jittable and broadcasts over any leading axes; the tracker calls
them on padded arrays: means [S, T, 8], covariances [S, T, 3, 4], masks [S, T]. Padding
slots are passed through unchanged (``mask`` False; where ``update`` limits a coasting track's
size velocity, a free slot's zero mean stays zero).

Covariances are stored per axis. In this model (F = [[I, I], [0, I]], H = [I 0], diagonal
process and measurement noise, diagonal initial covariance) the four axes never correlate:
the 8x8 covariance is exactly four 2x2 (position, velocity) blocks, one per axis, for every
track at every step. So ``cov[..., 3, 4]`` holds, per axis (last index: the box's four
numbers), row 0 var(position), row 1 cov(position, velocity), row 2 var(velocity);
``full_covariance`` expands it to the 8x8 matrix. The filter equations below are the
general ones restricted to that form (the tests check them against full-matrix float64
equations). Written per axis, every step is a few elementwise loops that XLA fuses, where
small batched matmuls and Cholesky factors are slow on CPU; symmetry holds by construction,
the innovation variance is at least ``jitter`` + the measurement noise (> 0), and no square
root or factorisation is taken: there is nothing that can give NaN.

Noise follows Deep SORT and BoT-SORT: standard deviations proportional to the box size,
weights ``std_weight_position`` (1/20) and ``std_weight_velocity`` (1/160). In "xyah" every
axis but the aspect scales with the height h and the aspect has fixed deviations
(``std_aspect*``); in "xywh" cx and w scale with the width, cy and h with the height, so a
box that a frame border cuts (its width shrinking, its height not) keeps a filter whose
horizontal and vertical uncertainty each follow their own extent. Sizes are floored at
``min_height`` inside the noise model, so zero-size boxes still get positive noise.
"""

from dataclasses import dataclass, fields

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

# chi2.ppf(0.95, df) for df = 1..9 (as in Deep SORT); index by degrees of freedom.
CHI2INV95 = {1: 3.8415, 2: 5.9915, 3: 7.8147, 4: 9.4877, 5: 11.070, 6: 12.592, 7: 14.067,
             8: 15.507, 9: 16.919}

# Rows of the per-axis covariance [..., 3, 4].
VAR_POS, COV_POS_VEL, VAR_VEL = 0, 1, 2


@dataclass(frozen=True)
class KalmanParams:
    """Noise model; a pytree of numbers. Its leaves may be arrays that broadcast against the
    leading axes of the states (one value per stream: [S, 1] for [S, T] tracks)."""

    std_weight_position: float = 1.0 / 20
    std_weight_velocity: float = 1.0 / 160
    std_aspect: float = 1e-2          # process noise of the aspect ratio
    std_aspect_velocity: float = 1e-5
    std_aspect_measurement: float = 1e-1
    min_height: float = 1.0           # px; floor for the height (and width) in the noise model
    jitter: float = 1e-6              # added to the innovation variance
    coast_size_change: float = 0.0    # > 0: a track left without a measurement keeps a size velocity of
                                      # at most this part of its size a frame (0: off; ``update``)
    max_size_change: float = 0.0      # > 0: a measurement whose height differs from the track's by more than
                                      # this part of it updates the position only, while the filter is
                                      # sure of the height (0: off; ``update``)
    jump_noise: float = 1.0           # >= 1: such a measurement, once taken (the filter unsure), counts with
                                      # this times its size axes' measurement variance (1: as any other)


jax.tree_util.register_dataclass(KalmanParams, data_fields=[f.name for f in fields(KalmanParams)],
                                 meta_fields=[])


BOXES = ("xyah", "xywh")


def _axis_variances(x, weight, aspect_std, p, box):
    """Per-axis noise variances [..., 4] for states or measurements x [..., >= 4]: in "xyah",
    (weight * h)^2 for cx, cy, h and aspect_std^2 for a; in "xywh", (weight * w)^2 for cx, w
    and (weight * h)^2 for cy, h. Sizes floored at ``p.min_height``."""
    h = jnp.maximum(x[..., 3], p.min_height)
    if box == "xyah":
        std = weight * h
        return jnp.stack([std, std, jnp.broadcast_to(aspect_std, std.shape), std], -1) ** 2
    if box != "xywh":
        raise ValueError(f"box layout {box!r}: expected one of {BOXES}")
    w = jnp.maximum(x[..., 2], p.min_height)
    return jnp.stack([weight * w, weight * h, weight * w, weight * h], -1) ** 2


def empty(shape: tuple[int, ...]) -> tuple[Array, Array]:
    """Moments of free slots, shape (S, T): zero means [S, T, 8] and per-axis identity
    covariances [S, T, 3, 4], so that padding is always well-posed."""
    identity = np.asarray([[1.0] * 4, [0.0] * 4, [1.0] * 4], np.float32)
    # Made on the host and put on the device in one transfer: as jnp ops, each eager call would
    # compile a program of its own in every process (~0.05 s each; docs/performance.md).
    return jax.device_put((np.zeros(tuple(shape) + (8,), np.float32), np.broadcast_to(identity, tuple(shape) + (3, 4))))


def full_covariance(cov: ArrayLike) -> Array:
    """Per-axis covariance [..., 3, 4] -> the full 8x8 state covariance [..., 8, 8]."""
    pos, vel = jnp.arange(4), jnp.arange(4, 8)
    full = jnp.zeros(cov.shape[:-2] + (8, 8), jnp.result_type(cov))
    full = full.at[..., pos, pos].set(cov[..., VAR_POS, :])
    full = full.at[..., pos, vel].set(cov[..., COV_POS_VEL, :])
    full = full.at[..., vel, pos].set(cov[..., COV_POS_VEL, :])
    return full.at[..., vel, vel].set(cov[..., VAR_VEL, :])


def initiate(measurement: ArrayLike, p: KalmanParams = KalmanParams(), box: str = "xyah") -> tuple[Array, Array]:
    """New tracks from measurements [..., 4] (``box`` layout) -> mean [..., 8], cov [..., 3, 4]."""
    var_pos = _axis_variances(measurement, 2 * p.std_weight_position, p.std_aspect, p, box)
    var_vel = _axis_variances(measurement, 10 * p.std_weight_velocity, p.std_aspect_velocity, p, box)
    mean = jnp.concatenate([measurement, jnp.zeros_like(measurement)], axis=-1)
    return mean, jnp.stack([var_pos, jnp.zeros_like(var_pos), var_vel], axis=-2)


def predict(mean: ArrayLike, cov: ArrayLike, mask: ArrayLike, p: KalmanParams = KalmanParams(),
            box: str = "xyah") -> tuple[Array, Array]:
    """One frame ahead. mean [..., 8], cov [..., 3, 4], mask [...] -> (mean, cov).

    Per axis, F P F^T + Q with F = [[1, 1], [0, 1]].
    """
    q_pos = _axis_variances(mean, p.std_weight_position, p.std_aspect, p, box)
    q_vel = _axis_variances(mean, p.std_weight_velocity, p.std_aspect_velocity, p, box)
    pp, pv, vv = cov[..., VAR_POS, :], cov[..., COV_POS_VEL, :], cov[..., VAR_VEL, :]
    new_cov = jnp.stack([pp + 2 * pv + vv + q_pos, pv + vv, vv + q_vel], axis=-2)
    new_mean = jnp.concatenate([mean[..., :4] + mean[..., 4:], mean[..., 4:]], axis=-1)
    return (jnp.where(mask[..., None], new_mean, mean),
            jnp.where(mask[..., None, None], new_cov, cov))


def predict_frames(mean: ArrayLike, cov: ArrayLike, mask: ArrayLike, frames: ArrayLike | None,
                   p: KalmanParams = KalmanParams(), box: str = "xyah") -> tuple[Array, Array]:
    """``frames`` [S] (>= 1; None: 1) predictions of every track where mask [S, T]: the motion
    over the frames since each stream's last step, exactly as that many ``predict`` calls
    (the process noise follows the predicted height each frame)."""
    mean, cov = predict(mean, cov, mask, p, box)
    if frames is None:
        return mean, cov

    def another(i, mc):
        return predict(*mc, mask & (i < frames)[:, None], p, box)

    return jax.lax.fori_loop(1, jnp.max(frames), another, (mean, cov))


def warp(mean: ArrayLike, cov: ArrayLike, transform: ArrayLike, mask: ArrayLike,
         box: str = "xyah") -> tuple[Array, Array]:
    """Move tracks into the next frame's pixels: camera-motion compensation.

    mean [S, T, 8], cov [S, T, 3, 4], mask [S, T]; transform [S, 2, 3]: x' = A x + t, from the
    previous frame's pixels to this frame's (identity for a static stream).

    The centre moves by the full affine map and its velocity by A; the box scales by
    s = sqrt(|det A|) (h and its velocity, and w and its velocity in "xywh"; the aspect w/h
    of "xyah" is left alone, exact for a similarity). The covariance, A P A^T on the (cx, cy)
    blocks and s^2 P on h (and w), is kept in the per-axis form: each axis gets its exact
    marginal variances (var(cx') = a11^2 var(cx) + a12^2 var(cy), and likewise for the
    position-velocity and velocity terms) and the cx-cy correlation a rotation creates,
    a11 a21 var(cx) + a12 a22 var(cy), is dropped. It is zero without rotation and, at the roll
    of hand-held or vehicle cameras (MOT17: under 0.5 deg a frame), under 1% of the variances.
    Sums of squares times variances: the covariance stays
    symmetric and positive.
    """
    a = transform[:, None, :, :2]                                     # [S, 1, 2, 2]
    shift = transform[:, None, :, 2]                                  # [S, 1, 2]
    scale = jnp.sqrt(jnp.abs(a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]))   # [S, 1]
    centre, velocity = mean[..., 0:2], mean[..., 4:6]

    def linear(v):
        return jnp.stack([a[..., 0, 0] * v[..., 0] + a[..., 0, 1] * v[..., 1],
                          a[..., 1, 0] * v[..., 0] + a[..., 1, 1] * v[..., 1]], -1)

    third = 1.0 if box == "xyah" else scale[..., None]              # a is scale-free, w is not
    new_mean = jnp.concatenate([linear(centre) + shift, third * mean[..., 2:3], scale[..., None] * mean[..., 3:4],
                                linear(velocity), third * mean[..., 6:7], scale[..., None] * mean[..., 7:8]], -1)
    squared = (a * a)[:, :, None]                                     # [S, 1, 1, 2, 2]
    cx, cy = cov[..., 0], cov[..., 1]                                 # [S, T, 3] each
    new_cov = jnp.stack([squared[..., 0, 0] * cx + squared[..., 0, 1] * cy,
                         squared[..., 1, 0] * cx + squared[..., 1, 1] * cy,
                         (third * third) * cov[..., 2], (scale * scale)[..., None] * cov[..., 3]], -1)
    return (jnp.where(mask[..., None], new_mean, mean),
            jnp.where(mask[..., None, None], new_cov, cov))


def extrapolate(mean: ArrayLike, offsets: ArrayLike) -> Array:
    """The predicted position of every track ``offsets`` frames from its mean's time, as
    repeated ``predict`` would give it (exact: the mean moves at constant velocity).
    mean [S, T, 8], offsets [S, J] (frames, any sign) -> boxes [S, T, J, 4] (the mean's layout)."""
    return mean[..., None, :4] + offsets[:, None, :, None] * mean[..., None, 4:]


def _measurement_noise(mean, p, box):
    """R's diagonal plus the jitter [..., 4]: at least ``jitter`` > 0."""
    return _axis_variances(mean, p.std_weight_position, p.std_aspect_measurement, p, box) \
        + jnp.expand_dims(p.jitter, -1)


def project(mean: ArrayLike, cov: ArrayLike, p: KalmanParams = KalmanParams(),
            box: str = "xyah") -> tuple[Array, Array]:
    """State -> measurement space: (mean [..., 4], innovation variances [..., 4]).

    The innovation covariance H P H^T + R is diagonal in this model; these are its entries.
    """
    return mean[..., :4], cov[..., VAR_POS, :] + _measurement_noise(mean, p, box)


def update(mean: ArrayLike, cov: ArrayLike, measurement: ArrayLike, mask: ArrayLike,
           p: KalmanParams = KalmanParams(), box: str = "xyah") -> tuple[Array, Array]:
    """Correct with measurements [..., 4] (``box`` layout) where mask [...] is True.

    Per axis, with measurement noise r and innovation variance s = pp + r: gain
    K = (pp, pv) / s, x' = x + K (z - x_pos), P' = P - K s K^T, i.e. pp' = pp r / s,
    pv' = pv r / s, vv' = vv - pv^2 / s (r / s rather than 1 - pp / s: no cancellation).
    Where mask is False the track coasts: its moments stay, but with ``p.coast_size_change`` > 0
    its size velocities (of a or w, and of h) are limited to that part of its size a frame. A
    person's box changes size slowly; one that shrinks fast is mostly a partial box (a person half
    behind another, about to vanish), and carried on over the frames of an occlusion that velocity
    takes the prediction away from its person (docs/results.md, "Eighth round").

    With ``p.max_size_change`` > 0, a measurement whose height differs from the track's by more
    than that part of it updates the position axes (cx, cy) only, and the size axes coast as
    above, while the filter is sure of the height (its predicted sd under half the limit). Such a
    jump is mostly a box around two people or a partial one, not the person's size: taken in, it
    grows or shrinks the track off its person's next box. A height left coasting grows uncertain,
    so a lasting change is taken after a few frames and no track keeps a wrong size (at 0.2: the
    third such box; docs/results.md, "Ninth round"). It is taken as a measurement of its size
    ``p.jump_noise`` times as uncertain as others (variances): the track moves part of the way
    and stays unsure of its height, so that the person's own box, if the jump was a box around
    two, still passes its gate next frame (docs/results.md, "Tenth round").
    """
    pp, pv, vv = cov[..., VAR_POS, :], cov[..., COV_POS_VEL, :], cov[..., VAR_VEL, :]
    innovation = measurement - mean[..., :4]
    limit, height = p.max_size_change, jnp.maximum(mean[..., 3], p.min_height)
    jumped = (limit > 0) & (jnp.abs(innovation[..., 3]) > limit * height)
    unsure = pp[..., 3] > (0.5 * limit * height) ** 2     # the filter's own height sd above half the limit
    size_noise = jnp.where(jumped, p.jump_noise, 1.0)[..., None]
    r = _measurement_noise(mean, p, box) * jnp.concatenate([jnp.ones_like(size_noise)] * 2 + [size_noise] * 2, -1)
    s = pp + r
    new_mean = mean + jnp.concatenate([pp / s * innovation, pv / s * innovation], axis=-1)
    new_cov = jnp.stack([pp * r / s, pv * r / s, vv - pv * pv / s], axis=-2)
    size_taken = mask & (~jumped | unsure)
    axes = jnp.stack([mask, mask, size_taken, size_taken], -1)       # [..., 4]: the axes measured
    return (jnp.where(jnp.concatenate([axes, axes], -1), new_mean, _coasting(mean, p)),
            jnp.where(axes[..., None, :], new_cov, cov))


def _coasting(mean, p):
    """mean [..., 8] of tracks without a measurement: size velocities (entries 6, 7: of a or w,
    and of h) within +-``p.coast_size_change`` x the size (entries 2, 3) where that is > 0."""
    rate = jnp.expand_dims(p.coast_size_change, -1)
    bound = rate * jnp.abs(mean[..., 2:4])
    return mean.at[..., 6:8].set(jnp.where(rate > 0, jnp.clip(mean[..., 6:8], -bound, bound), mean[..., 6:8]))


def gating_distance(mean: ArrayLike, cov: ArrayLike, measurements: ArrayLike, p: KalmanParams = KalmanParams(),
                    only_position: bool = False, box: str = "xyah") -> Array:
    """Squared Mahalanobis distance of every measurement to every track.

    mean [..., T, 8], cov [..., T, 3, 4], measurements [..., D, 4] (``box`` layout) -> [..., T, D].
    With ``only_position`` only (cx, cy) count (compare against the 2-dof quantile).
    The innovation covariance is diagonal, so this is a sum over axes, written one axis at
    a time on [..., T, D] arrays (a trailing axis of 4 would make XLA:CPU loop badly).
    """
    predicted, s = project(mean, cov, p, box)
    axes = 2 if only_position else 4
    return sum((measurements[..., None, :, i] - predicted[..., :, None, i]) ** 2
               / s[..., :, None, i] for i in range(axes))
