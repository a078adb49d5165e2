"""The ``mptjax`` command line. Thin: parse arguments, call the library, print.

  mptjax demo                         track a simulated scene and score it (no files needed)
  mptjax track SEQ_DIR... --out DIR   track MOTChallenge sequences from their detections
  mptjax eval RESULTS_DIR --gt ROOT   score result files as MOTChallenge does
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from mptjax import config, runs
from mptjax.config import ConfigError
from mptjax.eval import evaluate_sequences, format_table
from mptjax.eval.data import BENCHMARKS, EvalInputError
from mptjax.eval.evaluate import SequenceInput, crop_frames
from mptjax.io import mot
from mptjax.io.mot import MotFormatError
from mptjax.pipeline import SequenceError, load_sequence, parse_frame_range, track_sequences
from mptjax.tracker import use_synchronous_cpu_dispatch

USER_ERRORS = (ConfigError, MotFormatError, EvalInputError, SequenceError)

EXAMPLES = """examples:
  mptjax demo
  mptjax track ../shared/data/mot15/TUD-Campus ../shared/data/mot15/TUD-Stadtmitte --out runs/tud
  mptjax track ../shared/data/mot15/PETS09-S2L1 --frames 1-397 --out runs/pets --eval
  mptjax track SEQ_DIR --config configs/sort.yaml --set tracker.max_age=5 --out runs/x
  mptjax eval runs/tud --gt ../shared/data/mot15 --json runs/tud/metrics.json
