"""The detection prefilter: which input detections the tracker sees (score, size, NMS)."""

from dataclasses import dataclass

import numpy as np

from mptjax.core.boxes import greedy_nms
from mptjax.core.terms import on


@dataclass(frozen=True)
class DetectionsParams:
    """The config's ``detections`` section."""

    min_confidence: float = 0.75  # drop detections scoring below this
    min_height: float = 0.0       # px; drop smaller boxes
    nms_iou: float = 1.0          # greedy NMS at this IoU (1.0: off)
    # ByteTrack's low-score stage (BYTE): detections scoring in [low_confidence, min_confidence)
    # are kept too, matched last by IoU to tracks still unmatched, and never start a track.
    low_confidence: float = 0.1   # 0: off (ByteTrack: 0.1)
    # BoT-SORT's new-track threshold: detections scoring in [min_confidence, birth_confidence)
    # are matched like any other but never start a track. Off for det.txt input: its scores come
    # from any detector, on any scale (the video defaults set it for our detectors' scores).
    birth_confidence: float = 0.0  # at or below min_confidence: off (any kept detection may start one)

    @property
    def lowest_kept(self) -> float:
        """The lowest score a kept detection may have (BYTE's low threshold when it is on)."""
        return self.low_confidence if on(self.low_confidence) else self.min_confidence

    @property
    def high_confidence(self) -> float | None:
        """With BYTE on, the score below which a detection is a low-score one; else None."""
        return self.min_confidence if on(self.low_confidence) else None

    @property
    def births_from(self) -> float | None:
        """With a birth threshold above min_confidence, the score a detection needs to start a
        track; else None (every ordinary detection kept may)."""
        return self.birth_confidence if self.birth_confidence > self.min_confidence else None


def prefilter(dets: np.ndarray, params: DetectionsParams) -> tuple[np.ndarray, np.ndarray]:
    """One frame's dets [D, 5] (x, y, w, h, score) -> (kept rows [K, 5], their indices into ``dets``)."""
    idx = prefilter_frames(dets, np.array([0, len(dets)]), params)
    return dets[idx], idx


def prefilter_frames(dets: np.ndarray, offsets: np.ndarray, params: DetectionsParams) -> np.ndarray:
    """``prefilter`` for a whole sequence at once: dets [N, 5] (x, y, w, h, score) in frame
    order, offsets [L + 1] (frame f's rows are ``offsets[f-1]:offsets[f]``) -> the kept rows'
    indices into dets [K], ascending: score and size row by row, NMS within each frame.
    Rows outside frames 1..L are never kept."""
    keep = (dets[:, 4] >= params.lowest_kept) & (dets[:, 3] >= params.min_height)
    keep[:offsets[0]] = keep[offsets[-1]:] = False
    idx = np.flatnonzero(keep)
    if params.nms_iou >= 1.0:
        return idx
    bounds = np.searchsorted(idx, offsets)
    frames = [idx[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    return np.concatenate([part if len(part) < 2 else
                           part[np.sort(greedy_nms(dets[part, :4], dets[part, 4], params.nms_iou))]
                           for part in frames] or [idx[:0]])
