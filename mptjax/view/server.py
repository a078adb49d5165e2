"""The viewer's HTTP server, bound to the loopback interface only.

  GET /                      the page (page.html)
  GET /meta.json             first/last frame, frame size, frame rate
  GET /tracks.json           {frame: [[id, x, y, w, h], ...]}
  GET /list.json             [{id, first, last, frames}, ...]: every track, by id
  GET /errors.json           with ground truth: CLEAR's errors per frame and their totals, {} without
  GET /frame/<n>.jpg         frame n as JPEG (decoded once at start)
  GET /thumb/<id>.jpg        a crop of track id at its middle row
  GET /export?id=K&format=   csv | json | avi: track K's trajectory, or the video highlighting it
"""

from __future__ import annotations

import errno
import json
import tempfile
import threading
import warnings
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import cv2
import numpy as np

from mptjax.errors import UserError
from mptjax.eval.evaluate import frame_errors
from mptjax.io.frames import FrameSource, FrameSourceError
from mptjax.outputs import video as viz
from mptjax.outputs.target import trajectory, trajectory_csv, trajectory_json
from mptjax.rows import ROW_WIDTH

PAGE = Path(__file__).with_name("page.html")


class ViewerError(UserError, ValueError):
    """The viewer cannot serve (a bad or busy port); the message says what to do."""


def _warn_if_not_of(rows: np.ndarray, name: str, first: int, last: int, size: tuple[int, int]) -> None:
    """One line each where the results do not look like this video's: rows past its frames,
    boxes wholly outside its picture (they are shown as they are)."""
    later = rows[rows[:, 0] > last]
    if len(later):
        warnings.warn(f"the results have {len(later)} row(s) for frames {int(later[:, 0].min())}-"
                      f"{int(later[:, 0].max())}, but {name} is shown on frames {first}-{last}: are they "
                      "this video's?", stacklevel=3)
    x, y, w, h = rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5]
    outside = (x >= size[0]) | (y >= size[1]) | (x + w <= 0) | (y + h <= 0)
    if outside.any():
        warnings.warn(f"{int(outside.sum())} result box(es) lie wholly outside the {size[0]}x{size[1]} "
                      f"frames of {name}: are the results this video's?", stacklevel=3)


def _listed(track_id: int, own: np.ndarray) -> dict:
    """A track's entry in the page's track list: its id, first and last frame, rows."""
    return {"id": track_id, "first": int(own[:, 0].min()), "last": int(own[:, 0].max()), "frames": len(own)}


