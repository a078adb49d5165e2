"""The tracker: one jitted device call per frame around a thin, vectorised host step.

``Tracker`` runs S >= 1 streams in lock step. Per frame:

1. device (``step.advance``): Kalman-correct the previous frame's matches and start its new
   tracks (nothing on the first frame), then predict every track and build the gated cascade
   (confirmed tracks only) and IoU-stage cost matrices [S, T, D] for this frame;
2. host: matching cascade (or one global Hungarian) over confirmed tracks, then the IoU stage
   for tentative and just-missed tracks (``assign.solve_streams``, all streams at once);
   life cycle, free slots and IDs on NumPy arrays [S, T]; output rows.

The correction of frame t runs inside frame t+1's call; ``finish()`` (or reading
``track_state``) runs the last one. The host never does filter arithmetic and keeps no Python
object per track: its per-track data are the arrays in ``Lifecycle`` [S, T, ...], the output
rows held back while a track is tentative included (so confirmed tracks are written from their
first frame).
"""

import os
from dataclasses import dataclass

import jax
import numpy as np

from mptjax import assign
from mptjax.config import TrackerParams
from mptjax.core import state as track_state
from mptjax.core.costs import INFEASIBLE
from mptjax.core import step
from mptjax.core.state import CONFIRMED, FREE, TENTATIVE
from mptjax.core.step import StepParams
from mptjax.linking import interpolate


# Output rows: frame, id, x, y, w, h, score (MOTChallenge's first seven columns).
ROW_WIDTH = 7
# Detections are padded to a power of two at least this big (few shapes, few compilations).
MIN_DETECTION_SLOTS = 8


def use_synchronous_cpu_dispatch():
    """Run jitted calls on the CPU in the calling thread (a process-wide JAX setting).

    The tracker waits for every device call's costs right away, so JAX's asynchronous CPU
    dispatch buys nothing and costs a hand-over between threads per call: measured here,
    single-stream tracking runs about 1.5x faster without it, batched runs no slower. The
    ``mptjax`` command line calls this; programs that embed the tracker may too.
    """
    jax.config.update("jax_cpu_enable_async_dispatch", False)


