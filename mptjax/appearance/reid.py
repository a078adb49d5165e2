"""The re-identification network of the chapter's Table 1 (Wojke & Bewley's cosine metric
learning net), as Flax modules.

Input `[N, 128, 64, 3]` RGB in [0, 1]; output `[N, 128]` unit-norm features:

  conv 3x3 32 -> conv 3x3 32 -> max-pool 3x3 /2 -> residual 32 -> residual 32
  -> residual 64 /2 -> residual 64 -> residual 128 /2 -> residual 128
  -> dense 128 -> batch norm -> L2 normalisation

Convolutions are followed by batch norm and ELU; residual blocks are pre-activation
(BN-ELU-conv-BN-ELU-dropout-conv) with a 1x1 projection where the shape changes.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

CROP_HEIGHT, CROP_WIDTH = 128, 64
# (channels, stride) of the six residual blocks.
RESIDUAL_BLOCKS = ((32, 1), (32, 1), (64, 2), (64, 1), (128, 2), (128, 1))
FEATURE_DIM = 128


class ResidualBlock(nn.Module):
    """Pre-activation residual block; a 1x1 projection shortcut where channels or stride change."""

    features: int
    stride: int = 1
    dropout: float = 0.4

    @nn.compact
    def __call__(self, x: jax.Array, train: bool) -> jax.Array:
        norm = lambda name: nn.BatchNorm(use_running_average=not train, momentum=0.9, name=name)
        y = nn.elu(norm("bn_1")(x))
        shortcut = x
        if self.stride != 1 or x.shape[-1] != self.features:
            shortcut = nn.Conv(self.features, (1, 1), strides=self.stride, use_bias=False, name="project")(y)
        y = nn.Conv(self.features, (3, 3), strides=self.stride, padding="SAME", use_bias=False, name="conv_1")(y)
        y = nn.elu(norm("bn_2")(y))
        y = nn.Dropout(self.dropout, deterministic=not train)(y)
        y = nn.Conv(self.features, (3, 3), padding="SAME", use_bias=False, name="conv_2")(y)
        return shortcut + y


class ReIDNet(nn.Module):
    """Crops [N, 128, 64, 3] in [0, 1] -> unit features [N, 128] (Table 1)."""

    feature_dim: int = FEATURE_DIM
    dropout: float = 0.4

    @nn.compact
    def __call__(self, crops: jax.Array, train: bool = False) -> jax.Array:
        norm = lambda name: nn.BatchNorm(use_running_average=not train, momentum=0.9, name=name)
        x = crops - 0.5
        x = nn.elu(norm("bn_conv_1")(nn.Conv(32, (3, 3), padding="SAME", use_bias=False, name="conv_1")(x)))
        x = nn.elu(norm("bn_conv_2")(nn.Conv(32, (3, 3), padding="SAME", use_bias=False, name="conv_2")(x)))
        x = nn.max_pool(x, (3, 3), strides=(2, 2), padding="SAME")
        for i, (features, stride) in enumerate(RESIDUAL_BLOCKS):
            x = ResidualBlock(features, stride, self.dropout, name=f"residual_{i + 4}")(x, train)
        x = nn.elu(norm("bn_final")(x))
        x = x.reshape(x.shape[0], -1)
        x = nn.Dropout(self.dropout, deterministic=not train)(x)
        x = nn.Dense(self.feature_dim, name="dense_10")(x)
        x = norm("bn_dense")(x)
        return x / jnp.maximum(jnp.linalg.norm(x, axis=-1, keepdims=True), 1e-12)


@jax.jit
def embed_uint8(variables: dict, crops: jax.Array) -> jax.Array:
    """uint8 RGB crops [N, 128, 64, 3] -> unit features [N, 128] (inference mode; the net
    is trained on uint8 crops scaled to [0, 1])."""
    return ReIDNet().apply(variables, crops.astype(jnp.float32) / 255.0, train=False)


def embed_crops(variables: dict, crops: np.ndarray, batch: int = 64) -> np.ndarray:
    """uint8 RGB crops [N, 128, 64, 3] -> unit features [N, 128], `batch` crops per call."""
    out = [np.asarray(embed_uint8(variables, jnp.asarray(crops[i : i + batch])))
           for i in range(0, len(crops), batch)]
    return np.concatenate(out) if out else np.zeros((0, FEATURE_DIM), np.float32)
