"""Detecting a sequence: a detector over a frame source, as a ``MotSequence`` to track (what
``mptjax track VIDEO`` does) or as a MOTChallenge det.txt; partial results kept on failure."""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

import numpy as np

from mptjax.detect.detector import Detector
from mptjax.io import mot
from mptjax.io.atomic import write_text
from mptjax.io.camera_motion import CameraMotionParams, FrameMotion
from mptjax.io.frames import FrameSource, FrameSourceError, open_source
from mptjax.io.interrupt import StopOnInterrupt
from mptjax.io.progress import Progress
from mptjax.io.sequence import MotSequence, SequenceError


@dataclasses.dataclass(frozen=True)
class DetectorSpec:
    """Detect people in the frames instead of reading det.txt (``mptjax track --detector``)."""

    name: str = "yolox"
    tiles: tuple[int, int] | None = None   # (rows, cols) of extra tiles, or None
    every: int = 1                         # detect every n-th frame; boxes in between interpolated
    batch: int = 8
    weights: str | None = None             # yolox: an imported model; faster_rcnn: a trained file
    input_scale: float = 1.0               # yolox: frames scaled by this before detecting

    @classmethod
    def from_record(cls, record: dict) -> DetectorSpec:
        """The spec of a run record's ``detector`` entry (``dataclasses.asdict`` of one)."""
        tiles = record.get("tiles")
        return cls(**dict(record, tiles=tuple(tiles) if tiles else None))


class DetectionFailed(SequenceError):
    """The detector or the frame source failed part-way; `done` holds the detections of the
    frames finished before (a `mot.Detections`, possibly empty) so that they are not lost."""

    def __init__(self, message: str, done: mot.Detections):
        super().__init__(message)
        self.done = done


