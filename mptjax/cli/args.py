"""Argument types and argument groups that several commands share."""

import argparse
from pathlib import Path

from mptjax.io.live import is_live
from mptjax.io.sequence import SequenceError, parse_frame_range
from mptjax.outputs import sinks


def frames(text):
    """--frames FIRST-LAST -> (first, last or None); None for an empty value."""
    try:
        return parse_frame_range(text) if text else None
    except SequenceError as err:      # argparse then names the argument and exits 2
        raise argparse.ArgumentTypeError(str(err)) from None


def at_least(minimum: int):
    """An argparse type: an integer >= minimum (argparse then names the argument, exit 2)."""
    def integer(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value
    integer.__name__ = f"integer >= {minimum}"
    return integer


MAX_INPUT_SCALE = 4.0    # a 1080p frame at 4x is 7680x4320 already: beyond, memory runs out


def input_scale(text):
    """--input-scale S -> a float in (0, MAX_INPUT_SCALE], or "auto" (chosen per scene)."""
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or auto, got {text!r}") from None
    if not 0 < value <= MAX_INPUT_SCALE:        # also refuses nan
        raise argparse.ArgumentTypeError(f"must be in (0, {MAX_INPUT_SCALE:g}], got {text}")
    return value


def tiles(text):
    """--tiles RxC -> (rows, cols)."""
    try:
        rows, cols = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ROWSxCOLS (e.g. 2x2), got {text!r}") from None
    if rows < 1 or cols < 1:
        raise argparse.ArgumentTypeError(f"expected ROWSxCOLS of at least 1x1, got {text!r}")
    return rows, cols


def add_config(p):
    p.add_argument("--config", type=Path, help="YAML config (default: the built-in defaults, "
                   "identical to configs/default.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set tracker.max_age=40 (repeatable)")


def add_overwrite(p):
    p.add_argument("--overwrite", action="store_true", help="replace the results of a run that was "
                   "written to --out before (removes exactly that run's files; without it such a "
                   "folder is refused)")


def source(text: str) -> Path | str:
    """A SOURCE argument: a live source's text as given (a URL is no path), else a Path."""
    return text if is_live(text) else Path(text)


def add_run(p, videos=False, exports=True):
    """What every command that tracks sequence folders takes (videos: and video files and
    image folders, as `track` does; exports: --export, for commands that write run directories)."""
    if videos:
        p.add_argument("seq_dirs", nargs="+", type=source, metavar="SOURCE",
                       help="MOTChallenge sequence folders (seqinfo.ini, det/det.txt), video files, "
                       "image folders (people found by --detector, YOLOX by default), or live sources: "
                       "rtsp://..., http(s)://..., /dev/videoN, camera:N (tracked together)")
    else:
        p.add_argument("seq_dirs", nargs="+", type=Path, metavar="SEQ_DIR",
                       help="MOTChallenge sequence folders (seqinfo.ini, det/det.txt)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    add_overwrite(p)
    add_config(p)
    p.add_argument("--frames", type=frames, help="track only frames FIRST-LAST (e.g. 1-397)")
    if not exports:
        return
    p.add_argument("--export", nargs="+", default=[], choices=sinks.FORMATS, metavar="FORMAT",
                   help="also write the whole run as OUT/results.csv (csv: sequence, frame, id, box, score) "
                   "and/or OUT/results.json (json: tracks with their rows)")


def add_source(p):
    """What every command that reads frames takes: SOURCE, --video, --frames."""
    p.add_argument("source", type=Path, metavar="SOURCE", help="video file, image folder or sequence folder")
    p.add_argument("--video", type=Path, help="frames for a sequence folder without img1/")
    p.add_argument("--frames", type=frames, help="only frames FIRST-LAST")


def add_training(p, example_config):
    p.add_argument("--config", type=Path, help=f"YAML training config (e.g. {example_config})")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", type=Path, required=True, help="run directory")
    p.add_argument("--quiet", action="store_true")
