"""Image preprocessing as jitted functions: channel order, TensorFlow's legacy resize, scaling."""

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike


def _resize_axis(x, size, axis):
    """Linear resample of one axis to `size` samples, TF1 `resize_bilinear` style.

    Output sample i reads input position i * (in / out) (no half-pixel offset,
    `align_corners=False`), clamped at the last sample: what frozen TF1 graphs do.
    """
    n = x.shape[axis]
    pos = jnp.arange(size, dtype=jnp.float32) * jnp.float32(n / size)
    low = jnp.floor(pos).astype(jnp.int32)
    high = jnp.minimum(low + 1, n - 1)
    frac = pos - low
    shape = [1] * x.ndim
    shape[axis] = size
    frac = frac.reshape(shape)
    a, b = jnp.take(x, low, axis=axis), jnp.take(x, high, axis=axis)
    return a + (b - a) * frac


def resize_bilinear_tf1(images: ArrayLike, height: int, width: int) -> Array:
    """images [B, H, W, C] float32 -> [B, height, width, C] (columns first, then rows, as TF)."""
    return _resize_axis(_resize_axis(images, width, 2), height, 1)


def to_model_input(images: ArrayLike, height: int, width: int, bgr: bool) -> Array:
    """uint8 images [B, H, W, 3] -> float32 [B, height, width, 3] RGB in [-1, 1]."""
    x = images.astype(jnp.float32)
    if bgr:
        x = x[..., ::-1]
    x = resize_bilinear_tf1(x, height, width)
    return x * (2.0 / 255.0) - 1.0
