"""The device-resident loop: a run whose detections are known in advance (det files, a
finished detection pass), every frame of every stream inside one jitted ``lax.scan`` per
chunk of frames.

``Tracker.step`` makes one device call a frame around the host's matching (scipy) and life
cycle. ``run`` hands the device whole chunks: per frame the prediction and costs
(``core.step.frame_costs``), the matching stages (``tracker.matching.match``, the same
function the host runs) with the JAX solver (``assign.augmenting``), the life cycle
(``tracker.lifecycle``'s functions, the host's too) and the Kalman correction, with nothing
on the host in between. Each frame leaves a record per slot; the host turns the records into
rows afterwards with ``tracker.output``, as the host loop writes them. The host loop stays
the reference: the two agree wherever the assignments' optima are unique (the dev sequences:
identical results, tested).

The slots are fixed within a chunk: a chunk that needs more reruns with twice as many.
"""

from collections.abc import Callable, Iterable, Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mptjax.assign import augmenting
from mptjax.core import state as track_state
from mptjax.core import step as core_step
from mptjax.core.state import CONFIRMED, FREE, TENTATIVE
from mptjax.rows import empty
from mptjax.tracker import Tracker, output
from mptjax.tracker.inputs import Step
from mptjax.tracker.lifecycle import Counts, after_matches, with_new_tracks
from mptjax.tracker.matching import match

# Frames per device call: larger chunks mean fewer calls, more memory for the records.
CHUNK = 64
_INT16_MAX = np.iinfo(np.int16).max


class Frames(NamedTuple):
    """A chunk's inputs, K frames of S streams padded to D detections."""

    det_tlwh: np.ndarray          # [K, S, D, 4] float32 px
    num_dets: np.ndarray          # [K, S] int32
    low: np.ndarray | None        # [K, S, D] bool: BYTE's low-score detections, or None
    features: np.ndarray | None   # [K, S, D, F + C] float32, or None
    active: np.ndarray            # [K, S] bool: the stream has this frame
    elapsed: np.ndarray           # [K, S] int32: frames since the stream's previous step
    warps: np.ndarray | None      # [K, S, 2, 3] float32: the camera's motion since then, or None


class SlotRecord(NamedTuple):
    """What a frame leaves per slot for writing its rows, [S, T] (stacked over frames)."""

    det_index: jax.Array      # int16: the detection matched or started with, -1
    gaps: jax.Array           # int16: frames missed before this match
    track_id: jax.Array       # int32
    status: jax.Array         # int8, after the frame
    confirmed_now: jax.Array  # bool
    dead: jax.Array           # bool: the track died in this frame
    boxes: jax.Array          # [S, T, 4] float32 tlwh: the previous frame's, Kalman-corrected


class _Carry(NamedTuple):
    state: track_state.TrackState
    counts: Counts
    # The frame's correction runs in the next frame's ``core_step.advance``, as on the host
    # (one program for both: the same float results): (matched, new) detection per slot
    # [S, T, 2], and that frame's detections [S, D, 4] and features.
    assignment: jax.Array
    det_tlwh: jax.Array
    features: jax.Array | None
    overflow: jax.Array       # [] bool: a frame had more new tracks than free slots


def _frame(carry, x, limits, values, switches, cascade_levels, sparse):
    """One frame of every stream: the previous frame's correction, then predict, cost,
    match and the life cycle."""
    det_tlwh, num_dets, low, features, active, elapsed, warps = x
    counts = carry.counts
    status = jnp.where(active[:, None], counts.status, FREE)
    tentative, confirmed = status == TENTATIVE, status == CONFIRMED
    frames = elapsed if sparse else None
    state, boxes, (cascade, iou_stage) = _computed_once(partial(
        core_step.advance, carry.state, carry.assignment, carry.det_tlwh, carry.features, status,
        det_tlwh, num_dets, features, values, switches, frames, warps), num_dets)
    since = counts.time_since_update + (tentative | confirmed) * elapsed[:, None]
    counts = counts._replace(time_since_update=since)
    det_mask = jnp.arange(det_tlwh.shape[1]) < num_dets[:, None]
    matched_det, unmatched = match(cascade, iou_stage, tentative, confirmed, det_mask, since,
                                   cascade_levels, low, values.byte_max_iou_distance, frames,
                                   solve=augmenting.solve_streams)
    gaps = jnp.where(matched_det >= 0, since - 1, 0)
    max_age, n_init = limits
    counts, confirmed_now, dead = after_matches(counts, matched_det, tentative, confirmed, max_age, n_init)
    short = ((counts.status == FREE).sum(axis=1) < unmatched.sum(axis=1)).any()
    counts, new_det = with_new_tracks(counts, unmatched, n_init)
    record = SlotRecord(jnp.maximum(matched_det, new_det).astype(jnp.int16),
                        jnp.minimum(gaps, _INT16_MAX).astype(jnp.int16), counts.track_id.astype(jnp.int32),
                        counts.status.astype(jnp.int8), confirmed_now, dead, boxes)
    assignment = jnp.stack([matched_det, new_det], axis=-1).astype(jnp.int32)
    return _Carry(state, counts, assignment, det_tlwh, features, carry.overflow | short), record


