"""Annotated video: boxes, IDs and trails of the last seconds of each trajectory.

The video is written to a temporary file beside the target and renamed when complete, so a
crash or Ctrl-C never leaves a truncated video behind.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import NamedTuple, TextIO

import cv2
import numpy as np

from mptjax.io.atomic import WriteFailed, temporary
from mptjax.io.frames import FrameSource, FrameSourceError
from mptjax.io.progress import Progress
from mptjax.outputs import counts as counting


def colour_of(track_id: int) -> tuple[int, int, int]:
    """A stable, well-separated BGR colour per ID (golden-ratio hues)."""
    hue = int((track_id * 0.618033988749895 % 1.0) * 180)
    bgr = cv2.cvtColor(np.uint8([[[hue, 220, 255]]]), cv2.COLOR_HSV2BGR)[0, 0]
    return int(bgr[0]), int(bgr[1]), int(bgr[2])


# Labels are sized for a 480-pixel-high frame and scaled with the frame's height, so that they
# read the same at 1080p as at PAL; each sits on a dark plate.
BASE_HEIGHT = 480
FONT = cv2.FONT_HERSHEY_SIMPLEX


def label_scale(height: int) -> float:
    """How much larger than at ``BASE_HEIGHT`` a frame of ``height`` pixels draws its labels."""
    return max(1.0, height / BASE_HEIGHT)


def _label(out, text, origin, colour, size, scale):
    """``text`` at ``origin`` (its bottom left, px) on a dark plate, in ``colour``."""
    font, thick = size * scale, max(1, round(2 * scale))
    (w, h), base = cv2.getTextSize(text, FONT, font, thick)
    x, y = int(origin[0]), int(max(origin[1], h + base + 2))
    pad = max(1, round(2 * scale))
    cv2.rectangle(out, (x - pad, y - h - base - pad), (x + w + pad, y + pad), (0, 0, 0), -1)
    cv2.putText(out, text, (x, y - base // 2), FONT, font, colour, thick, cv2.LINE_AA)
    return y + pad


def _legend(out, track_ids, scale):
    """A swatch and the ID of each track on the frame, top right, a line each."""
    line = round(22 * scale)
    right = out.shape[1] - round(8 * scale)
    for k, track_id in enumerate(track_ids):
        text = f"ID {track_id}"
        (w, _), _ = cv2.getTextSize(text, FONT, 0.5 * scale, max(1, round(2 * scale)))
        y = round(8 * scale) + (k + 1) * line
        swatch = round(14 * scale)
        x = right - w - swatch - round(6 * scale)
        cv2.rectangle(out, (x, y - swatch), (x + swatch, y), colour_of(track_id), -1)
        _label(out, text, (x + swatch + round(4 * scale), y), colour_of(track_id), 0.5, scale)


def draw_frame(image: np.ndarray, rows: np.ndarray, history: np.ndarray, number: int,
               legend: bool = False) -> np.ndarray:
    """Draws this frame's rows [K, 7] (boxes + IDs) and trails of `history` rows (bottom centres
    of earlier frames) onto a copy of the BGR image; with `legend`, the IDs on the frame with
    their colours, top right. Lines and labels scale with the frame's height."""
    out = image.copy()
    scale = label_scale(image.shape[0])
    width = max(2, round(2 * scale))
    for track_id in np.unique(history[:, 1]).astype(int):
        trail = history[history[:, 1] == track_id]
        points = np.c_[trail[:, 2] + trail[:, 4] / 2, trail[:, 3] + trail[:, 5]].astype(np.int32)
        cv2.polylines(out, [points], False, colour_of(track_id), width, cv2.LINE_AA)
    for _, track_id, x, y, w, h, _score in rows:
        colour = colour_of(int(track_id))
        cv2.rectangle(out, (int(x), int(y)), (int(x + w), int(y + h)), colour, width)
        _label(out, str(int(track_id)), (x, y - 4 * scale), colour, 0.5, scale)
    _label(out, f"frame {number}", (8 * scale, 24 * scale), (255, 255, 255), 0.6, scale)
    if legend:
        _legend(out, sorted(int(t) for t in np.unique(rows[:, 1])), scale)
    return out


