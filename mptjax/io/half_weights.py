"""Weight files: a network's variables as float16 msgpack with a metadata dict (half the
size of float32). The trainers write them; the detector and the re-ID net read them."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np
from flax import serialization

from mptjax.io.atomic import write_bytes


def save_half_weights(path: Path, variables: dict, meta: dict):
    """Variables (any pytree of arrays) and `meta` (JSON-like) -> `path`, atomically."""
    half = jax.tree.map(lambda a: np.asarray(a, np.float16), variables)
    write_bytes(path, serialization.msgpack_serialize({"variables": half, "meta": meta}))


def load_half_weights(path: Path) -> tuple[dict, dict]:
    """-> (float32 variables, metadata) of a `save_half_weights` file."""
    payload = serialization.msgpack_restore(Path(path).read_bytes())
    return jax.tree.map(lambda a: np.asarray(a, np.float32), payload["variables"]), payload["meta"]
