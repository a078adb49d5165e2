"""Running a detector over a frame source and caching the result as a MOTChallenge det.txt."""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from mptjax.detect.detector import Detector
from mptjax.io.atomic import write_text
from mptjax.io.frames import FrameSource


def detect_frames(detector: Detector, source: FrameSource, first: int = 1, last: int | None = None,
                  batch_size: int = 8, timing: dict | None = None,
                  every: int = 1) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Yields (frame number, tlwh [N, 4] px, scores [N]) for frames first, first + every, ...,
    detecting in batches.

    `timing`, if given, accumulates seconds under "decode" and "detect", counts "frames"
    detected and records the "last_frame" decoded.
    """
    timing = {} if timing is None else timing

    def decoded():
        for number, image in source.frames(first, last):
            timing["last_frame"] = number
            if (number - first) % every == 0:
                yield number, image

    frames = decoded()
    while True:
        start = time.perf_counter()
        chunk = list(itertools.islice(frames, batch_size))
        decoded_at = time.perf_counter()
        if not chunk:
            return
        found = detector([image for _, image in chunk])
        timing["decode"] = timing.get("decode", 0.0) + decoded_at - start
        timing["detect"] = timing.get("detect", 0.0) + time.perf_counter() - decoded_at
        timing["frames"] = timing.get("frames", 0) + len(chunk)
        for b, (number, _) in enumerate(chunk):
            tlwh, scores, _ = found.tlwh(b)
            yield number, tlwh, scores


def det_lines(number: int, tlwh: np.ndarray, scores: np.ndarray) -> list[str]:
    """MOTChallenge det.txt lines `frame,-1,x,y,w,h,score,-1,-1,-1` of one frame."""
    return [f"{number},-1,{x:.2f},{y:.2f},{w:.2f},{h:.2f},{s:.5f},-1,-1,-1\n"
            for (x, y, w, h), s in zip(tlwh.tolist(), scores.tolist(), strict=True)]


def write_det_file(path: Path, rows: Iterator[tuple[int, np.ndarray, np.ndarray]], min_score: float = 0.0) -> int:
    """Writes all frames' detections scoring >= min_score atomically; returns the line count.

    Ctrl-C or an error while detecting still writes the frames done so far (then re-raises),
    so a long run is never lost half-way nor left as a half-written file.
    """
    lines: list[str] = []
    frames = 0
    try:
        for number, tlwh, scores in rows:
            keep = scores >= min_score
            lines += det_lines(number, tlwh[keep], scores[keep])
            frames += 1
    finally:
        if frames:  # a source that yields no frame at all leaves no file behind
            write_text(path, "".join(lines))
    return len(lines)
