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

import sys

from mptjax.io import interrupt


def main(argv=None) -> int:
    """Run ``mptjax`` with argv (None: the process's arguments); returns the exit status."""
    with interrupt.held_while_starting() as received:
        from mptjax.cli import app
    if received:
        print("mptjax: interrupted while starting", file=sys.stderr)
        return interrupt.exit_status()
    return app.main(argv)
