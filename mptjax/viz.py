"""Annotated video: boxes, IDs and trails of the last seconds of each trajectory.

The video is written to a temporary file beside the target and renamed when complete, so a
crash or Ctrl-C never leaves a truncated video behind.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import TextIO

import cv2
import numpy as np

from mptjax.io.atomic import WriteFailed, temporary
from mptjax.io.frames import FrameSource, FrameSourceError
from mptjax.io.progress import Progress


def colour_of(track_id: int) -> tuple[int, int, int]:
    """A stable, well-separated BGR colour per ID (golden-ratio hues)."""
    hue = int((track_id * 0.618033988749895 % 1.0) * 180)
    bgr = cv2.cvtColor(np.uint8([[[hue, 220, 255]]]), cv2.COLOR_HSV2BGR)[0, 0]
    return int(bgr[0]), int(bgr[1]), int(bgr[2])


def draw_frame(image: np.ndarray, rows: np.ndarray, history: np.ndarray, number: int) -> np.ndarray:
    """Draws this frame's rows [K, 7] (boxes + IDs) and trails of `history` rows (bottom centres
    of earlier frames) onto a copy of the BGR image."""
    out = image.copy()
    for track_id in np.unique(history[:, 1]).astype(int):
        trail = history[history[:, 1] == track_id]
        points = np.c_[trail[:, 2] + trail[:, 4] / 2, trail[:, 3] + trail[:, 5]].astype(np.int32)
        cv2.polylines(out, [points], False, colour_of(track_id), 2, cv2.LINE_AA)
    for _, track_id, x, y, w, h, _score in rows:
        colour = colour_of(int(track_id))
        cv2.rectangle(out, (int(x), int(y)), (int(x + w), int(y + h)), colour, 2)
        cv2.putText(out, str(int(track_id)), (int(x), max(int(y) - 4, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                    colour, 2, cv2.LINE_AA)
    cv2.putText(out, f"frame {number}", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
    return out


def _check_complete(tmp: str, path: Path, written: int) -> None:
    """OpenCV's writer reports nothing when a write fails (a full disk, a file size limit): read
    the finished file back and refuse it, as a ``WriteFailed``, unless it holds every frame."""
    capture = cv2.VideoCapture(tmp)
    found = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else 0
    capture.release()
    if found != written:
        raise WriteFailed(errno.EIO, f"{path}: not written: the video holds {found} of its {written} frames "
                          "(is the disk full?); nothing was kept")


def write_annotated_video(path: Path, source: FrameSource, rows: np.ndarray, first: int, last: int,
                          trail_seconds: float = 2.0, progress: TextIO | None = None) -> int:
    """Writes frames first..last with `rows` drawn on them as an MJPG AVI; returns frames written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fps = source.frame_rate()
    trail = max(1, round(trail_seconds * fps))
    fd, tmp = temporary(path)
    os.close(fd)
    writer, written = None, 0
    shown = Progress(f"writing {path.name}", last - first + 1, progress)
    try:
        for number, image in source.frames(first, last):
            if writer is None:
                h, w = image.shape[:2]
                writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
                if not writer.isOpened():
                    raise FrameSourceError(f"{path}: OpenCV cannot write an MJPG video here")
            now = rows[rows[:, 0] == number]
            past = rows[(rows[:, 0] <= number) & (rows[:, 0] > number - trail)]
            writer.write(draw_frame(image, now, past, number))
            written += 1
            shown.update(written)
        shown.close()
        if writer is not None:
            writer.release()
            writer = None
        _check_complete(tmp, path, written)
        os.replace(tmp, path)
    finally:
        if writer is not None:
            writer.release()
        Path(tmp).unlink(missing_ok=True)
    return written
