"""Detecting a sequence: a detector over a frame source, as a ``MotSequence`` to track (what
``mptjax track VIDEO`` does) or as a MOTChallenge det.txt; partial results kept on failure."""

from __future__ import annotations

import dataclasses
import itertools
import queue
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TextIO

import numpy as np

from mptjax.detect.detector import Detector
from mptjax.detect.scene_scale import SceneScale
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
    input_scale: float | str = "auto"      # yolox: frames scaled by this before detecting ("auto": per scene)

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


@dataclasses.dataclass
class DetectionTiming:
    """Where a detection pass's time went, and how far it got."""

    decode: float = 0.0              # seconds waiting for decoded frames (the pipeline's loss)
    decoding: float = 0.0            # seconds the read-ahead thread spent decoding them
    detect: float = 0.0              # seconds in the detector
    frames: int = 0                  # frames detected
    last_frame: int | None = None    # the last frame decoded (passed over ones included)
    interrupted: bool = False        # Ctrl-C stopped the pass early
    input_scale: float | None = None  # the scale chosen for the scene (``--input-scale auto``)

    def record(self) -> dict:
        """The run record's form: seconds and frames, and where an interrupted pass stopped."""
        out = {"decode": self.decode, "decoding": self.decoding, "detect": self.detect, "frames": self.frames}
        if self.interrupted:
            out["interrupted_at_frame"] = self.last_frame
        if self.input_scale is not None:
            out["input_scale"] = self.input_scale
        return out


def detect_frames(detector: Detector, source: FrameSource, first: int = 1, last: int | None = None,
                  batch_size: int = 8, timing: DetectionTiming | None = None, every: int = 1,
                  motion: FrameMotion | None = None) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Yields (frame number, tlwh [N, 4] px, scores [N]) for frames first, first + every, ...,
    detecting in batches.

    The frames are decoded ahead on a thread while the detector runs (frames in between passed
    over without their pixels), and `motion`, if given, gets each detected frame with its
    people masked out (``FrameMotion.add``) on a second thread while the next batch is
    detected: the camera's motion from one detected frame to the next, with no second decode.
    Both threads only move work off the detector's path: the results are those of doing it in
    turn. With every > 1 a ``SceneScale`` detector first chooses its scale on the first
    batch_size consecutive frames (``_choose_scale``). `timing`, if given, accumulates the pass's
    ``DetectionTiming``.
    """
    timing = DetectionTiming() if timing is None else timing
    previous = [first - every]                  # the last frame given to ``motion``
    if every > 1:
        _choose_scale(detector, source, first, last, batch_size, timing)

    def decoded():          # on the thread, timed there (the detector waits only for what it lags)
        frames = iter(source.frames(first, last, every))
        while True:
            start = time.perf_counter()
            item = next(frames, None)
            if item is None:
                return
            number, image = item
            small = motion.shrink(image) if motion is not None and image is not None else None
            timing.decoding += time.perf_counter() - start
            yield number, image, small

    def to_detect(items):   # here: the frames to detect, counting those passed over
        for number, image, small in items:
            timing.last_frame = number
            if image is not None:
                yield number, image, small

    def follow(chunk, detected):
        for number, _, small in chunk:
            motion.add(small, detected[number][0], number - previous[0] if previous[0] >= first else 1)
            previous[0] = number

    with ReadAhead(decoded(), 2 * batch_size * every) as items, ThreadPoolExecutor(1, "camera motion") as worker:
        frames, following = to_detect(items), None
        while True:
            start = time.perf_counter()
            chunk = list(itertools.islice(frames, batch_size))
            decoded_at = time.perf_counter()
            if not chunk:
                break
            found = detector([image for _, image, _ in chunk])
            timing.decode += decoded_at - start
            timing.detect += time.perf_counter() - decoded_at
            timing.frames += len(chunk)
            detected = {number: found.tlwh(b)[:2] for b, (number, _, _) in enumerate(chunk)}
            if motion is not None:
                if following is not None:
                    following.result()
                following = worker.submit(follow, chunk, detected)
            yield from ((number, tlwh, scores) for number, (tlwh, scores) in detected.items())
        if following is not None:
            following.result()
    if motion is not None and (timing.last_frame or 0) > previous[0] >= first:
        motion.pass_over(timing.last_frame - previous[0])


def _choose_scale(detector: Detector, source: FrameSource, first: int, last: int | None, batch_size: int,
                  timing: DetectionTiming) -> None:
    """A scene's ``--input-scale auto`` chosen on its first ``batch_size`` consecutive frames, the
    first batch of a pass over every frame, for a pass over every n-th: so that it gets the same
    scale, and its frames the same detections (spread over n times as many frames, a first batch
    of another scene's people would choose another scale where the median is near a step)."""
    if not isinstance(detector, SceneScale) or detector.chosen is not None:
        return
    end = first + batch_size - 1 if last is None else min(last, first + batch_size - 1)
    start = time.perf_counter()
    images = [image for _, image in source.frames(first, end)]
    if not images:                  # nothing in the range: the pass says so, naming it
        return
    decoded_at = time.perf_counter()
    detector.choose(images)
    timing.decode += decoded_at - start           # the detector waited for these frames
    timing.detect += time.perf_counter() - decoded_at


class ReadAhead:
    """An iterator's items produced on a thread, up to ``depth`` ahead of the consumer; its
    errors are raised in the consumer, in order. A context manager (leaving stops the thread)."""

    _END = object()

    def __init__(self, items, depth: int):
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._fill, args=(items,), name="decode ahead", daemon=True)

    def _fill(self, items):
        try:
            for item in items:
                if self._stop.is_set():
                    return
                self._put((item, None))
        except BaseException as error:      # handed to the consumer, raised there
            self._put((None, error))
            return
        self._put((self._END, None))

    def _put(self, entry):
        while not self._stop.is_set():
            try:
                self._queue.put(entry, timeout=0.1)
                return
            except queue.Full:
                continue

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(timeout=10.0)

    def __iter__(self):
        return self

    def __next__(self):
        item, error = self._queue.get()
        if error is not None:
            raise error
        if item is self._END:
            self._queue.put((self._END, None))    # later calls end too
            raise StopIteration
        return item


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
                      detect_every: int = 1, batch_size: int = 8, timing: DetectionTiming | None = None,
                      progress: TextIO | None = None,
                      camera_motion: CameraMotionParams | None = None) -> MotSequence:
    """A MotSequence whose detections come from `detector` on `source`'s frames first,
    first + detect_every, ... (the tracker then steps once per detected frame).

    timing: optional ``DetectionTiming`` to accumulate; when Ctrl-C stopped the detection early
    it says so (``interrupted``): the sequence then ends at the last frame detected, so that
    what was done is still tracked and written.
    progress: optional stream for a line every 25 detected frames with frames per second.
    camera_motion: estimate the camera's motion from the frames as they are decoded (the
    sequence's ``camera_motion``), unless None or its source is "none" or "file".
    """
    timing = DetectionTiming() if timing is None else timing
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
                shown.update(len(numbers))
                if stop.requested and len(numbers) == timing.frames:   # a whole batch is in: stop here
                    timing.interrupted, timing.last_frame = True, number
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
    length = timing.last_frame
    info = mot.SeqInfo(source.name, source.frame_rate(), length)
    return MotSequence(source.name, info, so_far(), None, first, length, source, detect_every,
                       motion.result() if motion is not None else None)


