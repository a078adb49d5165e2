"""YOLOX (Megvii, Apache-2.0) as Flax modules: CSPDarknet, PAFPN and the decoupled head.

One module builds every size through its depth and width multipliers and the depthwise
switch (`SIZES`). Module names follow the official PyTorch code (`backbone.backbone.dark3.1
.conv1`, `head.cls_preds.0`; a list index `i` becomes `_i`), so that a checkpoint maps onto
the parameters by name and an ONNX export by each convolution's place in the graph
(`mptjax.detect.importers.yolox`). Batch norm is folded into each convolution at import: this
is an inference model.

Shapes: images `[B, H, W, 3]` float32, BGR 0-255 (no normalisation; H, W multiples of 32)
-> `[B, N, 5 + C]`, N = sum over strides 8, 16, 32 of (H / s)(W / s), cells row-major per
level: raw box values (dx, dy, log w, log h), objectness and C class scores (both sigmoid),
exactly the official export's `output` (`decode_in_inference=False`).
"""

from __future__ import annotations

import dataclasses
import math

import flax.linen as nn
import jax
import jax.numpy as jnp

from mptjax.detect.models.layers import DepthwiseConv, PointwiseConv

STRIDES = (8, 16, 32)
# Official model sizes: (depth multiplier, width multiplier, depthwise convolutions).
SIZES = {
    "nano": (0.33, 0.25, True),
    "tiny": (0.33, 0.375, False),
    "s": (0.33, 0.50, False),
    "m": (0.67, 0.75, False),
    "l": (1.0, 1.0, False),
    "x": (1.33, 1.25, False),
}
BN_EPS = 1e-3  # YOLOX sets every BatchNorm2d's eps to 1e-3 (`init_yolo`)


@dataclasses.dataclass(frozen=True)
class YOLOXSpec:
    """What fixes the architecture: a named size and the number of classes."""

    size: str = "nano"
    num_classes: int = 80

    def __post_init__(self):
        if self.size not in SIZES:
            raise ValueError(f"YOLOX size {self.size!r}: choose from {', '.join(SIZES)}")
        if self.num_classes < 1:
            raise ValueError(f"YOLOX num_classes {self.num_classes}: need >= 1")

    @property
    def depth(self) -> float:
        return SIZES[self.size][0]

    @property
    def width(self) -> float:
        return SIZES[self.size][1]

    @property
    def depthwise(self) -> bool:
        return SIZES[self.size][2]

    def channels(self, base: int) -> int:
        return int(base * self.width)

    def repeats(self, base: int) -> int:
        return max(round(base * self.depth), 1)


def silu(x: jax.Array) -> jax.Array:
    """x * sigmoid(x), as x / (1 + exp(-x)): the same to float32 rounding (<= 1e-6 here), and
    XLA:CPU runs it about twice as fast as `jax.nn.silu`; SiLU after every convolution is a
    large part of YOLOX's time on a CPU."""
    return x / (1.0 + jnp.exp(-x))


class BaseConv(nn.Module):
    """Convolution (batch norm folded in) then SiLU; padding k // 2 as PyTorch's YOLOX."""

    features: int
    kernel: int = 1
    stride: int = 1
    groups: int = 1  # 1, or the input channels (depthwise)

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        pad = self.kernel // 2
        if self.groups > 1:
            x = DepthwiseConv(self.kernel, self.stride, pad, name="conv")(x)
        elif self.kernel == 1 and self.stride == 1:
            x = PointwiseConv(self.features, name="conv")(x)
        else:
            x = nn.Conv(self.features, (self.kernel, self.kernel), self.stride, padding=((pad, pad), (pad, pad)),
                        name="conv")(x)
        return silu(x)


class DWConv(nn.Module):
    """Depthwise k x k then pointwise 1x1 (YOLOX's `DWConv`), each with SiLU."""

    features: int
    kernel: int = 3
    stride: int = 1

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        x = BaseConv(x.shape[-1], self.kernel, self.stride, groups=x.shape[-1], name="dconv")(x)
        return BaseConv(self.features, name="pconv")(x)


def conv3(features: int, stride: int, depthwise: bool, name: str) -> nn.Module:
    """YOLOX's `Conv`: a 3x3 BaseConv, or DWConv in the depthwise sizes."""
    return DWConv(features, 3, stride, name=name) if depthwise else BaseConv(features, 3, stride, name=name)


