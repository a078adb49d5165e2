"""A frame's detections and features in, checked and packed into the padded device arrays."""

from typing import NamedTuple

import numpy as np

from mptjax.core.arrays import padded_size

# Detections are padded to a power of two at least this big (few shapes, few compilations).
MIN_DETECTION_SLOTS = 8


class StackedDetections(NamedTuple):
    """All streams' detections of one frame, stacked."""

    rows: np.ndarray       # [N, 5] float64 (x, y, w, h, score; px)
    counts: np.ndarray     # [S] int32: rows per stream
    first_row: np.ndarray  # [S]: each stream's first row in ``rows``


class DeviceInputs(NamedTuple):
    """What the jitted step takes for one frame's detections."""

    det_tlwh: np.ndarray           # [S, D, 4] float32 px, zero padding
    features: np.ndarray | None    # [S, D, F + C] float32 (re-ID made unit norm), or None
    low: np.ndarray | None         # [S, D] bool: low-score detections (BYTE), or None
    unborn: np.ndarray | None = None  # [S, D] bool: detections that may not start a track, or None
    scores: np.ndarray | None = None  # [S, D] float32 scores (0 padding), where the costs fuse them, or None


class DetectedFrame(NamedTuple):
    """One tracker step's inputs, as ``Tracker.step`` takes them (the device-resident loop
    takes a run of them)."""

    detections: list                  # S arrays [D_s, 5] (x, y, w, h, score; px)
    features: list | None = None      # S arrays [D_s, F + C], or None
    active: np.ndarray | None = None  # [S] bool: streams that have this step (None: all)
    frames: np.ndarray | None = None  # [S] int >= 1: frames since each stream's last step (None: 1)
    warps: np.ndarray | None = None   # [S, 2, 3]: the camera's motion since then (None: static)


def stack_detections(detections: list) -> StackedDetections:
    """S arrays [D_s, 5] (an empty one may have any shape) -> ``StackedDetections``; a wrong
    shape, a non-finite value or a negative size is an error naming the stream and row."""
    arrays = [np.asarray(d, np.float64) for d in detections]
    for stream, a in enumerate(arrays):
        if a.size and (a.ndim != 2 or a.shape[1] != 5):
            raise ValueError(f"stream {stream}: detections (x, y, w, h, score) must be [D, 5], "
                             f"got shape {a.shape}")
    rows = [a.reshape(-1, 5) for a in arrays]
    counts = np.array([len(r) for r in rows], np.int32)
    if len(rows) == 1:
        dets = rows[0]                # one stream: no copy
    else:
        dets = np.concatenate(rows) if rows else np.zeros((0, 5))
    _check_detections(dets, counts)
    return StackedDetections(dets, counts, counts.cumsum() - counts)


def _first_bad(bad, counts):
    """bad [N] bool over stacked rows -> (stream, row within it) of the first True."""
    row = int(np.argmax(bad))
    stream = int(np.searchsorted(np.cumsum(counts), row, side="right"))
    return stream, row - int(np.sum(counts[:stream]))


def _check_detections(dets, counts):
    """Stacked detections [N, 5] (x, y, w, h, score): finite, no negative sizes."""
    if (dets[:, 2:4] >= 0).all() and np.isfinite(dets).all():
        return
    for bad, problem in ((~np.isfinite(dets).all(axis=1), "is not finite"),
                         ((dets[:, 2:4] < 0).any(axis=1), "has a negative width or height")):
        if bad.any():
            stream, row = _first_bad(bad, counts)
            raise ValueError(f"stream {stream}: detection {row} {problem}: "
                             f"{dets[np.argmax(bad)].tolist()}")


def pack(stacked: StackedDetections, features: list | None, feature_dim: int, cue_dim: int,
         high_confidence: float | np.ndarray | None, births_from: float | np.ndarray | None = None,
         with_scores: bool = False) -> DeviceInputs:
    """Stacked detections and their features (S arrays [D_s, F + C], or None) -> padded
    ``DeviceInputs`` for S = len(counts) streams.

    Re-ID features are made unit norm; features are checked in float32, as the device
    gets them. high_confidence: detections scoring below it are low-score ones (BYTE);
    births_from: those scoring below it may not start a track; each one value, or one per
    stream [S] (-inf: none is), or None (the mask is None)."""
    dets, counts, first_row = stacked
    num_streams = len(counts)
    size = padded_size(counts.max(), minimum=MIN_DETECTION_SLOTS)
    # Stacked row i of stream s goes to padded row s * size + (i - first row of s).
    target = np.arange(len(dets))
    if num_streams > 1:
        target += (np.arange(num_streams) * size - first_row).repeat(counts)
    det_tlwh = np.zeros((num_streams, size, 4), np.float32)
    det_tlwh.reshape(-1, 4)[target] = dets[:, :4]

    def scored_below(threshold):      # [S, D] bool, False on padding; None for no threshold
        if threshold is None:
            return None
        below = np.zeros((num_streams, size), bool)
        below.reshape(-1)[target] = dets[:, 4] < (threshold if np.ndim(threshold) == 0 else
                                                  np.repeat(threshold, counts))
        return below

    low, unborn = scored_below(high_confidence), scored_below(births_from)
    scores = None
    if with_scores:
        scores = np.zeros((num_streams, size), np.float32)
        scores.reshape(-1)[target] = dets[:, 4]
    width = feature_dim + cue_dim
    if not width:
        return DeviceInputs(det_tlwh, None, low, unborn, scores)
    if len(features) != num_streams:
        raise ValueError(f"expected features for {num_streams} streams, got {len(features)}")
    rows = []
    for s, (f, n) in enumerate(zip(features, counts, strict=True)):
        f = np.asarray(f, np.float32)
        if f.shape != (n, width) and not (n == 0 and f.size == 0):
            raise ValueError(f"stream {s}: features must be [{n}, {width}] "
                             f"(one row per detection), got shape {f.shape}")
        rows.append(f.reshape(n, width))
    rows = np.concatenate(rows)
    bad = ~np.isfinite(rows).all(axis=1)
    if bad.any():
        s, row = _first_bad(bad, counts)
        raise ValueError(f"stream {s}: features of detection {row} are not finite")
    embedding = rows[:, :feature_dim]
    norm = np.linalg.norm(embedding, axis=1, keepdims=True)
    padded = np.zeros((num_streams, size, width), np.float32)
    flat = padded.reshape(-1, width)
    flat[target, :feature_dim] = embedding / np.maximum(norm, 1e-12)
    flat[target, feature_dim:] = rows[:, feature_dim:]
    return DeviceInputs(det_tlwh, padded, low, unborn, scores)
