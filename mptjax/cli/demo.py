"""`mptjax demo`: track a simulated scene with known ground truth and score it (no files needed)."""

import sys
from pathlib import Path

from mptjax import config, records
from mptjax.cli import args as common
from mptjax.eval import format_table, score_tables
from mptjax.io import mot
from mptjax.io.atomic import write_json
from mptjax.pipeline import track_sequences


def cmd_demo(args):
    from mptjax.sim import SceneSpec, simulated_sequence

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
    metrics = score_tables([(seq.name, gt, rows, 1, spec.num_frames)], "MOT15")
    print(format_table(metrics))
    print(f"tracker: {timing.fps:.0f} frames/s (including JIT compilation)", file=sys.stderr)
    if args.out:
        write_json(args.out / "metrics.json", metrics)
        records.write_run_record(args.out, cfg, sys.argv, scene=vars(spec))
    return 0


def register(sub):
    p = sub.add_parser("demo", help="track a simulated scene with known ground truth and score it",
                       description="Simulate people walking and crossing with noisy, missed "
                       "and false detections; track them and print the MOTChallenge metrics.")
    common.add_config(p)
    p.add_argument("--people", type=int, default=12, help="people in the scene (default 12)")
    p.add_argument("--frames", type=int, default=200, help="frames (default 200)")
    p.add_argument("--out", type=Path, help="also write results, metrics and config here")
    p.set_defaults(func=cmd_demo)
