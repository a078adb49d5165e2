"""From MOTChallenge sequence folders (detections on disk) to trajectories.

``load_sequence`` reads a folder laid out as MOTChallenge ships it (``seqinfo.ini``,
``det/det.txt``, optionally ``gt/gt.txt``); ``track_sequences`` runs them all as one batch
of streams through a single ``Tracker`` and returns each sequence's result rows.
"""

import signal
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mptjax.detections import filter_detections
from mptjax.io import mot
from mptjax.io.frames import FrameSource, FrameSourceError, open_source
from mptjax.linking import interpolate, link
from mptjax.tracker import Tracker


class SequenceError(ValueError):
    """A sequence folder that cannot be tracked; the message names the folder and file."""


class DetectionFailed(SequenceError):
    """The detector or the frame source failed part-way; `done` holds the detections of the
    frames finished before (a `mot.Detections`, possibly empty) so that they are not lost."""

    def __init__(self, message, done):
        super().__init__(message)
        self.done = done


@dataclass(frozen=True)
class MotSequence:
    name: str
    info: mot.SeqInfo
    detections: mot.Detections
    gt_path: Path | None
    first_frame: int = 1
    last_frame: int = 0          # inclusive; 0 until set from the sequence length
    images: FrameSource | None = None   # the frames (img1/ or a video), when there are any
    frame_step: int = 1          # detections every frame_step-th frame (see detected_sequence)

    @property
    def num_frames(self):
        return self.last_frame - self.first_frame + 1


def parse_frame_range(text):
    """'1-397' -> (1, 397); '301-' -> (301, None)."""
    first, sep, last = text.partition("-")
    try:
        first = int(first)
        last = int(last) if last else None
    except ValueError:
        raise SequenceError(f"--frames {text!r}: expected FIRST-LAST, e.g. 1-397") from None
    if not sep or first < 1 or (last is not None and last < first):
        raise SequenceError(f"--frames {text!r}: expected FIRST-LAST with 1 <= FIRST <= LAST")
    return first, last


def load_sequence(seq_dir, frames=None, detections=None, video=None):
    """Read a MOTChallenge sequence folder.

    frames: optional (first, last) to track a part of the sequence (last None: to the end).
    detections: optional path to a det file other than ``SEQ_DIR/det/det.txt``.
    video: the sequence's frames as a video, for folders without ``img1/`` (appearance).
    """
    seq_dir = Path(seq_dir)
    if not seq_dir.is_dir():
        raise SequenceError(f"{seq_dir}: no such sequence folder")
    ini = seq_dir / "seqinfo.ini"
    if not ini.is_file():
        raise SequenceError(f"{seq_dir}: no seqinfo.ini (is this a MOTChallenge sequence folder?)")
    info = mot.read_seqinfo(ini)
    det_path = Path(detections) if detections else seq_dir / "det" / "det.txt"
    if not det_path.is_file():
        raise SequenceError(f"{seq_dir}: no detections at {det_path}")
    dets = mot.read_detections(det_path)
    if len(dets) and dets.frames.max() > info.length:
        raise SequenceError(f"{det_path}: detections for frame {dets.frames.max()}, but "
                            f"{ini} says seqLength={info.length}")
    first, last = frames or (1, None)
    last = info.length if last is None else min(last, info.length)
    if first > last:
        raise SequenceError(f"{seq_dir}: frames {first}-{last} are outside 1-{info.length}")
    gt = seq_dir / "gt" / "gt.txt"
    try:
        images = open_source(seq_dir, video=video)
    except FrameSourceError:
        if video is not None:
            raise
        images = None   # motion-only tracking needs no frames
    return MotSequence(info.name or seq_dir.name, info, dets, gt if gt.is_file() else None,
                       first, last, images)


@dataclass
class Timing:
    frames: int = 0          # stream-frames processed
    steps: int = 0           # tracker steps (each advances all streams)
    tracker_s: float = 0.0   # time inside Tracker.step
    appearance_s: float = 0.0  # re-ID features and cues from the frames, before tracking
    interrupted: bool = False  # Ctrl-C stopped the run after ``steps`` steps

    @property
    def fps(self):
        """Stream-frames per second of tracker time."""
        return self.frames / self.tracker_s if self.tracker_s > 0 else float("nan")


