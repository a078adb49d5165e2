"""One frame of the tracker, written once for both loops.

``track_frame`` is the frame's whole sequence: the device call (``advance``: the previous frame's
Kalman correction, then this frame's prediction and gated costs), the matching stages
(``matching.match``), the life cycle (``lifecycle``) and the frame's ``SlotRecord``, from which
``output.RowWriter`` writes rows. The host's ``Tracker.step`` runs it on NumPy arrays around
one jitted ``advance`` (costs fetched, scipy's solver); the device-resident loop
(``tracker.resident``) runs it traced inside ``lax.scan`` with the JAX solver.
"""

from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from mptjax import assign
from mptjax.core import association
from mptjax.core import state as track_state
from mptjax.core.association import AssociationParams, Switches
from mptjax.core.costs import gate
from mptjax.core.state import TrackState
from mptjax.tracker.lifecycle import (
    CONFIRMED,
    FREE,
    TENTATIVE,
    Limits,
    Slots,
    after_matches,
    capacity_for,
    grown,
    with_new_tracks,
)
from mptjax.tracker.matching import Candidates, MatchPolicy, match
from mptjax.tracker.output import SlotRecord


class Deferred(NamedTuple):
    """A frame's Kalman correction, run at the start of the next frame's device call (one
    device call a frame)."""

    assignment: Any        # [S, T, 2] int32: the (matched, new) detection of each slot, -1
    det_tlwh: Any          # [S, D, 4] float32 px: that frame's padded detections
    features: Any          # [S, D, F + C] float32, or None


class FrameInputs(NamedTuple):
    """A frame of S streams, padded to D detections (``inputs.pack``)."""

    det_tlwh: Any          # [S, D, 4] float32 px
    num_dets: Any          # [S] int32 real detections (the rest is padding)
    low: Any = None        # [S, D] bool: BYTE's low-score detections, or None
    features: Any = None   # [S, D, F + C] float32, or None
    active: Any = None     # [S] bool: the streams that have this frame (None: all)
    elapsed: Any = None    # [S] int32 >= 1: frames since each stream's previous step (None: 1)
    warps: Any = None      # [S, 2, 3] float32: the camera's motion since then (None: static)
    unborn: Any = None     # [S, D] bool: detections below the birth threshold, or None
    scores: Any = None     # [S, D] float32 scores, where the costs fuse them (``fuse_score``), or None


class Carry(NamedTuple):
    """What a frame starts from: the device state, the slots' life cycle, the correction due."""

    state: TrackState
    slots: Slots
    deferred: Deferred


def track_frame(carry: Carry, x: FrameInputs, advance: Callable, policy: MatchPolicy, limits: Limits,
         solve: Callable = assign.solve_streams) -> tuple[Carry, SlotRecord, Any]:
    """One frame of every stream. advance: ``advance`` with the association bound (values,
    switches); policy, limits: the matching rules and life-cycle limits; solve: the solver.

    On the host (NumPy slots) the costs come back to NumPy and a frame with more new tracks
    than free slots gets twice the slots at once; traced, it is only flagged.
    Returns (the next carry, the frame's record, whether slots ran short).
    """
    on_host = isinstance(carry.slots.status, np.ndarray)
    xp = np if on_host else jnp
    status, num_dets = carry.slots.status, x.num_dets
    if x.active is not None:                         # inactive streams: no tracks, no detections
        status = xp.where(x.active[:, None], status, FREE)
        num_dets = xp.where(x.active, num_dets, 0)
    tentative, confirmed = status == TENTATIVE, status == CONFIRMED
    # what the device half reads (each host array handed to a jitted call costs a conversion)
    state, boxes, costs = advance(carry.state, carry.deferred, status,
                                  x._replace(num_dets=num_dets, low=None, active=None, unborn=None))
    cascade, iou_stage = np.asarray(costs) if on_host else costs
    elapsed = 1 if x.elapsed is None else x.elapsed[:, None]
    slots = carry.slots._replace(time_since_update=carry.slots.time_since_update + (tentative | confirmed) * elapsed)
    det_mask = xp.arange(x.det_tlwh.shape[1]) < num_dets[:, None]
    who = Candidates(tentative, confirmed, slots.time_since_update, det_mask, x.low)
    matched_det, unmatched = match(cascade, iou_stage, who, policy, x.elapsed, solve, limits.max_age)
    if x.unborn is not None:                         # matched like the rest; no track of their own
        unmatched = unmatched & ~x.unborn
    gaps = xp.where(matched_det >= 0, slots.time_since_update - 1, 0)    # frames missed before this match
    slots, confirmed_now, dead = after_matches(slots, matched_det, tentative, confirmed, limits)
    short = ((slots.status == FREE).sum(axis=1) < unmatched.sum(axis=1)).any()
    if on_host and short:                            # the device loop reruns its chunk instead
        capacity = capacity_for(slots, unmatched)
        pad = ((0, 0), (0, capacity - slots.capacity))
        matched_det, gaps = np.pad(matched_det, pad, constant_values=-1), np.pad(gaps, pad)
        confirmed_now, dead = np.pad(confirmed_now, pad), np.pad(dead, pad)
        slots, state = grown(slots, capacity), track_state.grow(state, capacity)
    slots, new_det = with_new_tracks(slots, unmatched, limits.n_init)
    corrected = matched_det if x.active is None else \
        xp.where(x.active[:, None], matched_det, association.NOT_STEPPED)   # inactive streams: left as they are
    assignment = xp.stack([corrected, new_det], axis=-1).astype(xp.int32)
    record = SlotRecord(xp.maximum(matched_det, new_det), gaps, slots.track_id, slots.status, confirmed_now,
                        dead, boxes)                 # a slot has a match or a start, not both
    return Carry(state, slots, Deferred(assignment, x.det_tlwh, x.features)), record, short


