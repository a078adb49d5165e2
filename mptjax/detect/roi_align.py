"""RoI Align (He et al. 2017, Mask R-CNN) as a pure jitted function.

We pool with RoI Align rather than the original RoI max-pooling: it samples the feature map
bilinearly at regular points inside each bin instead of rounding box edges to cells, which
matters for people a few feature cells wide. `aligned` half-pixel convention: a feature cell
(i, j) covers input pixels [i * s, (i + 1) * s), its centre sits at (i + 0.5) * s.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike


def _bilinear(features, y, x):
    """features [H, W, C], y/x [...] in cell units (centre of cell i at i) -> [..., C].

    Points outside [-1, H] x [-1, W] read zero, as Detectron's RoIAlign; others clamp.
    """
    h, w = features.shape[:2]
    inside = (y >= -1.0) & (y <= h) & (x >= -1.0) & (x <= w)
    y, x = jnp.clip(y, 0.0, h - 1), jnp.clip(x, 0.0, w - 1)
    y0, x0 = jnp.floor(y).astype(jnp.int32), jnp.floor(x).astype(jnp.int32)
    y1, x1 = jnp.minimum(y0 + 1, h - 1), jnp.minimum(x0 + 1, w - 1)
    fy, fx = (y - y0)[..., None], (x - x0)[..., None]
    top = features[y0, x0] * (1 - fx) + features[y0, x1] * fx
    bottom = features[y1, x0] * (1 - fx) + features[y1, x1] * fx
    return jnp.where(inside[..., None], top * (1 - fy) + bottom * fy, 0.0)


@partial(jax.jit, static_argnames=("output_size", "sampling_ratio"))
def roi_align(features: ArrayLike, rois: ArrayLike, stride: float, output_size: int = 7,
              sampling_ratio: int = 2) -> Array:
    """One image: features [H, W, C], rois [R, 4] yxyx px -> pooled [R, S, S, C], S = output_size.

    Each of the S x S bins averages `sampling_ratio`^2 bilinear samples at evenly spaced points.
    """
    n = output_size * sampling_ratio
    grid = (jnp.arange(n, dtype=jnp.float32) + 0.5) / n  # sample positions in [0, 1] of the box
    box = rois / stride - 0.5  # px -> cell coordinates (cell centres at integers)
    ys = box[:, 0:1] + grid[None, :] * (box[:, 2:3] - box[:, 0:1])  # [R, n]
    xs = box[:, 1:2] + grid[None, :] * (box[:, 3:4] - box[:, 1:2])
    samples = _bilinear(features, ys[:, :, None], xs[:, None, :])  # [R, n, n, C]
    r, c = rois.shape[0], features.shape[-1]
    samples = samples.reshape(r, output_size, sampling_ratio, output_size, sampling_ratio, c)
    return samples.mean(axis=(2, 4))
