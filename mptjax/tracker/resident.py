"""The device-resident loop: a run whose detections are known in advance (det files, a
finished detection pass), every frame of every stream inside one jitted ``lax.scan`` per
chunk of frames.

``Tracker.step`` makes one device call a frame around the host's matching (scipy) and life
cycle. ``run`` hands the device whole chunks of a ``TrackerProgram``'s frames: the scan's body is the same frame
(``tracker.frame.track_frame``) with the JAX solver (``assign.augmenting``) and nothing on the host in
between. Each frame leaves its ``SlotRecord``; the host turns the records into rows afterwards
with the tracker's own ``output.RowWriter``. The host loop stays the reference: the two agree
wherever the assignments' optima are unique (the dev sequences: identical results, tested).

The slots are fixed within a chunk: a chunk that needs more reruns with twice as many.
"""

from collections.abc import Callable, Iterable, Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mptjax.assign import augmenting
from mptjax.core import association
from mptjax.core import state as track_state
from mptjax.rows import empty
from mptjax.tracker import frame as tracker_frame
from mptjax.tracker.frame import Carry, FrameInputs
from mptjax.tracker.host import Tracker
from mptjax.tracker.inputs import DetectedFrame
from mptjax.tracker.lifecycle import Limits, Slots, grown
from mptjax.tracker.matching import MatchPolicy
from mptjax.tracker.output import SlotRecord
from mptjax.tracker.program import TrackerProgram

# Frames per device call: larger chunks mean fewer calls, more memory for the records.
CHUNK = 64
_INT16_MAX = np.iinfo(np.int16).max


class _Carry(NamedTuple):
    frame: Carry
    overflow: jax.Array       # [] bool: a frame had more new tracks than free slots


def _frame(carry: _Carry, x: FrameInputs, limits: Limits, values, switches, cascade_levels, sparse):
    """``tracker.frame.track_frame`` traced, its record made compact (int16 indices, int8 status)."""
    advance = lambda *args, **kwargs: _computed_once(partial(
        tracker_frame.advance, *args, values=values, switches=switches, **kwargs), x.num_dets)
    policy = MatchPolicy(cascade_levels, values.byte_max_iou_distance, values.unmatched_cost, values.stale_cost)
    after, record, short = tracker_frame.track_frame(carry.frame, x if sparse else x._replace(elapsed=None), advance,
                                              policy, limits, solve=augmenting.solve_streams)
    record = record._replace(det_index=record.det_index.astype(jnp.int16),
                             gaps=jnp.minimum(record.gaps, _INT16_MAX).astype(jnp.int16),
                             track_id=record.track_id.astype(jnp.int32), status=record.status.astype(jnp.int8))
    return _Carry(after, carry.overflow | short), record


def _computed_once(fn, counts):
    """fn()'s result, computed once. XLA:CPU fuses an elementwise chain such as the costs into
    each of its consumers -- the solver has many -- and so computes it again for each
    (measured: the frame twice as slow); it drops optimization barriers, but not a
    conditional's boundary. counts: any input >= 0, so that the branch always runs."""
    shapes = jax.eval_shape(fn)
    return jax.lax.cond(jnp.min(counts) >= 0, fn,
                        lambda: jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shapes))


@partial(jax.jit, static_argnames=("switches", "cascade_levels", "sparse"))
def run_chunk(carry: _Carry, frames: FrameInputs, limits: Limits, values: jax.Array, switches: association.Switches,
              cascade_levels: bool, sparse: bool) -> tuple[_Carry, SlotRecord]:
    """K frames (``FrameInputs`` [K, S, ...]) from carry; limits [S] each; values [S, P],
    switches: the tracker's association (``core.association.stream_values``). Returns
    the carry after them and the frames' ``SlotRecord`` [K, S, T]."""
    body = partial(_frame, limits=limits, values=association.unpacked(values, switches), switches=switches,
                   cascade_levels=cascade_levels, sparse=sparse)
    return jax.lax.scan(body, carry, frames)


class DeviceRun(NamedTuple):
    """What ``run`` returns."""

    rows: list            # each stream's rows [K_s, 7] that the steps made final
    steps: int            # the steps run (fewer than given when stopped)
    tracker: Tracker      # the host loop where the device left off: its ``finish()`` gives the rest

    def finished(self) -> list:
        """Each stream's rows [K_s, 7], those of ``tracker.finish()`` after them (once: it
        finishes the tracker)."""
        return [np.concatenate([a, b]) for a, b in zip(self.rows, self.tracker.finish(), strict=True)]