class CountsOverlay(NamedTuple):
    """The counts drawn on each frame: every line with its in / out so far, every zone with
    the people inside it on the frame (``outputs.counts``)."""

    lines: tuple
    zones: tuple
    events: dict              # {line name: (frames [E] of its events, [E] bool: in)}
    rows: np.ndarray          # all the rows [K, 7], for who is inside on each frame

    @classmethod
    def of(cls, rows: np.ndarray, lines, zones) -> "CountsOverlay":
        events = counting.Counter(lines, ()).add(rows)
        by_line = {line.name: (np.array([e.frame for e in events if e.counter == line.name], int),
                               np.array([e.what == "in" for e in events if e.counter == line.name], bool))
                   for line in lines}
        return cls(tuple(lines), tuple(zones), by_line, rows)

    def draw(self, out: np.ndarray, number: int, scale: float) -> None:
        width, colour = max(2, round(2 * scale)), (0, 255, 255)
        for line in self.lines:
            a, b = (tuple(int(round(v)) for v in end) for end in (line.a, line.b))
            cv2.line(out, a, b, colour, width, cv2.LINE_AA)
            frames, is_in = self.events[line.name]
            so_far = frames <= number
            _label(out, f"{line.name}: in {int((is_in & so_far).sum())}, out {int((~is_in & so_far).sum())}",
                   (min(a[0], b[0]), min(a[1], b[1]) - 6 * scale), colour, 0.5, scale)
        now = self.rows[self.rows[:, 0] == number]
        for zone in self.zones:
            points = np.round(np.asarray(zone.points)).astype(np.int32)
            cv2.polylines(out, [points], True, colour, width, cv2.LINE_AA)
            inside = int(zone.inside(counting.anchors(now)).sum()) if len(now) else 0
            _label(out, f"{zone.name}: {inside} inside", (points[:, 0].min(), points[:, 1].min() - 6 * scale),
                   colour, 0.5, scale)


def _check_complete(tmp: str, path: Path, written: int) -> None:
    """OpenCV's writer reports nothing when a write fails (a full disk, a file size limit): read
    the finished file back and refuse it, as a ``WriteFailed``, unless it holds every frame."""
    capture = cv2.VideoCapture(tmp)
    found = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else 0
    capture.release()
    if found != written:
        raise WriteFailed(errno.EIO, f"{path}: not written: the video holds {found} of its {written} frames "
                          "(is the disk full?); nothing was kept")


# The annotated video's codec by the file's extension: both are in OpenCV's pip wheels (H.264
# is not). MPEG-4 Part 2 keeps the drawn frames near the source's size; MJPG is a JPEG a frame.
CODECS = {".mp4": "mp4v", ".avi": "MJPG"}


def write_annotated_video(path: Path, source: FrameSource, rows: np.ndarray, first: int, last: int,
                          trail_seconds: float = 2.0, progress: TextIO | None = None, legend: bool = False,
                          counts: CountsOverlay | None = None) -> int:
    """Writes frames first..last with `rows` drawn on them (with `legend`, the IDs on each frame
    listed with their colours; with `counts`, its lines and zones and their counts) as an MP4
    (MPEG-4) or an MJPG AVI, by `path`'s extension (``CODECS``); returns frames written."""
    path = Path(path)
    codec = CODECS[path.suffix.lower()]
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
                writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*codec), fps, (w, h))
                if not writer.isOpened():
                    raise FrameSourceError(f"{path}: OpenCV cannot write a {codec} video here")
            now = rows[rows[:, 0] == number]
            past = rows[(rows[:, 0] <= number) & (rows[:, 0] > number - trail)]
            drawn = draw_frame(image, now, past, number, legend)
            if counts is not None:
                counts.draw(drawn, number, label_scale(drawn.shape[0]))
            writer.write(drawn)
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
