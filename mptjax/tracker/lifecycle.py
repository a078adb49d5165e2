"""The track life cycle, all streams at once: hits, misses, confirmation, deletion, free slots
and IDs on arrays [S, T] (no Python object per track).

Written once for both loops: the host's ``Tracker`` runs these functions on NumPy arrays, the
device-resident loop (``tracker.resident``) on JAX arrays inside its jitted scan.
"""

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from mptjax.core.arrays import row_scatter
from mptjax.tracker.params import TrackerParams

# A slot's status, as the device step gets it (int32 [S, T]).
FREE, TENTATIVE, CONFIRMED = 0, 1, 2


class Slots(NamedTuple):
    """Every slot's place in the life cycle, [S, T] (and [S]): NumPy arrays on the host, JAX
    arrays in the device-resident loop."""

    status: Any             # FREE / TENTATIVE / CONFIRMED
    track_id: Any           # ID within its stream, from 1; 0 for free slots
    hits: Any               # consecutive-while-tentative, then total matches
    time_since_update: Any  # frames since the last match
    next_id: Any            # [S] the ID the next new track of each stream gets

    @property
    def capacity(self) -> int:
        return self.status.shape[1]


class Limits(NamedTuple):
    """Each stream's life-cycle limits [S] (``TrackerParams``), fixed for a run."""

    max_age: Any    # frames a confirmed track survives unmatched
    n_init: Any     # hits that confirm a track

    @classmethod
    def of(cls, params: Sequence[TrackerParams]) -> "Limits":
        return cls(*(np.array([getattr(p, name) for p in params], np.int64) for name in cls._fields))


def empty(num_streams: int, capacity: int) -> Slots:
    """No tracks, in ``capacity`` slots of each stream: NumPy, status int32, the rest int64."""
    z = lambda: np.zeros((num_streams, capacity), np.int64)
    return Slots(np.zeros((num_streams, capacity), np.int32), z(), z(), z(), np.ones(num_streams, np.int64))


def grown(slots: Slots, capacity: int) -> Slots:
    """slots with ``capacity`` slots per stream (the new ones free)."""
    xp = slots.status.__array_namespace__()
    pad = ((0, 0), (0, capacity - slots.capacity))
    return slots._replace(**{name: xp.pad(getattr(slots, name), pad) for name in Slots._fields[:-1]})


def capacity_for(slots: Slots, unmatched: np.ndarray) -> int:
    """The slots per stream (the capacity, doubled as often as needed) that leave a free slot
    for every unmatched detection [S, D] (host arrays)."""
    spare = int(((slots.status == FREE).sum(axis=1) - unmatched.sum(axis=1)).min())
    capacity = slots.capacity
    while capacity - slots.capacity + spare < 0:
        capacity *= 2
    return capacity


def after_matches(slots: Slots, matched_det, tentative, confirmed, limits: Limits):
    """Hits, misses, confirmation and deletion after a frame's matches [S, T] (-1: none).

    tentative, confirmed [S, T]: the slots' status before them (inactive streams: neither).
    Returns (slots, confirmed now [S, T], died [S, T]).
    """
    xp = matched_det.__array_namespace__()
    matched = matched_det >= 0
    hits = slots.hits + matched
    since = xp.where(matched, 0, slots.time_since_update)
    # A tentative track dies on its first miss: one with n_init hits was matched just now.
    confirmed_now = tentative & (hits >= limits.n_init[:, None])
    dead = ~matched & (tentative | (confirmed & (since > limits.max_age[:, None])))
    status = xp.where(dead, FREE, xp.where(confirmed_now, CONFIRMED, slots.status))
    return (slots._replace(status=status.astype(slots.status.dtype), hits=hits, time_since_update=since,
                           track_id=xp.where(dead, 0, slots.track_id)), confirmed_now, dead)


def with_new_tracks(slots: Slots, unmatched, n_init):
    """Start a track for each unmatched detection ([S, D] bool) of every stream, the k-th of
    them in the k-th free slot (which must exist), tentative (confirmed when n_init [S] is 1).
    Returns (slots, new_det [S, T]: the detection each slot starts with, or -1)."""
    xp = unmatched.__array_namespace__()
    if isinstance(unmatched, np.ndarray) and not unmatched.any():   # the host's common case, at no cost
        return slots, np.full(slots.status.shape, -1, np.int64)
    free = slots.status == FREE
    need = unmatched.sum(axis=1)
    rank = xp.cumsum(free, axis=1) - 1                     # each free slot's rank among them
    starts = free & (rank < need[:, None])
    num_dets = unmatched.shape[1]
    det_rank = xp.where(unmatched, xp.cumsum(unmatched, axis=1) - 1, num_dets)
    by_rank = row_scatter(num_dets, det_rank, xp.arange(num_dets)[None, :])   # k-th unmatched detection
    picked = xp.take_along_axis(by_rank, xp.clip(rank, 0, num_dets - 1), axis=1)
    fresh = xp.where(n_init > 1, TENTATIVE, CONFIRMED)[:, None]
    status = xp.where(starts, fresh, slots.status).astype(slots.status.dtype)
    return (Slots(status, xp.where(starts, slots.next_id[:, None] + rank, slots.track_id),
                  xp.where(starts, 1, slots.hits), xp.where(starts, 0, slots.time_since_update),
                  slots.next_id + need),
            xp.where(starts, picked, -1))
