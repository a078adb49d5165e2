"""What a tracker runs, fixed when it is built: ``TrackerProgram``.

The program holds everything both loops share and neither changes: the streams' life-cycle
limits and output settings, the association's switches (static: which terms are computed) and
numbers (one device array [S, P]), the matching policy, the score thresholds, the feature
sizes and the stream sharding, and the jitted device halves bound to them. A loop over it
holds only what a frame changes (``frame.Carry`` and the ``output.RowWriter``): the host loop
(``host.Tracker``) and the device-resident one (``resident.run``) start from ``start``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any, Protocol

import jax
import numpy as np

from mptjax.core import state as track_state
from mptjax.core.association import AssociationParams, Switches, bind, shared_switches, stream_values
from mptjax.core.association import correct_and_box as correct_and_box_fn
from mptjax.core.terms import StateSizes
from mptjax.tracker import frame as one_frame
from mptjax.tracker import inputs, lifecycle
from mptjax.tracker.frame import Carry, Deferred
from mptjax.tracker.matching import MatchPolicy
from mptjax.tracker.output import RowWriter
from mptjax.tracker.params import TrackerParams, shared
from mptjax.tracker.prefilter import DetectionsParams


class TrackerConfig(Protocol):
    """What a tracker reads of a ``config.Config`` (which sits above the tracker): its tracker,
    association and detections sections."""

    tracker: TrackerParams
    association: AssociationParams
    detections: DetectionsParams


@dataclasses.dataclass(frozen=True, eq=False)
class TrackerProgram:
    """The fixed part of a tracker over ``num_streams`` streams (``build`` makes one)."""

    params: TrackerParams                   # the streams' shared settings (``params.shared``)
    per_stream: tuple[TrackerParams, ...]   # each stream's own (limits, gap filling)
    switches: Switches                      # static: the terms and gates computed
    values: Any                             # [S, P] device array: each stream's association numbers
    policy: MatchPolicy                     # the matching stages (cascade or global; BYTE's gate [S])
    limits: lifecycle.Limits                # [S] each: n_init, max_age, ...
    num_streams: int
    feature_dim: int                        # F (0: none)
    cue_dim: int                            # C (0: none)
    high_confidence: Any                    # BYTE's threshold: None, one number or [S]
    birth_confidence: Any                   # the birth threshold: None, one number or [S]
    sharding: Any                           # the stream axis over devices, or None
    advance: Callable                       # ``frame.advance`` with values and switches bound
    correct_and_box: Callable               # ``core.association.correct_and_box``, the same

    @classmethod
    def build(cls, params: TrackerParams | Sequence[TrackerParams] = TrackerParams(),
              association: AssociationParams | Sequence[AssociationParams] = AssociationParams(),
              num_streams: int = 1, feature_dim: int = 0, devices: list | None = None, cue_dim: int = 0,
              high_confidence: float | Sequence[float] | None = None,
              birth_confidence: float | Sequence[float] | None = None) -> TrackerProgram:
        """The program of ``host.Tracker``'s arguments (its docstring says what each means)."""
        per_stream = _per_stream(params, num_streams, "params")
        associations = _per_stream(association, num_streams, "association")
        switches = shared_switches(associations)
        sharding = _stream_sharding(devices, num_streams)
        values = _placed(jax.device_put(stream_values(associations)), sharding)
        keep = sharding is None          # a kept trace is of a program on one device
        advance, correct_and_box = bind(one_frame.advance, switches, keep), bind(correct_and_box_fn, switches, keep)
        return cls(shared(per_stream), per_stream, switches, values,
                   MatchPolicy(shared(per_stream).matching == "cascade",
                               np.array([a.byte_max_iou_distance for a in associations], np.float32),
                               np.array([a.unmatched_cost for a in associations], np.float32),
                               np.array([a.stale_cost for a in associations], np.float32)),
                   lifecycle.Limits.of(per_stream), num_streams, feature_dim, cue_dim,
                   _threshold(high_confidence, num_streams, "high_confidence"),
                   _threshold(birth_confidence, num_streams, "birth_confidence"), sharding,
                   partial(advance, values=values), partial(correct_and_box, values=values))

    @classmethod
    def from_config(cls, cfg: TrackerConfig, num_streams: int = 1,
                    stream_configs: Sequence[TrackerConfig] | None = None,
                    **options) -> TrackerProgram:
        """The program for ``config.Config`` cfg: its tracker and association sections, and
        BYTE's and the birth threshold from its detections section; or, with stream_configs (one
        per stream, differing only where streams may: see ``config.shared_part``), each stream's
        own life-cycle limits, association numbers and thresholds. options: as ``build``'s."""
        if stream_configs is None:
            return cls.build(cfg.tracker, cfg.association, num_streams=num_streams,
                             high_confidence=cfg.detections.high_confidence,
                             birth_confidence=cfg.detections.births_from, **options)

        def per_stream(thresholds):    # None where no stream has one; -inf for those without
            return None if all(t is None for t in thresholds) else [-np.inf if t is None else t for t in thresholds]

        return cls.build([c.tracker for c in stream_configs], [c.association for c in stream_configs],
                         num_streams=num_streams,
                         high_confidence=per_stream([c.detections.high_confidence for c in stream_configs]),
                         birth_confidence=per_stream([c.detections.births_from for c in stream_configs]),
                         **options)

    def start(self, capacity: int) -> Carry:
        """The carry of a loop before its first frame: ``capacity`` free slots a stream, no
        tracks, nothing to correct."""
        sizes = StateSizes(self.params.budget if self.feature_dim else 0, self.feature_dim, self.cue_dim)
        state = track_state.empty_state(self.num_streams, capacity, sizes, self.switches.motion,
                                        self.switches.stateful)
        return Carry(self.place(state), lifecycle.empty(self.num_streams, capacity), None)

    def writer(self, capacity: int) -> RowWriter:
        """A new ``output.RowWriter`` for this program's streams."""
        return RowWriter(self.params, self.per_stream, capacity)

    def place(self, state):
        """Put the state's leaves on the stream sharding (no-op when unsharded)."""
        return _placed(state, self.sharding)

    def pack_inputs(self, detections: list, features: list | None) -> tuple:
        """Check a frame's inputs (as ``Tracker.step`` takes them) against this program;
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

    def elapsed(self, frames) -> np.ndarray | None:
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

    def no_correction(self, capacity: int, det_slots: int = inputs.MIN_DETECTION_SLOTS) -> Deferred:
        """A deferred correction that changes nothing (the first frame has none), shaped like a
        frame without detections padded to ``det_slots``: the first frame runs the same program."""
        width = self.feature_dim + self.cue_dim
        return Deferred(np.full((self.num_streams, capacity, 2), -1, np.int32),
                        np.zeros((self.num_streams, det_slots, 4), np.float32),
                        np.zeros((self.num_streams, det_slots, width), np.float32) if width else None)


def _placed(state, sharding):
    return state if sharding is None else jax.device_put(state, sharding)


def _stream_sharding(devices, num_streams):
    """NamedSharding that splits the leading (stream) axis over ``devices``, or None."""
    if devices is None or len(devices) <= 1:
        return None
    if num_streams % len(devices):
        raise ValueError(f"cannot shard {num_streams} streams over {len(devices)} devices: "
                         "the number of streams must be a multiple of the number of devices")
    mesh = jax.sharding.Mesh(np.asarray(devices), ("streams",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("streams"))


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
