"""Box formats and IoU, as pure array functions (work on NumPy and JAX arrays alike).

Formats, all in pixels:
  tlwh: (left, top, width, height)           -- MOTChallenge files
  xyxy: (left, top, right, bottom)
  xyah: (centre x, centre y, width / height, height) -- the Kalman filter's measurement
"""

import jax.numpy as jnp

# Heights and widths below this are treated as this, so that aspect ratios stay finite.
MIN_SIZE = 1e-3


def tlwh_to_xyah(tlwh):
    """[..., 4] tlwh -> [..., 4] xyah."""
    x, y, w, h = (tlwh[..., i] for i in range(4))
    h_safe = jnp.maximum(h, MIN_SIZE)
    return jnp.stack([x + w / 2, y + h / 2, w / h_safe, h], axis=-1)


def xyah_to_tlwh(xyah):
    """[..., 4] xyah -> [..., 4] tlwh."""
    cx, cy, a, h = (xyah[..., i] for i in range(4))
    w = a * h
    return jnp.stack([cx - w / 2, cy - h / 2, w, h], axis=-1)


def tlwh_to_xyxy(tlwh):
    """[..., 4] tlwh -> [..., 4] xyxy."""
    return jnp.concatenate([tlwh[..., :2], tlwh[..., :2] + tlwh[..., 2:4]], axis=-1)


def iou_matrix(a_tlwh, b_tlwh):
    """Pairwise IoU. a: [..., N, 4], b: [..., M, 4] (tlwh) -> [..., N, M] in [0, 1].

    Boxes with no area have IoU 0 with everything (never NaN).
    """
    a = tlwh_to_xyxy(a_tlwh)[..., :, None, :]
    b = tlwh_to_xyxy(b_tlwh)[..., None, :, :]
    iw = jnp.maximum(jnp.minimum(a[..., 2], b[..., 2]) - jnp.maximum(a[..., 0], b[..., 0]), 0.0)
    ih = jnp.maximum(jnp.minimum(a[..., 3], b[..., 3]) - jnp.maximum(a[..., 1], b[..., 1]), 0.0)
    inter = iw * ih
    area_a = jnp.maximum(a[..., 2] - a[..., 0], 0.0) * jnp.maximum(a[..., 3] - a[..., 1], 0.0)
    area_b = jnp.maximum(b[..., 2] - b[..., 0], 0.0) * jnp.maximum(b[..., 3] - b[..., 1], 0.0)
    union = area_a + area_b - inter
    return jnp.where(union > 0, inter / jnp.where(union > 0, union, 1.0), 0.0)
