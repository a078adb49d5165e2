"""The command line assembled: every command group's parser, the handlers run with one-line
errors (``errors.UserError``: exit 2), stop signals (exit 128 + the signal) and pipes handled.
``mptjax.cli.main`` imports this once stop signals are held (its own import is light)."""

import argparse
import os
import sys
import warnings

# FFmpeg's own log lines ("moov atom not found") would come before our one-line errors, which
# say the same with the file's name: keep FFmpeg quiet (AV_LOG_QUIET) unless the user asks;
# and OpenCV's warnings (a live stream's failed reconnects), which our messages say too.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")

from mptjax import __version__
from mptjax.cli import demo, detect, reproduce, score, track, train, view
from mptjax.errors import UserError
from mptjax.io import interrupt
from mptjax.io.atomic import WriteFailed
from mptjax.runtime import check_platforms, use_compilation_cache, use_synchronous_cpu_dispatch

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


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one line (`mptjax track: error: ...`, exit 2) and where
    to look for the usage, instead of a usage block."""

    def error(self, message):
        if message.startswith("argument ") and message.endswith("expected one argument"):
            message += " (a value that starts with '-' is written --option=VALUE)"
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mptjax", description="Multi-person tracking in JAX: track MOTChallenge "
        "sequences, videos and image folders, and score them as MOTChallenge does.", epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"mptjax {__version__}")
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
    interrupt.stop_signals_interrupt()
    default_format, stderr = warnings.formatwarning, sys.stderr
    warnings.formatwarning = _warning_line(args.command)
    sys.stderr = _Unbreakable(stderr)
    try:
        status = _run(args)
        sys.stdout.flush()        # here, not at exit: a closed stdout is then caught below
        return status
    except BrokenPipeError:       # stdout closed by its reader (`mptjax eval ... | head -1`)
        _silence_stdout()
        return 128 + 13           # as a shell reports a process ended by SIGPIPE
    finally:
        warnings.formatwarning, sys.stderr = default_format, stderr


def _run(args) -> int:
    try:
        check_platforms()
        return args.func(args)
    except WriteFailed as err:      # the machine's, not the user's: exit 1
        print(f"mptjax {args.command}: error: {err.strerror}", file=sys.stderr)
        return 1
    except UserError as err:        # what the user gave: one line, exit 2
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
        return interrupt.exit_status()
    except Exception:
        _report_bug(args.command)
        raise


class _Unbreakable:
    """stderr that a vanished reader cannot break: progress and messages are not worth a run
    (`mptjax track ... 2>&1 | head -2` must still write its results)."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except (OSError, ValueError):
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except (OSError, ValueError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _silence_stdout():
    """Point stdout at /dev/null, so that the interpreter's final flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _report_bug(command):
    print(f"mptjax {__version__}: unexpected error in `mptjax {command}`: a bug; please report it "
          "with the traceback below", file=sys.stderr)


def _warning_line(command):
    """Warnings as one line each, `mptjax track: warning: ...` (no source line)."""
    return lambda message, category, filename, lineno, line=None: f"mptjax {command}: warning: {message}\n"
