"""The ``mptjax`` command line: one module per command group, each parser beside its
handler (``app`` assembles them); handlers parse, call the library and print.

  mptjax demo                         track a simulated scene and score it (no files needed)
  mptjax track SOURCE... --out DIR    track sequence folders (det.txt), videos or image folders
  mptjax eval RESULTS_DIR --gt ROOT   score result files as MOTChallenge does
  mptjax rerun | report | sweep       reproduce, compare and grid-search run directories
  mptjax weights import-yolox FILE    convert a YOLOX / ByteTrack detector once (the default)
  mptjax weights import-ssdlite       convert the SSDLite pedestrian detector once
  mptjax detect SOURCE --out DET      detect people in a video / image folder -> det.txt
  mptjax eval-det DET --gt GT         score detections: AP50, AP50:95, recall
  mptjax view RESULTS SOURCE          play results in the browser, click a person, export them

This package's own import is light on purpose: importing the command line (JAX, Flax, OpenCV)
takes a second or two, and a Ctrl-C, SIGTERM or SIGHUP then must end the command with one line
and 128 + the signal, not a traceback from inside an import, a crash or nothing at all.
"""

import atexit
import os
import sys
from typing import NoReturn

from mptjax.io import interrupt


def main(argv=None) -> int:
    """Run ``mptjax`` with argv (None: the process's arguments); returns the exit status."""
    with interrupt.held_while_starting() as received:
        from mptjax.cli import app
    if received:
        print("mptjax: interrupted while starting", file=sys.stderr)
        return interrupt.exit_status()
    return app.main(argv)


def run() -> NoReturn:
    """The ``mptjax`` script and ``python -m mptjax.cli``: ``main()``, then the process ends
    without tearing its modules down. By then every output is written, renamed and closed, and
    finalising JAX's, XLA's, SciPy's and OpenCV's modules would only free memory the OS frees
    anyway, in 0.5-0.9 s of every process (docs/performance.md, "Start-up"). The exit handlers
    still run and the standard streams are flushed. An exception leaves the normal way."""
    status = main()
    atexit._run_exitfuncs()   # what the interpreter's own exit would run first (logging's flush, JAX's clean-up)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # a closed pipe (`| head`) or stream: nothing more can reach it
            pass
    os._exit(0 if status is None else status)   # as sys.exit(None) would
