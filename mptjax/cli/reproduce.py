"""`mptjax rerun`, `report`, `sweep` and `tune`: reproduce, compare, grid-search and search."""

import sys
from pathlib import Path

from mptjax import runs
from mptjax.cli import args as common
from mptjax.eval import format_table
from mptjax.eval.evaluate import format_report
from mptjax.io.atomic import check_writable
from mptjax.runs import sweep, tune


def cmd_rerun(args):
    found = runs.rerun(args.run_dir, args.out, progress=None if args.quiet else sys.stderr,
                       overwrite=args.overwrite)
    if not found.scored:
        differ = ", ".join(found.differing_results)
        why = "has no metrics" if found.old_metrics is None else \
            "has metrics, but no ground truth lies beside its sequences to score the new run"
        print(f"{args.run_dir} {why}: compared the result files, "
              + (f"which DIFFER for {differ}" if differ else "identical"))
        return 0 if found.same else 1
    print(format_table(found.new_metrics))
    print(f"metrics {'identical to' if found.same else 'DIFFER from'} {args.run_dir}")
    return 0 if found.same else 1


def cmd_report(args):
    from mptjax.view import report

    if args.html is not None:
        check_writable(args.html, "--html")       # before reading the runs
    found = report.read_runs(args.run_dirs)
    print(format_report([(str(r.path), r.metrics["COMBINED"], r.tracker_fps) for r in found]))
    if args.html is not None:
        report.write_page(args.html, found)
        print(f"report page: {len(found)} runs -> {args.html}", file=sys.stderr)
    return 0


def cmd_sweep(args):
    spec = runs.RunSpec(tuple(str(d) for d in args.seq_dirs), args.frames, exports=tuple(args.export))
    rows = sweep.sweep(spec, args.config, args.overrides, args.grid, args.out, progress=sys.stderr,
                      overwrite=args.overwrite)
    print(format_report([(" ".join(r["overrides"]), r["metrics"], r["tracker_fps"]) for r in rows]))
    return 0


def cmd_tune(args):
    from mptjax.io.rundir import RunDirError, claim
    from mptjax.view import tune_page

    spec = runs.RunSpec(tuple(str(d) for d in args.seq_dirs), args.frames)
    if (args.out / tune.FILES[0]).exists() and not args.overwrite:
        raise RunDirError(f"--out {args.out}: holds another search ({tune.FILES[0]}); pass --overwrite to "
                          "replace it, or choose another --out")
    with claim(args.out, args.overwrite):
        found = tune.tune(spec, args.config, args.overrides, args.space, args.trials, args.objective, args.seed,
                          progress=None if args.quiet else sys.stderr)
        best_file = tune.write(args.out, found)
        tune_page.write_page(args.out / "report.html", found)
    rows, objective = found["trials"], found["objective"]
    shown = sorted(rows, key=lambda r: -r["all"])[:5]
    print(f"| trial | {objective} | overrides |\n|---|---|---|")
    for r in shown:
        print(f"| {r['trial']} | {100 * r['all']:.2f} | {' '.join(r['overrides']) or '(the starting config)'} |")
    if found["folds"]:
        print(f"\n| left out | chosen on the others | {objective} there | on the left-out one | "
              "the starting config on it |\n|---|---|---|---|---|")
        for f in found["folds"]:
            print(f"| {f['left_out']} | trial {f['chosen']} | {100 * f['on_the_others']:.2f} | "
                  f"{100 * f['on_the_left_out']:.2f} | {100 * f['start_on_the_left_out']:.2f} |")
    print(f"best config: {best_file} (trial {found['best']}); report page: {args.out / 'report.html'}",
          file=sys.stderr)
    return 0


def register(sub):
    p = sub.add_parser("rerun", help="re-track a run directory with its own config and compare",
                       description="Track RUN_DIR's sequences again as they ran, with "
                       "RUN_DIR/config.yaml, into OUT; exit 0 when the metrics are identical, "
                       "1 when they differ.")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run directory (its run.json and config.yaml)")
    p.add_argument("--out", type=Path, required=True, help="where the new run is written (a run directory)")
    common.add_overwrite(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_rerun)

    p = sub.add_parser("report", help="compare run directories in one table",
                       description="One row per run directory (tracked with --eval): "
                       "combined metrics and tracker frames/s (which include JIT compilation; "
                       "experiments/bench_tracker.py measures steady-state speed).")
    p.add_argument("run_dirs", nargs="+", type=Path, metavar="RUN_DIR")
    p.add_argument("--html", type=Path, metavar="PAGE.html",
                   help="also write one self-contained page (inline SVG, opens from disk): the table, "
                   "per-sequence bars, HOTA / DetA / AssA over alpha and, for a sweep's runs, HOTA over "
                   "its grid with the best setting marked")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("sweep", help="grid search over config keys, one run directory each",
                       description="Track and score SEQ_DIRs once per combination of the "
                       "--grid values; writes OUT/<k>_<values>/ run directories and "
                       "OUT/sweep.json, prints a table. Settings that differ only in numbers "
                       "(detections, life-cycle limits, association thresholds, weights and noise, "
                       "linking) track as one batch of streams, each with the results it would get "
                       "alone; settings that switch a gate or cue on or off, as separate batches.")
    common.add_run(p)
    p.add_argument("--grid", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="e.g. --grid tracker.max_age=15,30 (repeatable: all combinations)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("tune", help="random search over config ranges, checked leaving each sequence out",
                       description="Draw --trials settings from the --space ranges (the starting config "
                       "is trial 0), track them as batches of streams, score each on every sequence, "
                       "and pick the best by --objective over all of them (COMBINED); leaving each "
                       "sequence out, say what the pick made on the others scores on it. Writes "
                       "OUT/tune.json, OUT/best.yaml (a config for --config) and OUT/report.html.")
    common.add_run(p, exports=False)
    p.add_argument("--space", action="append", required=True, metavar="KEY=RANGE",
                   help="a range to draw from: KEY=LOW:HIGH (uniform; whole numbers for an integer key), "
                   "KEY=LOW:HIGH:log, or KEY=A,B,C (e.g. --space tracker.max_age=10:120); repeatable")
    p.add_argument("--trials", type=common.at_least(2), default=64, help="settings tried, the starting one "
                   "included (default 64: one batch of streams on a CPU)")
    p.add_argument("--objective", default="HOTA", choices=tune.OBJECTIVES, help="what the best maximises")
    p.add_argument("--seed", type=int, default=0, help="the draws' seed (the same seed, the same trials)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_tune)
