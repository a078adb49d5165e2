"""Batched crop extraction: boxes of a frame -> fixed-size crops, as one jitted function."""

from functools import partial

import jax
import jax.numpy as jnp

from mptjax.appearance.reid import CROP_HEIGHT, CROP_WIDTH


def _bilinear(image, ys, xs):
    """image [H, W, C]; ys [h], xs [w] float pixel centres -> [h, w, C]; edges replicated."""
    h, w = image.shape[:2]
    ys = jnp.clip(ys, 0.0, h - 1.0)
    xs = jnp.clip(xs, 0.0, w - 1.0)
    y0, x0 = jnp.floor(ys).astype(jnp.int32), jnp.floor(xs).astype(jnp.int32)
    y1, x1 = jnp.minimum(y0 + 1, h - 1), jnp.minimum(x0 + 1, w - 1)
    fy, fx = (ys - y0)[:, None, None], (xs - x0)[None, :, None]
    rows0, rows1 = image[y0], image[y1]
    top = rows0[:, x0] * (1 - fx) + rows0[:, x1] * fx
    bottom = rows1[:, x0] * (1 - fx) + rows1[:, x1] * fx
    return top * (1 - fy) + bottom * fy


@partial(jax.jit, static_argnames=("height", "width", "keep_aspect", "bgr"))
def extract_crops(frame, tlwh, height=CROP_HEIGHT, width=CROP_WIDTH, keep_aspect=True, bgr=True):
    """frame [H, W, 3] uint8; tlwh [N, 4] px -> crops [N, height, width, 3] RGB float32 in [0, 1].

    With `keep_aspect` a box is first widened or narrowed about its centre to the crop's
    aspect ratio (as Deep SORT does), so people are not stretched. Parts of a box outside
    the frame repeat the frame's edge pixels; boxes with no area give a crop of one pixel.
    """
    image = frame.astype(jnp.float32) / 255.0
    if bgr:
        image = image[..., ::-1]
    x, y, w, h = (tlwh[:, i] for i in range(4))
    if keep_aspect:
        new_w = h * (width / height)
        x, w = x + (w - new_w) / 2, new_w

    def one(x, y, w, h):
        # sample at the centres of the crop's pixels, in frame pixel coordinates
        ys = y + (jnp.arange(height) + 0.5) * (h / height) - 0.5
        xs = x + (jnp.arange(width) + 0.5) * (w / width) - 0.5
        return _bilinear(image, ys, xs)

    return jax.vmap(one)(x, y, w, h)