def _computed_once(fn, counts):
    """fn()'s result, computed once. XLA:CPU fuses an elementwise chain such as the costs into
    each of its consumers -- the solver has many -- and so computes it again for each
    (measured: the frame twice as slow); it drops optimization barriers, but not a
    conditional's boundary. counts: any input >= 0, so that the branch always runs."""
    shapes = jax.eval_shape(fn)
    return jax.lax.cond(jnp.min(counts) >= 0, fn,
                        lambda: jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shapes))


@partial(jax.jit, static_argnames=("switches", "cascade_levels", "sparse"))
def run_chunk(carry: _Carry, frames: Frames, limits: tuple, values: jax.Array, switches: core_step.Switches,
              cascade_levels: bool, sparse: bool) -> tuple[_Carry, SlotRecord]:
    """K frames (``Frames``) from carry; limits: (max_age, n_init), each [S]; values [S, P],
    switches: the tracker's association (``core.step.stream_values``). Returns
    the carry after them and the frames' ``SlotRecord`` [K, S, T]."""
    body = partial(_frame, limits=limits, values=core_step.unpacked(values, switches), switches=switches,
                   cascade_levels=cascade_levels, sparse=sparse)
    return jax.lax.scan(body, carry, frames)


def run(tracker: Tracker, steps: Iterable[tuple], chunk: int = CHUNK,
        should_stop: Callable[[], bool] | None = None,
        progress: Callable[[int], None] | None = None) -> tuple[list, int]:
    """Run the steps on the device. Returns (each stream's rows [K_s, 7], all of them; the
    number of steps run).

    tracker: a new ``Tracker`` (no step taken): its settings, streams and slots.
    steps: ``tracker.inputs.Step``s (or tuples in its order), as ``Tracker.step`` takes them.
    should_stop: asked before each chunk; True ends the run there, with the rows so far.
    progress: called with the steps run after each chunk.
    The tracker is left as after the steps run and ``finish``.
    """
    if tracker.frame.any():
        raise ValueError("the device-resident loop starts from a new Tracker (this one has taken steps)")
    if tracker.params.between_detections != "interpolate":
        raise ValueError("the device-resident loop writes interpolated in-between frames only "
                         "(tracker.between_detections: interpolate)")
    steps = [Step(*s) for s in steps]
    moving = any(s.warps is not None for s in steps)
    packed = [(*tracker.pack_inputs(s.detections, s.features), _active(s.active, tracker.num_streams),
               _elapsed(s.frames, tracker.num_streams), _warps(tracker, s.warps) if moving else None)
              for s in steps]
    slots = max((p[1].det_tlwh.shape[1] for p in packed), default=1)
    settings = dict(values=tracker.values, switches=tracker.switches,
                    cascade_levels=tracker.params.matching == "cascade",
                    sparse=any(int(p[3].max(initial=1)) > 1 for p in packed))
    limits = (jnp.asarray(tracker.life.max_age, jnp.int32), jnp.asarray(tracker.life.n_init, jnp.int32))
    carry = _first_carry(tracker, slots)
    rows, done = _Rows(tracker), 0
    for begin in range(0, len(packed), chunk):
        if should_stop is not None and should_stop():
            break
        part = packed[begin:begin + chunk]
        frames = _chunk_frames(part, chunk, slots, tracker)
        after, records = run_chunk(carry, frames, limits, **settings)
        while bool(after.overflow):                   # more tracks than slots: twice the slots
            carry = _grown(carry, 2 * carry.state.shape[1])
            after, records = run_chunk(carry, frames, limits, **settings)
        carry = after
        rows.add(part, jax.device_get(records))
        done += len(part)
        if progress is not None:
            progress(done)
    correct_and_box = core_step.bind(core_step.correct_and_box, tracker.switches)
    tracker.state, boxes = correct_and_box(carry.state, carry.assignment[..., 0], carry.assignment[..., 1],
                                           carry.det_tlwh, carry.features, values=tracker.values)
    tracker.life.set_counts(jax.device_get(carry.counts))
    return rows.finish(np.asarray(boxes)), done


def _first_carry(tracker: Tracker, slots: int) -> _Carry:
    """The new tracker's state, and a previous frame with nothing to correct."""
    num_streams, width = tracker.num_streams, tracker.feature_dim + tracker.cue_dim
    return _Carry(tracker.state, Counts(*(jnp.asarray(a, jnp.int32) for a in tracker.life.counts)),
                  jnp.full((num_streams, tracker.capacity, 2), -1, jnp.int32),
                  jnp.zeros((num_streams, slots, 4), jnp.float32),
                  jnp.zeros((num_streams, slots, width), jnp.float32) if width else None,
                  jnp.asarray(False))


