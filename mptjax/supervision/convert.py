"""``sv.Detections`` <-> mptjax's arrays: detections [D, 5] (x, y, w, h, score; px) in,
result rows [K, 7] (frame, id, x, y, w, h, score) out."""

import numpy as np

try:
    import supervision as sv
except ImportError as err:           # the optional extra
    raise ImportError("mptjax.supervision needs supervision: pip install 'mptjax[supervision]'") from err

from mptjax.rows import BOX, ID, SCORE


def from_detections(detections: "sv.Detections") -> np.ndarray:
    """sv.Detections (xyxy px; confidence, or None: all 1) -> [D, 5] float64 (x, y, w, h, score),
    what ``mptjax.Tracker.step`` and ``prefilter`` take. A box that is not finite or whose
    corners are the wrong way round is a ValueError naming its index."""
    if not isinstance(detections, sv.Detections):
        raise TypeError(f"expected sv.Detections, got {type(detections).__name__}")
    xyxy = np.asarray(detections.xyxy, np.float64).reshape(-1, 4)
    scores = np.ones(len(xyxy)) if detections.confidence is None else np.asarray(detections.confidence, np.float64)
    table = np.c_[xyxy[:, :2], xyxy[:, 2:] - xyxy[:, :2], scores.reshape(-1)]
    for bad, problem in ((~np.isfinite(table).all(axis=1), "is not finite"),
                         ((table[:, 2:4] < 0).any(axis=1), "has x_max < x_min or y_max < y_min")):
        if bad.any():
            index = int(np.argmax(bad))
            raise ValueError(f"detections[{index}] {problem}: xyxy {xyxy[index].tolist()}, "
                             f"confidence {scores[index]}")
    return table


def to_detections(rows: np.ndarray) -> "sv.Detections":
    """Result rows [K, 7] (one frame's, e.g. ``rows[rows[:, 0] == f]``) -> sv.Detections with
    xyxy, confidence (the row's score) and tracker_id (the track's ID)."""
    rows = np.asarray(rows, np.float64).reshape(-1, 7)
    box = rows[:, BOX]
    return sv.Detections(xyxy=np.c_[box[:, :2], box[:, :2] + box[:, 2:]].reshape(-1, 4),
                         confidence=rows[:, SCORE], tracker_id=rows[:, ID].astype(int))
