"""One frame's matching stages, all streams at once: Deep SORT's cascade and IoU stage, then
ByteTrack's low-score stage (BYTE).

Written once for both paths: on NumPy arrays with the host's solver (``assign.solve_streams``,
the reference), and on JAX arrays inside the device-resident step with the JAX one
(``assign.augmenting.solve_streams``).
"""

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from mptjax import assign
from mptjax.core.arrays import row_scatter
from mptjax.core.costs import INFEASIBLE


def used(matched, shape: tuple):
    """[S, T] matched detection indices (-1: none) -> [S, D] bool: detections taken."""
    return row_scatter(shape[1], matched % (shape[1] + 1), True, fill=False)   # -1: the spare column


def _worth_solving(*masks) -> bool:
    """Whether a stage has candidates: tested on the host, where skipping saves time; a
    traced stage always runs (its solver finds nothing to match)."""
    return not isinstance(masks[0], np.ndarray) or all(m.any() for m in masks)


class Candidates(NamedTuple):
    """Who takes part in a frame's matching: NumPy arrays on the host, JAX ones on the device."""

    tentative: Any           # [S, T] bool
    confirmed: Any           # [S, T] bool
    time_since_update: Any   # [S, T] frames since each track's last match, this frame counted
    det_mask: Any            # [S, D] bool: real detections (the rest is padding)
    low: Any = None          # [S, D] bool: BYTE's low-score detections, or None (BYTE off)


class MatchPolicy(NamedTuple):
    """How a frame's stages match (the config's ``tracker.matching`` and BYTE's gate)."""

    cascade_levels: bool = True              # Deep SORT's cascade by age, or one Hungarian
    byte_max_iou_distance: Any = 0.5         # BYTE's stage: 1 - IoU at most this; one, or [S]
    unmatched_cost: Any = 0.0                # the first stage's price of a pair left unmatched; one, or [S]
                                             # (0: none, as many pairs as the gates allow)
    stale_cost: Any = 0.0                    # the first stage's extra cost of a track's pairs at a whole
                                             # life unmatched; one, or [S] (0: none)


def stale(time_since_update, frames, policy: MatchPolicy, max_age):
    """[S, T] extra cost of each track's pairs in the first stage: ``policy.stale_cost`` x the
    part of its life (``max_age`` frames, one or [S]: ``Limits.max_age``) it had spent unmatched
    before the previous step, at most all of it -- a soft cascade: a track seen last step wins
    a contested detection from one missed for a while by what their costs leave between them,
    not always (Deep SORT's cascade decides crossings by age alone)."""
    xp = time_since_update.__array_namespace__()
    missed = time_since_update - (1 if frames is None else frames[:, None])
    life = xp.maximum(xp.reshape(xp.asarray(max_age, dtype=xp.float32), (-1, 1)), 1.0)
    cost = xp.reshape(xp.asarray(policy.stale_cost, dtype=xp.float32), (-1, 1))
    return cost * xp.clip(missed / life, 0.0, 1.0)


def match(cascade: np.ndarray, iou_stage: np.ndarray, who: Candidates, policy: MatchPolicy = MatchPolicy(),
          frames: np.ndarray | None = None, solve: Callable = assign.solve_streams, max_age=1) -> tuple:
    """Match tracks to detections: the cascade (or one Hungarian, without
    ``policy.cascade_levels``) over the tracks the device gated ``cascade`` to (confirmed ones;
    all when detecting every n-th frame), then the IoU stage for the tentative tracks and the
    confirmed ones missed this frame only, both still unmatched, then -- with ``who.low``, the
    low-score detections -- BYTE's stage: those confirmed tracks still unmatched against the
    low-score detections, by IoU (1 - IoU at most ``policy.byte_max_iou_distance``).

    cascade, iou_stage [S, T, D] costs; frames [S]: frames since each stream's previous step
    (None: 1), so that "missed this frame only" means matched at the previous step. The first
    stage pays ``policy.unmatched_cost`` for a track and a detection it leaves unmatched
    (``assign.hungarian``) and ``stale`` on each track's pairs (max_age: the tracks' life, one
    or [S]); the later stages, whose costs are IoUs within their gates, take the most pairs.
    solve: the assignment solver (``assign.solve_streams``' contract); the arrays are NumPy
    ones for the host's, JAX ones for ``assign.augmenting.solve_streams``.
    Returns (matched_det [S, T] (-1: none), unmatched ordinary detections [S, D] bool: the
    new tracks).
    """
    tentative, confirmed, time_since_update, det_mask, low = who
    xp = det_mask.__array_namespace__()
    levels = time_since_update if policy.cascade_levels else None
    high = det_mask if low is None else det_mask & ~low
    price = xp.broadcast_to(xp.asarray(policy.unmatched_cost, dtype=cascade.dtype), cascade.shape[:1])
    if xp is not np or np.any(policy.stale_cost):      # the host skips a cost of 0 in every stream
        extra = stale(time_since_update, frames, policy, max_age).astype(cascade.dtype)
        cascade = xp.where(cascade < INFEASIBLE, cascade + extra[:, :, None], cascade)
    first = solve(cascade, None, None if low is None else high, levels, xp.where(price > 0, price, xp.inf))
    free_dets = high & ~used(first, det_mask.shape)
    seen_last = confirmed & (time_since_update == (1 if frames is None else frames[:, None]))
    candidates = (tentative | seen_last) & (first < 0)     # tentative ones may be matched already
    matched = first
    if _worth_solving(candidates, free_dets):
        second = solve(iou_stage, candidates, free_dets)
        matched, free_dets = xp.maximum(first, second), free_dets & ~used(second, det_mask.shape)
    if low is not None and _worth_solving(low):
        candidates = seen_last & (matched < 0)
        if _worth_solving(candidates):
            gate = xp.reshape(xp.asarray(policy.byte_max_iou_distance), (-1, 1, 1))
            gated = xp.where(iou_stage <= gate, iou_stage, INFEASIBLE)
            matched = xp.maximum(matched, solve(gated, candidates, det_mask & low))
    return matched, free_dets
