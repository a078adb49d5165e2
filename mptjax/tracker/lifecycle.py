"""The track life cycle on the host, all streams at once: hits, misses, confirmation,
deletion, free slots and IDs, on NumPy arrays [S, T] (no Python object per track)."""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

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

    def update(self, matched_det: np.ndarray, tentative: np.ndarray, confirmed: np.ndarray) -> np.ndarray:
        """Hits, misses, confirmation and deletion after a frame's matches [S, T] (-1: none);
        tentative and confirmed [S, T]: the slots' status before them. Returns the tracks
        confirmed now [S, T]."""
        matched = matched_det >= 0
        self.hits += matched
        self.time_since_update[matched] = 0
        # A tentative track dies on its first miss: one with n_init hits was matched just now.
        confirmed_now = tentative & (self.hits >= self.n_init[:, None])
        self.status[confirmed_now] = CONFIRMED
        dead = ~matched & (tentative | (confirmed & (self.time_since_update > self.max_age[:, None])))
        self.status[dead] = FREE
        self.track_id[dead] = 0
        self.num_held[dead] = 0
        return confirmed_now

    def start(self, unmatched: np.ndarray) -> np.ndarray:
        """Put each unmatched detection ([S, D] bool) in a free slot, growing the slots when
        needed; returns new_det [S, T]: the detection each slot starts with, or -1."""
        if not unmatched.any():
            return np.full(self.status.shape, -1, np.int64)
        need = unmatched.sum(axis=1)
        spare = (self.status == FREE).sum(axis=1) - need
        if spare.min() < 0:
            capacity = self.capacity
            while capacity - self.capacity + spare.min() < 0:
                capacity *= 2
            self.grow(capacity)
        new_det = np.full(self.status.shape, -1, np.int64)
        s, d = unmatched.nonzero()
        rank = (unmatched.cumsum(axis=1) - 1)[s, d]              # k-th new track of its stream
        free_first = (self.status != FREE).argsort(axis=1, kind="stable")
        t = free_first[s, rank]
        new_det[s, t] = d
        self.status[s, t] = np.where(self.n_init[s] > 1, TENTATIVE, CONFIRMED)
        self.track_id[s, t] = self.next_id[s] + rank
        self.hits[s, t] = 1
        self.time_since_update[s, t] = 0
        self.next_id += need
        return new_det