def _active(active, num_streams):
    return np.ones(num_streams, bool) if active is None else np.asarray(active, bool)


def _elapsed(frames, num_streams):
    return np.ones(num_streams, np.int32) if frames is None else np.asarray(frames, np.int32)


def _warps(tracker, warps):
    """A step's camera motion [S, 2, 3] float32, identities for None (as the host checks it)."""
    if warps is None:
        return np.broadcast_to(np.eye(2, 3, dtype=np.float32), (tracker.num_streams, 2, 3))
    return tracker.checked_warps(warps)


def _chunk_frames(part: Sequence[tuple], chunk: int, slots: int, tracker: Tracker) -> Frames:
    """Up to ``chunk`` packed steps -> ``Frames`` of exactly ``chunk`` frames (the last
    chunk padded with frames no stream has), detections padded to ``slots``."""
    num_streams, width = tracker.num_streams, tracker.feature_dim + tracker.cue_dim
    det_tlwh = np.zeros((chunk, num_streams, slots, 4), np.float32)
    num_dets = np.zeros((chunk, num_streams), np.int32)
    low = np.zeros((chunk, num_streams, slots), bool) if tracker.high_confidence is not None else None
    features = np.zeros((chunk, num_streams, slots, width), np.float32) if width else None
    active = np.zeros((chunk, num_streams), bool)
    elapsed = np.ones((chunk, num_streams), np.int32)
    moving = part[0][4] is not None
    warps = np.broadcast_to(np.eye(2, 3, dtype=np.float32), (chunk, num_streams, 2, 3)).copy() if moving else None
    for k, (stacked, inputs, on, frames, warp) in enumerate(part):
        d = inputs.det_tlwh.shape[1]
        det_tlwh[k, :, :d] = inputs.det_tlwh
        num_dets[k] = np.where(on, stacked.counts, 0)
        active[k], elapsed[k] = on, frames
        if low is not None:
            low[k, :, :d] = inputs.low
        if features is not None:
            features[k, :, :d] = inputs.features
        if warps is not None:
            warps[k] = warp
    return Frames(det_tlwh, num_dets, low, features, active, elapsed, warps)


def _grown(carry: _Carry, capacity: int) -> _Carry:
    """The carry with ``capacity`` slots (new ones free)."""
    pad = ((0, 0), (0, capacity - carry.state.shape[1]))
    counts = carry.counts._replace(**{name: jnp.pad(getattr(carry.counts, name), pad)
                                      for name in ("status", "track_id", "hits", "time_since_update")})
    assignment = jnp.pad(carry.assignment, pad + ((0, 0),), constant_values=-1)
    return carry._replace(state=track_state.grow(carry.state, capacity), counts=counts,
                          assignment=assignment, overflow=jnp.asarray(False))


class _Rows:
    """The rows of the records, frame by frame, as the host loop writes them: a frame's
    rows once its corrected boxes are known (with filtered boxes: in the next frame's record)."""

    def __init__(self, tracker: Tracker):
        self.tracker, self.unwritten = tracker, None
        self.filtered = tracker.params.output_boxes == "filtered"
        self.written = [[] for _ in range(tracker.num_streams)]

    def add(self, part: Sequence[tuple], records: SlotRecord) -> None:
        """A chunk's steps (packed) and their records [K, S, T]."""
        tracker, life = self.tracker, self.tracker.life
        if records.status.shape[2] > life.capacity:
            life.grow(records.status.shape[2])
        for k, (stacked, _, on, frames, _) in enumerate(part):
            self._write_unwritten(records.boxes[k])
            tracker.frame[on] += frames[on]
            life.status, life.track_id = records.status[k].astype(np.int32), records.track_id[k].astype(np.int64)
            life.num_held[records.dead[k]] = 0
            planned = output.plan(life, tracker.frame, records.det_index[k].astype(np.int64),
                                  records.gaps[k].astype(np.int64), records.confirmed_now[k],
                                  stacked.rows, stacked.first_row)
            self.unwritten = planned
            if not self.filtered:
                self._write_unwritten(None)

    def finish(self, boxes: np.ndarray) -> list:
        """The last frame's rows with its corrected boxes [S, T, 4]; -> each stream's rows."""
        self._write_unwritten(boxes)
        return [np.concatenate(r) if r else empty() for r in self.written]

    def _write_unwritten(self, boxes):
        if self.unwritten is None:
            return
        planned, self.unwritten = self.unwritten, None
        if self.filtered:
            planned.rows[:, 2:6] = boxes[planned.stream, planned.slot]
        tracker = self.tracker
        for stream, rows in enumerate(output.write(planned, tracker.life, tracker.params, tracker.num_streams)):
            if len(rows):
                self.written[stream].append(rows)
