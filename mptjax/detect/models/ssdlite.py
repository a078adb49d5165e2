"""SSDLite with a MobileNetV2 feature extractor, as Flax modules.

The layout is that of the TensorFlow Object Detection API's `ssdlite_mobilenet_v2` (depth
multiplier 1, 300x300 input, six feature maps of 19, 10, 5, 3, 2 and 1 cells), so that the
frozen pedestrian graph's constants map one to one onto these parameters
(`mptjax.detect.importers.ssdlite`). Batch norm is folded into the convolutions at import:
this is an inference model, and a folded conv is one op instead of two.

Shapes: images `[B, 300, 300, 3]` float in [-1, 1] -> box encodings `[B, A, 4]`
(ty, tx, th, tw) and class logits `[B, A, C + 1]` (background first), A = 1917.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from mptjax.detect.models.layers import DepthwiseConv, PointwiseConv

# (expansion factor, output channels, stride) of MobileNetV2's 17 inverted residual blocks.
MOBILENET_V2_BLOCKS = (
    (1, 16, 1),
    (6, 24, 2), (6, 24, 1),
    (6, 32, 2), (6, 32, 1), (6, 32, 1),
    (6, 64, 2), (6, 64, 1), (6, 64, 1), (6, 64, 1),
    (6, 96, 1), (6, 96, 1), (6, 96, 1),
    (6, 160, 2), (6, 160, 1), (6, 160, 1),
    (6, 320, 1),
)  # fmt: skip
# The SSD feature map taps the expansion of block 13 (stride 16), before its stride-2 depthwise.
FIRST_TAP_BLOCK = 13
# (1x1 bottleneck channels, output channels) of the four extra stride-2 SSDLite layers.
EXTRA_LAYERS = ((256, 512), (128, 256), (128, 256), (64, 128))


class ConvReLU6(nn.Module):
    """Convolution (batch norm folded in) then ReLU6; `depthwise` makes it per-channel."""

    features: int
    kernel: int = 1
    stride: int = 1
    depthwise: bool = False
    activate: bool = True

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        if self.depthwise:
            x = DepthwiseConv(self.kernel, self.stride, name="conv")(x)
        elif self.kernel == 1 and self.stride == 1:
            x = PointwiseConv(self.features, name="conv")(x)
        else:  # Flax's SAME is TensorFlow's: the extra row/column of padding goes low-right
            x = nn.Conv(self.features, (self.kernel, self.kernel), strides=self.stride, padding="SAME", name="conv")(x)
        return jnp.clip(x, 0.0, 6.0) if self.activate else x


class InvertedResidual(nn.Module):
    """MobileNetV2 block: 1x1 expand, 3x3 depthwise, linear 1x1 project, identity shortcut."""

    expansion: int
    features: int
    stride: int

    @nn.compact
    def __call__(self, x: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Returns (block output, expansion output); the latter is an SSD tap."""
        inputs = x
        if self.expansion != 1:
            x = ConvReLU6(x.shape[-1] * self.expansion, name="expand")(x)
        expanded = x
        x = ConvReLU6(x.shape[-1], 3, self.stride, depthwise=True, name="depthwise")(x)
        x = ConvReLU6(self.features, activate=False, name="project")(x)
        if self.stride == 1 and inputs.shape[-1] == self.features:
            x = x + inputs
        return x, expanded


class MobileNetV2Features(nn.Module):
    """MobileNetV2 plus the SSDLite extra layers: the six feature maps SSD predicts from."""

    @nn.compact
    def __call__(self, x: jax.Array) -> list[jax.Array]:
        x = ConvReLU6(32, 3, 2, name="Conv")(x)
        maps = []
        for index, (expansion, features, stride) in enumerate(MOBILENET_V2_BLOCKS):
            x, expanded = InvertedResidual(expansion, features, stride, name=f"block_{index}")(x)
            if index == FIRST_TAP_BLOCK:
                maps.append(expanded)
        x = ConvReLU6(1280, name="Conv_1")(x)
        maps.append(x)
        for index, (bottleneck, features) in enumerate(EXTRA_LAYERS):
            x = ConvReLU6(bottleneck, name=f"extra_{index}_1x1")(x)
            x = ConvReLU6(bottleneck, 3, 2, depthwise=True, name=f"extra_{index}_depthwise")(x)
            x = ConvReLU6(features, name=f"extra_{index}_3x3")(x)
            maps.append(x)
        return maps


class SeparablePredictor(nn.Module):
    """SSDLite's predictor: 3x3 depthwise conv + ReLU6, then a 1x1 conv to `A * width` values."""

    anchors: int
    width: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        """[B, H, W, C] -> [B, H * W * anchors, width], anchors fastest within a cell."""
        x = ConvReLU6(x.shape[-1], 3, depthwise=True, name="depthwise")(x)
        x = PointwiseConv(self.anchors * self.width, name="conv")(x)
        return x.reshape(x.shape[0], -1, self.width)


class SSDLite(nn.Module):
    """SSDLite-MobileNetV2: images in [-1, 1] -> (box encodings [B, A, 4], logits [B, A, C+1])."""

    num_classes: int = 1
    anchors_per_map: Sequence[int] = (3, 6, 6, 6, 6, 6)

    @nn.compact
    def __call__(self, images: jax.Array) -> tuple[jax.Array, jax.Array]:
        maps = MobileNetV2Features(name="features")(images)
        boxes, logits = [], []
        for index, (feature_map, anchors) in enumerate(zip(maps, self.anchors_per_map, strict=True)):
            boxes.append(SeparablePredictor(anchors, 4, name=f"box_{index}")(feature_map))
            logits.append(SeparablePredictor(anchors, self.num_classes + 1, name=f"class_{index}")(feature_map))
        return jnp.concatenate(boxes, axis=1), jnp.concatenate(logits, axis=1)
