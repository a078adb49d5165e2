"""A video served as an IP camera serves it: MJPEG over HTTP (``multipart/x-mixed-replace``),
on loopback, at a fixed frame rate. For trying and testing live tracking without a camera:

    python -m mptjax.io.mjpeg_server ../shared/data/video/PETS09-S2L1.avi --fps 10 --port 8765
    mptjax track http://127.0.0.1:8765/stream.mjpg --out runs/live

The first connection gets the frames once, paced from its start (frame k at k / fps s);
later ones get 404 (the stream is over), so a client sees the stream end as it would a
camera's that was switched off, not as a lost connection.
"""

from __future__ import annotations

import argparse
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2


def jpeg_frames(video: str, limit: int | None = None, quality: int = 90) -> list[bytes]:
    """The video's frames (the first ``limit``) as JPEG files' bytes."""
    capture = cv2.VideoCapture(str(video))
    frames = []
    while limit is None or len(frames) < limit:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])[1].tobytes())
    capture.release()
    if not frames:
        raise ValueError(f"{video}: no frame could be decoded")
    return frames


class MjpegServer:
    """Serves ``frames`` (JPEG bytes) at ``fps`` on 127.0.0.1:``port`` (0: a free port, see
    ``url``) from a thread; ``stop_after`` frames: drop the connection there and refuse new
    ones (a camera that went away). A context manager."""

    def __init__(self, frames: list[bytes], fps: float, port: int = 0, stop_after: int | None = None):
        self.frames, self.fps, self.stop_after = frames, fps, stop_after
        self.served = 0
        self._used = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                if server._used.is_set():
                    self.send_error(404, "the stream is over")
                    return
                server._used.set()
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                began = time.perf_counter()
                for k, jpeg in enumerate(server.frames):
                    if server.stop_after is not None and k >= server.stop_after:
                        threading.Thread(target=server.go_away, daemon=True).start()
                        return
                    time.sleep(max(0.0, began + k / server.fps - time.perf_counter()))
                    try:
                        self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                                         % len(jpeg) + jpeg + b"\r\n")
                    except OSError:
                        return
                    server.served = k + 1
                self.wfile.write(b"--frame--\r\n")

            def log_message(self, *args):
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.httpd.daemon_threads = True
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def go_away(self) -> None:
        """Stop serving and close the port: connections are refused from now on."""
        self.httpd.shutdown()
        self.httpd.server_close()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/stream.mjpg"

    def __enter__(self) -> MjpegServer:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.go_away()


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m mptjax.io.mjpeg_server", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("video", help="any video OpenCV reads")
    parser.add_argument("--fps", type=float, default=10.0, help="frames a second (default 10)")
    parser.add_argument("--port", type=int, default=8765, help="on 127.0.0.1 (default 8765)")
    parser.add_argument("--frames", type=int, default=None, help="serve only the first N frames")
    args = parser.parse_args()
    with MjpegServer(jpeg_frames(args.video, args.frames), args.fps, args.port) as server:
        print(f"serving {len(server.frames)} frames of {args.video} at {args.fps:g} frames/s on {server.url}",
              flush=True)
        try:
            while True:            # after the stream: 404 for new connections, until Ctrl-C
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
