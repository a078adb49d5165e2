"""Appearance of every detection of a sequence, from its frames: re-ID features and cues.

`describe_detections` runs once per sequence before tracking, like Deep SORT's feature
generation, and returns one row per detection: the re-ID feature (128) and/or the hand-made
cue vector (`core.cues.CUE_DIM`), in that order. Detections the tracker will not see (below
the score threshold) get zero rows and cost nothing.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TextIO

import jax.numpy as jnp
import numpy as np

from mptjax.appearance.crops import extract_crops
from mptjax.appearance.reid import embed_uint8
from mptjax.core import cues
from mptjax.core.arrays import padded_size
from mptjax.errors import UserError
from mptjax.io.frames import FrameSource
from mptjax.io.half_weights import load_half_weights
from mptjax.io.progress import Progress

BUILTIN_WEIGHTS = Path(__file__).parent / "weights" / "reid_pets09.msgpack"


class AppearanceError(UserError, ValueError):
    """Appearance asked for but not computable (no frames, missing weights)."""


def reid_variables(name: str) -> dict:
    """`builtin` or a path to a reid.msgpack -> the network's variables."""
    path = BUILTIN_WEIGHTS if name == "builtin" else Path(name)
    if not path.is_file():
        raise AppearanceError(f"re-ID weights not found: {path}"
                              + (" (train them with `mptjax train-reid`)" if name != "builtin" else ""))
    variables, _ = load_half_weights(path)
    return variables


def describe_detections(source: FrameSource, frames: np.ndarray, tlwh: np.ndarray, wanted: np.ndarray,
                        first: int, last: int, variables: dict | None, with_cues: bool,
                        timing: dict | None = None, progress: TextIO | None = None) -> np.ndarray:
    """Rows [N, F + C] for detections (frames [N], tlwh [N, 4], wanted [N] bool).

    F = 128 with `variables` (re-ID weights), else 0; C = CUE_DIM with `with_cues`, else 0;
    each frame's through ``describe_frame``.
    """
    width = (128 if variables is not None else 0) + (cues.CUE_DIM if with_cues else 0)
    out = np.zeros((len(frames), width), np.float32)
    spent = 0.0
    shown = Progress(f"appearance of {source.name}", last - first + 1, progress)
    for number, image in source.frames(first, last):
        shown.update(number - first + 1)
        rows = np.flatnonzero((frames == number) & wanted)
        if len(rows) == 0:
            continue
        start = time.perf_counter()
        out[rows] = describe_frame(image, tlwh[rows], variables, with_cues)
        spent += time.perf_counter() - start
    shown.close()
    if timing is not None:
        timing["embed_s"] = timing.get("embed_s", 0.0) + spent
    return out


def describe_frame(image: np.ndarray, tlwh: np.ndarray, variables: dict | None, with_cues: bool) -> np.ndarray:
    """Rows [N, F + C] for one frame's detections: image [H, W, 3] BGR uint8, tlwh [N, 4] px
    (F, C as ``describe_detections``'). Detections are padded to a power of two, so few
    shapes compile."""
    if not len(tlwh):
        return np.zeros((0, (128 if variables is not None else 0) + (cues.CUE_DIM if with_cues else 0)), np.float32)
    size = padded_size(len(tlwh))
    boxes = np.zeros((size, 4), np.float32)
    boxes[: len(tlwh)] = tlwh
    boxes[len(tlwh) :] = (0, 0, 1, 1)
    crops = extract_crops(image, boxes)
    parts = []
    if variables is not None:
        # the net was trained on uint8 crops: round the same way (training.reid_data._to_uint8)
        parts.append(embed_uint8(variables, jnp.clip(crops * 255.0 + 0.5, 0, 255).astype(jnp.uint8)))
    if with_cues:
        mask = jnp.arange(size) < len(tlwh)
        parts.append(cues.describe(crops, jnp.asarray(boxes), mask))
    return np.asarray(jnp.concatenate(parts, axis=1))[: len(tlwh)]
