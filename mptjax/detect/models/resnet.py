"""ResNet backbones as small Flax modules (He et al. 2016), for the Faster R-CNN detector.

The chapter picks a 30-layer ResNet for speed and gives only its depth. We read ResNet-30 as
ResNet-34 less two basic blocks in the third stage, `[3, 4, 4, 3]`: 1 stem conv + 2 x 14 block
convs + the classifier layer = 30, as ResNet-34 counts 34. Deeper variants are the paper's
(bottleneck blocks from 50 on), for the chapter's Table 3 timing experiment.

Shortcuts are identities where shapes match (the chapter's Eq. 1, y = F(x) + x) and 1x1
projections where stride or width change (Eq. 2, y = F(x) + W_s x). Images are NHWC floats.
"""

from __future__ import annotations

import flax.linen as nn
import jax
from jax import Array
from jax.typing import ArrayLike

# depth -> (block kind, blocks per stage)
DEPTHS = {
    18: ("basic", (2, 2, 2, 2)),
    30: ("basic", (3, 4, 4, 3)),
    34: ("basic", (3, 4, 6, 3)),
    50: ("bottleneck", (3, 4, 6, 3)),
    101: ("bottleneck", (3, 4, 23, 3)),
    152: ("bottleneck", (3, 8, 36, 3)),
}


class ConvBN(nn.Module):
    """Conv (no bias) + batch norm (+ ReLU): batch statistics in training, running ones after."""

    features: int
    kernel: int = 3
    stride: int = 1
    dilation: int = 1
    relu: bool = True

    @nn.compact
    def __call__(self, x: jax.Array, train: bool) -> jax.Array:
        x = nn.Conv(self.features, (self.kernel, self.kernel), (self.stride, self.stride),
                    padding="SAME", kernel_dilation=self.dilation, use_bias=False)(x)
        x = nn.BatchNorm(use_running_average=not train, momentum=0.9, epsilon=1e-5)(x)
        return nn.relu(x) if self.relu else x


class BasicBlock(nn.Module):
    """Two 3x3 convs; output width = `features`."""

    features: int
    stride: int = 1
    dilation: int = 1

    @nn.compact
    def __call__(self, x: ArrayLike, train: bool) -> Array:
        y = ConvBN(self.features, 3, self.stride, self.dilation)(x, train)
        y = ConvBN(self.features, 3, 1, self.dilation, relu=False)(y, train)
        return nn.relu(y + shortcut(x, self.features, self.stride, train))


class BottleneckBlock(nn.Module):
    """1x1 reduce, 3x3, 1x1 expand (x4); output width = 4 * `features`."""

    features: int
    stride: int = 1
    dilation: int = 1

    @nn.compact
    def __call__(self, x: ArrayLike, train: bool) -> Array:
        y = ConvBN(self.features, 1)(x, train)
        y = ConvBN(self.features, 3, self.stride, self.dilation)(y, train)
        y = ConvBN(self.features * 4, 1, relu=False)(y, train)
        return nn.relu(y + shortcut(x, self.features * 4, self.stride, train))


def shortcut(x: ArrayLike, features: int, stride: int, train: bool) -> Array:
    """Identity when shapes match (Eq. 1), else a strided 1x1 projection (Eq. 2)."""
    if stride == 1 and x.shape[-1] == features:
        return x
    return ConvBN(features, 1, stride, relu=False)(x, train)


class ResNet(nn.Module):
    """Feature extractor: stem (7x7/2 conv, 3x3/2 max-pool) and four stages, no classifier.

    `width` scales every stage's channels (64, 128, 256, 512 at 1.0). With `output_stride` 16
    the last stage keeps stride 16 and dilates its convs by 2 instead (as DeepLab does), so all
    layers work on the map that the detector's RPN and RoI pooling read.
    Input [B, H, W, 3] -> features [B, ceil(H / s), ceil(W / s), C], s = output_stride.
    """

    depth: int = 30
    width: float = 1.0
    output_stride: int = 16

    @property
    def out_channels(self) -> int:
        kind, _ = DEPTHS[self.depth]
        return self._stage_width(3) * (4 if kind == "bottleneck" else 1)

    def _stage_width(self, i: int) -> int:
        return max(8, round(64 * 2**i * self.width))

    @nn.compact
    def __call__(self, x: jax.Array, train: bool = False) -> jax.Array:
        if self.depth not in DEPTHS:
            raise ValueError(f"ResNet depth {self.depth}: choose from {sorted(DEPTHS)}")
        if self.output_stride not in (16, 32):
            raise ValueError(f"output_stride {self.output_stride}: 16 or 32")
        kind, stages = DEPTHS[self.depth]
        block = BasicBlock if kind == "basic" else BottleneckBlock
        x = ConvBN(self._stage_width(0), 7, 2)(x, train)
        x = nn.max_pool(x, (3, 3), (2, 2), padding="SAME")
        for i, blocks in enumerate(stages):
            dilated = i == 3 and self.output_stride == 16
            stride = 1 if i == 0 or dilated else 2
            for j in range(blocks):
                x = block(self._stage_width(i), stride if j == 0 else 1, 2 if dilated else 1)(x, train)
        return x

