"""Progress lines for long loops: done / total, rate and time left. On a terminal the line is
rewritten in place; in a log file (not a terminal) a plain line about every tenth of the way."""

import sys
import time
from typing import TextIO


class Progress:
    """``update(done)`` after each item; ``close()`` at the end. stream None: silent."""

    def __init__(self, label: str, total: int | None, stream: TextIO | None = sys.stderr, unit: str = "frames"):
        self.label, self.total, self.stream, self.unit = label, total, stream, unit
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.began = time.perf_counter()
        self._step = max(1, (total or 100) // 10)          # a log file gets a line per tenth
        self._shown_at, self._next_step, self._open = 0.0, self._step, False

    def update(self, done: int, rate: float | None = None) -> None:
        """done items so far; rate: items per second to show (default: since the start)."""
        if self.stream is None:
            return
        now = time.perf_counter()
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
        if self.total and rate > 0 and not finished:
            left = f", {(self.total - done) / rate:.0f} s left"
        line = f"  {self.label}: {self.unit} {done}{of}  {rate:.1f} {self.unit}/s{left}"
        if self.tty:
            print(f"\r{line}\x1b[K", end="", file=self.stream, flush=True)
            self._open = True
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self._open:
            print(file=self.stream, flush=True)
            self._open = False
