"""One frame's matching stages, all streams at once: Deep SORT's cascade and IoU stage, then
ByteTrack's low-score stage (BYTE)."""

import numpy as np

from mptjax import assign
from mptjax.core.costs import INFEASIBLE


def used(matched: np.ndarray, shape: tuple) -> np.ndarray:
    """[S, T] matched detection indices (-1: none) -> [S, D] bool: detections taken."""
    taken = np.zeros((shape[0], shape[1] + 1), bool)   # -1 marks the spare last column
    taken[np.arange(shape[0])[:, None], matched] = True
    return taken[:, :-1]


def match(cascade: np.ndarray, iou_stage: np.ndarray, tentative: np.ndarray, confirmed: np.ndarray,
          det_mask: np.ndarray, time_since_update: np.ndarray, cascade_levels: bool = True,
          low: np.ndarray | None = None, byte_max_iou_distance: float = 0.5,
          frames: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Match tracks to detections: the cascade (or one Hungarian, without
    ``cascade_levels``) over the tracks the device gated ``cascade`` to (confirmed ones; all
    when detecting every n-th frame), then the IoU stage for the tentative tracks and the
    confirmed ones missed this frame only, both still unmatched, then --
    with ``low`` [S, D], the low-score detections -- BYTE's stage: those confirmed tracks
    still unmatched against the low-score detections, by IoU.

    cascade, iou_stage [S, T, D] costs; tentative, confirmed, time_since_update [S, T] (frames);
    det_mask [S, D]; frames [S]: frames since each stream's previous step (None: 1), so that
    "missed this frame only" means matched at the previous step.
    Returns (matched_det [S, T] (-1: none), unmatched ordinary detections [S, D] bool: the
    new tracks).
    """
    levels = time_since_update if cascade_levels else None
    high = det_mask if low is None else det_mask & ~low
    first = assign.solve_streams(cascade, cols=None if low is None else high, levels=levels)
    free_dets = high & ~used(first, det_mask.shape)
    seen_last = confirmed & (time_since_update == (1 if frames is None else frames[:, None]))
    candidates = (tentative | seen_last) & (first < 0)     # tentative ones may be matched already
    matched = first
    if candidates.any() and free_dets.any():
        second = assign.solve_streams(iou_stage, candidates, free_dets)
        matched, free_dets = np.maximum(first, second), free_dets & ~used(second, det_mask.shape)
    if low is not None and low.any():
        candidates = seen_last & (matched < 0)
        if candidates.any():
            gated = np.where(iou_stage <= byte_max_iou_distance, iou_stage, INFEASIBLE)
            matched = np.maximum(matched, assign.solve_streams(gated, candidates, det_mask & low))
    return matched, free_dets
