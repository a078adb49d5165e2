"""`mptjax eval` (tracking results, as MOTChallenge scores them) and `mptjax eval-det`
(detections: AP50, AP50:95, recall)."""

import json
import warnings
from pathlib import Path

import numpy as np

from mptjax.cli import args as common
from mptjax.eval import format_table
from mptjax.eval.data import BENCHMARKS
from mptjax.eval.detection import score_frame_range
from mptjax.eval.evaluate import score_results_folder
from mptjax.io import mot
from mptjax.io.atomic import check_writable, write_json, write_text
from mptjax.io.sequence import SequenceError
from mptjax.runs import record as records


def cmd_eval(args):
    if args.json:                # the folders' result and ground-truth files are the inputs
        check_writable(args.json, "--json", inputs=[*Path(args.results).glob("*.txt"),
                                                     *Path(args.gt).glob("*/gt/gt.txt")])
    tracked = None
    if args.frames is None and (run := _run_frames(args.results)) is not None:
        tracked, chosen = run
        if chosen:
            spans = ", ".join(f"{name} {first}-{last}" for name, (first, last) in tracked.items())
            warnings.warn(f"scoring the frames the run tracked (its --frames, in run.json): {spans}; "
                          "--frames scores others", stacklevel=2)
    metrics = score_results_folder(args.results, args.gt, args.seqs, args.frames, args.benchmark, tracked)
    print(format_table(metrics))
    if args.json:
        write_json(args.json, metrics)
    return 0


def _run_frames(run_dir: Path) -> tuple[dict, bool] | None:
    """The frames each sequence of a run directory was tracked on ({name: (first, last)}, from
    its run.json) and whether the run chose them (--frames); None for a folder that is no run."""
    try:
        record = records.read_run(run_dir)
    except SequenceError:     # no run.json, or not one
        return None
    return {name: s.frames for name, s in record.sequences.items()}, bool((record.spec or {}).get("frames"))


def _detected_frames(det_path: Path) -> tuple[int, int] | None:
    """The frames a run detected, for the OUT/<name>.det.txt it keeps (run.json beside it),
    said in one line; None for any other det file."""
    name = det_path.name.removesuffix(".det.txt")
    run = _run_frames(det_path.parent) if name != det_path.name else None
    if run is None or name not in run[0]:
        return None
    first, last = run[0][name]
    warnings.warn(f"scoring frames {first}-{last}, the frames the run detected (its run.json); --frames "
                  "scores others", stacklevel=2)
    return first, last


def cmd_eval_det(args):
    if args.json:
        check_writable(args.json, "--json", inputs=[args.detections, args.gt])
    dets, gt = mot.read_detections(args.detections), mot.read_ground_truth(args.gt)
    told = args.frames or _detected_frames(args.detections)         # the frames scored, if said
    first, last = told or (1, None)
    # As `mptjax eval` does, score up to the ground truth's last frame: later frames have no
    # people to match, and their detections would all count as false positives. Said so.
    covered = int(gt[:, 0].max()) if len(gt) else 0
    if last is None or last > covered:
        past = int(((dets.frames > covered) & (dets.frames <= (last or np.inf))).sum())
        if past:
            warnings.warn(f"{past} detections on frames after {covered}, the ground truth's last, are not "
                          "scored", stacklevel=2)
        last = covered
    detected_to = int(dets.frames.max()) if len(dets.frames) else 0
    if told is None and detected_to < last:
        # A det file does not say which frames were run; ending early is most often a part run.
        warnings.warn(f"the detections end at frame {detected_to}, the ground truth at {last}: frames "
                      f"{detected_to + 1}-{last} are scored with no detection (their people missed); "
                      f"--frames {first}-{detected_to} scores the detected part", stacklevel=2)
    scores = score_frame_range(dets.frames, dets.tlwh, dets.scores, gt, first, last,
                               score_threshold=args.score_threshold)
    print(f"{args.detections}: AP50 {scores.ap50:.3f}  AP50:95 {scores.ap50_95:.3f}  "
          f"max recall {scores.max_recall:.3f}  recall@{args.score_threshold:g} {scores.recall:.3f}  "
          f"precision@{args.score_threshold:g} {scores.precision:.3f}  "
          f"({scores.num_detections} detections, {scores.num_gt} gt boxes)")
    if args.json:
        write_text(args.json, json.dumps(scores.as_dict(), indent=2) + "\n")
    return 0


def register(sub):
    p = sub.add_parser("eval-det", help="score detections against ground truth: AP50, AP50:95, recall",
                       description="PASCAL VOC matching (all-point AP); gt boxes flagged 0 are ignored.")
    p.add_argument("detections", type=Path, metavar="DET_TXT")
    p.add_argument("--gt", type=Path, required=True, metavar="GT_TXT")
    p.add_argument("--frames", type=common.frames, help="only frames FIRST-LAST (e.g. 1-397)")
    p.add_argument("--score-threshold", type=float, default=0.5, help="for recall/precision (default 0.5)")
    p.add_argument("--json", type=Path, help="also write the scores as JSON")
    p.set_defaults(func=cmd_eval_det)

    p = sub.add_parser("eval", help="score result files against ground truth (HOTA, CLEAR, IDF1)",
                       description="Score RESULTS_DIR/<seq>.txt against GT/<seq>/gt/gt.txt "
                       "exactly as MOTChallenge (TrackEval) does; prints a table.")
    p.add_argument("results", type=Path, metavar="RESULTS_DIR")
    p.add_argument("--gt", type=Path, required=True, metavar="GT_ROOT",
                   help="folder of sequence folders with gt/gt.txt and seqinfo.ini")
    p.add_argument("--seqs", nargs="+", help="only these sequences (default: every *.txt but *.det.txt)")
    p.add_argument("--frames", type=common.frames, help="score only frames FIRST-LAST (e.g. 301-397)")
    p.add_argument("--benchmark", choices=("auto",) + BENCHMARKS, default="auto",
                   help="MOT15: no preprocessing; MOT16/17/20: distractor removal "
                   "(default: auto, from the gt columns)")
    p.add_argument("--json", type=Path, help="also write the metrics as JSON")
    p.set_defaults(func=cmd_eval)
