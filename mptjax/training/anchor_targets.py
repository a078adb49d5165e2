"""Training targets for Faster R-CNN as pure jitted functions with static shapes (one image;
vmap for a batch).

Boxes are `[..., 4]` (ymin, xmin, ymax, xmax) px. Ground truth is padded to G boxes with a
validity mask, so every image of a batch compiles to the same program.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from mptjax.core.boxes import corner_iou
from mptjax.detect.boxcoder import encode

# Labels of anchors and RoIs: positives are 1, background 0, ignored -1.
IGNORE = -1


def label_anchors(anchors: ArrayLike, gt_boxes: ArrayLike, gt_valid: ArrayLike, positive_iou: float = 0.7,
                  negative_iou: float = 0.3) -> Array:
    """The RPN's anchor labels (Ren et al. 2015).

    anchors [A, 4], gt_boxes [G, 4], gt_valid [G] -> (labels [A] in {1, 0, -1}, matched gt [A]).
    Positive: IoU > `positive_iou` with some box, or the best anchor of a box (ties included,
    so that every box gets one); background: IoU < `negative_iou` with all boxes; else ignored.
    """
    iou = jnp.where(gt_valid[None, :], corner_iou(anchors, gt_boxes), -1.0)  # [A, G]
    best_iou = jnp.max(iou, axis=1)
    matched = jnp.argmax(iou, axis=1)
    best_of_box = jnp.max(iou, axis=0)  # [G]
    is_best = jnp.any((iou == best_of_box[None, :]) & (best_of_box[None, :] > 0.0) & gt_valid[None, :], axis=1)
    labels = jnp.where(best_iou < negative_iou, 0, IGNORE)
    labels = jnp.where((best_iou > positive_iou) | is_best, 1, labels)
    return labels.astype(jnp.int32), matched


def sample_labels(key: ArrayLike, labels: ArrayLike, size: int, positive_fraction: float) -> Array:
    """Keeps at most `size * positive_fraction` random positives and fills up to `size` with
    random background; the rest become ignored. labels [N] -> labels [N]."""
    n_pos_max = int(size * positive_fraction)
    priority = jax.random.uniform(key, labels.shape)

    def keep_top(candidates, k_max, budget):
        # The `budget` highest priorities among the candidates (budget <= k_max, traced).
        score = jnp.where(candidates, priority, -1.0)
        threshold_index = jnp.clip(budget - 1, 0, k_max - 1)
        top = jax.lax.top_k(score, k_max)[0]
        threshold = jnp.where(budget > 0, top[threshold_index], 2.0)
        return candidates & (score >= threshold)

    positives = keep_top(labels == 1, min(n_pos_max, labels.shape[0]), jnp.minimum(jnp.sum(labels == 1), n_pos_max))
    n_neg = size - jnp.sum(positives)
    negatives = keep_top(labels == 0, min(size, labels.shape[0]), jnp.minimum(jnp.sum(labels == 0), n_neg))
    return jnp.where(positives, 1, jnp.where(negatives, 0, IGNORE)).astype(jnp.int32)


def roi_targets(key: ArrayLike, rois: ArrayLike, roi_valid: ArrayLike, gt_boxes: ArrayLike, gt_classes: ArrayLike,
                gt_valid: ArrayLike, size: int, positive_fraction: float, foreground_iou: float = 0.5,
                scales: tuple[float, ...] = (10.0, 10.0, 5.0, 5.0)) -> tuple:
    """Second-stage targets: samples `size` RoIs from the proposals plus the gt boxes.

    rois [P, 4], roi_valid [P], gt_boxes [G, 4], gt_classes [G] (1..C), gt_valid [G] ->
    (rois [size, 4], classes [size] (0 = background), box codes [size, 4], weight [size] (1 for
    sampled RoIs, 0 for padding where too few candidates exist)).
    """
    candidates = jnp.concatenate([rois, gt_boxes])
    valid = jnp.concatenate([roi_valid, gt_valid])
    if len(candidates) < size:  # static: pad so that `size` RoIs can always be returned
        candidates = jnp.pad(candidates, ((0, size - len(candidates)), (0, 0)))
        valid = jnp.pad(valid, (0, size - len(valid)))
    iou = jnp.where(gt_valid[None, :], corner_iou(candidates, gt_boxes), -1.0)
    best_iou, matched = jnp.max(iou, axis=1), jnp.argmax(iou, axis=1)
    labels = jnp.where(best_iou >= foreground_iou, 1, 0)
    labels = jnp.where(valid, labels, IGNORE)
    sampled = sample_labels(key, labels, size, positive_fraction)
    # The sampled ones first (foreground before background), then padding.
    order = jnp.argsort(-(sampled + 1), stable=True)[:size]
    chosen = sampled[order]
    classes = jnp.where(chosen == 1, gt_classes[matched[order]], 0)
    codes = encode(gt_boxes[matched[order]], candidates[order], scales)
    return candidates[order], classes.astype(jnp.int32), codes, (chosen >= 0).astype(jnp.float32)