class Bottleneck(nn.Module):
    """1x1 then 3x3, with an identity shortcut when asked and the shapes allow."""

    features: int
    shortcut: bool
    depthwise: bool

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        y = BaseConv(self.features, name="conv1")(x)  # expansion 1.0 inside a CSP layer
        y = conv3(self.features, 1, self.depthwise, "conv2")(y)
        return y + x if self.shortcut and x.shape[-1] == self.features else y


class CSPLayer(nn.Module):
    """Cross-stage partial layer: two 1x1 branches, n bottlenecks on the first, 1x1 merge."""

    features: int
    n: int
    shortcut: bool = True
    depthwise: bool = False

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        hidden = int(self.features * 0.5)
        x1 = BaseConv(hidden, name="conv1")(x)
        x2 = BaseConv(hidden, name="conv2")(x)
        for i in range(self.n):
            x1 = Bottleneck(hidden, self.shortcut, self.depthwise, name=f"m_{i}")(x1)
        return BaseConv(self.features, name="conv3")(jnp.concatenate([x1, x2], axis=-1))


def max_pool5(x: jax.Array) -> jax.Array:
    """5x5 max pool, stride 1, padded to keep the size ([B, H, W, C]), as two 1-D pools."""
    x = nn.max_pool(x, (5, 1), (1, 1), ((2, 2), (0, 0)))
    return nn.max_pool(x, (1, 5), (1, 1), ((0, 0), (2, 2)))


