"""Convolutions in the forms XLA:CPU runs fastest, with the parameters of their `nn.Conv` twins.

Shared by the detectors: SSDLite pads as TensorFlow (SAME), YOLOX as PyTorch (k // 2 on
every side); both store kernels HWIO ([k, k, in, out]; depthwise [k, k, 1, C]) and a bias.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp


def same_padding(size: int, kernel: int, stride: int) -> tuple[int, int]:
    """TensorFlow's SAME padding of one axis: (low, high), the odd extra pixel going high."""
    out = -(-size // stride)
    total = max((out - 1) * stride + kernel - size, 0)
    return total // 2, total - total // 2


class DepthwiseConv(nn.Module):
    """Per-channel k x k convolution, written as a sum of k*k shifted products.

    Same parameters as `nn.Conv(feature_group_count=C)` (kernel [k, k, 1, C], bias [C]), but
    XLA:CPU runs this form an order of magnitude faster than its grouped convolution
    (docs/performance.md). `padding` None is TensorFlow's SAME; an int p pads p on every side
    (PyTorch's `padding=p`).
    """

    kernel_size: int = 3
    stride: int = 1
    padding: int | None = None

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        k, s, channels = self.kernel_size, self.stride, x.shape[-1]
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (k, k, 1, channels))
        bias = self.param("bias", nn.initializers.zeros, (channels,))
        if self.padding is None:
            (top, bottom), (left, right) = (same_padding(n, k, s) for n in x.shape[1:3])
        else:
            top = bottom = left = right = self.padding
        padded = jnp.pad(x, ((0, 0), (top, bottom), (left, right), (0, 0)))
        out_h = (x.shape[1] + top + bottom - k) // s + 1
        out_w = (x.shape[2] + left + right - k) // s + 1
        out = bias
        for i in range(k):
            for j in range(k):
                window = padded[:, i : i + (out_h - 1) * s + 1 : s, j : j + (out_w - 1) * s + 1 : s]
                out = out + window * kernel[i, j, 0]
        return out


class PointwiseConv(nn.Module):
    """1x1 convolution as a matrix product over channels (kernel [1, 1, in, out], bias [out]).

    Same parameters as `nn.Conv((1, 1))`; XLA:CPU runs the product several times faster than
    its convolution on the SSDLite and YOLOX shapes.
    """

    features: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (1, 1, x.shape[-1], self.features))
        bias = self.param("bias", nn.initializers.zeros, (self.features,))
        return jnp.einsum("bhwc,cd->bhwd", x, kernel[0, 0]) + bias