def run(program: TrackerProgram, steps: Iterable[tuple], chunk: int = CHUNK,
        should_stop: Callable[[], bool] | None = None,
        progress: Callable[[int], None] | None = None, capacity: int = 32) -> DeviceRun:
    """Run the steps on the device, from no tracks (``capacity`` slots a stream to begin with).

    program: the tracker's (``Tracker.program``, or ``TrackerProgram.from_config``).
    steps: ``tracker.inputs.DetectedFrame``s (or tuples in its order), as ``Tracker.step`` takes them.
    should_stop: asked before each chunk; True ends the run there, with the rows so far.
    progress: called with the steps run after each chunk.
    The rows equal the host loop's ``Tracker.step`` rows; ``DeviceRun.tracker.finish()`` gives
    what its ``finish()`` would.
    """
    if program.params.between_detections != "interpolate":
        raise ValueError("the device-resident loop writes interpolated in-between frames only "
                         "(tracker.between_detections: interpolate)")
    steps = [DetectedFrame(*s) for s in steps]
    moving = any(s.warps is not None for s in steps)
    packed = [(*program.pack_inputs(s.detections, s.features), _active(s.active, program.num_streams),
               _elapsed(s.frames, program.num_streams), _warps(program, s.warps) if moving else None)
              for s in steps]
    slots = max((p[1].det_tlwh.shape[1] for p in packed), default=1)
    settings = dict(values=program.values, switches=program.switches,
                    cascade_levels=program.params.matching == "cascade",
                    sparse=any(int(p[3].max(initial=1)) > 1 for p in packed))
    limits = Limits(*(jnp.asarray(a, jnp.int32) for a in program.limits))
    carry, writer = _first_carry(program, capacity, slots), program.writer(capacity)
    rows, done = [[] for _ in range(program.num_streams)], 0
    for begin in range(0, len(packed), chunk):
        if should_stop is not None and should_stop():
            break
        part = packed[begin:begin + chunk]
        frames = _chunk_frames(part, chunk, slots, program)
        after, records = run_chunk(carry, frames, limits, **settings)
        while bool(after.overflow):                   # more tracks than slots: twice the slots
            carry = _grown(carry, 2 * carry.frame.slots.capacity)
            after, records = run_chunk(carry, frames, limits, **settings)
        carry = after
        records = jax.device_get(records)
        for k, (stacked, _, on, elapsed, _) in enumerate(part):
            _extend(rows, writer.add(jax.tree.map(lambda a, k=k: a[k], records), stacked, on, elapsed))
        done += len(part)
        if progress is not None:
            progress(done)
    return DeviceRun([np.concatenate(r) if r else empty() for r in rows], done,
                     Tracker.at(program, _on_host(program, carry.frame), writer))


def _first_carry(program: TrackerProgram, capacity: int, det_slots: int) -> _Carry:
    """A new loop's state, and a previous frame with nothing to correct."""
    start = program.start(capacity)
    nothing = jax.tree.map(jnp.asarray, program.no_correction(capacity, det_slots))
    life = Slots(*(jnp.asarray(a, jnp.int32) for a in start.slots))
    return _Carry(Carry(start.state, life, nothing), jnp.asarray(False))


def _on_host(program: TrackerProgram, carry: Carry) -> Carry:
    """The device loop's last carry as the host loop keeps one (NumPy slots, placed state)."""
    return Carry(program.place(carry.state), Slots(np.asarray(carry.slots.status, np.int32),
                                                   *(np.asarray(a, np.int64) for a in carry.slots[1:])),
                 carry.deferred)


def _extend(rows: list, written: list) -> None:
    """Each stream's list of row arrays, extended by a step's rows (S arrays)."""
    for stream, r in enumerate(written):
        if len(r):
            rows[stream].append(r)


def _active(active, num_streams):
    return np.ones(num_streams, bool) if active is None else np.asarray(active, bool)


def _elapsed(frames, num_streams):
    return np.ones(num_streams, np.int32) if frames is None else np.asarray(frames, np.int32)


def _warps(program, warps):
    """A step's camera motion [S, 2, 3] float32, identities for None (as the host checks it)."""
    if warps is None:
        return np.broadcast_to(np.eye(2, 3, dtype=np.float32), (program.num_streams, 2, 3))
    return program.checked_warps(warps)


def _chunk_frames(part: Sequence[tuple], chunk: int, slots: int, program: TrackerProgram) -> FrameInputs:
    """Up to ``chunk`` packed steps -> ``FrameInputs`` [K, S, ...] of exactly K = ``chunk`` frames (the last
    chunk padded with frames no stream has), detections padded to ``slots``."""
    num_streams, width = program.num_streams, program.feature_dim + program.cue_dim
    det_tlwh = np.zeros((chunk, num_streams, slots, 4), np.float32)
    num_dets = np.zeros((chunk, num_streams), np.int32)
    low, unborn = (np.zeros((chunk, num_streams, slots), bool) if threshold is not None else None
                   for threshold in (program.high_confidence, program.birth_confidence))
    features = np.zeros((chunk, num_streams, slots, width), np.float32) if width else None
    scores = np.zeros((chunk, num_streams, slots), np.float32) if program.switches.fuse_score else None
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
        if unborn is not None:
            unborn[k, :, :d] = inputs.unborn
        if features is not None:
            features[k, :, :d] = inputs.features
        if scores is not None:
            scores[k, :, :d] = inputs.scores
        if warps is not None:
            warps[k] = warp
    return FrameInputs(det_tlwh, num_dets, low, features, active, elapsed, warps, unborn, scores)


def _grown(carry: _Carry, capacity: int) -> _Carry:
    """The carry with ``capacity`` slots (new ones free)."""
    c = carry.frame
    pad = ((0, 0), (0, capacity - c.slots.capacity), (0, 0))
    deferred = c.deferred._replace(assignment=jnp.pad(c.deferred.assignment, pad, constant_values=-1))
    return _Carry(Carry(track_state.grow(c.state, capacity), grown(c.slots, capacity), deferred),
                  jnp.asarray(False))
