"""Cost terms between tracks and detections, their fusion and gating; all [..., T, D].

Every term is a pure function. Lower is better. A pair that is not allowed (outside a gate,
or padding) carries ``INFEASIBLE``, a large finite number: the Hungarian solver then treats
it as "never", and no inf or NaN can enter the host loop.
"""

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from mptjax.core.boxes import iou_matrix

INFEASIBLE = 1e5


def iou_cost(track_tlwh: ArrayLike, det_tlwh: ArrayLike) -> Array:
    """1 - IoU. track_tlwh [..., T, 4], det_tlwh [..., D, 4] -> [..., T, D] in [0, 1]."""
    return 1.0 - iou_matrix(track_tlwh, det_tlwh)


def score_fused(iou_cost: ArrayLike, det_scores: ArrayLike | None) -> Array:
    """BoT-SORT's score-fused IoU cost: 1 - IoU x score. iou_cost [S, T, D], det_scores [S, D]
    (None: iou_cost as it is)."""
    return iou_cost if det_scores is None else 1.0 - (1.0 - iou_cost) * det_scores[:, None, :]


def motion_cost(gating_d2: ArrayLike, gating_threshold: float) -> Array:
    """Squared Mahalanobis distance scaled so the gate sits at 1. [..., T, D]."""
    return gating_d2 / gating_threshold


def appearance_cost(gallery: ArrayLike, gallery_mask: ArrayLike, features: ArrayLike) -> Array:
    """Smallest cosine distance between a detection and any feature in the track's gallery.

    gallery [..., T, B, F] (unit rows), gallery_mask [..., T, B], features [..., D, F]
    (unit rows) -> [..., T, D] in [0, 2]. A track with an empty gallery costs 1 (orthogonal).
    """
    sim = jnp.einsum("...tbf,...df->...tdb", gallery, features)
    sim = jnp.where(gallery_mask[..., :, None, :], sim, -jnp.inf)
    best = jnp.max(sim, axis=-1)
    return jnp.where(jnp.isfinite(best), 1.0 - best, 1.0)


def fuse(terms: dict, weights: dict) -> Array:
    """Weighted sum of cost terms, in ``terms``' order. terms, weights: dicts keyed by term name."""
    return sum(weights[name] * term for name, term in terms.items())


def gate(cost: ArrayLike, allowed: ArrayLike) -> Array:
    """``cost`` where ``allowed`` (bool, broadcastable), else INFEASIBLE."""
    return jnp.where(allowed, cost, INFEASIBLE)


def pair_mask(track_mask: ArrayLike, det_mask: ArrayLike) -> Array:
    """[..., T] and [..., D] validity masks -> [..., T, D]."""
    return track_mask[..., :, None] & det_mask[..., None, :]
