"""Ctrl-C as a request: long loops stop at a clean point and keep what they did."""

import signal


class StopOnInterrupt:
    """While active, the first Ctrl-C only sets ``requested`` (the loop stops after its current
    item, so no step is left half-way); a second one raises KeyboardInterrupt."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self):
        try:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        except ValueError:      # not the main thread (e.g. a worker): leave signals alone
            self._previous = None
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
        return False
