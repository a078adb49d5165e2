"""`mptjax demo`: track a simulated scene with known ground truth and score it (no files needed)."""

import sys
from pathlib import Path

from mptjax import config
from mptjax.cli import args as common
from mptjax.eval import evaluate_sequences, format_table
from mptjax.eval.evaluate import SequenceInput
from mptjax.io import mot
from mptjax.io.atomic import write_json
from mptjax.runs import record as records
from mptjax.runs.batch import track_sequences

MIN_FRAMES = 4   # the scene starts people in its first half and keeps them a third of it


def cmd_demo(args):
    from mptjax.io.sim import SceneSpec, simulated_sequence

    cfg = config.load(args.config, args.overrides)
    spec = SceneSpec(num_people=args.people, num_frames=args.frames)
    seq, gt = simulated_sequence(spec, seed=cfg.seed)
    print(f"simulated scene: {spec.num_people} people, {spec.num_frames} frames, "
          f"{len(seq.detections)} detections (seed {cfg.seed})", file=sys.stderr)
    results, timing = track_sequences([seq], cfg, progress=None)
    rows = results[seq.name]
    if args.out:
        mot.write_results(args.out / f"{seq.name}.txt", rows)
        rows = mot.read_results(args.out / f"{seq.name}.txt")   # score what was written
    # Every frame of the scene is scored: its ground truth is whole, empty frames included.
    metrics = evaluate_sequences([SequenceInput(seq.name, gt, rows, spec.num_frames)], "MOT15")
    print(format_table(metrics))
    print(f"tracker: {timing.fps:.0f} frames/s (including JIT compilation)", file=sys.stderr)
    if args.out:
        write_json(args.out / "metrics.json", metrics)
        records.write_run_record(args.out, cfg, records.new_record(cfg, sys.argv, scene=vars(spec)))
    return 0


def register(sub):
    p = sub.add_parser("demo", help="track a simulated scene with known ground truth and score it",
                       description="Simulate people walking and crossing with noisy, missed "
                       "and false detections; track them and print the MOTChallenge metrics.")
    common.add_config(p)
    p.add_argument("--people", type=common.at_least(1), default=12, help="people in the scene (default 12)")
    p.add_argument("--frames", type=common.at_least(MIN_FRAMES), default=200,
                   help=f"frames (default 200; at least {MIN_FRAMES}: people enter in the first half)")
    p.add_argument("--out", type=Path, help="also write results, metrics and config here")
    p.set_defaults(func=cmd_demo)
