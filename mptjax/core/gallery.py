"""Deep SORT's appearance gallery: a cost term's per-track state (``core.terms.TermState``).

Each track keeps its last B re-ID features (unit rows) in a ring buffer; a detection costs the
smallest cosine distance to any of them (``costs.appearance_cost``). A new track starts an
empty gallery and writes its first feature.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from mptjax.core import costs


class Gallery(NamedTuple):
    """Per-track state [S, T, ...]."""

    features: Array   # [S, T, B, F] last B features (unit norm)
    length: Array     # [S, T] int32 features stored (<= B)
    pos: Array        # [S, T] int32 next ring-buffer slot to write

    @property
    def mask(self) -> Array:
        """[S, T, B] bool: which rows hold a feature."""
        return jnp.arange(self.features.shape[2]) < self.length[..., None]


def init(num_streams: int, capacity: int, sizes) -> Gallery | None:
    """Empty galleries of ``sizes.budget`` rows of ``sizes.feature_dim`` (``terms.StateSizes``);
    None where either is 0 (nothing to keep: the appearance term is then skipped)."""
    if sizes.budget == 0 or sizes.feature_dim == 0:
        return None
    s, t = num_streams, capacity
    return Gallery(jnp.zeros((s, t, sizes.budget, sizes.feature_dim), jnp.float32),
                   jnp.zeros((s, t), jnp.int32), jnp.zeros((s, t), jnp.int32))


def update(gallery: Gallery, seen, p=None) -> Gallery:
    """Write each matched or started slot's feature (``seen.embedding``, ``core.terms.Seen``)."""
    writes = seen.matched | seen.started
    length = jnp.where(seen.started, 0, gallery.length)
    pos = jnp.where(seen.started, 0, gallery.pos)
    budget = gallery.features.shape[2]
    slot = jax.nn.one_hot(pos, budget, dtype=bool) & writes[..., None]      # [S, T, B]
    return Gallery(jnp.where(slot[..., None], seen.embedding[..., None, :], gallery.features),
                   jnp.where(writes, jnp.minimum(length + 1, budget), length),
                   jnp.where(writes, (pos + 1) % budget, pos))


def cost(gallery: Gallery, embedding: ArrayLike) -> Array:
    """[S, T, D]: each detection's (embedding [S, D, F]) smallest cosine distance to a gallery."""
    return costs.appearance_cost(gallery.features, gallery.mask, embedding)
