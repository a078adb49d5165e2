"""Many live sources in one process: a reader thread per camera, one batched step for all.

``CameraLoop`` takes, round after round, the newest frame of every source that has one (each
source's own numbering, ``every`` frames apart at least), detects it with that source's
detector, and steps all of them at once (``runs.stream.StreamTracker``: sources without a new
frame sit the round out; each has its own camera motion and life times at its own frame rate).
A source whose connection is lost (``io.live.ConnectionLost``, after its reconnects) or that
ends ends alone, and the others go on; the loop ends with the last of them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from mptjax.config import Config
from mptjax.io.live import ConnectionLost, LiveSource
from mptjax.runs.stream import Frame, LiveStats, StreamTracker

Detect = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]   # BGR image -> (tlwh [N, 4], scores [N])

POLL_S = 0.005    # how long a round with no new frame anywhere waits before looking again


class Lags:
    """Seconds from each frame's arrival to its rows being final, once a frame (``LiveStats.lags``)."""

    def __init__(self, arrivals: list, stats: LiveStats):
        self.arrivals, self.stats, self.seen = arrivals, stats, set()

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        if len(rows):
            now = time.perf_counter()
            for f in np.unique(rows[:, 0]).astype(int):
                if f not in self.seen and f <= len(self.arrivals):
                    self.seen.add(f)
                    self.stats.lags.append(now - self.arrivals[f - 1])
        return rows


class CameraLoop:
    """The sources' rounds (module docstring). readers: started ``LiveSource``s; detects: a
    detector for each."""

    def __init__(self, readers: Sequence[LiveSource], detects: Sequence[Detect], cfg: Config, every: int = 1):
        self.readers, self.detects, self.every = list(readers), list(detects), every
        self.streams = StreamTracker(cfg, [r.frame_rate for r in self.readers])
        self.stats = self.streams.stats
        self.lags = [Lags(r.arrivals, st) for r, st in zip(self.readers, self.stats)]
        self.next_after = [0] * len(self.readers)
        self.ended = [False] * len(self.readers)
        self.lost: list[ConnectionLost | None] = [None] * len(self.readers)   # why a source ended early

    def first_frames(self) -> list[np.ndarray | None]:
        """Each source's first frame (waiting for it), not tracked: the warm-up's; None for a
        source that ended (or was lost) before one."""
        firsts = []
        for s, reader in enumerate(self.readers):
            try:
                got = reader.newest()
            except ConnectionLost as err:
                got, self.lost[s] = None, err
            self.ended[s] = got is None
            self.next_after[s] = got[0] if got else 0
            firsts.append(got[1] if got else None)
        return firsts

    def rounds(self, should_stop: Callable[[], bool] = lambda: False) -> Iterator[list[np.ndarray]]:
        """Each round's rows per source (final now), then the rows held back at the end; stops
        after the round in which ``should_stop()`` turns true (every ``LiveStats.interrupted``)."""
        while not all(self.ended):
            frames = [self._newest(s) for s in range(len(self.readers))]
            if not any(f is not None for f in frames):
                time.sleep(POLL_S)
                continue
            yield [lag(rows) for lag, rows in zip(self.lags, self.streams.step(frames))]
            if should_stop():
                for stats in self.stats:
                    stats.interrupted = True
                break
        stopped = self.stats[0].interrupted
        last = [None if stopped or lost else r.received for r, lost in zip(self.readers, self.lost)]
        yield [lag(rows) for lag, rows in zip(self.lags, self.streams.finish(last))]

    def _newest(self, s: int) -> Frame | None:
        """Source s's newest frame, detected, or None (none new; or it has ended: ``ended``)."""
        if self.ended[s]:
            return None
        try:
            got = self.readers[s].newest(after=self.next_after[s], timeout=0)
        except ConnectionLost as err:
            self.ended[s], self.lost[s] = True, err
            return None
        if got is None:
            self.ended[s] = self.readers[s].ended
            return None
        number, image = got
        self.next_after[s] = number + self.every - 1
        began = time.perf_counter()
        tlwh, scores = self.detects[s](image)
        self.stats[s].add("detect", began)
        return Frame(number, tlwh, scores, image)


def warm_up(detects: Sequence[Detect], cfg: Config, images: Sequence[np.ndarray]) -> None:
    """Compile what the rounds run -- each detector on its source's frame size, the batched
    steps over one and several frames with and without camera motion -- on frames then dropped,
    so that the streams' first seconds are not lost to compilation."""
    found = [detect(image) for detect, image in zip(detects, images)]
    streams = StreamTracker(cfg, [None] * len(images))
    for number in (1, 2, 4):
        streams.step([Frame(number, *f, image) for f, image in zip(found, images)])
    streams.finish([5] * len(images))
