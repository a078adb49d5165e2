"""Ctrl-C as a request: long loops stop at a clean point and keep what they did. SIGTERM
(what a service manager or `kill` sends) and SIGHUP (a closed terminal) are taken the same way."""

import os
import signal
import sys
from contextlib import contextmanager

# The signals that ask a run to stop: Ctrl-C, `kill` / a service manager, a closed terminal.
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

_presses = 0       # stop signals this process has had while a StopOnInterrupt was (or had been) active
_first = signal.SIGINT   # the first of them: the exit status says which (128 + its number)


def _name(signum):
    return "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name


def _say(text):
    try:                     # a closed stderr must not turn a clean stop into a crash
        sys.stderr.write(text)
        sys.stderr.flush()
    except (OSError, ValueError):
        pass


def _handle(signum, frame):
    global _presses, _first
    _presses += 1
    if _presses > 1:
        _say(f"\n{_name(signum)} again: stopped at once (files written so far are complete)\n")
        os._exit(128 + signum)
    _first = signum
    _say(f"\n{_name(signum)}: stopping after the current step ({_name(signum)} again: at once)\n")


def exit_status() -> int:
    """The exit status of a run stopped by a signal: 128 + the first one's number (130 for
    Ctrl-C, 143 for SIGTERM, 129 for SIGHUP), as a shell reports a process it ended."""
    return 128 + _first


def _raise(signum, frame):
    global _first
    _first = signum
    raise KeyboardInterrupt(_name(signum))


@contextmanager
def held_while_starting():
    """Stop signals while a program starts (its imports): remembered, not raised, since a
    KeyboardInterrupt inside an import leaves modules half made (a C extension's, at worst a
    crash). Yields the list of those received; the previous handlers are back afterwards."""
    received = []

    def remember(signum, frame):
        global _first
        if not received:
            _first = signum
        received.append(signum)

    previous = {}
    for signum in STOP_SIGNALS:
        try:
            previous[signum] = signal.signal(signum, remember)
        except ValueError:      # not the main thread: nothing to hold
            break
    try:
        yield received
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def stop_signals_interrupt() -> None:
    """Outside a ``StopOnInterrupt``, every stop signal raises KeyboardInterrupt, as Ctrl-C
    does by default (so that the command line cleans up and says so, instead of dying
    mid-write); ``exit_status`` then tells which."""
    for signum in STOP_SIGNALS:
        try:
            signal.signal(signum, _raise)
        except ValueError:      # not the main thread
            return


class StopOnInterrupt:
    """While active, the first stop signal (Ctrl-C, SIGTERM, SIGHUP) only sets ``requested``
    (the loop stops after its current item, so no step is left half-way); a second one, here or
    in any later stage of the run, ends the process at once (exit 128 + its number).

    At once means ``os._exit``: raising KeyboardInterrupt there would unwind through a JAX/XLA
    call in flight and tear its threads down under it (a segmentation fault, seen). Every
    result file is written atomically, so nothing is left half-written. After a first Ctrl-C
    the handler stays installed, so that the stages after it (tracking what was detected,
    writing) still stop at once on the second."""

    def __init__(self):
        self._previous = {}
        self._at_start = 0

    @property
    def requested(self) -> bool:
        return _presses > self._at_start

    def __enter__(self):
        self._at_start = _presses
        try:
            self._previous = {signum: signal.signal(signum, _handle) for signum in STOP_SIGNALS}
        except ValueError:      # not the main thread (e.g. a worker): leave signals alone
            self._previous = {}
        return self

    def __exit__(self, *exc):
        if not _presses:
            for signum, previous in self._previous.items():
                signal.signal(signum, previous)
        return False
