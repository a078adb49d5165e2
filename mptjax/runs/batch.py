"""The tracking loop: sequences in, one batch of streams through a ``Tracker``, rows out.

``track_sequences`` steps every sequence (a ``io.sequence.MotSequence``) in lock step, one
stream each, prefiltering each frame's detections, and returns each sequence's result rows
in its own frame numbers (``rows``), linked offline when the config asks for it.
"""

import sys
import time
from dataclasses import dataclass, field
from typing import TextIO

import numpy as np

from mptjax import rows as row_ops
from mptjax.appearance.prepass import AppearanceInputs, appearance_inputs, fragment_appearance
from mptjax.config import Config, at_frame_rate
from mptjax.io.camera_motion import CameraMotion, CameraMotionParams, estimate
from mptjax.io.interrupt import StopOnInterrupt
from mptjax.io.progress import Progress
from mptjax.io.sequence import MotSequence, SequenceError
from mptjax.tracker import Tracker, TrackerProgram, resident
from mptjax.tracker.inputs import DetectedFrame
from mptjax.tracker.linking import link
from mptjax.tracker.prefilter import prefilter_frames


@dataclass
class Timing:
    """Where a tracking run's time went."""

    frames: int = 0          # stream-frames processed
    steps: int = 0           # tracker steps (each advances all streams)
    tracker_s: float = 0.0   # time inside Tracker.step
    appearance_s: float = 0.0  # re-ID features and cues from the frames, before tracking
    camera_motion: dict = field(default_factory=dict)   # {sequence: CameraMotion.record()} of those moving
    linking_s: float = 0.0   # offline tracklet linking, after tracking
    interrupted: bool = False  # Ctrl-C stopped the run after ``steps`` steps

    @property
    def fps(self) -> float:
        """Stream-frames per second of tracker time."""
        return self.frames / self.tracker_s if self.tracker_s > 0 else float("nan")

    def merge(self, other: "Timing") -> "Timing":
        """The timing of two runs of separate groups of streams, one after the other."""
        return Timing(self.frames + other.frames, self.steps + other.steps,
                      self.tracker_s + other.tracker_s, self.appearance_s + other.appearance_s,
                      camera_motion={**self.camera_motion, **other.camera_motion},
                      linking_s=self.linking_s + other.linking_s, interrupted=self.interrupted or other.interrupted)


def _collect(acc, outputs, sequences):
    """Append each stream's output rows, renumbered from the tracker's frames to the sequence's."""
    for kept, out, seq in zip(acc, outputs, sequences):
        if len(out):
            kept.append(row_ops.to_frames(out, seq.first_frame))


def _kept_detections(sequences, features, prefilters):
    """Per stream what its prefilter keeps of its whole sequence, prefiltered once (not frame
    by frame, which cost more than the tracker in a batched sweep): (rows [K, 5], their feature
    rows [K, F + C] or None, frame offsets into them [L + 1]). Streams with the same
    detections, features and prefilter -- a sweep's settings -- share the arrays."""
    shared, kept = {}, []
    for i, seq in enumerate(sequences):
        d = seq.detections
        key = (id(d), seq.info.length, prefilters[i], None if features is None else id(features[i]))
        if key not in shared:
            offsets = d.frame_slices(seq.info.length)
            rows = np.c_[d.tlwh, d.scores]
            idx = prefilter_frames(rows, offsets, prefilters[i])
            shared[key] = (rows[idx], None if features is None else features[i][idx], np.searchsorted(idx, offsets))
        kept.append(shared[key])
    return kept


def camera_motions(sequences: list[MotSequence], params: CameraMotionParams) -> list[CameraMotion | None]:
    """Each sequence's camera motion as ``params.source`` asks (``CameraMotionParams``): its
    gmc.txt's or the detection pass's (``MotSequence.camera_motion``), estimated here from its
    frames (``frames``, for det.txt folders with images; once per frames and detections, so a
    sweep's copies of a sequence share it), or None (a static camera). A source asked for that
    a sequence lacks is a ``SequenceError`` naming it."""
    estimated, motions = {}, []
    for seq in sequences:
        known = seq.camera_motion
        if params.source == "none" or (params.source == "auto" and known is None):
            motions.append(None)
        elif known is not None and params.source in ("auto", known.source):
            motions.append(known)
        elif params.source == "file":
            raise SequenceError(f"{seq.name}: camera_motion.source is 'file', but the sequence has no gmc.txt")
        elif seq.images is None:
            raise SequenceError(f"{seq.name}: camera_motion.source is 'frames', but the sequence has no "
                                "frames (img1/ or --video)")
        else:
            key = (seq.images, seq.first_frame, seq.last_frame, id(seq.detections))
            if key not in estimated:
                d = seq.detections
                estimated[key] = estimate(seq.images.frames(seq.first_frame, seq.last_frame),
                                          lambda n, d=d: d.tlwh[d.frames == n], params, seq.first_frame)
            motions.append(estimated[key])
    return motions


def _step_warps(k, sequences, motions):
    """The camera motion [S, 2, 3] of every stream from its step k - 1's frame to step k's
    (the identity where a stream has none, or no such frames); None where no stream moves."""
    if all(m is None for m in motions):
        return None
    warps = np.broadcast_to(np.eye(2, 3), (len(sequences), 2, 3)).copy()
    for i, (seq, motion) in enumerate(zip(sequences, motions)):
        frame = seq.first_frame + k * seq.frame_step
        if motion is not None and k and frame <= seq.last_frame:
            warps[i] = motion.between(frame - seq.frame_step, frame)
    return warps