class SPPBottleneck(nn.Module):
    """Spatial pyramid pooling: max pools 5, 9, 13 (stride 1, same size) beside the input.

    The 9 and 13 pools are the 5 pool applied twice and three times (exact for a max with
    -inf padding), each as two 1-D pools: with XLA:CPU's 2-D windows this block took 17 ms
    an image at 576x768 (YOLOX-Nano), now 2.5 ms."""

    features: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        x = BaseConv(x.shape[-1] // 2, name="conv1")(x)
        pool5 = max_pool5(x)
        pool9 = max_pool5(pool5)
        pool13 = max_pool5(pool9)
        return BaseConv(self.features, name="conv2")(jnp.concatenate([x, pool5, pool9, pool13], axis=-1))


def focus(x: jax.Array) -> jax.Array:
    """[B, H, W, C] -> [B, H/2, W/2, 4C]: the four pixel phases, in YOLOX's channel order
    (top-left, bottom-left, top-right, bottom-right)."""
    return jnp.concatenate([x[:, ::2, ::2], x[:, 1::2, ::2], x[:, ::2, 1::2], x[:, 1::2, 1::2]], axis=-1)


class Focus(nn.Module):
    features: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        return BaseConv(self.features, 3, name="conv")(focus(x))


class CSPDarknet(nn.Module):
    """The backbone: Focus stem and four stride-2 stages -> (dark3, dark4, dark5), strides 8, 16, 32."""

    spec: YOLOXSpec

    @nn.compact
    def __call__(self, x: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        spec, dw = self.spec, self.spec.depthwise
        base, depth = spec.channels(64), spec.repeats(3)
        x = Focus(base, name="stem")(x)
        outputs = []
        for stage, (mult, n) in enumerate(((2, depth), (4, depth * 3), (8, depth * 3)), start=2):
            x = conv3(base * mult, 2, dw, f"dark{stage}_0")(x)
            x = CSPLayer(base * mult, n, depthwise=dw, name=f"dark{stage}_1")(x)
            outputs.append(x)
        x = conv3(base * 16, 2, dw, "dark5_0")(x)
        x = SPPBottleneck(base * 16, name="dark5_1")(x)
        x = CSPLayer(base * 16, depth, shortcut=False, depthwise=dw, name="dark5_2")(x)
        return outputs[1], outputs[2], x


def upsample2(x: jax.Array) -> jax.Array:
    """Nearest-neighbour x2 upsampling of [B, H, W, C]."""
    return jnp.repeat(jnp.repeat(x, 2, axis=1), 2, axis=2)


class YOLOPAFPN(nn.Module):
    """CSPDarknet and the path-aggregation neck -> features at strides 8, 16, 32."""

    spec: YOLOXSpec

    @nn.compact
    def __call__(self, images: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        spec, dw = self.spec, self.spec.depthwise
        c3, c4, c5 = spec.channels(256), spec.channels(512), spec.channels(1024)
        n = round(3 * spec.depth)
        x2, x1, x0 = CSPDarknet(spec, name="backbone")(images)
        fpn_out0 = BaseConv(c4, name="lateral_conv0")(x0)
        f_out0 = CSPLayer(c4, n, False, dw, name="C3_p4")(jnp.concatenate([upsample2(fpn_out0), x1], axis=-1))
        fpn_out1 = BaseConv(c3, name="reduce_conv1")(f_out0)
        pan_out2 = CSPLayer(c3, n, False, dw, name="C3_p3")(jnp.concatenate([upsample2(fpn_out1), x2], axis=-1))
        p_out1 = conv3(c3, 2, dw, "bu_conv2")(pan_out2)
        pan_out1 = CSPLayer(c4, n, False, dw, name="C3_n3")(jnp.concatenate([p_out1, fpn_out1], axis=-1))
        p_out0 = conv3(c4, 2, dw, "bu_conv1")(pan_out1)
        pan_out0 = CSPLayer(c5, n, False, dw, name="C3_n4")(jnp.concatenate([p_out0, fpn_out0], axis=-1))
        return pan_out2, pan_out1, pan_out0


class YOLOXHead(nn.Module):
    """Decoupled head per level: 1x1 stem, then two 3x3 convs each for classes and boxes."""

    spec: YOLOXSpec

    @nn.compact
    def __call__(self, features: list) -> jax.Array:
        spec, hidden = self.spec, self.spec.channels(256)
        outputs = []
        for k, x in enumerate(features):
            x = BaseConv(hidden, name=f"stems_{k}")(x)
            cls = x
            for j in range(2):
                cls = conv3(hidden, 1, spec.depthwise, f"cls_convs_{k}_{j}")(cls)
            cls = PointwiseConv(spec.num_classes, name=f"cls_preds_{k}")(cls)
            reg = x
            for j in range(2):
                reg = conv3(hidden, 1, spec.depthwise, f"reg_convs_{k}_{j}")(reg)
            box = PointwiseConv(4, name=f"reg_preds_{k}")(reg)
            obj = PointwiseConv(1, name=f"obj_preds_{k}")(reg)
            level = jnp.concatenate([box, jax.nn.sigmoid(obj), jax.nn.sigmoid(cls)], axis=-1)
            outputs.append(level.reshape(level.shape[0], -1, level.shape[-1]))
        return jnp.concatenate(outputs, axis=1)


class YOLOX(nn.Module):
    """images [B, H, W, 3] BGR 0-255 -> raw head output [B, N, 5 + C] (see the module docstring)."""

    spec: YOLOXSpec

    @nn.compact
    def __call__(self, images: jax.Array) -> jax.Array:
        return YOLOXHead(self.spec, name="head")(YOLOPAFPN(self.spec, name="backbone")(images))


def grid(height: int, width: int) -> tuple[jax.Array, jax.Array]:
    """Cell centres' offsets and strides of every output row for an input of H x W:
    (xy [N, 2] cells, stride [N, 1] px), in the head's row order."""
    xy, stride = [], []
    for s in STRIDES:
        ys, xs = jnp.meshgrid(jnp.arange(height // s), jnp.arange(width // s), indexing="ij")
        xy.append(jnp.stack([xs.ravel(), ys.ravel()], axis=-1).astype(jnp.float32))
        stride.append(jnp.full((xy[-1].shape[0], 1), s, jnp.float32))
    return jnp.concatenate(xy), jnp.concatenate(stride)


def decode(raw: jax.Array, height: int, width: int) -> tuple[jax.Array, jax.Array]:
    """Raw head output [B, N, 5 + C] of an H x W input -> (boxes [B, N, 4] x0, y0, x1, y1 in
    input pixels, scores [B, N, C] = objectness x class score), as YOLOX's `decode_outputs`."""
    xy, stride = grid(height, width)
    centre = (raw[..., :2] + xy) * stride
    size = jnp.exp(raw[..., 2:4]) * stride
    boxes = jnp.concatenate([centre - size / 2, centre + size / 2], axis=-1)
    return boxes, raw[..., 4:5] * raw[..., 5:]


def padded_input_size(height: int, width: int, scale: float = 1.0) -> tuple[int, int]:
    """The network input for a frame of H x W scaled by `scale`: each side rounded up to a
    multiple of 32 (the largest stride), so nothing of the frame is cut and little is padded."""
    return (math.ceil(height * scale / 32) * 32, math.ceil(width * scale / 32) * 32)
