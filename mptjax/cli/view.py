"""`mptjax view`: play results in the browser, click a person to follow and export them."""

import time
from pathlib import Path

from mptjax.cli import args as common
from mptjax.io import mot
from mptjax.io.frames import open_source
from mptjax.io.rundir import RECORD
from mptjax.io.sequence import SequenceError
from mptjax.runs import record as records


def frames_to_show(rows, asked: tuple[int, int | None] | None) -> tuple[int, int | None]:
    """--frames as given, else the frames the results cover (the slider runs over the run, not
    the whole video), else all."""
    if asked:
        return asked
    return (int(rows[:, 0].min()), int(rows[:, 0].max())) if len(rows) else (1, None)


def ground_truth(results: Path, gt_root: Path | None):
    """The gt table to show errors against: GT_ROOT/<name>/gt/gt.txt with --gt, else the one
    beside the sequence a run directory tracked (its run.json), else None."""
    name = results.stem
    if gt_root is not None:
        path = gt_root / name / "gt" / "gt.txt"
        if not path.is_file():
            raise SequenceError(f"--gt {gt_root}: no ground truth for {name} ({path} does not exist)")
        return mot.read_ground_truth(path)
    if (results.parent / RECORD).is_file():
        entry = records.read_run(results.parent).sequences.get(name)
        path = Path(entry.dir) / "gt" / "gt.txt" if entry else None
        if path is not None and path.is_file():
            return mot.read_ground_truth(path)
    return None


def cmd_view(args):
    from mptjax.view.server import Viewer

    rows = mot.read_results(args.results)
    gt = ground_truth(args.results, args.gt)
    viewer = Viewer(open_source(args.source, video=args.video), rows, *frames_to_show(rows, args.frames), gt=gt)
    url = viewer.serve(args.port)
    errors = ""
    if gt is not None:
        totals = viewer.errors["totals"]
        errors = (f"; against the ground truth: {totals['FN']} missed, {totals['FP']} false positives, "
                  f"{totals['IDSW']} ID switches")
    print(f"viewing {args.results} on {url}  (loopback only; Ctrl-C to stop{errors})", flush=True)
    try:
        while True:
            time.sleep(3600)
    finally:
        viewer.close()


def register(sub):
    p = sub.add_parser("view", help="play a video with its results in the browser; click a person to follow them",
                       description="Serve a local page (127.0.0.1 only) that plays the frames with the "
                       "result boxes, a track list and an ID timeline (click to seek), and with ground "
                       "truth the errors on the frames (key n: the next one); clicking a person shows only "
                       "their trajectory and offers it for export (CSV, JSON, highlighted video).")
    p.add_argument("results", type=Path, metavar="RESULTS_TXT")
    common.add_source(p)
    p.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default 8765; 0: any free)")
    p.add_argument("--gt", type=Path, metavar="ROOT", help="show CLEAR's errors (misses, false positives, ID "
                   "switches) against ROOT/<name>/gt/gt.txt; default: the gt beside the sequence of a run "
                   "directory's results (its run.json), if any")
    p.set_defaults(func=cmd_view)
