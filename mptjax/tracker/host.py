"""The host loop: ``Tracker``, one jitted device call per frame around a thin, vectorised
host step, over a ``program.TrackerProgram``.

``Tracker`` runs S >= 1 streams in lock step. Per frame (``frame.track_frame``, the one sequence both
loops run):

1. device (``frame.advance``): Kalman-correct the previous frame's matches and start its
   new tracks (nothing on the first frame), then predict every track and build the gated
   cascade (confirmed tracks only) and IoU-stage cost matrices [S, T, D] for this frame;
2. host: the matching stages (``matching``, over ``assign``) and the life cycle
   (``lifecycle``) on NumPy arrays [S, T]; then the rows (``output.RowWriter``).

The correction of frame t runs inside frame t+1's call; ``finish()`` (or ``flush()``) runs
the last one. The host never does filter arithmetic and keeps no Python object per track.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mptjax.core import association
from mptjax.core import state as track_state
from mptjax.core.association import AssociationParams
from mptjax.tracker import frame as one_frame
from mptjax.tracker.frame import Carry, FrameInputs
from mptjax.tracker.output import Coasting, RowWriter, detection_ids, joined
from mptjax.tracker.params import TrackerParams
from mptjax.tracker.program import TrackerConfig, TrackerProgram


class Tracker:
    """Multi-object tracker over ``num_streams`` independent streams.

    Args:
      params: life cycle and output (``TrackerParams``), or one per stream: streams may differ
        in ``max_age``, ``n_init`` and ``fill_gaps`` (a batch of settings, e.g. a sweep), and
        each stream then gets the results it would alone.
      association: the jitted step's ``AssociationParams``, or one per stream: streams may
        differ in every number that does not switch a computation on or off
        (``core.association.Switches``), again each with the results it would get alone.
      num_streams: S.
      feature_dim: F, the re-ID feature size, or 0 for none (features are made unit norm).
      cue_dim: C, the hand-made cue vector size (``core.cues.CUE_DIM``), or 0 for none;
        each detection's features row is then its F re-ID values followed by its C cues.
      capacity: initial track slots per stream (grows by doubling when needed).
      devices: optional list of JAX devices to shard the stream axis over (S must be a
        multiple of their number); results are the same as unsharded.
      high_confidence: with ByteTrack's low-score stage, detections scoring below this are
        low-score ones: matched last, by IoU (``association.byte_max_iou_distance``), to
        confirmed tracks seen in the previous frame and still unmatched; they never start a
        track. None: every detection is an ordinary one. One value per stream [S] gives each
        stream its own (-inf: BYTE off for that stream).
      birth_confidence: detections scoring below this are matched like the others but never
        start a track (BoT-SORT's new-track threshold); None: any ordinary detection may. One
        value, or one per stream [S] (-inf: off for that stream).
    """

    def __init__(self, params: TrackerParams | Sequence[TrackerParams] = TrackerParams(),
                 association: AssociationParams | Sequence[AssociationParams] = AssociationParams(),
                 num_streams: int = 1,
                 feature_dim: int = 0, capacity: int = 32, devices: list | None = None, cue_dim: int = 0,
                 high_confidence: float | Sequence[float] | None = None,
                 birth_confidence: float | Sequence[float] | None = None):
        program = TrackerProgram.build(params, association, num_streams, feature_dim, devices, cue_dim,
                                       high_confidence, birth_confidence)
        self._begin(program, program.start(capacity), program.writer(capacity))

    def _begin(self, program: TrackerProgram, carry: Carry, writer: RowWriter) -> None:
        # carry.deferred: the last frame's correction, fused into the next frame's device call
        # (None: nothing to correct); the writer holds the rows that wait for it (filtered boxes).
        self.program, self.carry, self.writer = program, carry, writer
        self._record = None           # the last step's (SlotRecord, detections per stream [S])

    @classmethod
    def of(cls, program: TrackerProgram, capacity: int = 32) -> Tracker:
        """A new host loop over ``program``."""
        return cls.at(program, program.start(capacity), program.writer(capacity))

    @classmethod
    def at(cls, program: TrackerProgram, carry: Carry, writer: RowWriter) -> Tracker:
        """The host loop over ``program`` from a given point: ``carry`` and ``writer`` as a
        loop left them (the device-resident loop's end, for ``finish``)."""
        tracker = cls.__new__(cls)
        tracker._begin(program, carry, writer)
        return tracker

    @classmethod
    def from_config(cls, cfg: TrackerConfig, num_streams: int = 1,
                    stream_configs: Sequence[TrackerConfig] | None = None,
                    capacity: int = 32, **options) -> Tracker:
        """A tracker for ``config.Config`` cfg (``TrackerProgram.from_config``; options: the
        constructor's devices, feature_dim, cue_dim)."""
        return cls.of(TrackerProgram.from_config(cfg, num_streams, stream_configs, **options), capacity)

    @property
    def num_streams(self) -> int:
        return self.program.num_streams

    @property
    def capacity(self) -> int:
        return self.carry.slots.capacity

    @property
    def state(self) -> track_state.TrackState:
        """The device state (its last correction possibly still deferred: ``flush``)."""
        return self.carry.state

    @property
    def frame(self) -> np.ndarray:
        """[S] each stream's frame number (0 before its first step)."""
        return self.writer.frame

    def detection_ids(self) -> list:
        """The last step's S arrays [D_s] int64: the ID of the confirmed track each of its
        detections updated or started, -1 where none did (unmatched, or a tentative track's).
        What a caller labelling this frame's detections wants; the rows add the tentative
        frames of tracks confirmed later, filled gaps and (``output_boxes``) filtered boxes."""
        if self._record is None:
            raise RuntimeError("detection_ids() before the first step")
        return detection_ids(*self._record)

    def flush(self) -> track_state.TrackState:
        """Run the last frame's deferred correction now; returns the device ``TrackState``."""
        return self._flushed()[0]

    def _flushed(self):
        """The deferred correction run; -> (state, the corrected boxes [S, T, 4], or None)."""
        state, deferred = self.carry.state, self.carry.deferred
        if deferred is None:
            return state, None
        state, boxes = self.program.correct_and_box(state, deferred.assignment[..., 0], deferred.assignment[..., 1],
                                                    deferred.det_tlwh, deferred.features)
        self.carry = self.carry._replace(state=state, deferred=None)
        return state, boxes

    def step(self, detections: list, features: list | None = None, active: np.ndarray | None = None,
             frames: np.ndarray | None = None, warps: np.ndarray | None = None) -> list:
        """Advance every stream to its next detected frame.

        detections: S arrays [D_s, 5] (x, y, w, h, score; px), possibly empty.
        features: S arrays [D_s, F + C] when ``feature_dim`` or ``cue_dim`` > 0, else None.
        active: optional [S] bool; inactive streams (ended, or not started) are left untouched.
        frames: optional [S] int >= 1, the frames since each stream's previous step (a stream's
          first step: 1); None: 1 each. Time is counted in frames: the filter predicts over
          them, ``max_age`` and ``fill_gaps`` count them, and rows carry frame numbers; hits
          (``n_init``) count steps, i.e. detected frames.
        warps: optional [S, 2, 3], the camera's motion since each stream's previous step: the
          affine map x' = A x + t from that frame's pixels to this one's (identity: a static
          camera; ``camera_motion``). Tracks are moved by it before they are predicted.
          None: every camera static.
        Returns S arrays [K_s, 7] of output rows (frame, id, x, y, w, h, score) that became
        final in this step. Rows carry their frame number: with ``emit_tentative`` and
        ``fill_gaps`` some are for earlier frames, and with filtered boxes a frame's rows are
        returned by the next step (or by ``finish``), once its correction has run.
        """
        p = self.program
        stacked, packed = p.pack_inputs(detections, features)
        active = None if active is None else np.asarray(active, bool)
        x = FrameInputs(packed.det_tlwh, stacked.counts, packed.low, packed.features, active,
                        p.elapsed(frames), p.checked_warps(warps), packed.unborn, packed.scores)
        previous = self.carry if self.carry.deferred is not None else self.carry._replace(
            deferred=p.no_correction(self.capacity))
        self.carry, record, _ = one_frame.track_frame(previous, x, p.advance, p.policy, p.limits)
        self._record = record, stacked.counts
        if self.carry.state.shape[1] > previous.state.shape[1]:      # more slots: placed as before
            self.carry = self.carry._replace(state=p.place(self.carry.state))
        coasting = None
        if x.elapsed is not None and p.params.between_detections == "predict":
            skipped = x.elapsed - 1 if active is None else np.where(active, x.elapsed - 1, 0)
            coasting = self._coasting(previous.slots, skipped, 1 - x.elapsed)
        return self.writer.add(record, stacked, active, x.elapsed, coasting)

    def finish(self, frames_after: np.ndarray | None = None) -> list:
        """Rows still held back at the end of a run (filtered boxes of the last frame).

        Tentative tracks that never confirmed are dropped, as they would be on a miss.
        frames_after: optional [S] ints >= 0, frames each stream has after its last step
        (detecting every n-th frame, the last few have no detection): they get the Kalman
        prediction of the confirmed tracks matched at that step.
        """
        if frames_after is not None:
            frames_after = np.asarray(frames_after)
            if frames_after.shape != (self.num_streams,) or (frames_after < 0).any():
                raise ValueError(f"frames_after must be [{self.num_streams}] ints >= 0, got {frames_after.tolist()}")
        _, boxes = self._flushed()
        outputs = self.writer.release(boxes)
        if frames_after is not None and frames_after.max(initial=0) > 0:
            counts = frames_after.astype(np.int64)
            outputs = joined(outputs, self.writer.coast(self._coasting(self.carry.slots, counts, 1)))
        return outputs

    def _coasting(self, slots, counts, first_offset) -> Coasting:
        """Rows for the next counts [S] frames after each stream's last step, of the tracks
        ``slots`` had matched there; first_offset [S] (or one int): where the first of those
        frames lies from the time of the state's mean, in frames."""
        offsets = np.arange(max(int(counts.max()), 1))[None, :] + np.reshape(first_offset, (-1, 1))
        offsets = np.broadcast_to(offsets, (self.num_streams, offsets.shape[1])).astype(np.float32)
        boxes = association.coast_boxes(self.state.mean, offsets, self.program.switches.motion)
        return Coasting(slots, np.asarray(boxes), counts)
