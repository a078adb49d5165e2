"""Box encoding relative to anchors (the Faster R-CNN / SSD box coder), as pure functions.

Boxes are `[..., 4]` (ymin, xmin, ymax, xmax), in any one unit shared by boxes and anchors
(normalised for SSD, pixels for Faster R-CNN). Codes are (ty, tx, th, tw) multiplied by
`scales`; the TensorFlow Object Detection API uses (10, 10, 5, 5) for SSD.
"""

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

# Keeps log() and division finite for degenerate boxes, as the TF API's coder does.
EPSILON = 1e-8


def _centre_size(boxes):
    h = boxes[..., 2] - boxes[..., 0]
    w = boxes[..., 3] - boxes[..., 1]
    return boxes[..., 0] + h / 2, boxes[..., 1] + w / 2, h, w


def encode(boxes: ArrayLike, anchors: ArrayLike, scales: tuple[float, ...] = (10.0, 10.0, 5.0, 5.0)) -> Array:
    """boxes, anchors [..., 4] yxyx -> codes [..., 4]."""
    yc, xc, h, w = _centre_size(boxes)
    yca, xca, ha, wa = _centre_size(anchors)
    ha, wa, h, w = ha + EPSILON, wa + EPSILON, h + EPSILON, w + EPSILON
    codes = jnp.stack([(yc - yca) / ha, (xc - xca) / wa, jnp.log(h / ha), jnp.log(w / wa)], axis=-1)
    return codes * jnp.asarray(scales, codes.dtype)


def decode(codes: ArrayLike, anchors: ArrayLike, scales: tuple[float, ...] = (10.0, 10.0, 5.0, 5.0)) -> Array:
    """codes [..., 4], anchors [..., 4] yxyx -> boxes [..., 4] yxyx."""
    ty, tx, th, tw = (codes[..., i] / scales[i] for i in range(4))
    yca, xca, ha, wa = _centre_size(anchors)
    h, w = jnp.exp(th) * ha, jnp.exp(tw) * wa
    yc, xc = ty * ha + yca, tx * wa + xca
    return jnp.stack([yc - h / 2, xc - w / 2, yc + h / 2, xc + w / 2], axis=-1)
