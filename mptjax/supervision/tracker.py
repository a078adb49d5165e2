"""``Tracker``: mptjax behind roboflow ``trackers``' interface, on ``sv.Detections``."""

from __future__ import annotations

import os

import numpy as np

from mptjax import rows as row_ops
from mptjax.config import VIDEO_DEFAULTS, Config, load
from mptjax.runs.stream import Frame, StreamTracker
from mptjax.supervision.convert import from_detections, sv


class Tracker:
    """One stream tracked from the ``sv.Detections`` of any detector, a frame per ``update``.

    config: a ``Config``, a YAML file, or None: the video defaults (what ``mptjax track VIDEO``
    runs: keep detections from 0.6, start tracks from 0.8, BYTE's stage below 0.6, the
    detections' own boxes). frame_rate: the frames' rate, which life times are taken at.

    What ``update`` returns for a frame is what is known then: each detection labelled with the
    confirmed track it updated or started. The final rows (``rows``, ``finish()``) know more:
    a track's tentative frames once it is confirmed (``tracker.emit_tentative``), frames it
    missed filled once it is seen again (``tracker.fill_gaps``), and, with ``output_boxes:
    filtered``, the Kalman-corrected boxes instead of the detections'.
    """

    def __init__(self, config: Config | str | os.PathLike | None = None, frame_rate: float = 30.0):
        if frame_rate <= 0:
            raise ValueError(f"frame_rate must be > 0, got {frame_rate}")
        self.config = config if isinstance(config, Config) else load(config, defaults=VIDEO_DEFAULTS)
        self.frame_rate = float(frame_rate)
        self.reset()

    def reset(self) -> None:
        """Forget every track and start IDs and frames again from 1 (a new video or scene)."""
        self._stream = StreamTracker(self.config, [self.frame_rate])
        self._frame = 0
        self._rows: list[np.ndarray] = []

    def update(self, detections: sv.Detections, frame: np.ndarray | None = None) -> sv.Detections:
        """The next frame's detections (xyxy px, confidence; None: 1) -> the same detections, in
        their order, with ``tracker_id``: the confirmed track each belongs to, -1 for none
        (filtered out by score, unmatched, or a track not confirmed yet). frame: the BGR image
        [H, W, 3]; given, the camera's motion is estimated from it (``camera_motion``), and
        the config's appearance cues, if any, read it."""
        boxes = from_detections(detections)
        self._frame += 1
        self._rows.append(self._stream.step([Frame(self._frame, boxes[:, :4], boxes[:, 4], frame)])[0])
        ids = np.full(len(boxes), -1, int)
        ids[self._stream.kept[0]] = self._stream.tracker.detection_ids()[0]
        labelled = detections[np.arange(len(boxes))] if len(boxes) else sv.Detections.empty()
        labelled.tracker_id = ids
        return labelled

    @property
    def rows(self) -> np.ndarray:
        """The rows [K, 7] (frame, id, x, y, w, h, score; frames from 1) final so far."""
        return np.concatenate(self._rows) if self._rows else row_ops.empty()

    def finish(self) -> np.ndarray:
        """All the rows [K, 7], the held-back ones of the last frames included; ends the stream
        (``reset`` to start another)."""
        self._rows.append(self._stream.finish()[0])
        rows = self.rows
        return rows[np.lexsort((rows[:, row_ops.ID], rows[:, row_ops.FRAME]))]