def detected_sequences(sources: list, frames: tuple[int, int | None] | None, video: str | None,
                       spec: DetectorSpec, out_dir: Path, progress: TextIO | None = None,
                       camera_motion: CameraMotionParams | None = None) -> tuple[list[MotSequence], dict]:
    """Sequences from a detector run over each source's frames, and each one's
    ``DetectionTiming`` by name; the detections are kept as OUT/<name>.det.txt (OUT/<name>.partial.det.txt, the
    frames done, when the detector fails part-way). camera_motion: as ``detected_sequence``'s."""
    from mptjax.detect import load_detector
    from mptjax.detect.scene_scale import chosen_scale

    if spec.every < 1:
        raise SequenceError(f"--detect-every {spec.every}: must be >= 1")
    opened = [open_source(src, video=video) for src in sources]   # bad sources first, then weights
    names = [source.name for source in opened]
    if len(set(names)) != len(names):     # known now, before any frame is detected
        raise SequenceError(f"two sources share a name: {names}; each names its result files "
                            "(OUT/<name>.txt): rename or link one")
    detector = load_detector(spec.name, tiles=spec.tiles, batch_size=spec.batch, weights=spec.weights,
                             input_scale=spec.input_scale)
    first, last = frames or (1, None)
    seqs, timings = [], {}
    for src, source in zip(sources, opened, strict=True):
        if isinstance(detector, SceneScale):          # each scene chooses its own scale
            detector = detector.for_scene()
        timing = DetectionTiming()
        try:
            seq = detected_sequence(source, detector, first, last, spec.every, spec.batch, timing, progress,
                                    camera_motion)
            timing.input_scale = chosen_scale(detector)
        except DetectionFailed as failure:
            if not len(failure.done.frames):
                raise
            kept = Path(out_dir) / f"{source.name}.partial.det.txt"
            write_detections(kept, failure.done)
            raise SequenceError(f"{failure}; the detections made so far are kept in {kept}") from failure
        gt = Path(src) / "gt" / "gt.txt"
        seqs.append(dataclasses.replace(seq, gt_path=gt if gt.is_file() else None))
        write_detections(Path(out_dir) / f"{seq.name}.det.txt", seq.detections)
        timings[seq.name] = timing
    return seqs, timings

