"""`mptjax view`: play results in the browser, click a person to follow and export them."""

import time
from pathlib import Path

from mptjax.cli import args as common
from mptjax.io import mot
from mptjax.io.frames import open_source


def cmd_view(args):
    from mptjax.viewer.server import Viewer

    first, last = args.frames or (1, None)
    viewer = Viewer(open_source(args.source, video=args.video), mot.read_results(args.results), first, last)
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