class Viewer:
    """Frames (as JPEG) and result rows [N, 7] of one sequence, served on 127.0.0.1:port; with
    ``gt`` (its gt.txt table) also the errors of CLEAR's matching on the frames shown."""

    def __init__(self, source: FrameSource, rows: np.ndarray, first: int = 1, last: int | None = None,
                 gt: np.ndarray | None = None):
        self.source, self.rows = source, rows[:, :ROW_WIDTH]
        self.jpegs: dict[int, bytes] = {}
        for number, image in source.frames(first, last):
            self.jpegs[number] = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes()
            self.size = image.shape[1], image.shape[0]
        if not self.jpegs:
            raise FrameSourceError(f"{source.name}: no frames to show")
        self.first, self.last = min(self.jpegs), max(self.jpegs)
        _warn_if_not_of(self.rows, source.name, self.first, self.last, self.size)
        by_frame: dict[str, list] = {}
        for f, i, x, y, w, h, _ in self.rows:
            by_frame.setdefault(str(int(f)), []).append([int(i), round(x, 1), round(y, 1), round(w, 1), round(h, 1)])
        self.tracks = by_frame
        self.track_list = [_listed(int(i), trajectory(self.rows, i)) for i in np.unique(self.rows[:, 1])]
        self.errors = {}
        if gt is not None:
            frames, totals = frame_errors(gt, self.rows, self.first, self.last)
            self.errors = {"frames": {str(f): e for f, e in frames.items()}, "totals": totals}
        self.httpd: ThreadingHTTPServer | None = None

    def thumbnail(self, track_id: int) -> bytes | None:
        """A JPEG crop of the track at its middle row (None: no such track, or its frame is not shown)."""
        own = trajectory(self.rows, track_id)
        if not len(own):
            return None
        f, _, x, y, w, h, _ = own[len(own) // 2]
        jpeg = self.jpegs.get(int(f))
        if jpeg is None:
            return None
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        x0, y0 = max(int(x), 0), max(int(y), 0)
        crop = image[y0:max(int(y + h), y0 + 1), x0:max(int(x + w), x0 + 1)]
        if not crop.size:
            return None
        crop = cv2.resize(crop, (max(1, round(48 * crop.shape[1] / crop.shape[0])), 48))
        return cv2.imencode(".jpg", crop)[1].tobytes()

    def export(self, track_id: int, kind: str) -> tuple[bytes, str]:
        rows = trajectory(self.rows, track_id)
        if kind == "csv":
            return trajectory_csv(rows).encode(), "text/csv"
        if kind == "json":
            return trajectory_json(track_id, rows).encode(), "application/json"
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "highlight.avi"
            # The track's own frames, not the whole video.
            viz.write_annotated_video(path, self.source, rows, int(rows[:, 0].min()), int(rows[:, 0].max()))
            return path.read_bytes(), "video/x-msvideo"

    def serve(self, port: int = 0) -> str:
        """Starts serving in a background thread; returns the URL."""
        viewer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet: the CLI prints the URL, not every request
                pass

            def _send(self, body: bytes, kind: str, status: int = 200, name: str | None = None):
                self.send_response(status)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                if name:
                    self.send_header("Content-Disposition", f'attachment; filename="{name}"')
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self):  # the name http.server dispatches to
                # A page elsewhere may point a name it controls at 127.0.0.1 (DNS rebinding):
                # answer only requests addressed to this server by its loopback names.
                port = viewer.httpd.server_address[1]
                if self.headers.get("Host") not in (f"127.0.0.1:{port}", f"localhost:{port}"):
                    return self._send(b"forbidden: unexpected Host header", "text/plain", 403)
                url = urlparse(self.path)
                if url.path == "/":
                    return self._send(PAGE.read_bytes(), "text/html; charset=utf-8")
                if url.path == "/meta.json":
                    meta = {"name": viewer.source.name, "first": viewer.first, "last": viewer.last,
                            "width": viewer.size[0], "height": viewer.size[1], "fps": viewer.source.frame_rate()}
                    return self._send(json.dumps(meta).encode(), "application/json")
                if url.path == "/tracks.json":
                    return self._send(json.dumps(viewer.tracks).encode(), "application/json")
                if url.path == "/list.json":
                    return self._send(json.dumps(viewer.track_list).encode(), "application/json")
                if url.path == "/errors.json":
                    return self._send(json.dumps(viewer.errors).encode(), "application/json")
                if url.path.startswith("/thumb/") and url.path.endswith(".jpg"):
                    name = url.path[7:-4]
                    jpeg = viewer.thumbnail(int(name)) if name.isdigit() else None
                    return self._send(jpeg, "image/jpeg") if jpeg else self._send(b"no such track", "text/plain", 404)
                if url.path.startswith("/frame/") and url.path.endswith(".jpg"):
                    jpeg = viewer.jpegs.get(int(url.path[7:-4]) if url.path[7:-4].isdigit() else -1)
                    return self._send(jpeg, "image/jpeg") if jpeg else self._send(b"no such frame", "text/plain", 404)
                if url.path == "/export":
                    query = parse_qs(url.query)
                    kind = query.get("format", ["csv"])[0]
                    try:
                        track_id = int(query["id"][0])
                    except (KeyError, ValueError):
                        return self._send(b"export needs id=<track id>", "text/plain", 400)
                    if kind not in ("csv", "json", "avi") or not len(trajectory(viewer.rows, track_id)):
                        return self._send(b"unknown track or format", "text/plain", 404)
                    body, mime = viewer.export(track_id, kind)
                    return self._send(body, mime, name=f"{viewer.source.name}-track{track_id}.{kind}")
                return self._send(b"not found", "text/plain", 404)

        if not 0 <= port <= 65535:
            raise ViewerError(f"--port {port}: a port is 0-65535 (0 picks a free one)")
        try:
            self.httpd = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                raise ViewerError(f"port {port} on 127.0.0.1 is in use: pass --port N (0 picks a free one)") from None
            raise
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/"

    def close(self):
        if self.httpd is not None:
            self.httpd.shutdown()
            self.httpd.server_close()
