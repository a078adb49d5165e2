"""Benchmark: a parameter sweep as one batch against the same sweep one setting after another.

Both write the same run directories (a test checks the files are identical); this times them
in one process, batched first, JIT compilation included in both (each compiles once), and
the batched sweep once more, compiled already (``batched_compiled_tracker_s``: what
compiling cost it). Prints JSON: wall seconds and tracker seconds of each, and their ratios.

    python3 experiments/bench_sweep.py [--grid tracker.max_age=5,10,15,20,30,40,60,90
        tracker.n_init=1,2,3,4 tracker.fill_gaps=0,8] [--loop host|device] [--visiontrack]
        > experiments/results_bench_sweep_2026-12-16.json

--loop: the batched sweep's tracker.loop (the one-by-one runs keep the host loop, as before).
--visiontrack: also ByteTrack in C++ (visiontrack-cpp, `pip install .[bench]`) doing the same
runs, one tracker per (setting, sequence), with the setting's max_age and n_init (it has no
fill_gaps) on the same det files, tracker calls only (detections converted before timing).

The default grid is 64 settings over TUD-Campus, TUD-Stadtmitte and PETS09-S2L1 1-397 (192 streams).
One over association numbers, 64 settings in one batch too:

    python3 experiments/bench_sweep.py --visiontrack --grid association.gating_threshold=4,6,9.4877,12
        association.weight_iou=0.5,1,2,4 association.kalman.std_weight_position=0.03,0.05
        association.max_iou_distance=0.6,0.7

JAX runs with synchronous CPU dispatch, as the command line sets it.
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from mptjax import config, runs
from mptjax.runs import record as records
from mptjax.runs import sweep
from mptjax.runtime import use_synchronous_cpu_dispatch

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mot15"
SEQUENCES = ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1")
GRID = ["tracker.max_age=5,10,15,20,30,40,60,90", "tracker.n_init=1,2,3,4", "tracker.fill_gaps=0,8"]


def tracker_seconds(folder, batches=None):
    """Tracker time of a sweep folder's runs: their sum, or with ``batches`` (lists of indices
    of the grid's settings, ``sweep.batches``) one run's per batch, which holds the whole
    batch's time, plus those of the settings in none."""
    times = [json.loads(p.read_text())["timing"]["tracker_s"] for p in sorted(Path(folder).glob("*/run.json"))]
    if batches is None:
        return sum(times)
    batched = {k for batch in batches for k in batch}
    return sum(times[batch[0]] for batch in batches) + sum(t for k, t in enumerate(times) if k not in batched)


def one_by_one(spec, grid_items, out):
    """The sweep as it ran before batching: one track_run per setting."""
    for k, combo in enumerate(sweep.grid(grid_items)):
        runs.track_run(spec, config.load(None, combo), Path(out) / sweep.sweep_run_name(k, combo))


def visiontrack_seconds(grid_items):
    """Tracker seconds of visiontrack-cpp over every (setting, sequence) of the grid."""
    import visiontrack_cpp
    from bench_tracker import _xyxy, load_frames  # beside this script

    inputs = [[(_xyxy(d), d[:, 4].astype("float64")) for d in load_frames(DATA, name)[:397]]
              for name in SEQUENCES]
    settings = [config.load(None, combo).tracker for combo in sweep.grid(grid_items)]
    start = time.perf_counter()
    for params in settings:
        for frames in inputs:
            tracker = visiontrack_cpp.ByteTracker(
                visiontrack_cpp.TrackerConfig(max_age=params.max_age, n_init=params.n_init))
            for boxes, scores in frames:
                tracker.update(boxes, scores)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grid", nargs="+", default=GRID)
    parser.add_argument("--loop", choices=("host", "device"), default="host")
    parser.add_argument("--visiontrack", action="store_true")
    args = parser.parse_args()
    use_synchronous_cpu_dispatch()      # as the command line runs (mptjax sweep)
    spec = runs.RunSpec(tuple(str(DATA / name) for name in SEQUENCES), (1, 397), score=True)   # PETS: its gt
    report = {"grid": args.grid, "settings": len(sweep.grid(args.grid)), "sequences": SEQUENCES,
              "environment": records.environment(), "loop": args.loop}
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        sweep.sweep(spec, None, [f"tracker.loop={args.loop}"], args.grid, Path(tmp) / "batched")
        report["batched_wall_s"] = time.perf_counter() - start
        batches = sweep.batches(spec, [config.load(None, [f"tracker.loop={args.loop}", *combo])
                                       for combo in sweep.grid(args.grid)])
        report["batches"] = [len(batch) for batch in batches]
        report["batched_tracker_s"] = tracker_seconds(Path(tmp) / "batched", batches)
        # Again, compiled already: how much of the first batched run was JIT compilation.
        sweep.sweep(spec, None, [f"tracker.loop={args.loop}"], args.grid, Path(tmp) / "batched_again")
        report["batched_compiled_tracker_s"] = tracker_seconds(Path(tmp) / "batched_again", batches)
        print("batched", report, file=sys.stderr)
        start = time.perf_counter()
        one_by_one(spec, args.grid, Path(tmp) / "one_by_one")
        report["one_by_one_wall_s"] = time.perf_counter() - start
        report["one_by_one_tracker_s"] = tracker_seconds(Path(tmp) / "one_by_one")
        print("one by one", report, file=sys.stderr)
    report["wall_speedup"] = report["one_by_one_wall_s"] / report["batched_wall_s"]
    report["tracker_speedup"] = report["one_by_one_tracker_s"] / report["batched_tracker_s"]
    if args.visiontrack:
        report["visiontrack_tracker_s"] = visiontrack_seconds(args.grid)
        report["tracker_speedup_vs_visiontrack"] = report["visiontrack_tracker_s"] / report["batched_tracker_s"]
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
