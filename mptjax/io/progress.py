"""Progress lines for long loops: done / total, rate and time left. On a terminal the line is
rewritten in place; in a log file (not a terminal) a plain line about every tenth of the way.

``Progress`` is one loop's line; inside a ``RunProgress`` (a whole run of several passes over
its frames: detecting, appearance, tracking, writing a video) the loops report to it instead,
and the run shows one line: the pass under way, its frames, and the time left for the run.
"""

from __future__ import annotations

import sys
import time
from typing import ClassVar, TextIO

# A loop's first report comes after its first item or batch, which pays for compiling its
# programs (seconds on a first run, against milliseconds a frame after): rates that tell the
# time left are measured from that report on, so that the compile is not taken for the pace
# of every frame to come (it made the time left 10-200x too long while tracking began).

# Seconds a frame a pass not yet begun is expected to take, where its own rate is unknown:
# tracking is ~1-5 ms a frame on a 2-core CPU (docs/performance.md); a pass over the images
# (appearance, writing a video) is taken to be as slow as detecting was.
TRACKING_S_PER_FRAME = 0.005


class Progress:
    """``update(done)`` after each item; ``close()`` at the end. stream None: silent."""

    def __init__(self, label: str, total: int | None, stream: TextIO | None = sys.stderr, unit: str = "frames"):
        self.label, self.total, self.stream, self.unit = label, total, stream, unit
        self.run = RunProgress.active if stream is not None else None
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.began = time.perf_counter()
        self._step = max(1, (total or 100) // 10)          # a log file gets a line per tenth
        self._shown_at, self._next_step, self._open = 0.0, self._step, False
        self.warm: tuple[float, int] | None = None        # (time, done) of the first update

    def update(self, done: int, rate: float | None = None) -> None:
        """done items so far; rate: items per second to show (default: since the start)."""
        now = time.perf_counter()
        if self.warm is None:
            self.warm = (now, done)
        if self.run is not None:
            self.run.report(self, done)
            return
        if self.stream is None:
            return
        finished = self.total is not None and done >= self.total
        if self.tty:
            if not finished and now - self._shown_at < 0.25:
                return
        else:
            if not finished and done < self._next_step:
                return
            self._next_step = (done // self._step + 1) * self._step
        self._shown_at = now
        rate = done / max(now - self.began, 1e-9) if rate is None else rate
        of = f"/{self.total}" if self.total else ""
        left = ""
        pace = _pace(now - self.warm[0], done - self.warm[1]) or (1 / rate if rate > 0 else None)
        if self.total and pace is not None and not finished:
            left = f", {(self.total - done) * pace:.0f} s left"
        line = f"  {self.label}: {self.unit} {done}{of}  {rate:.1f} {self.unit}/s{left}"
        if self.tty:
            print(f"\r{line}\x1b[K", end="", file=self.stream, flush=True)
            self._open = True
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self.run is not None:
            self.run.finished(self)
            return
        if self._open:
            print(file=self.stream, flush=True)
            self._open = False


class RunProgress:
    """One progress line for a whole run: ``passes`` [(kind, frames)] in order, kinds being the
    first word of the loops' labels ("detecting", "appearance", "tracking", "writing"); frames
    None where unknown. While active (a context manager), each ``Progress`` made reports here:
    the line gives the pass under way with its frames done / total and the run's time left --
    the rest of each pass at its own rate, or, not begun, at ``TRACKING_S_PER_FRAME`` (tracking)
    or detecting's rate (the other passes over the images). On a terminal the line is rewritten
    at most 4 times a second; in a log, a line as a pass passes each tenth of its frames, at most
    one every ``interval`` seconds (default 10)."""

    active: ClassVar[RunProgress | None] = None

    def __init__(self, passes: list[tuple[str, int | None]], stream: TextIO | None = sys.stderr,
                 interval: float | None = None):
        self.passes, self.stream = passes, stream
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.interval = interval if interval is not None else 0.25 if self.tty else 10.0
        self.done: dict[str, int] = {}        # frames of finished loops, per kind
        self.spent: dict[str, float] = {}     # their seconds
        self.warm: dict[str, tuple[float, int]] = {}   # their seconds and frames after the first report
        self._current: dict = {}              # Progress -> (kind, done)
        self._shown_at, self._open = 0.0, False
        self._tenths: dict[str, int] = {}     # per pass, the tenths of it shown (a log's lines)

    def __enter__(self) -> RunProgress:
        RunProgress.active = self
        return self

    def __exit__(self, *exc) -> None:
        RunProgress.active = None
        if self._open:
            print(file=self.stream, flush=True)

    def report(self, loop: Progress, done: int) -> None:
        kind = loop.label.split()[0]
        now = time.perf_counter()
        self._current[loop] = (kind, done)
        total = dict(self.passes).get(kind)
        doing = self.done.get(kind, 0) + done
        tenth = self.tty or not total or doing * 10 // total > self._tenths.get(kind, 0)
        if self.stream is None or not tenth or now - self._shown_at < self.interval:
            return
        self._shown_at = now
        if total:
            self._tenths[kind] = doing * 10 // total
        left = self.seconds_left()
        line = (f"  run: {kind} {doing}{f'/{total}' if total else ''} frames"
                + (f", {left:.0f} s left" if left is not None else ""))
        if self.tty:
            print(f"\r{line}\x1b[K", end="", file=self.stream, flush=True)
            self._open = True
        else:
            print(line, file=self.stream, flush=True)

    def finished(self, loop: Progress) -> None:
        now = time.perf_counter()
        kind, done = self._current.pop(loop, (loop.label.split()[0], 0))
        self.done[kind] = self.done.get(kind, 0) + done
        self.spent[kind] = self.spent.get(kind, 0.0) + now - loop.began
        seconds, frames = self.warm.get(kind, (0.0, 0))
        first_at, first_done = loop.warm or (now, 0)
        self.warm[kind] = (seconds + now - first_at, frames + done - first_done)

    def seconds_left(self) -> float | None:
        """The run's time left, or None while it cannot be told (no rate measured yet, or a
        pass of unknown length). A pass's seconds a frame are those after its loops' first
        reports (the compile excluded), or, with no frame after one yet, since its start."""
        now = time.perf_counter()
        done, spent, warm = dict(self.done), dict(self.spent), dict(self.warm)
        for loop, (kind, count) in self._current.items():
            first_at, first_done = loop.warm
            done[kind] = done.get(kind, 0) + count
            spent[kind] = spent.get(kind, 0.0) + now - loop.began
            seconds, frames = warm.get(kind, (0.0, 0))
            warm[kind] = (seconds + now - first_at, frames + count - first_done)
        rate = {kind: _pace(*warm.get(kind, (0.0, 0))) or spent[kind] / done[kind] for kind in done if done[kind] > 0}
        left = 0.0
        for kind, frames in self.passes:
            per_frame = rate.get(kind, TRACKING_S_PER_FRAME if kind == "tracking" else rate.get("detecting"))
            if frames is None or per_frame is None:
                return None
            left += max(frames - done.get(kind, 0), 0) * per_frame
        return left


def _pace(seconds: float, frames: int) -> float | None:
    """Seconds a frame, or None without a frame to tell it."""
    return seconds / frames if frames > 0 else None
