"""Greedy non-maximum suppression with static shapes, jittable and batched by vmap.

Boxes are (ymin, xmin, ymax, xmax). Outputs are padded to `max_outputs` with a validity mask,
best score first, so that a batch of images compiles to one program.
"""

from functools import partial

import jax
import jax.numpy as jnp


def iou_one_to_many(box, boxes):
    """box [4], boxes [N, 4] (yxyx, corners in any order) -> [N] IoU; 0 where an area is 0."""
    def corners(b):
        return jnp.minimum(b[..., 0], b[..., 2]), jnp.minimum(b[..., 1], b[..., 3]), \
            jnp.maximum(b[..., 0], b[..., 2]), jnp.maximum(b[..., 1], b[..., 3])

    y0, x0, y1, x1 = corners(box)
    ys0, xs0, ys1, xs1 = corners(boxes)
    inter = jnp.maximum(jnp.minimum(y1, ys1) - jnp.maximum(y0, ys0), 0.0) * \
        jnp.maximum(jnp.minimum(x1, xs1) - jnp.maximum(x0, xs0), 0.0)
    union = (y1 - y0) * (x1 - x0) + (ys1 - ys0) * (xs1 - xs0) - inter
    return jnp.where(union > 0.0, inter / jnp.where(union > 0.0, union, 1.0), 0.0)


@partial(jax.jit, static_argnames=("max_outputs",))
def non_max_suppression(boxes, scores, max_outputs, iou_threshold, score_threshold):
    """One image: boxes [N, 4], scores [N] -> (indices [K] int32, valid [K] bool), K = max_outputs.

    Repeatedly keeps the best remaining box whose score is above `score_threshold` and drops
    every remaining box that overlaps it with IoU > `iou_threshold` (TensorFlow's rule).
    """
    remaining = jnp.where(scores > score_threshold, scores, -jnp.inf)

    def keep_best(remaining, _):
        best = jnp.argmax(remaining)
        valid = remaining[best] > -jnp.inf
        drop = (iou_one_to_many(boxes[best], boxes) > iou_threshold) | (jnp.arange(len(boxes)) == best)
        remaining = jnp.where(valid & drop, -jnp.inf, remaining)
        return remaining, (best.astype(jnp.int32), valid)

    _, (indices, valid) = jax.lax.scan(keep_best, remaining, None, length=max_outputs)
    return indices, valid


def batched_nms(boxes, scores, max_outputs, iou_threshold, score_threshold):
    """boxes [B, N, 4], scores [B, N] -> (indices [B, K], valid [B, K])."""
    return jax.vmap(non_max_suppression, in_axes=(0, 0, None, None, None))(
        boxes, scores, max_outputs, iou_threshold, score_threshold
    )
