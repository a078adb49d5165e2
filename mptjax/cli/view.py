"""`mptjax view`: play results in the browser, click a person to follow and export them."""

import time
from pathlib import Path

from mptjax.cli import args as common
from mptjax.io import mot
from mptjax.io.frames import open_source


def frames_to_show(rows, asked: tuple[int, int | None] | None) -> tuple[int, int | None]:
    """--frames as given, else the frames the results cover (the slider runs over the run, not
    the whole video), else all."""
    if asked:
        return asked
    return (int(rows[:, 0].min()), int(rows[:, 0].max())) if len(rows) else (1, None)


def cmd_view(args):
    from mptjax.viewer.server import Viewer

    rows = mot.read_results(args.results)
    viewer = Viewer(open_source(args.source, video=args.video), rows, *frames_to_show(rows, args.frames))
    url = viewer.serve(args.port)
    print(f"viewing {args.results} on {url}  (loopback only; Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(3600)
    finally:
        viewer.close()


def register(sub):
    p = sub.add_parser("view", help="play a video with its results in the browser; click a person to follow them",
                       description="Serve a local page (127.0.0.1 only) that plays the frames with the "
                       "result boxes; clicking a person shows only their trajectory and offers it for "
                       "export (CSV, JSON, highlighted video).")
    p.add_argument("results", type=Path, metavar="RESULTS_TXT")
    common.add_source(p)
    p.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default 8765; 0: any free)")
    p.set_defaults(func=cmd_view)
