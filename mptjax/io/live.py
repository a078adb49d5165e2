"""Live frame sources: a camera or a network stream, read as the frames come.

``is_live`` tells a live SOURCE (``rtsp://``, ``rtsps://``, ``http(s)://``, ``/dev/videoN``,
``camera:N``) from a file or folder. ``LiveSource`` reads it on a thread that keeps only the
newest frame: a consumer slower than the stream gets the latest frame when it asks, and the
frames in between are skipped, not queued (a queue would only grow the lag). Frames are
numbered from 1 in arrival order; every received frame counts, taken or not.

A stream that stops delivering is reopened at once. If that gives no frame but the server
accepts connections (a network source whose host:port answers), the stream has ended: the
source ends like a file. While the server cannot be reached (or a camera cannot be
reopened), it is tried ``retries`` more times, ``retry_wait`` seconds apart; then the
connection is lost: ``ConnectionLost``.
"""

from __future__ import annotations

import re
import socket
import threading
import time
from urllib.parse import urlsplit

import cv2
import numpy as np

from mptjax.io.frames import FrameSourceError
from mptjax.io.mot import safe_name

NETWORK_SCHEMES = ("rtsp", "rtsps", "http", "https")
DEFAULT_PORTS = {"rtsp": 554, "rtsps": 322, "http": 80, "https": 443}
_CAMERA = re.compile(r"^(?:camera:(\d+)|/dev/video(\d+))$")


class LiveSourceError(FrameSourceError):
    """A live source that cannot be opened; the message names it."""


class ConnectionLost(LiveSourceError):
    """A live source's connection lost part-way, and not regained (``LiveSource``'s retries)."""


def is_live(source) -> bool:
    """Whether SOURCE names a live source rather than a file or folder."""
    text = str(source)
    return urlsplit(text).scheme.lower() in NETWORK_SCHEMES or bool(_CAMERA.match(text))


def live_name(source: str) -> str:
    """The run's sequence name for a live source: camera:0 -> camera0, /dev/video2 -> video2,
    rtsp://host:8554/door/main -> main, http://host/ -> host (safe file-name characters)."""
    camera = _CAMERA.match(source)
    if camera:
        return f"{'camera' if source.startswith('camera:') else 'video'}{camera.group(1) or camera.group(2)}"
    parts = urlsplit(source)
    stem = parts.path.rstrip("/").rsplit("/", 1)[-1].split(".")[0] or parts.hostname or "stream"
    return safe_name(stem)


# A network stream that stalls (a server that accepts but sends nothing) counts as a failed read
# after this long, not a hang; then the reconnects begin.
NETWORK_TIMEOUT_MS = 5000


def _open_capture(source: str) -> cv2.VideoCapture:
    camera = _CAMERA.match(source)
    if camera is None:
        return cv2.VideoCapture(source, cv2.CAP_FFMPEG, [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, NETWORK_TIMEOUT_MS,
                                                         cv2.CAP_PROP_READ_TIMEOUT_MSEC, NETWORK_TIMEOUT_MS])
    if camera.group(1) is not None:
        return cv2.VideoCapture(int(camera.group(1)))
    return cv2.VideoCapture(source, cv2.CAP_V4L2)


def _server_answers(source: str, timeout: float = 2.0) -> bool:
    """Whether a network source's host:port accepts a TCP connection (False for cameras)."""
    parts = urlsplit(source)
    if parts.scheme.lower() not in NETWORK_SCHEMES or not parts.hostname:
        return False
    try:
        with socket.create_connection((parts.hostname, parts.port or DEFAULT_PORTS[parts.scheme.lower()]),
                                      timeout=timeout):
            return True
    except OSError:
        return False


BAD_READS = 25   # failed reads in a row before the source is taken to have ended (or reopened)


