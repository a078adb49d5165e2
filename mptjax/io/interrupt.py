"""Ctrl-C as a request: long loops stop at a clean point and keep what they did."""

import os
import signal
import sys

_presses = 0       # Ctrl-Cs this process has had while a StopOnInterrupt was (or had been) active


def _handle(signum, frame):
    global _presses
    _presses += 1
    if _presses > 1:
        sys.stderr.write("\ninterrupted again: stopped at once (files written so far are complete)\n")
        sys.stderr.flush()
        os._exit(130)
    sys.stderr.write("\nCtrl-C: stopping after the current step (Ctrl-C again: at once)\n")


class StopOnInterrupt:
    """While active, the first Ctrl-C only sets ``requested`` (the loop stops after its current
    item, so no step is left half-way); a second one, here or in any later stage of the run,
    ends the process at once (exit 130).

    At once means ``os._exit``: raising KeyboardInterrupt there would unwind through a JAX/XLA
    call in flight and tear its threads down under it (a segmentation fault, seen). Every
    result file is written atomically, so nothing is left half-written. After a first Ctrl-C
    the handler stays installed, so that the stages after it (tracking what was detected,
    writing) still stop at once on the second."""

    def __init__(self):
        self._previous = None
        self._at_start = 0

    @property
    def requested(self) -> bool:
        return _presses > self._at_start

    def __enter__(self):
        self._at_start = _presses
        try:
            self._previous = signal.signal(signal.SIGINT, _handle)
        except ValueError:      # not the main thread (e.g. a worker): leave signals alone
            self._previous = None
        return self

    def __exit__(self, *exc):
        if self._previous is not None and not _presses:
            signal.signal(signal.SIGINT, self._previous)
        return False
