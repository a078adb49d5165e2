"""Greedy non-maximum suppression with static shapes, jittable and batched by vmap.

Boxes are (ymin, xmin, ymax, xmax). Outputs are padded to `max_outputs` with a validity mask,
best score first, so that a batch of images compiles to one program.
"""

from functools import partial

import jax
import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from mptjax.core.boxes import corner_iou


def iou_one_to_many(box: ArrayLike, boxes: ArrayLike) -> Array:
    """box [4], boxes [N, 4] (yxyx, corners in any order) -> [N] IoU; 0 where an area is 0."""
    def corners(b):
        return jnp.stack([jnp.minimum(b[..., 0], b[..., 2]), jnp.minimum(b[..., 1], b[..., 3]),
                          jnp.maximum(b[..., 0], b[..., 2]), jnp.maximum(b[..., 1], b[..., 3])], axis=-1)

    return corner_iou(corners(box)[None], corners(boxes))[0]


@partial(jax.jit, static_argnames=("max_outputs",))
def non_max_suppression(boxes: ArrayLike, scores: ArrayLike, max_outputs: int, iou_threshold: float,
                        score_threshold: float) -> tuple[Array, Array]:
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


def batched_nms(boxes: ArrayLike, scores: ArrayLike, max_outputs: int, iou_threshold: float,
                score_threshold: float) -> tuple[Array, Array]:
    """boxes [B, N, 4], scores [B, N] -> (indices [B, K], valid [B, K])."""
    return jax.vmap(non_max_suppression, in_axes=(0, 0, None, None, None))(
        boxes, scores, max_outputs, iou_threshold, score_threshold
    )