def detect_frames(detector: Detector, source: FrameSource, first: int = 1, last: int | None = None,
                  batch_size: int = 8, timing: dict | None = None, every: int = 1,
                  motion: FrameMotion | None = None) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Yields (frame number, tlwh [N, 4] px, scores [N]) for frames first, first + every, ...,
    detecting in batches.

    `timing`, if given, accumulates seconds under "decode" and "detect", counts "frames"
    detected and records the "last_frame" decoded. `motion`, if given, gets every decoded
    frame, detected or not, in order (``FrameMotion.add``), with the people of the last frame
    detected at or before it masked out: the camera's motion, with no second decode.
    """
    timing = {} if timing is None else timing
    waiting = []                         # (number, downscaled grey frame) for ``motion``
    people = np.zeros((0, 4))

    def decoded():
        for number, image in source.frames(first, last):
            timing["last_frame"] = number
            if motion is not None:
                waiting.append((number, motion.shrink(image)))
            if (number - first) % every == 0:
                yield number, image

    frames = decoded()
    while True:
        start = time.perf_counter()
        chunk = list(itertools.islice(frames, batch_size))
        decoded_at = time.perf_counter()
        if not chunk:
            for _, small in waiting if motion is not None else ():   # frames after the last detected
                motion.add(small, people)
            return
        found = detector([image for _, image in chunk])
        timing["decode"] = timing.get("decode", 0.0) + decoded_at - start
        timing["detect"] = timing.get("detect", 0.0) + time.perf_counter() - decoded_at
        timing["frames"] = timing.get("frames", 0) + len(chunk)
        detected = {number: found.tlwh(b)[:2] for b, (number, _) in enumerate(chunk)}
        if motion is not None:
            for number, small in waiting:
                people = detected[number][0] if number in detected else people
                motion.add(small, people)
            waiting.clear()
        for number, (tlwh, scores) in detected.items():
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


def detection_count(source: FrameSource, first: int, last: int | None, every: int = 1) -> int | None:
    """How many frames detecting frames first..last, every `every`-th, will take (None: unknown)."""
    length = source.length()
    end = last if length is None else min(last or length, length)
    return None if end is None else max(0, (end - first) // every + 1)


def write_detections(path: Path, dets: mot.Detections) -> None:
    """A ``mot.Detections`` as a det.txt, atomically."""
    lines = [line for f in np.unique(dets.frames) for line in
             det_lines(int(f), dets.tlwh[dets.frames == f], dets.scores[dets.frames == f])]
    write_text(path, "".join(lines))


def detected_sequence(source: FrameSource, detector: Detector, first: int = 1, last: int | None = None,
                      detect_every: int = 1, batch_size: int = 8, timing: dict | None = None,
                      progress: TextIO | None = None,
                      camera_motion: CameraMotionParams | None = None) -> MotSequence:
    """A MotSequence whose detections come from `detector` on `source`'s frames first,
    first + detect_every, ... (the tracker then steps once per detected frame).

    timing: optional dict, gets "decode" and "detect" seconds, the frames detected and, when
    Ctrl-C stopped the detection early, "interrupted": the sequence then ends at the last
    frame detected, so that what was done is still tracked and written.
    progress: optional stream for a line every 25 detected frames with frames per second.
    camera_motion: estimate the camera's motion from the frames as they are decoded (the
    sequence's ``camera_motion``), unless None or its source is "none" or "file".
    """
    timing = {} if timing is None else timing
    numbers, boxes, scores = [], [], []
    estimating = camera_motion is not None and camera_motion.source in ("auto", "frames")
    motion = FrameMotion(camera_motion, first) if estimating else None
    shown = Progress(f"detecting {source.name}", detection_count(source, first, last, detect_every), progress)

    def so_far():
        if not numbers:
            return mot.Detections(np.zeros(0, int), np.zeros((0, 4)), np.zeros(0), None)
        return mot.Detections(np.concatenate(numbers), np.concatenate(boxes), np.concatenate(scores), None)

    with StopOnInterrupt() as stop:
        try:
            for number, tlwh, score in detect_frames(detector, source, first, last, batch_size, timing,
                                                     every=detect_every, motion=motion):
                numbers.append(np.full(len(score), number, int))
                boxes.append(tlwh.astype(float).reshape(-1, 4))
                scores.append(score.astype(float))
                done = timing.get("frames", 0)
                shown.update(len(numbers))
                if stop.requested and len(numbers) == done:   # a whole batch is in: stop here
                    timing["interrupted"] = True
                    timing["last_frame"] = number
                    break
        except FrameSourceError as error:
            if not numbers:         # not a video at all: its own one-line error
                raise
            raise DetectionFailed(f"{source.name}: the frames stop being readable after frame "
                                  f"{first + (len(numbers) - 1) * detect_every}: {error}", so_far()) from None
        except Exception as error:  # any failure of the detector or the decoder: keep what is done
            reached = f"after frame {first + (len(numbers) - 1) * detect_every}" if numbers else "at the start"
            raise DetectionFailed(f"{source.name}: detection failed {reached}: {type(error).__name__}: {error}",
                                  so_far()) from error
    shown.close()
    if not numbers:
        raise SequenceError(f"{source.name}: no frame in {first}-{last or 'the end'} could be read")
    length = timing["last_frame"]
    info = mot.SeqInfo(source.name, source.frame_rate(), length)
    return MotSequence(source.name, info, so_far(), None, first, length, source, detect_every,
                       motion.result() if motion is not None else None)


def detected_sequences(sources: list, frames: tuple[int, int | None] | None, video: str | None,
                       spec: DetectorSpec, out_dir: Path, progress: TextIO | None = None,
                       camera_motion: CameraMotionParams | None = None) -> tuple[list[MotSequence], dict]:
    """Sequences from a detector run over each source's frames, and each one's detection
    timing; the detections are kept as OUT/<name>.det.txt (OUT/<name>.partial.det.txt, the
    frames done, when the detector fails part-way). camera_motion: as ``detected_sequence``'s."""
    from mptjax.detect import load_detector

    if spec.every < 1:
        raise SequenceError(f"--detect-every {spec.every}: must be >= 1")
    opened = [open_source(src, video=video) for src in sources]   # bad sources first, then weights
    detector = load_detector(spec.name, tiles=spec.tiles, batch_size=spec.batch, weights=spec.weights,
                             input_scale=spec.input_scale)
    first, last = frames or (1, None)
    seqs, timings = [], {}
    for src, source in zip(sources, opened, strict=True):
        timing = {}
        try:
            seq = detected_sequence(source, detector, first, last, spec.every, spec.batch, timing, progress,
                                    camera_motion)
        except DetectionFailed as failure:
            if not len(failure.done.frames):
                raise
            kept = Path(out_dir) / f"{source.name}.partial.det.txt"
            write_detections(kept, failure.done)
            raise SequenceError(f"{failure}; the detections made so far are kept in {kept}") from failure
        gt = Path(src) / "gt" / "gt.txt"
        seqs.append(dataclasses.replace(seq, gt_path=gt if gt.is_file() else None))
        write_detections(Path(out_dir) / f"{seq.name}.det.txt", seq.detections)
        timings[seq.name] = {k: timing.get(k, 0.0) for k in ("decode", "detect", "frames")}
        if timing.get("interrupted"):
            timings[seq.name]["interrupted_at_frame"] = timing["last_frame"]
    return seqs, timings
