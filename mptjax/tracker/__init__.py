"""The tracker: one jitted device call per frame around a thin, vectorised host step.

``Tracker`` runs S >= 1 streams in lock step. Per frame (``frame.step``, the one sequence both
loops run):

1. device (``frame.advance``): Kalman-correct the previous frame's matches and start its
   new tracks (nothing on the first frame), then predict every track and build the gated
   cascade (confirmed tracks only) and IoU-stage cost matrices [S, T, D] for this frame;
2. host: the matching stages (``matching``, over ``assign``) and the life cycle
   (``lifecycle``) on NumPy arrays [S, T]; then the rows (``output.RowWriter``).

The correction of frame t runs inside frame t+1's call; ``finish()`` (or ``flush()``) runs
the last one. The host never does filter arithmetic and keeps no Python object per track.
"""

from collections.abc import Sequence
from functools import partial
from typing import TYPE_CHECKING

import jax
import numpy as np

from mptjax.core import state as track_state
from mptjax.core import step
from mptjax.core.step import AssociationParams
from mptjax.core.terms import StateSizes
from mptjax.tracker import frame as one_frame
from mptjax.tracker import inputs, lifecycle
from mptjax.tracker.frame import Carry, Deferred, FrameInputs
from mptjax.tracker.matching import MatchPolicy
from mptjax.tracker.output import Coasting, RowWriter, joined
from mptjax.tracker.params import TrackerParams, shared

__all__ = ["Tracker", "TrackerParams"]

if TYPE_CHECKING:       # config sits above the tracker: named for the type only
    from mptjax.config import Config