def use_one_cpu_core() -> int | None:
    """Pin this process to one CPU core (the lowest it may use); returns it (None where the OS
    has no affinity call). Call it before JAX runs anything: XLA sizes and places its CPU
    thread pool when its client starts, and later threads inherit the pin.

    The tracker's jitted programs are tiny; on XLA:CPU spreading their kernels over cores
    costs more in cross-core wake-ups than it gains (measured here: one device call 179 ->
    82 us at S = 1; single-stream tracking 1.2-2x faster over repeated runs, batched runs
    no slower). Convolution nets (detectors, re-ID) do want every core, so this is for
    tracking-only processes.
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    return core


@dataclass
class Lifecycle:
    """Host bookkeeping, all [S, T] NumPy arrays."""

    status: np.ndarray             # FREE / TENTATIVE / CONFIRMED (int32, as the device takes it)
    track_id: np.ndarray           # ID within its stream, from 1; 0 for free slots
    hits: np.ndarray               # consecutive-while-tentative, then total matches
    time_since_update: np.ndarray  # frames since the last match
    last_row: np.ndarray           # [S, T, 7] the track's last output row (for gap filling)
    held: np.ndarray               # [S, T, n_init - 1, 7] rows held back while tentative
    num_held: np.ndarray           # rows in ``held``

    @classmethod
    def empty(cls, num_streams, capacity, n_init):
        z = lambda: np.zeros((num_streams, capacity), np.int64)
        return cls(np.zeros((num_streams, capacity), np.int32), z(), z(), z(),
                   np.zeros((num_streams, capacity, ROW_WIDTH)),
                   np.zeros((num_streams, capacity, max(n_init - 1, 0), ROW_WIDTH)), z())

    def grow(self, capacity):
        pad = capacity - self.status.shape[1]
        for name, value in vars(self).items():
            widths = [(0, 0), (0, pad)] + [(0, 0)] * (value.ndim - 2)
            setattr(self, name, np.pad(value, widths))


def _stacked_detections(detections):
    """S arrays [D_s, 5] (an empty one may have any shape) -> (all rows [N, 5] float64,
    per-stream counts [S]); a wrong shape is an error naming the stream."""
    arrays = [np.asarray(d, np.float64) for d in detections]
    for stream, a in enumerate(arrays):
        if a.size and (a.ndim != 2 or a.shape[1] != 5):
            raise ValueError(f"stream {stream}: detections (x, y, w, h, score) must be [D, 5], "
                             f"got shape {a.shape}")
    rows = [a.reshape(-1, 5) for a in arrays]
    counts = np.array([len(r) for r in rows], np.int32)
    if len(rows) == 1:
        return rows[0], counts        # one stream: no copy
    return np.concatenate(rows) if rows else np.zeros((0, 5)), counts


def _first_bad(bad, counts):
    """bad [N] bool over stacked rows -> (stream, row within it) of the first True."""
    row = int(np.argmax(bad))
    stream = int(np.searchsorted(np.cumsum(counts), row, side="right"))
    return stream, row - int(np.sum(counts[:stream]))


def _validate_detections(dets, counts):
    """Stacked detections [N, 5] (x, y, w, h, score): finite, no negative sizes."""
    if (dets[:, 2:4] >= 0).all() and np.isfinite(dets).all():
        return
    for bad, problem in ((~np.isfinite(dets).all(axis=1), "is not finite"),
                         ((dets[:, 2:4] < 0).any(axis=1), "has a negative width or height")):
        if bad.any():
            stream, row = _first_bad(bad, counts)
            raise ValueError(f"stream {stream}: detection {row} {problem}: "
                             f"{dets[np.argmax(bad)].tolist()}")


def _stream_sharding(devices, num_streams):
    """NamedSharding that splits the leading (stream) axis over ``devices``, or None."""
    if devices is None or len(devices) <= 1:
        return None
    if num_streams % len(devices):
        raise ValueError(f"cannot shard {num_streams} streams over {len(devices)} devices: "
                         "the number of streams must be a multiple of the number of devices")
    mesh = jax.sharding.Mesh(np.asarray(devices), ("streams",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("streams"))


def _used(matched, shape):
    """[S, T] matched detection indices (-1: none) -> [S, D] bool: detections taken."""
    used = np.zeros((shape[0], shape[1] + 1), bool)   # -1 marks the spare last column
    used[np.arange(shape[0])[:, None], matched] = True
    return used[:, :-1]


class Tracker:
    """Multi-object tracker over ``num_streams`` independent streams.

    Args:
      params: life cycle and output (``TrackerParams``).
      association: jitted-step parameters (``StepParams``).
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
        track. None: every detection is an ordinary one.
    """

    def __init__(self, params=TrackerParams(), association=StepParams(), num_streams=1,
                 feature_dim=0, capacity=32, devices=None, cue_dim=0, high_confidence=None):
        self.params, self.association, self.high_confidence = params, association, high_confidence
        self._advance = step.bind(step.advance, association)
        self.num_streams, self.feature_dim, self.cue_dim = num_streams, feature_dim, cue_dim
        self.sharding = _stream_sharding(devices, num_streams)
        budget = params.budget if feature_dim else 0
        self.state = self._place(track_state.empty_state(num_streams, capacity, budget,
                                                         feature_dim, cue_dim))
        self.life = Lifecycle.empty(num_streams, capacity, params.n_init)
        self.next_id = np.ones(num_streams, np.int64)
        self.frame = np.zeros(num_streams, np.int64)
        # The last frame's correction, fused into the next frame's device call, and (with
        # filtered output boxes) the output rows that wait for its corrected boxes.
        self._deferred = None
        self._unwritten = None
        self._corrected_boxes = None

    def _place(self, state):
        """Put the state's leaves on the stream sharding (no-op when unsharded)."""
        if self.sharding is None:
            return state
        return jax.device_put(state, self.sharding)

    @property
    def track_state(self):
        """The device ``TrackState`` after the last frame's correction."""
        self._apply_deferred()
        return self.state

    def _apply_deferred(self):
        if self._deferred is not None:
            assignment, det_tlwh, features = self._deferred
            self.state, self._corrected_boxes = step.correct_and_box(
                self.state, assignment[..., 0], assignment[..., 1], det_tlwh, features,
                self.association)
            self._deferred = None

    @property
    def capacity(self):
        return self.life.status.shape[1]

    def _device_inputs(self, dets, counts, first_row, features):
        """Stacked detections [N, 5] (per-stream counts [S] and first rows [S]) and their
        features (S arrays [D_s, F + C], or None) -> padded float32 boxes [S, D, 4] (tlwh),
        features [S, D, F + C] (None without features) and, with the low-score stage, which
        padded detections are low-score ones [S, D] (else None).

        Re-ID features are made unit norm; features are checked in float32, as the device
        gets them."""
        size = track_state.padded_size(counts.max(), minimum=MIN_DETECTION_SLOTS)
        # Stacked row i of stream s goes to padded row s * size + (i - first row of s).
        target = np.arange(len(dets))
        if self.num_streams > 1:
            target += (np.arange(self.num_streams) * size - first_row).repeat(counts)
        det_tlwh = np.zeros((self.num_streams, size, 4), np.float32)
        det_tlwh.reshape(-1, 4)[target] = dets[:, :4]
        low = None
        if self.high_confidence is not None:
            low = np.zeros((self.num_streams, size), bool)
            low.reshape(-1)[target] = dets[:, 4] < self.high_confidence
        width = self.feature_dim + self.cue_dim
        if not width:
            return det_tlwh, None, low
        if len(features) != self.num_streams:
            raise ValueError(f"expected features for {self.num_streams} streams, "
                             f"got {len(features)}")
        rows = []
        for s, (f, n) in enumerate(zip(features, counts, strict=True)):
            f = np.asarray(f, np.float32)
            if f.shape != (n, width) and not (n == 0 and f.size == 0):
                raise ValueError(f"stream {s}: features must be [{n}, {width}] "
                                 f"(one row per detection), got shape {f.shape}")
            rows.append(f.reshape(n, width))
        rows = np.concatenate(rows)
        bad = ~np.isfinite(rows).all(axis=1)
        if bad.any():
            s, row = _first_bad(bad, counts)
            raise ValueError(f"stream {s}: features of detection {row} are not finite")
        embedding = rows[:, :self.feature_dim]
        norm = np.linalg.norm(embedding, axis=1, keepdims=True)
        padded = np.zeros((self.num_streams, size, width), np.float32)
        flat = padded.reshape(-1, width)
        flat[target, :self.feature_dim] = embedding / np.maximum(norm, 1e-12)
        flat[target, self.feature_dim:] = rows[:, self.feature_dim:]
        return det_tlwh, padded, low

    def step(self, detections, features=None, active=None):
        """Advance every stream by one frame.

        detections: S arrays [D_s, 5] (x, y, w, h, score; px), possibly empty.
        features: S arrays [D_s, F + C] when ``feature_dim`` or ``cue_dim`` > 0, else None.
        active: optional [S] bool; inactive streams (ended, or not started) are left untouched.
        Returns S arrays [K_s, 7] of output rows (frame, id, x, y, w, h, score) that became
        final in this step. Rows carry their frame number: with ``emit_tentative`` and
        ``fill_gaps`` some are for earlier frames, and with filtered boxes a frame's rows are
        returned by the next step (or by ``finish``), once its correction has run.
        """
        if len(detections) != self.num_streams:
            raise ValueError(f"expected detections for {self.num_streams} streams, "
                             f"got {len(detections)}")
        wants = self.feature_dim + self.cue_dim
        if wants and features is None:
            raise ValueError("this tracker was built with feature_dim or cue_dim > 0: pass features")
        if not wants and features is not None:
            raise ValueError("features given, but this tracker was built with feature_dim=0, cue_dim=0")
        dets, counts = _stacked_detections(detections)
        _validate_detections(dets, counts)
        first_row = counts.cumsum() - counts       # each stream's first row in ``dets``
        det_tlwh, det_features, low = self._device_inputs(dets, counts, first_row, features)
        life = self.life
        status = life.status
        if active is None:
            active, live_counts = slice(None), counts       # every stream
        else:
            active = np.asarray(active, bool)
            status = np.where(active[:, None], status, FREE)
            live_counts = np.where(active, counts, 0)
        tentative, confirmed = status == TENTATIVE, status == CONFIRMED
        valid = tentative | confirmed

        self.state, self._corrected_boxes, costs = self._advance(
            self.state, *(self._deferred or self._no_correction()), status, det_tlwh,
            live_counts, det_features)
        outputs = self._write_previous()
        self.frame[active] += 1
        life.time_since_update += valid
        cascade, iou_stage = np.asarray(costs)
        det_mask = np.arange(det_tlwh.shape[1]) < live_counts[:, None]

        matched_det, unmatched = self._match(cascade, iou_stage, tentative, confirmed, det_mask, low)

        # Frames missed before this match (for gap filling), read before the counter resets.
        gaps = np.where(matched_det >= 0, life.time_since_update - 1, 0)
        confirmed_now = self._update_lifecycle(matched_det, tentative, confirmed)
        new_det = self._start_tracks(unmatched)
        if self.capacity > matched_det.shape[1]:     # _start_tracks needed more slots
            pad = ((0, 0), (0, self.capacity - matched_det.shape[1]))
            matched_det = np.pad(matched_det, pad, constant_values=-1)
            gaps, confirmed_now = np.pad(gaps, pad), np.pad(confirmed_now, pad)
            self.state = self._place(track_state.grow(self.state, self.capacity))
        # The correction runs fused into the next frame's device call: one call per frame.
        assignment = np.empty((*matched_det.shape, 2), np.int32)
        assignment[..., 0], assignment[..., 1] = matched_det, new_det
        self._deferred = (assignment, det_tlwh, det_features)
        rows = self._rows(matched_det, new_det, gaps, confirmed_now, dets, first_row)
        if self.params.output_boxes == "filtered":
            self._unwritten = rows        # boxes replaced once the correction has run
            return outputs or [np.zeros((0, ROW_WIDTH)) for _ in range(self.num_streams)]
        return self._write(rows)

    def _no_correction(self):
        """A deferred correction that changes nothing (the first frame has none), shaped
        like a frame without detections: the first frame runs the same compiled program."""
        width = self.feature_dim + self.cue_dim
        return (np.full((self.num_streams, self.capacity, 2), -1, np.int32),
                np.zeros((self.num_streams, MIN_DETECTION_SLOTS, 4), np.float32),
                np.zeros((self.num_streams, MIN_DETECTION_SLOTS, width), np.float32)
                if width else None)

    def finish(self):
        """Rows still held back at the end of a run (filtered boxes of the last frame).

        Tentative tracks that never confirmed are dropped, as they would be on a miss.
        """
        self._apply_deferred()
        return self._write_previous() or [np.zeros((0, ROW_WIDTH))
                                          for _ in range(self.num_streams)]

    def _write_previous(self):
        """Write the last frame's rows with their Kalman-corrected boxes (filtered mode)."""
        if self._unwritten is None:
            return None
        boxes = np.asarray(self._corrected_boxes)
        s, t, rows = self._unwritten[:3]
        rows[:, 2:6] = boxes[s, t]
        rows, self._unwritten = self._unwritten, None
        return self._write(rows)

    def _match(self, cascade, iou_stage, tentative, confirmed, det_mask, low=None):
        """All streams: cascade (or one Hungarian) over confirmed tracks (the device gated
        ``cascade`` to them), then the IoU stage for tentative tracks and confirmed ones
        missed this frame only (Deep SORT), then -- with ``low`` [S, D], the low-score
        detections -- BYTE's stage: those confirmed tracks still unmatched against the
        low-score detections, by IoU. tentative, confirmed [S, T]; det_mask [S, D].

        Returns (matched_det [S, T], unmatched ordinary detections [S, D] bool: new tracks).
        """
        life = self.life
        levels = life.time_since_update if self.params.matching == "cascade" else None
        high = det_mask if low is None else det_mask & ~low
        first = assign.solve_streams(cascade, cols=None if low is None else high, levels=levels)
        free_dets = high & ~_used(first, det_mask.shape)
        seen_last = confirmed & (life.time_since_update == 1)
        candidates = tentative | (seen_last & (first < 0))
        matched = first
        if candidates.any() and free_dets.any():
            second = assign.solve_streams(iou_stage, candidates, free_dets)
            matched, free_dets = np.maximum(first, second), free_dets & ~_used(second, det_mask.shape)
        if low is not None and low.any():
            candidates = seen_last & (matched < 0)
            if candidates.any():
                gated = np.where(iou_stage <= self.association.byte_max_iou_distance, iou_stage, INFEASIBLE)
                matched = np.maximum(matched, assign.solve_streams(gated, candidates, det_mask & low))
        return matched, free_dets

    def _update_lifecycle(self, matched_det, tentative, confirmed):
        """Hits, misses, confirmation and deletion after this frame's matches; tentative and
        confirmed [S, T]: the slots' status before them. Returns the tracks confirmed now."""
        life, p = self.life, self.params
        matched = matched_det >= 0
        life.hits += matched
        life.time_since_update[matched] = 0
        # A tentative track dies on its first miss: one with n_init hits was matched just now.
        confirmed_now = tentative & (life.hits >= p.n_init)
        life.status[confirmed_now] = CONFIRMED
        dead = ~matched & (tentative | (confirmed & (life.time_since_update > p.max_age)))
        life.status[dead] = FREE
        life.track_id[dead] = 0
        life.num_held[dead] = 0
        return confirmed_now

    def _start_tracks(self, unmatched):
        """Put each unmatched detection ([S, D] bool) in a free slot; returns new_det [S, T]."""
        life = self.life
        if not unmatched.any():
            return np.full(life.status.shape, -1, np.int64)
        need = unmatched.sum(axis=1)
        spare = (life.status == FREE).sum(axis=1) - need
        if spare.min() < 0:
            capacity = self.capacity
            while capacity - self.capacity + spare.min() < 0:
                capacity *= 2
            life.grow(capacity)
        new_det = np.full(life.status.shape, -1, np.int64)
        s, d = unmatched.nonzero()
        rank = (unmatched.cumsum(axis=1) - 1)[s, d]              # k-th new track of its stream
        free_first = (life.status != FREE).argsort(axis=1, kind="stable")
        t = free_first[s, rank]
        new_det[s, t] = d
        life.status[s, t] = TENTATIVE if self.params.n_init > 1 else CONFIRMED
        life.track_id[s, t] = self.next_id[s] + rank
        life.hits[s, t] = 1
        life.time_since_update[s, t] = 0
        self.next_id += need
        return new_det

    def _rows(self, matched_det, new_det, gaps, confirmed_now, dets, first_row):
        """Output plan for the tracks matched or started this frame, all streams:
        (stream [K], slot [K], rows [K, 7] with detection boxes, confirmed [K],
        just confirmed [K], gap [K]). dets [N, 5]: the frame's stacked detections, each
        stream's from first_row [S]."""
        life = self.life
        det_index = np.maximum(matched_det, new_det)   # a slot has at most one of them
        s, t = (det_index >= 0).nonzero()
        rows = np.empty((len(s), ROW_WIDTH))
        rows[:, 0] = self.frame[s]
        rows[:, 1] = life.track_id[s, t]
        rows[:, 2:] = dets[first_row[s] + det_index[s, t]]
        return s, t, rows, life.status[s, t] == CONFIRMED, confirmed_now[s, t], gaps[s, t]

    def _write(self, plan):
        """Output rows per stream from a ``_rows`` plan: confirmed tracks' rows, plus
        held-back history.

        With ``emit_tentative`` a tentative track's rows are held back and written when it
        is confirmed (dropped if it dies first), so tracks are reported from their first frame.
        With ``fill_gaps`` a track re-detected after a short gap also gets rows for the
        missed frames, interpolated linearly from its last row.
        """
        p, life = self.params, self.life
        s, t, rows, confirmed, just_confirmed, gap = plan
        # Each part is skipped when empty: at S = 1 a NumPy call's fixed cost is what counts.
        all_confirmed = confirmed.all()
        parts, owners = ([rows], [s]) if all_confirmed else ([rows[confirmed]], [s[confirmed]])
        if p.fill_gaps and gap.any():
            i = ((gap > 0) & (gap <= p.fill_gaps)).nonzero()[0]   # only confirmed tracks miss
            if i.size:
                parts.append(interpolate(life.last_row[s[i], t[i]], rows[i]))
                owners.append(s[i].repeat(gap[i]))
        life.last_row[s, t] = rows
        if p.emit_tentative and p.n_init > 1:
            if not all_confirmed:                    # hold: at most n_init - 1 rows each
                i = (~confirmed).nonzero()[0]
                si, ti = s[i], t[i]
                count = life.num_held[si, ti]
                life.held[si, ti, count] = rows[i]
                life.num_held[si, ti] = count + 1
            if just_confirmed.any():                 # release, oldest first
                i = just_confirmed.nonzero()[0]
                si, ti = s[i], t[i]
                count = life.num_held[si, ti]
                parts.append(life.held[si, ti][np.arange(p.n_init - 1) < count[:, None]])
                owners.append(si.repeat(count))
                life.num_held[si, ti] = 0
        if len(parts) == 1:
            return self._per_stream(parts[0], owners[0])
        return self._per_stream(np.concatenate(parts), np.concatenate(owners))

    def _per_stream(self, out, owner):
        """Rows [K, 7] with their streams owner [K] -> S arrays, rows in order within each."""
        if self.num_streams == 1:
            return [out]
        out = out[owner.argsort(kind="stable")]
        bounds = np.cumsum(np.bincount(owner, minlength=self.num_streams)).tolist()
        return [out[a:b] for a, b in zip([0, *bounds[:-1]], bounds)]