class LiveSource:
    """A live source read on a thread. Use as a context manager (or ``start``/``close``);
    ``newest(after)`` waits for a frame numbered above ``after`` and returns the newest one,
    (number, BGR image [H, W, 3] uint8), or None once the stream has ended. Counters:
    ``received`` frames, ``reconnects`` made, ``unreadable`` reads that failed (corrupt parts
    are skipped: ``BAD_READS`` failures in a row end it); ``arrivals`` [received] the time.perf_counter()
    of each frame's arrival (for the lag of rows behind their frames)."""

    def __init__(self, source: str, retries: int = 3, retry_wait: float = 1.0):
        self.source, self.name = source, live_name(source)
        self.retries, self.retry_wait = retries, retry_wait
        self.received, self.reconnects, self.unreadable = 0, 0, 0
        self.arrivals: list[float] = []
        self.frame_rate: float | None = None
        self._latest: tuple[int, np.ndarray] | None = None
        self._ended, self._error = False, None
        self._closing = threading.Event()
        self._changed = threading.Condition()
        self._thread = threading.Thread(target=self._read, name=f"live {self.name}", daemon=True)
        self._capture = self._first_open()

    def _first_open(self) -> cv2.VideoCapture:
        for attempt in range(self.retries + 1):
            capture = _open_capture(self.source)
            if capture.isOpened():
                fps = capture.get(cv2.CAP_PROP_FPS)
                self.frame_rate = float(fps) if fps and 0 < fps < 1000 else None
                return capture
            capture.release()
            if attempt < self.retries:
                time.sleep(self.retry_wait)
        raise LiveSourceError(f"{self.source}: cannot open the stream ({self.retries + 1} tries, "
                              f"{self.retry_wait:g} s apart)")

    def start(self) -> LiveSource:
        self._thread.start()
        return self

    @property
    def ended(self) -> bool:
        """Whether the stream has ended (its last frame may still be unread: ``newest``)."""
        return self._ended

    def __enter__(self) -> LiveSource:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop reading (the thread ends after its current read)."""
        self._closing.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        if self._capture is not None and not self._thread.is_alive():
            self._capture.release()

    def newest(self, after: int = 0, timeout: float | None = None) -> tuple[int, np.ndarray] | None:
        """The newest frame numbered above ``after``, waiting for one; None once the stream has
        ended (or ``timeout`` seconds passed). A lost connection raises ``ConnectionLost``."""
        with self._changed:
            self._changed.wait_for(lambda: self._ended or (self._latest is not None and self._latest[0] > after),
                                   timeout)
            if self._latest is not None and self._latest[0] > after:
                return self._latest
            if self._error is not None:
                raise ConnectionLost(self._error)
            return None

    def _read(self) -> None:
        bad = 0                               # failed reads in a row
        try:
            while not self._closing.is_set():
                ok, image = self._capture.read()
                if ok:
                    bad = 0
                    self._publish(image)
                    continue
                bad, self.unreadable = bad + 1, self.unreadable + 1
                # A corrupt part fails one read and the stream goes on (the decoder resyncs at
                # the next part); an ended or broken one fails every read, at once.
                if bad >= BAD_READS:
                    if not self._reopen():
                        return
                    bad = 0
        except Exception as err:     # anything the decoder raises ends the stream with its message
            self._finish(f"{self.source}: reading failed after frame {self.received}: {type(err).__name__}: {err}")
        finally:
            self._finish(None)

    def _publish(self, image: np.ndarray) -> None:
        with self._changed:
            self.received += 1
            self.arrivals.append(time.perf_counter())
            self._latest = (self.received, image)
            self._changed.notify_all()

    def _reopen(self) -> bool:
        """After a failed read: reopen, at once and then up to ``retries`` times more, waiting
        ``retry_wait`` s between tries while the server cannot be reached. False when the stream
        is over: ended (the server answers, but with no frames), or lost (the error is set)."""
        self._capture.release()
        for attempt in range(self.retries + 1):
            if attempt and self._closing.wait(self.retry_wait):
                return False
            capture = _open_capture(self.source)
            ok, image = capture.read() if capture.isOpened() else (False, None)
            if ok:
                self._capture, self.reconnects = capture, self.reconnects + 1
                self._publish(image)
                return True
            capture.release()
            if _server_answers(self.source):
                return False                  # the stream has ended
        self._finish(f"{self.source}: the connection was lost after frame {self.received} and "
                     f"{self.retries} reconnects ({self.retry_wait:g} s apart) failed")
        return False

    def _finish(self, error: str | None) -> None:
        with self._changed:
            if not self._ended:
                self._ended, self._error = True, error
            self._changed.notify_all()
