"""The ``mptjax`` command line: one module per command group, each parser beside its
handler; handlers parse, call the library and print.

  mptjax demo                         track a simulated scene and score it (no files needed)
  mptjax track SEQ_DIR... --out DIR   track MOTChallenge sequences from their detections
  mptjax eval RESULTS_DIR --gt ROOT   score result files as MOTChallenge does
  mptjax rerun | report | sweep       reproduce, compare and grid-search run directories
  mptjax weights import-yolox FILE    convert a YOLOX / ByteTrack detector once (the default)
  mptjax weights import-ssdlite       convert the SSDLite pedestrian detector once
  mptjax detect SOURCE --out DET      detect people in a video / image folder -> det.txt
  mptjax eval-det DET --gt GT         score detections: AP50, AP50:95, recall
  mptjax view RESULTS SOURCE          play results in the browser, click a person, export them
"""

import argparse
import sys
import warnings

from mptjax import __version__
from mptjax.appearance.describe import AppearanceError
from mptjax.cli import demo, detect, reproduce, score, track, train, view
from mptjax.config import ConfigError
from mptjax.detect import ImageError, WeightsError
from mptjax.detect.graphdef import GraphDefError
from mptjax.distributed import ClusterError
from mptjax.eval.data import EvalInputError
from mptjax.io.atomic import OutputError
from mptjax.io.frames import FrameSourceError
from mptjax.io.mot import MotFormatError
from mptjax.io.rundir import RunDirError
from mptjax.io.sequence import SequenceError
from mptjax.runtime import use_compilation_cache, use_synchronous_cpu_dispatch
from mptjax.target import TargetError
from mptjax.viewer.server import ViewerError

# Errors in what the user gave (files, arguments, environment): one line, exit 2.
USER_ERRORS = (ConfigError, MotFormatError, EvalInputError, SequenceError, ClusterError, WeightsError,
               GraphDefError, FrameSourceError, ImageError, AppearanceError, TargetError, RunDirError,
               OutputError, ViewerError)

COMMAND_GROUPS = (demo, track, reproduce, view, detect, score, train)

EXAMPLES = """examples:
  mptjax demo
  mptjax track ../shared/data/mot15/TUD-Campus ../shared/data/mot15/TUD-Stadtmitte --out runs/tud
  mptjax track ../shared/data/mot15/PETS09-S2L1 --frames 1-397 --out runs/pets --eval
  mptjax track SEQ_DIR --config configs/sort.yaml --set tracker.max_age=5 --out runs/x
  mptjax eval runs/tud --gt ../shared/data/mot15 --json runs/tud/metrics.json
  mptjax rerun runs/pets --out runs/pets-again
  mptjax sweep ../shared/data/mot15/TUD-Campus --grid tracker.max_age=15,30 --out runs/sweep
  mptjax report runs/pets runs/sweep/*/
  mptjax weights import-yolox ../shared/models/yolox_nano.onnx
  mptjax weights import-ssdlite --download
  mptjax detect ../shared/data/video/PETS09-S2L1.avi --tiles 2x2 --out runs/det/PETS09-S2L1.txt
  mptjax eval-det runs/det/PETS09-S2L1.txt --gt ../shared/data/mot15/PETS09-S2L1/gt/gt.txt --frames 1-397
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mptjax", description="Multi-person tracking in JAX: track MOTChallenge "
        "sequences and score them as MOTChallenge does.", epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in COMMAND_GROUPS:
        group.register(sub)
    return parser


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as stop:      # argparse printed the usage error (2) or the help (0)
        return stop.code
    use_synchronous_cpu_dispatch()
    use_compilation_cache()
    default_format = warnings.formatwarning
    warnings.formatwarning = _warning_line(args.command)
    try:
        return _run(args)
    finally:
        warnings.formatwarning = default_format


def _run(args) -> int:
    try:
        return args.func(args)
    except USER_ERRORS as err:
        print(f"mptjax {args.command}: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        if err.filename is None:
            _report_bug(args.command)
            raise
        # A path of the user's that the OS refused (read-only, a file in the way, disk full).
        print(f"mptjax {args.command}: error: {err.filename}: {err.strerror or err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mptjax {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception:
        _report_bug(args.command)
        raise


def _report_bug(command):
    print(f"mptjax {__version__}: unexpected error in `mptjax {command}`: a bug; please report it "
          "with the traceback below", file=sys.stderr)


def _warning_line(command):
    """Warnings as one line each, `mptjax track: warning: ...` (no source line)."""
    return lambda message, category, filename, lineno, line=None: f"mptjax {command}: warning: {message}\n"