def _progress(done, total, timing, stream):
    if stream is None:
        return
    every = max(1, total // 10)
    if done == total or done % every == 0 or stream.isatty():
        end = "\n" if done == total or not stream.isatty() else "\r"
        print(f"  frame {done}/{total}  {timing.fps:8.0f} stream-frames/s", end=end, file=stream)


def _collect(rows, outputs, sequences):
    """Append each stream's output rows, renumbered from tracker steps to the sequence's frames."""
    for acc, out, seq in zip(rows, outputs, sequences):
        if len(out):
            out[:, 0] = seq.first_frame + (out[:, 0] - 1) * seq.frame_step
            acc.append(out)


def fill_between_steps(rows, step):
    """Rows for the frames between a track's consecutive rows `step` frames apart, linear in
    the frame: what the output of a run that detected every `step`-th frame needs."""
    if step == 1 or len(rows) == 0:
        return rows
    rows = rows[np.lexsort((rows[:, 0], rows[:, 1]))]
    same = (rows[1:, 1] == rows[:-1, 1]) & (rows[1:, 0] - rows[:-1, 0] == step)
    pairs = np.flatnonzero(same)
    out = np.concatenate([rows, interpolate(rows[pairs], rows[pairs + 1])])
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def detected_sequence(source, detector, first=1, last=None, detect_every=1, batch_size=8, timing=None,
                      progress=None):
    """A MotSequence whose detections come from `detector` on `source`'s frames first,
    first + detect_every, ... (the tracker then steps once per detected frame).

    timing: optional dict, gets "decode" and "detect" seconds, the frames detected and, when
    Ctrl-C stopped the detection early, "interrupted": the sequence then ends at the last
    frame detected, so that what was done is still tracked and written.
    progress: optional stream for a line every 25 detected frames with frames per second.
    """
    from mptjax.detect.run import detect_frames

    timing = {} if timing is None else timing
    numbers, boxes, scores = [], [], []

    def so_far():
        if not numbers:
            return mot.Detections(np.zeros(0, int), np.zeros((0, 4)), np.zeros(0), None)
        return mot.Detections(np.concatenate(numbers), np.concatenate(boxes), np.concatenate(scores), None)

    with _StopOnInterrupt() as stop:
        try:
            for number, tlwh, score in detect_frames(detector, source, first, last, batch_size, timing,
                                                     every=detect_every):
                numbers.append(np.full(len(score), number, int))
                boxes.append(tlwh.astype(float).reshape(-1, 4))
                scores.append(score.astype(float))
                done = timing.get("frames", 0)
                if progress is not None and len(numbers) % 25 == 0:
                    fps = len(numbers) / max(timing.get("decode", 0.0) + timing.get("detect", 0.0), 1e-9)
                    print(f"  detecting {source.name}: frame {number}  {fps:.1f} frames/s", file=progress)
                if stop.requested and len(numbers) == done:   # a whole batch is in: stop here
                    timing["interrupted"] = True
                    timing["last_frame"] = number
                    break
        except Exception as error:  # any failure of the detector or the decoder: keep what is done
            reached = f"after frame {first + (len(numbers) - 1) * detect_every}" if numbers else "at the start"
            raise DetectionFailed(f"{source.name}: detection failed {reached}: {type(error).__name__}: {error}",
                                  so_far()) from error
    if not numbers:
        raise SequenceError(f"{source.name}: no frame in {first}-{last or 'the end'} could be read")
    dets = so_far()
    length = timing["last_frame"]
    info = mot.SeqInfo(source.name, source.frame_rate(), length)
    # the tracker steps over frames first, first + step, ...: the last detected one ends it
    last_step = first + (length - first) // detect_every * detect_every
    return MotSequence(source.name, info, dets, None, first, last_step, source, detect_every)


class _StopOnInterrupt:
    """While active, the first Ctrl-C only asks the loop to stop after the current frame
    (so the tracker is never left half-way through a step); a second one interrupts."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self):
        try:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        except ValueError:      # not the main thread (e.g. a worker): leave signals alone
            self._previous = None
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False


def appearance_inputs(sequences, cfg):
    """Per sequence the feature rows [N, F + C] the config asks for, or None; and (F, C).

    Re-ID features come from the det files, or from the frames with ``appearance.reid_weights``;
    cues always from the frames. A config that needs frames a sequence lacks is an error.
    """
    from mptjax.appearance import describe
    from mptjax.core.cues import CUE_DIM

    a = cfg.association
    with_cues = bool(a.cues.used())
    compute_reid = a.weight_appearance > 0 and cfg.appearance.reid_weights != ""
    file_features = a.weight_appearance > 0 and not compute_reid
    if file_features:
        missing = [s.name for s in sequences if s.detections.features is None]
        if missing:
            warnings.warn(f"association.weight_appearance > 0, but the detections of "
                          f"{', '.join(missing)} carry no features (and appearance.reid_weights is "
                          "empty): tracking without re-ID features", stacklevel=3)
            file_features = False
        dims = {s.detections.features.shape[1] for s in sequences} if file_features else set()
        if len(dims) > 1:
            raise SequenceError(f"sequences carry features of different sizes: {sorted(dims)}")
    if not (with_cues or compute_reid or file_features):
        return None, 0, 0
    if with_cues or compute_reid:
        no_frames = [s.name for s in sequences if s.images is None]
        if no_frames:
            raise SequenceError(f"this config uses appearance from frames, but {', '.join(no_frames)} "
                                "has no img1/ folder: pass --video PATH")
    variables = describe.reid_variables(cfg.appearance.reid_weights) if compute_reid else None
    rows = []
    for s in sequences:
        d = s.detections
        parts = [d.features] if file_features else []
        if with_cues or compute_reid:
            wanted = (d.scores >= cfg.detections.lowest_kept) & (d.frames >= s.first_frame) \
                & (d.frames <= s.last_frame)
            parts.append(describe.describe_detections(s.images, d.frames, d.tlwh, wanted, s.first_frame,
                                                      s.last_frame, variables, with_cues))
        rows.append(np.concatenate(parts, axis=1).astype(np.float32))
    cue_dim = CUE_DIM if with_cues else 0
    return rows, rows[0].shape[1] - cue_dim, cue_dim


def _fragment_appearance(seq, rows, cfg, ends=3):
    """{track id: (re-ID features of its last `ends` rows, of its first)} for linking, from the
    frames; None without re-ID weights in the config or without frames."""
    if not cfg.appearance.reid_weights or seq.images is None or len(rows) == 0:
        return None
    from mptjax.appearance import describe

    picked, owners = [], []
    for tid in np.unique(rows[:, 1]):
        r = rows[rows[:, 1] == tid]
        r = r[np.argsort(r[:, 0], kind="stable")]
        for part, chosen in (("end", r[-ends:]), ("start", r[:ends])):
            picked.append(chosen)
            owners += [(int(tid), part)] * len(chosen)
    picked = np.concatenate(picked)
    feats = describe.describe_detections(seq.images, picked[:, 0].astype(int), picked[:, 2:6],
                                         np.ones(len(picked), bool), int(picked[:, 0].min()),
                                         int(picked[:, 0].max()), describe.reid_variables(cfg.appearance.reid_weights),
                                         with_cues=False)
    out = {}
    for (tid, part), f in zip(owners, feats, strict=True):
        end, start = out.setdefault(tid, ([], []))
        (end if part == "end" else start).append(f)   # the re-ID net already gives unit vectors
    return {tid: (np.asarray(e), np.asarray(st)) for tid, (e, st) in out.items()}


def track_sequences(sequences, cfg, progress=sys.stderr, devices=None, appearance=None):
    """Track sequences as one batch of streams. Returns ({name: rows [N, 7]}, Timing).

    Rows are (frame, id, x, y, w, h, score) with the sequence's own frame numbers; with
    ``cfg.linking.enabled`` fragments are linked afterwards (offline). Ctrl-C stops the loop
    after the current frame and returns what was tracked so far (``Timing.interrupted``);
    a second Ctrl-C interrupts at once.
    devices: optional JAX devices to shard the streams over (see ``Tracker``).
    appearance: ``appearance_inputs``' result, when computed ahead (experiments reuse it).
    """
    began = time.perf_counter()
    features, feature_dim, cue_dim = appearance or appearance_inputs(sequences, cfg)
    appearance_s = time.perf_counter() - began
    use_features = features is not None
    byte = cfg.detections.low_confidence > 0
    tracker = Tracker(cfg.tracker, cfg.association, num_streams=len(sequences), feature_dim=feature_dim,
                      cue_dim=cue_dim, devices=devices,
                      high_confidence=cfg.detections.min_confidence if byte else None)
    offsets = [s.detections.frame_slices(s.info.length) for s in sequences]
    steps = max(-(-s.num_frames // s.frame_step) for s in sequences)
    rows = [[] for _ in sequences]
    timing = Timing(appearance_s=appearance_s)
    with _StopOnInterrupt() as stop:
        for k in range(steps):
            if stop.requested:
                timing.interrupted = True
                break
            batch, feats, active = [], [], np.zeros(len(sequences), bool)
            for i, seq in enumerate(sequences):
                frame = seq.first_frame + k * seq.frame_step
                active[i] = frame <= seq.last_frame
                sl = slice(offsets[i][frame - 1], offsets[i][frame]) if active[i] else slice(0, 0)
                d = seq.detections
                dets, kept = filter_detections(np.c_[d.tlwh[sl], d.scores[sl]], cfg.detections)
                batch.append(dets)
                feats.append(features[i][sl][kept] if use_features else None)
            start = time.perf_counter()
            out = tracker.step(batch, feats if use_features else None, active)
            timing.tracker_s += time.perf_counter() - start
            timing.steps += 1
            timing.frames += int(active.sum())
            _collect(rows, out, sequences)
            _progress(k + 1, steps, timing, progress)
    start = time.perf_counter()
    _collect(rows, tracker.finish(), sequences)
    timing.tracker_s += time.perf_counter() - start
    merged = {seq.name: fill_between_steps(np.concatenate(r) if r else np.zeros((0, 7)), seq.frame_step)
              for seq, r in zip(sequences, rows)}
    if cfg.linking.enabled:
        lk = cfg.linking
        merged = {seq.name: link(merged[seq.name], lk.max_gap, lk.max_distance, lk.max_scale, lk.fill,
                                 _fragment_appearance(seq, merged[seq.name], cfg), lk.weight_appearance,
                                 lk.max_appearance_distance)
                  for seq in sequences}
    return merged, timing
