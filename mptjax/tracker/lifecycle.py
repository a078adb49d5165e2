"""The track life cycle, all streams at once: hits, misses, confirmation, deletion, free slots
and IDs on arrays [S, T] (no Python object per track).

``after_matches`` and ``with_new_tracks`` are written once for both paths: the host's
``Lifecycle`` runs them on NumPy arrays, the device-resident step (``tracker.resident``)
on JAX arrays inside its jitted loop."""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from mptjax.core.arrays import row_scatter
from mptjax.core.state import CONFIRMED, FREE, TENTATIVE
from mptjax.rows import ROW_WIDTH
from mptjax.tracker.params import PER_STREAM, TrackerParams


@dataclass
class Lifecycle:
    """Host bookkeeping: [S, T] arrays over track slots, and the IDs handed out [S]."""

    status: np.ndarray             # FREE / TENTATIVE / CONFIRMED (int32, as the device takes it)
    track_id: np.ndarray           # ID within its stream, from 1; 0 for free slots
    hits: np.ndarray               # consecutive-while-tentative, then total matches
    time_since_update: np.ndarray  # frames since the last match
    last_row: np.ndarray           # [S, T, 7] the track's last output row (for gap filling)
    held: np.ndarray               # [S, T, n_init - 1, 7] rows held back while tentative
    num_held: np.ndarray           # rows in ``held``
    next_id: np.ndarray            # [S] the ID the next new track of each stream gets
    max_age: np.ndarray            # [S] each stream's limits (``TrackerParams``), fixed
    n_init: np.ndarray
    fill_gaps: np.ndarray

    @classmethod
    def empty(cls, capacity: int, params: Sequence[TrackerParams]) -> "Lifecycle":
        """No tracks, in ``capacity`` slots of each of len(params) streams, each with its params' limits."""
        num_streams = len(params)
        limits = {name: np.array([getattr(p, name) for p in params], np.int64) for name in PER_STREAM}
        z = lambda: np.zeros((num_streams, capacity), np.int64)
        return cls(np.zeros((num_streams, capacity), np.int32), z(), z(), z(),
                   np.zeros((num_streams, capacity, ROW_WIDTH)),
                   np.zeros((num_streams, capacity, max(int(limits["n_init"].max()) - 1, 0), ROW_WIDTH)), z(),
                   np.ones(num_streams, np.int64), **limits)

    @property
    def capacity(self) -> int:
        return self.status.shape[1]

    def grow(self, capacity: int) -> None:
        """Pad the slot axis to ``capacity`` free slots."""
        pad = capacity - self.capacity
        for name, value in vars(self).items():
            if value.ndim >= 2:
                widths = [(0, 0), (0, pad)] + [(0, 0)] * (value.ndim - 2)
                setattr(self, name, np.pad(value, widths))

    @property
    def counts(self) -> "Counts":
        """The counters (``Counts``), which ``after_matches`` and ``with_new_tracks`` advance."""
        return Counts(self.status, self.track_id, self.hits, self.time_since_update, self.next_id)

    def set_counts(self, counts: "Counts") -> None:
        """Take the counters from ``counts`` (NumPy arrays; status int32, the rest int64)."""
        self.status = np.asarray(counts.status, np.int32)
        self.track_id, self.hits, self.time_since_update, self.next_id = (
            np.asarray(a, np.int64) for a in counts[1:])

    def update(self, matched_det: np.ndarray, tentative: np.ndarray, confirmed: np.ndarray) -> np.ndarray:
        """``after_matches`` on these slots; also drops the held rows of the tracks that died.
        Returns the tracks confirmed now [S, T]."""
        counts, confirmed_now, dead = after_matches(self.counts, matched_det, tentative, confirmed,
                                                    self.max_age, self.n_init)
        self.set_counts(counts)
        self.num_held[dead] = 0
        return confirmed_now

    def start(self, unmatched: np.ndarray) -> np.ndarray:
        """``with_new_tracks`` on these slots, growing them first when they are too few."""
        if not unmatched.any():
            return np.full(self.status.shape, -1, np.int64)
        spare = (self.status == FREE).sum(axis=1) - unmatched.sum(axis=1)
        if spare.min() < 0:
            capacity = self.capacity
            while capacity - self.capacity + spare.min() < 0:
                capacity *= 2
            self.grow(capacity)
        counts, new_det = with_new_tracks(self.counts, unmatched, self.n_init)
        self.set_counts(counts)
        return new_det


class Counts(NamedTuple):
    """The life cycle's counters, [S, T] over track slots (and [S]): NumPy arrays on the
    host, JAX arrays in the device-resident step; the functions below take either."""

    status: Any             # FREE / TENTATIVE / CONFIRMED
    track_id: Any           # ID within its stream, from 1; 0 for free slots
    hits: Any               # consecutive-while-tentative, then total matches
    time_since_update: Any  # frames since the last match
    next_id: Any            # [S] the ID the next new track of each stream gets


def after_matches(counts: Counts, matched_det, tentative, confirmed, max_age, n_init):
    """Hits, misses, confirmation and deletion after a frame's matches [S, T] (-1: none).

    tentative, confirmed [S, T]: the slots' status before them (inactive streams: neither);
    max_age, n_init [S]: each stream's limits. Returns (counts, confirmed now [S, T], died [S, T]).
    """
    xp = matched_det.__array_namespace__()
    matched = matched_det >= 0
    hits = counts.hits + matched
    since = xp.where(matched, 0, counts.time_since_update)
    # A tentative track dies on its first miss: one with n_init hits was matched just now.
    confirmed_now = tentative & (hits >= n_init[:, None])
    dead = ~matched & (tentative | (confirmed & (since > max_age[:, None])))
    status = xp.where(dead, FREE, xp.where(confirmed_now, CONFIRMED, counts.status))
    return (counts._replace(status=status.astype(counts.status.dtype), hits=hits, time_since_update=since,
                            track_id=xp.where(dead, 0, counts.track_id)), confirmed_now, dead)


def with_new_tracks(counts: Counts, unmatched, n_init):
    """Start a track for each unmatched detection ([S, D] bool) of every stream, the k-th of
    them in the k-th free slot (which must exist), tentative (confirmed when n_init [S] is 1).
    Returns (counts, new_det [S, T]: the detection each slot starts with, or -1)."""
    xp = unmatched.__array_namespace__()
    free = counts.status == FREE
    need = unmatched.sum(axis=1)
    rank = xp.cumsum(free, axis=1) - 1                     # each free slot's rank among them
    starts = free & (rank < need[:, None])
    num_dets = unmatched.shape[1]
    det_rank = xp.where(unmatched, xp.cumsum(unmatched, axis=1) - 1, num_dets)
    by_rank = row_scatter(num_dets, det_rank, xp.arange(num_dets)[None, :])   # k-th unmatched detection
    picked = xp.take_along_axis(by_rank, xp.clip(rank, 0, num_dets - 1), axis=1)
    fresh = xp.where(n_init > 1, TENTATIVE, CONFIRMED)[:, None]
    status = xp.where(starts, fresh, counts.status).astype(counts.status.dtype)
    return (Counts(status, xp.where(starts, counts.next_id[:, None] + rank, counts.track_id),
                   xp.where(starts, 1, counts.hits), xp.where(starts, 0, counts.time_since_update),
                   counts.next_id + need),
            xp.where(starts, picked, -1))