"""


def _add_config_args(p):
    p.add_argument("--config", type=Path, help="YAML config (default: the built-in defaults, "
                   "identical to configs/default.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set tracker.max_age=40 (repeatable)")


def _frames(text):
    return parse_frame_range(text) if text else None


def _score(named_tables, frames, benchmark):
    """named_tables: [(name, gt, results, seq length)] -> metrics dict (cropped to frames)."""
    inputs = []
    for name, gt, res, length in named_tables:
        first, last = frames or (1, length)
        last = length if last is None else min(last, length)
        inputs.append(SequenceInput(name, crop_frames(gt, first, last),
                                    crop_frames(res, first, last), last - first + 1))
    return evaluate_sequences(inputs, benchmark=benchmark)


def cmd_track(args):
    cfg = config.load(args.config, args.overrides)
    frames = _frames(args.frames)
    seqs = [load_sequence(d, frames) for d in args.seq_dirs]
    names = [s.name for s in seqs]
    if len(set(names)) != len(names):
        raise SequenceError(f"two sequences share a name: {names}")
    print(f"tracking {len(seqs)} sequence(s) as one batch: {', '.join(names)}", file=sys.stderr)
    start = time.perf_counter()
    results, timing = track_sequences(seqs, cfg, progress=None if args.quiet else sys.stderr)
    wall = time.perf_counter() - start
    for seq in seqs:
        mot.write_results(args.out / f"{seq.name}.txt", results[seq.name])
    record = {"sequences": {s.name: {"dir": str(Path(d).resolve()), "frames": [s.first_frame,
                                                                                 s.last_frame]}
                            for s, d in zip(seqs, args.seq_dirs)},
              "output_boxes": cfg.tracker.output_boxes,
              "timing": {"stream_frames": timing.frames, "tracker_s": timing.tracker_s,
                         "tracker_fps": timing.fps, "wall_s": wall}}
    print(f"wrote {len(seqs)} result file(s) to {args.out}/ ({timing.frames} frames, "
          f"{timing.fps:.0f} tracker frames/s; boxes: {cfg.tracker.output_boxes})",
          file=sys.stderr)
    if args.eval:
        # Score the files as written (what `mptjax eval` and MOTChallenge would read).
        scored = [(s.name, mot.read_ground_truth(s.gt_path),
                   mot.read_results(args.out / f"{s.name}.txt"), s.info.length)
                  for s in seqs if s.gt_path is not None]
        if scored:
            metrics = _score(scored, frames, "auto")
            print(format_table(metrics))
            record["metrics"] = metrics
            runs.write_json(args.out / "metrics.json", metrics)
        else:
            print("no ground truth in these sequences: nothing to score", file=sys.stderr)
    runs.write_run_record(args.out, cfg, sys.argv, **record)
    return 0


def cmd_eval(args):
    results_dir = args.results
    if not results_dir.is_dir():
        raise SequenceError(f"{results_dir}: no such results folder")
    files = sorted(results_dir.glob("*.txt"))
    if args.seqs:
        files = [results_dir / f"{name}.txt" for name in args.seqs]
    if not files:
        raise SequenceError(f"{results_dir}: no result files (*.txt)")
    tables = []
    for path in files:
        name = path.stem
        seq_dir = args.gt / name
        gt_path = seq_dir / "gt" / "gt.txt"
        if not gt_path.is_file():
            raise SequenceError(f"no ground truth for {name}: {gt_path} does not exist")
        info = mot.read_seqinfo(seq_dir / "seqinfo.ini")
        tables.append((name, mot.read_ground_truth(gt_path), mot.read_results(path),
                       info.length))
    metrics = _score(tables, _frames(args.frames), args.benchmark)
    print(format_table(metrics))
    if args.json:
        runs.write_json(args.json, metrics)
    return 0


def cmd_demo(args):
    from mptjax.sim import SceneSpec, simulate

    cfg = config.load(args.config, args.overrides)
    spec = SceneSpec(num_people=args.people, num_frames=args.frames)
    gt, dets = simulate(spec, seed=cfg.seed)
    detections = mot.Detections(dets[:, 0].astype(np.int64), dets[:, 2:6], dets[:, 6], None)
    seq = load_sim_sequence(detections, spec)
    print(f"simulated scene: {spec.num_people} people, {spec.num_frames} frames, "
          f"{len(dets)} detections (seed {cfg.seed})", file=sys.stderr)
    results, timing = track_sequences([seq], cfg, progress=None)
    metrics = evaluate_sequences([SequenceInput("simulated", gt, results["simulated"],
                                                spec.num_frames)], benchmark="MOT15")
    print(format_table(metrics))
    print(f"tracker: {timing.fps:.0f} frames/s", file=sys.stderr)
    if args.out:
        mot.write_results(args.out / "simulated.txt", results["simulated"])
        runs.write_json(args.out / "metrics.json", metrics)
        runs.write_run_record(args.out, cfg, sys.argv, scene=vars(spec))
    return 0


def load_sim_sequence(detections, spec):
    from mptjax.pipeline import MotSequence

    info = mot.SeqInfo("simulated", 25.0, spec.num_frames, spec.width, spec.height)
    return MotSequence("simulated", info, detections, None, 1, spec.num_frames)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="mptjax", description="Multi-person tracking in JAX: track MOTChallenge "
        "sequences and score them as MOTChallenge does.", epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("demo", help="track a simulated scene with known ground truth and score it",
                       description="Simulate people walking and crossing with noisy, missed "
                       "and false detections; track them and print the MOTChallenge metrics.")
    _add_config_args(p)
    p.add_argument("--people", type=int, default=12, help="people in the scene (default 12)")
    p.add_argument("--frames", type=int, default=200, help="frames (default 200)")
    p.add_argument("--out", type=Path, help="also write results, metrics and config here")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("track", help="track MOTChallenge sequence folders from their detections",
                       description="Track one or more MOTChallenge sequence folders (each with "
                       "seqinfo.ini and det/det.txt) as one batch of streams. Writes "
                       "OUT/<sequence>.txt, OUT/config.yaml (the resolved config) and "
                       "OUT/run.json (timing, versions).")
    p.add_argument("seq_dirs", nargs="+", type=Path, metavar="SEQ_DIR")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    _add_config_args(p)
    p.add_argument("--frames", help="track only frames FIRST-LAST (e.g. 1-397)")
    p.add_argument("--eval", action="store_true",
                   help="score against SEQ_DIR/gt/gt.txt where it exists; writes metrics.json")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser("eval", help="score result files against ground truth (HOTA, CLEAR, IDF1)",
                       description="Score RESULTS_DIR/<seq>.txt against GT/<seq>/gt/gt.txt "
                       "exactly as MOTChallenge (TrackEval) does; prints a table.")
    p.add_argument("results", type=Path, metavar="RESULTS_DIR")
    p.add_argument("--gt", type=Path, required=True, metavar="GT_ROOT",
                   help="folder of sequence folders with gt/gt.txt and seqinfo.ini")
    p.add_argument("--seqs", nargs="+", help="only these sequences (default: every *.txt)")
    p.add_argument("--frames", help="score only frames FIRST-LAST (e.g. 301-397)")
    p.add_argument("--benchmark", choices=("auto",) + BENCHMARKS, default="auto",
                   help="MOT15: no preprocessing; MOT16/17/20: distractor removal "
                   "(default: auto, from the gt columns)")
    p.add_argument("--json", type=Path, help="also write the metrics as JSON")
    p.set_defaults(func=cmd_eval)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    use_synchronous_cpu_dispatch()
    try:
        return args.func(args)
    except USER_ERRORS as err:
        print(f"mptjax {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mptjax {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