def _stream_sharding(devices, num_streams):
    """NamedSharding that splits the leading (stream) axis over ``devices``, or None."""
    if devices is None or len(devices) <= 1:
        return None
    if num_streams % len(devices):
        raise ValueError(f"cannot shard {num_streams} streams over {len(devices)} devices: "
                         "the number of streams must be a multiple of the number of devices")
    mesh = jax.sharding.Mesh(np.asarray(devices), ("streams",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("streams"))


class Tracker:
    """Multi-object tracker over ``num_streams`` independent streams.

    Args:
      params: life cycle and output (``TrackerParams``), or one per stream: streams may differ
        in ``max_age``, ``n_init`` and ``fill_gaps`` (a batch of settings, e.g. a sweep), and
        each stream then gets the results it would alone.
      association: the jitted step's ``AssociationParams``, or one per stream: streams may
        differ in every number that does not switch a computation on or off
        (``core.step.Switches``), again each with the results it would get alone.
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
        per_stream, associations = _per_stream(params, num_streams, "params"), \
            _per_stream(association, num_streams, "association")
        self.params = shared(per_stream)
        self.high_confidence = _threshold(high_confidence, num_streams, "high_confidence")
        self.birth_confidence = _threshold(birth_confidence, num_streams, "birth_confidence")
        # The association's numbers live on the device, one array [S, P]; its switches are static.
        self.switches = step.shared_switches(associations)
        self._advance = step.bind(one_frame.advance, self.switches)
        self._correct_and_box = step.bind(step.correct_and_box, self.switches)
        self.num_streams, self.feature_dim, self.cue_dim = num_streams, feature_dim, cue_dim
        self.sharding = _stream_sharding(devices, num_streams)
        self.values = self._place(jax.device_put(step.stream_values(associations)))
        self.policy = MatchPolicy(self.params.matching == "cascade",     # BYTE's gate [S], host side
                                  np.array([a.byte_max_iou_distance for a in associations], np.float32))
        self.limits = lifecycle.Limits.of(per_stream)
        budget = self.params.budget if feature_dim else 0
        # deferred: the last frame's correction, fused into the next frame's device call (None:
        # nothing to correct); the writer holds the rows that wait for it (filtered boxes).
        sizes = StateSizes(budget, feature_dim, cue_dim)
        self.carry = Carry(self._place(track_state.empty_state(num_streams, capacity, sizes, self.switches.motion,
                                                               self.switches.stateful)),
                           lifecycle.empty(num_streams, capacity), None)
        self.writer = RowWriter(self.params, per_stream, capacity)

    @classmethod
    def from_config(cls, cfg: "Config", num_streams: int = 1, stream_configs: Sequence["Config"] | None = None,
                    **options) -> "Tracker":
        """A tracker for ``config.Config`` cfg: its tracker and association sections, and
        BYTE's and the birth threshold from its detections section; or, with stream_configs (one
        per stream, differing only where streams may: see ``config.shared_part``), each stream's
        own life-cycle limits, association numbers and thresholds. options: as the constructor's."""
        if stream_configs is None:
            return cls(cfg.tracker, cfg.association, num_streams=num_streams,
                       high_confidence=cfg.detections.high_confidence,
                       birth_confidence=cfg.detections.births_from, **options)

        def per_stream(thresholds):    # None where no stream has one; -inf for those without
            return None if all(t is None for t in thresholds) else [-np.inf if t is None else t for t in thresholds]

        return cls([c.tracker for c in stream_configs], [c.association for c in stream_configs],
                   num_streams=num_streams,
                   high_confidence=per_stream([c.detections.high_confidence for c in stream_configs]),
                   birth_confidence=per_stream([c.detections.births_from for c in stream_configs]),
                   **options)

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

    def resume(self, carry: Carry) -> None:
        """Continue from ``carry``, a frame's result computed elsewhere (the device loop's)."""
        self.carry = Carry(self._place(carry.state), lifecycle.Slots(
            np.asarray(carry.slots.status, np.int32), *(np.asarray(a, np.int64) for a in carry.slots[1:])),
            carry.deferred)

    def _place(self, state):
        """Put the state's leaves on the stream sharding (no-op when unsharded)."""
        if self.sharding is None:
            return state
        return jax.device_put(state, self.sharding)

    def flush(self) -> track_state.TrackState:
        """Run the last frame's deferred correction now; returns the device ``TrackState``."""
        return self._flushed()[0]

    def _flushed(self):
        """The deferred correction run; -> (state, the corrected boxes [S, T, 4], or None)."""
        state, deferred = self.carry.state, self.carry.deferred
        if deferred is None:
            return state, None
        state, boxes = self._correct_and_box(state, deferred.assignment[..., 0], deferred.assignment[..., 1],
                                             deferred.det_tlwh, deferred.features, values=self.values)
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
        stacked, packed = self.pack_inputs(detections, features)
        active = None if active is None else np.asarray(active, bool)
        x = FrameInputs(packed.det_tlwh, stacked.counts, packed.low, packed.features, active,
                        self._elapsed(frames), self.checked_warps(warps), packed.unborn, packed.scores)
        previous = self.carry if self.carry.deferred is not None else self.carry._replace(
            deferred=self.no_correction())
        self.carry, record, _ = one_frame.step(previous, x, partial(self._advance, values=self.values),
                                               self.policy, self.limits)
        if self.carry.state.shape[1] > previous.state.shape[1]:      # more slots: placed as before
            self.carry = self.carry._replace(state=self._place(self.carry.state))
        coasting = None
        if x.elapsed is not None and self.params.between_detections == "predict":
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
        return Coasting(slots, np.asarray(step.coast_boxes(self.state.mean, offsets, self.switches.motion)), counts)

    def pack_inputs(self, detections: list, features: list | None) -> tuple:
        """Check a frame's inputs (as ``step`` takes them) against this tracker;
        -> (``inputs.StackedDetections``, ``inputs.DeviceInputs``)."""
        if len(detections) != self.num_streams:
            raise ValueError(f"expected detections for {self.num_streams} streams, "
                             f"got {len(detections)}")
        wants = self.feature_dim + self.cue_dim
        if wants and features is None:
            raise ValueError("this tracker was built with feature_dim or cue_dim > 0: pass features")
        if not wants and features is not None:
            raise ValueError("features given, but this tracker was built with feature_dim=0, cue_dim=0")
        stacked = inputs.stack_detections(detections)
        return stacked, inputs.pack(stacked, features, self.feature_dim, self.cue_dim,
                                    self.high_confidence, self.birth_confidence, self.switches.fuse_score)

    def _elapsed(self, frames):
        """frames [S] (or None) -> int32 [S], or None where every stream advances one frame
        (which keeps the single-prediction program and the plain host arithmetic)."""
        if frames is None:
            return None
        elapsed = np.asarray(frames, np.int32)
        if elapsed.shape != (self.num_streams,) or elapsed.min() < 1:
            raise ValueError(f"frames must be [{self.num_streams}] ints >= 1, got {elapsed.tolist()}")
        return None if elapsed.max() == 1 else elapsed

    def checked_warps(self, warps: np.ndarray | None) -> np.ndarray | None:
        """warps [S, 2, 3] (or None) -> float32 [S, 2, 3] of finite maps, or None."""
        if warps is None:
            return None
        warps = np.asarray(warps, np.float32)
        finite = bool(np.isfinite(warps).all())
        if warps.shape != (self.num_streams, 2, 3) or not finite:
            raise ValueError(f"warps must be [{self.num_streams}, 2, 3] finite affine maps, got shape "
                             f"{warps.shape}" + ("" if finite else " with non-finite values"))
        return warps

    def no_correction(self, det_slots: int = inputs.MIN_DETECTION_SLOTS) -> Deferred:
        """A deferred correction that changes nothing (the first frame has none), shaped like a
        frame without detections padded to ``det_slots``: the first frame runs the same program."""
        width = self.feature_dim + self.cue_dim
        return Deferred(np.full((self.num_streams, self.capacity, 2), -1, np.int32),
                        np.zeros((self.num_streams, det_slots, 4), np.float32),
                        np.zeros((self.num_streams, det_slots, width), np.float32) if width else None)


def _threshold(value, num_streams: int, name: str):
    """A score threshold: None, one number, or one per stream (-> float64 [S])."""
    if value is None or not np.ndim(value):
        return value
    value = np.asarray(value, np.float64)
    if value.shape != (num_streams,):
        raise ValueError(f"{name}: one value or {num_streams}, got {value.shape}")
    return value


def _per_stream(params, num_streams: int, name: str) -> tuple:
    """One settings object, or one per stream -> one per stream (a tuple of num_streams)."""
    per_stream = tuple(params) if isinstance(params, (list, tuple)) else (params,) * num_streams
    if len(per_stream) != num_streams:
        raise ValueError(f"{name} for {len(per_stream)} streams, but num_streams is {num_streams}")
    return per_stream
