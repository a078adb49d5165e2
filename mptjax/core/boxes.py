"""Box formats, IoU and greedy NMS: the one box module of tracker, detectors and prefilter.

Formats, all in pixels:
  tlwh: (left, top, width, height)           -- MOTChallenge files
  xyxy: (left, top, right, bottom)            -- corners; (top, left, bottom, right) works too
  xyah: (centre x, centre y, width / height, height) -- Deep SORT's Kalman measurement
  cxywh: (centre x, centre y, width, height)          -- BoT-SORT's Kalman measurement

The IoU functions take NumPy arrays (and then compute in NumPy, on the host) or JAX arrays
(traceable inside jit). The scorer keeps its own TrackEval-exact copy (``eval.data.box_iou``).
"""

import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

# Heights and widths below this are treated as this, so that aspect ratios stay finite.
MIN_SIZE = 1e-3


def _namespace(*arrays):
    """NumPy when every array is a NumPy array (host code), else jax.numpy."""
    return np if all(isinstance(a, np.ndarray) for a in arrays) else jnp


def tlwh_to_xyah(tlwh: ArrayLike) -> Array:
    """[..., 4] tlwh -> [..., 4] xyah."""
    x, y, w, h = (tlwh[..., i] for i in range(4))
    h_safe = jnp.maximum(h, MIN_SIZE)
    return jnp.stack([x + w / 2, y + h / 2, w / h_safe, h], axis=-1)


def xyah_to_tlwh(xyah: ArrayLike) -> Array:
    """[..., 4] xyah -> [..., 4] tlwh."""
    cx, cy, a, h = (xyah[..., i] for i in range(4))
    w = a * h
    return jnp.stack([cx - w / 2, cy - h / 2, w, h], axis=-1)


def tlwh_to_cxywh(tlwh: ArrayLike) -> Array:
    """[..., 4] tlwh -> [..., 4] cxywh."""
    return jnp.concatenate([tlwh[..., :2] + tlwh[..., 2:4] / 2, tlwh[..., 2:4]], axis=-1)


def cxywh_to_tlwh(cxywh: ArrayLike) -> Array:
    """[..., 4] cxywh -> [..., 4] tlwh."""
    return jnp.concatenate([cxywh[..., :2] - cxywh[..., 2:4] / 2, cxywh[..., 2:4]], axis=-1)


def tlwh_to_xyxy(tlwh: ArrayLike) -> ArrayLike:
    """[..., 4] tlwh -> [..., 4] xyxy."""
    xp = _namespace(tlwh)
    return xp.concatenate([tlwh[..., :2], tlwh[..., :2] + tlwh[..., 2:4]], axis=-1)


def corner_iou(a: ArrayLike, b: ArrayLike) -> ArrayLike:
    """Pairwise IoU of corner boxes. a: [..., N, 4], b: [..., M, 4] -> [..., N, M] in [0, 1].

    Both in the same corner order (xyxy, or yxyx: the formula is symmetric in the axes).
    Boxes with no area have IoU 0 with everything (never NaN).
    """
    xp = _namespace(a, b)
    a, b = a[..., :, None, :], b[..., None, :, :]
    extent = lambda lo, hi: xp.maximum(hi - lo, 0.0)
    inter = extent(xp.maximum(a[..., 0], b[..., 0]), xp.minimum(a[..., 2], b[..., 2])) * \
        extent(xp.maximum(a[..., 1], b[..., 1]), xp.minimum(a[..., 3], b[..., 3]))
    area_a = extent(a[..., 0], a[..., 2]) * extent(a[..., 1], a[..., 3])
    area_b = extent(b[..., 0], b[..., 2]) * extent(b[..., 1], b[..., 3])
    union = area_a + area_b - inter
    return xp.where(union > 0, inter / xp.where(union > 0, union, 1.0), 0.0)


def buffered(tlwh: ArrayLike, buffer: ArrayLike) -> Array:
    """Boxes [..., 4] tlwh grown by ``buffer`` times their width and height on every side
    (C-BIoU's buffered box: two boxes that a fast or irregular move left apart still overlap).
    buffer broadcasts against the leading axes ([..., ] or one value); 0 leaves them as they are."""
    b = jnp.expand_dims(buffer, -1)
    return jnp.concatenate([tlwh[..., :2] - b * tlwh[..., 2:4], (1 + 2 * b) * tlwh[..., 2:4]], axis=-1)


def iou_matrix(a_tlwh: ArrayLike, b_tlwh: ArrayLike) -> ArrayLike:
    """Pairwise IoU. a: [..., N, 4], b: [..., M, 4] (tlwh) -> [..., N, M] in [0, 1]."""
    return corner_iou(tlwh_to_xyxy(a_tlwh), tlwh_to_xyxy(b_tlwh))


def greedy_nms(tlwh: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Host greedy NMS. tlwh [D, 4] (NumPy), scores [D] -> kept indices, best score first.

    A box is dropped when its IoU with a kept, higher-scoring box exceeds ``iou_threshold``.
    (The detectors' jitted, static-shape NMS is ``detect.nms``.)
    """
    order = np.argsort(-scores, kind="stable")
    iou = iou_matrix(tlwh[order], tlwh[order])
    keep = np.ones(len(order), bool)
    for i in range(len(order)):
        if keep[i]:
            keep[i + 1:] &= iou[i, i + 1:] <= iou_threshold
    return order[keep]