def _frame_inputs(k, sequences, kept):
    """Tracker step k's inputs: per stream its kept detections [D_s, 5] (``_kept_detections``)
    and their feature rows (None without features), and which streams still have frames [S]."""
    batch, feats, active = [], [], np.zeros(len(sequences), bool)
    for i, seq in enumerate(sequences):
        frame = seq.first_frame + k * seq.frame_step
        active[i] = frame <= seq.last_frame
        rows, features, offsets = kept[i]
        sl = slice(offsets[frame - 1], offsets[frame]) if active[i] else slice(0, 0)
        batch.append(rows[sl])
        feats.append(features[sl] if features is not None else None)
    return batch, feats if kept and kept[0][1] is not None else None, active


def _track_on_host(tracker, inputs, steps, acc, sequences, timing, progress):
    """Step the tracker through the steps' inputs, one host step each; Ctrl-C stops after a step."""
    shown = Progress("tracking", steps, progress, unit="frame")
    with StopOnInterrupt() as stop:
        for k, inputs_k in enumerate(inputs):
            if stop.requested:
                timing.interrupted = True
                break
            start = time.perf_counter()
            out = tracker.step(*inputs_k)
            timing.tracker_s += time.perf_counter() - start
            timing.steps += 1
            timing.frames += int(inputs_k.active.sum())
            _collect(acc, out, sequences)
            shown.update(k + 1)
    shown.close()


def _track_resident(program, inputs, acc, sequences, timing, progress) -> Tracker:
    """All the steps' inputs through the device-resident loop (``tracker.resident``), a chunk
    of frames at a time; Ctrl-C stops after a chunk. Returns the host loop where it left off."""
    shown = Progress("tracking", len(inputs), progress, unit="frame")
    start = time.perf_counter()
    with StopOnInterrupt() as stop:
        ran = resident.run(program, inputs, should_stop=lambda: stop.requested, progress=shown.update)
    timing.tracker_s += time.perf_counter() - start
    shown.close()
    _collect(acc, ran.rows, sequences)
    timing.interrupted = ran.steps < len(inputs)
    timing.steps += ran.steps
    timing.frames += int(sum(step.active.sum() for step in inputs[:ran.steps]))
    return ran.tracker


def track_sequences(sequences: list[MotSequence], cfg: Config, progress: TextIO | None = sys.stderr,
                    devices: list | None = None, appearance: AppearanceInputs | None = None,
                    stream_configs: list[Config] | None = None) -> tuple[dict, Timing]:
    """Track sequences as one batch of streams. Returns ({name: rows [N, 7]}, Timing).

    Rows are (frame, id, x, y, w, h, score) with the sequence's own frame numbers; with
    ``cfg.linking.enabled`` fragments are linked afterwards (offline). Ctrl-C stops the loop
    after the current frame and returns what was tracked so far (``Timing.interrupted``);
    a second Ctrl-C interrupts at once.
    devices: optional JAX devices to shard the streams over (see ``Tracker``).
    appearance: ``appearance_inputs``' result, when computed ahead (experiments reuse it).
    stream_configs: one config per sequence, whose detections section, life-cycle limits,
    association numbers and linking section are used for it instead of cfg's (a batch of
    settings: they may differ only there, ``config.shared_part``; the rest comes from cfg).
    Each sequence's limits are taken at its frame rate (``config.at_frame_rate``).
    """
    configs = [at_frame_rate(c, s.info.frame_rate)
               for c, s in zip(stream_configs or [cfg] * len(sequences), sequences)]
    stream_configs = configs if stream_configs or any(c != cfg for c in configs) else None
    began = time.perf_counter()
    appearance = appearance or appearance_inputs(sequences, cfg, progress)
    timing = Timing(appearance_s=time.perf_counter() - began if appearance.features is not None else 0.0)
    motions = camera_motions(sequences, cfg.camera_motion)
    timing.camera_motion = {s.name: m.record() for s, m in zip(sequences, motions) if m is not None}
    program = TrackerProgram.from_config(cfg, len(sequences), stream_configs=stream_configs,
                                         feature_dim=appearance.feature_dim, cue_dim=appearance.cue_dim,
                                         devices=devices)
    kept = _kept_detections(sequences, appearance.features, [c.detections for c in configs])
    detected = np.array([-(-s.num_frames // s.frame_step) for s in sequences])   # detected frames of each
    steps = int(detected.max())
    frame_steps = np.array([s.frame_step for s in sequences])   # frames between detected frames
    acc = [[] for _ in sequences]
    inputs = (DetectedFrame(*_frame_inputs(k, sequences, kept), frame_steps if k and frame_steps.max() > 1 else None,
                   _step_warps(k, sequences, motions)) for k in range(steps))
    if cfg.tracker.loop == "device":
        tracker = _track_resident(program, list(inputs), acc, sequences, timing, progress)
    else:
        tracker = Tracker.of(program)
        _track_on_host(tracker, inputs, steps, acc, sequences, timing, progress)
    # Detecting every n-th frame, a sequence's last frames may come after its last detected one.
    last_detected = np.array([s.first_frame for s in sequences]) + (detected - 1) * frame_steps
    frames_after = None if timing.interrupted else np.array([s.last_frame for s in sequences]) - last_detected
    start = time.perf_counter()
    _collect(acc, tracker.finish(frames_after), sequences)
    timing.tracker_s += time.perf_counter() - start
    merged = {seq.name: row_ops.fill_between_steps(np.concatenate(r) if r else row_ops.empty(),
                                                   seq.frame_step)
              for seq, r in zip(sequences, acc)}
    start = time.perf_counter()
    for seq, c in zip(sequences, configs):   # each with its own linking
        if c.linking.enabled:
            merged[seq.name] = link(merged[seq.name], c.linking,
                                    fragment_appearance(seq, merged[seq.name], cfg.appearance.reid_weights))
    timing.linking_s = time.perf_counter() - start
    return merged, timing
