"""Benchmark: tracker-only speed on the shared MOT15 sequences, single and batched streams.

Prints JSON. Tracker time only: detections are parsed and split per frame before timing,
and each configuration runs once untimed first so that compilation is excluded.
With --sort, mptjax and SORT runs alternate within each repeat, and the speed-up is the
median of the per-repeat ratios: on a shared machine whose speed drifts, both then see the
same slow and fast phases.

  python experiments/bench_tracker.py [--data ../shared/data/mot15] [--repeats 3]
      [--streams 1 8 64 256] [--sort]

--sort also times SORT (pip package simple-online-realtime-tracking) on the same
detections in the same process, for a same-machine comparison: single-stream, and for each
S run stream by stream (S SORT instances, one after another), which is how SORT scales.
Memory: the process's peak resident set size after each configuration.
"""

import argparse
import json
import os
import platform
import resource
import statistics
import time
from pathlib import Path

import numpy as np

from mptjax import config, records
from mptjax.io import mot
from mptjax.runtime import use_one_cpu_core, use_synchronous_cpu_dispatch
from mptjax.tracker import Tracker

SEQUENCES = ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1")


def load_frames(data, name):
    """Per-frame detection arrays [D, 5] (x, y, w, h, score) of a sequence."""
    info = mot.read_seqinfo(data / name / "seqinfo.ini")
    dets = mot.read_detections(data / name / "det" / "det.txt")
    off = dets.frame_slices(info.length)
    return [np.c_[dets.tlwh[off[f]:off[f + 1]], dets.scores[off[f]:off[f + 1]]]
            for f in range(info.length)]


def time_single(cfg, frames):
    tracker = Tracker(cfg.tracker, cfg.association)
    start = time.perf_counter()
    for dets in frames:
        tracker.step([dets])
    tracker.finish()
    return time.perf_counter() - start


def time_batched(cfg, streams, num_frames):
    """streams: list of per-frame detection lists (already offset); num_frames steps."""
    tracker = Tracker(cfg.tracker, cfg.association, num_streams=len(streams))
    batches = [[s[k % len(s)] for s in streams] for k in range(num_frames)]
    start = time.perf_counter()
    for batch in batches:
        tracker.step(batch)
    return time.perf_counter() - start


def _sort_rows(frames):
    # SORT takes rows x1, y1, x2, y2, score, original index.
    return [np.c_[d[:, :2], d[:, :2] + d[:, 2:4], d[:, 4], np.arange(len(d))] if len(d)
            else np.empty((0, 6)) for d in frames]


def time_sort(frames):
    return time_sort_streams([frames], len(frames))


def time_sort_streams(streams, num_frames):
    """S SORT instances run one after another over num_frames frames each."""
    from sort import Sort  # optional peer, experiments only

    rows = [_sort_rows([s[k % len(s)] for k in range(num_frames)]) for s in streams]
    start = time.perf_counter()
    for stream_rows in rows:
        tracker = Sort()
        for r in stream_rows:
            tracker.update(r)
    return time.perf_counter() - start


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def median_rates(fns, count, repeats):
    """fns: name -> (() -> seconds for ``count`` frames). Each runs once untimed (compilation,
    caches), then ``repeats`` rounds with every fn once per round, alternating. Returns
    (name -> median frames/s, name -> per-round seconds)."""
    for fn in fns.values():
        fn()
    seconds = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            seconds[name].append(fn())
    return {name: count / statistics.median(t) for name, t in seconds.items()}, seconds


def speedup(seconds):
    """Median over rounds of SORT's time / mptjax's time."""
    return statistics.median(s / m for m, s in zip(seconds["mptjax"], seconds["sort"]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent
                        / "shared" / "data" / "mot15")
    parser.add_argument("--config", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--streams", type=int, nargs="+", default=[1, 8, 64, 256])
    parser.add_argument("--batched-frames", type=int, default=200)
    parser.add_argument("--sort", action="store_true", help="also time SORT")
    parser.add_argument("--async-dispatch", action="store_true",
                        help="keep JAX's asynchronous CPU dispatch (the mptjax CLI turns it off)")
    parser.add_argument("--one-core", action="store_true",
                        help="pin the process to one core first (mptjax track --one-core)")
    args = parser.parse_args()
    if args.one_core:
        use_one_cpu_core()
    if not args.async_dispatch:
        use_synchronous_cpu_dispatch()
    cfg = config.load(args.config)
    seqs = {name: load_frames(args.data, name) for name in SEQUENCES}
    out = {"machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                       "processor": platform.processor() or platform.machine()},
           "environment": records.environment(), "repeats": args.repeats,
           "async_dispatch": args.async_dispatch, "one_core": args.one_core, "single_stream": {}}
    all_frames = [f for frames in seqs.values() for f in frames]
    for name, frames in list(seqs.items()) + [("all", all_frames)]:
        fns = {"mptjax": lambda: time_single(cfg, frames)}
        if args.sort:
            fns["sort"] = lambda: time_sort(frames)
        rates, seconds = median_rates(fns, len(frames), args.repeats)
        row = {"frames": len(frames), "mptjax_fps": rates["mptjax"]}
        if args.sort:
            row.update(sort_fps=rates["sort"], speedup_vs_sort=speedup(seconds))
        out["single_stream"][name] = row
    out["batched"] = {}
    pool = list(seqs.values())
    for s in args.streams:
        # Stream i replays sequence i % 3 from offset 7 * i, so streams differ.
        streams = [pool[i % len(pool)][(7 * i) % len(pool[i % len(pool)]):]
                   + pool[i % len(pool)][:(7 * i) % len(pool[i % len(pool)])]
                   for i in range(s)]
        n = args.batched_frames
        fns = {"mptjax": lambda: time_batched(cfg, streams, n)}
        if args.sort:
            fns["sort"] = lambda: time_sort_streams(streams, n)
        rates, seconds = median_rates(fns, n * s, args.repeats)
        row = {"stream_frames_per_s": rates["mptjax"], "steps_per_s": rates["mptjax"] / s,
               "peak_rss_mb": peak_rss_mb()}
        if args.sort:
            row.update(sort_stream_frames_per_s=rates["sort"], speedup_vs_sort=speedup(seconds))
        out["batched"][str(s)] = row
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