@partial(jax.jit, static_argnames="switches")
def advance(state: TrackState, deferred: Deferred, status: ArrayLike, x: FrameInputs,
            values: AssociationParams, switches: Switches) -> tuple[TrackState, Array, Array]:
    """The device half of a frame: ``core.association.correct`` for the previous frame (``deferred``)
    fused with ``frame_costs`` for this one (``x``: its detections, features, frames since the
    last step and camera motion): one device call a frame instead of two.

    status [S, T] (``FREE`` / ``TENTATIVE`` / ``CONFIRMED``); values, switches: the association
    (``core.association.predict_and_cost``'s).
    Returns (state, corrected boxes of the previous frame [S, T, 4] tlwh, costs [2, S, T, D]).
    """
    assignment, prev_det_tlwh, prev_features = deferred
    state, boxes = association.correct_and_box(state, assignment[..., 0], assignment[..., 1],
                                             prev_det_tlwh, prev_features, values, switches)
    state, costs = frame_costs(state, status, x, values, switches)
    return state, boxes, costs


@partial(jax.jit, static_argnames="switches")
def frame_costs(state: TrackState, status: ArrayLike, x: FrameInputs, values: AssociationParams,
                switches: Switches) -> tuple[TrackState, Array]:
    """``core.association.predict_and_cost`` for the tracks of the slots' status [S, T] and the frame
    ``x`` (its detections, features and scores; the frames since the last step and the
    camera's motion). Returns (predicted state, costs [2, S, T, D]: the cascade cost, over
    confirmed tracks (all tracks of a stream whose frames since its last step were more than
    one), and the IoU-stage cost over all).
    """
    frames = x.elapsed
    det_mask = jnp.arange(x.det_tlwh.shape[1]) < x.num_dets[:, None]
    confirmed = status == CONFIRMED
    # The cascade is for confirmed tracks; where a stream's frames were left out (detecting every
    # n-th frame), tentative ones join it, gated by the Mahalanobis distance alone: a new track
    # has no velocity yet, and n frames on its person has often left any IoU gate (a walker moves
    # about a box width in 5 frames), so it would die before its n_init-th hit (measured:
    # docs/results.md). Per stream: a batch's streams may step over different gaps (live
    # cameras), and each gets what it would alone.
    dets = association.Detections(x.det_tlwh, det_mask, x.features, x.scores)
    skipped = None if frames is None else (frames > 1)[:, None]           # [S, 1]: frames were left out
    state, cascade, iou_stage = association.predict_and_cost(state, status != FREE, dets, values, switches, frames,
                                                           x.warps, None if frames is None else confirmed | ~skipped)
    in_cascade = confirmed if frames is None else jnp.where(skipped, status != FREE, confirmed)
    cascade = gate(cascade, in_cascade[..., None])
    return state, jnp.stack([cascade, iou_stage])
