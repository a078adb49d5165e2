"""Benchmark: tracker-only speed on the shared MOT15 sequences, single and batched streams,
beside peer trackers run in the same process on the same detections.

Prints JSON. Tracker time only: detections are parsed and split per frame (and converted to
each peer's input) before timing, and each configuration runs once untimed first so that
compilation is excluded. mptjax and the peers alternate within each repeat, and a speed-up is
the median of the per-repeat ratios: on a shared machine whose speed drifts, all then see the
same slow and fast phases.

  python experiments/bench_tracker.py [--data ../shared/data/mot15] [--repeats 3]
      [--streams 1 8 64 256] [--loops host device] [--peers sort visiontrack-cpp ioutrack-rs]

--loops: mptjax's host loop (``mptjax``, the default) and/or its device-resident one
(``mptjax-device``, ``tracker.loop: device``: a whole run handed over at once, its packing
and row writing included in its time).

--peers: SORT (Python, simple-online-realtime-tracking; see experiments/README.md), ByteTrack in
C++ (visiontrack-cpp) and SORT in Rust (ioutrack-rs; these two: `pip install .[bench]`), each
with its default settings:
single-stream, and for each S run stream by stream (S instances, one after another), which is
how they scale. --sort is --peers sort. Memory: the process's peak resident set size after
each configuration.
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

from mptjax import config
from mptjax.io import mot
from mptjax.runs import record as records
from mptjax.runtime import use_one_cpu_core, use_synchronous_cpu_dispatch
from mptjax.tracker import Tracker, resident

SEQUENCES = ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1")


def load_frames(data, name):
    """Per-frame detection arrays [D, 5] (x, y, w, h, score) of a sequence."""
    info = mot.read_seqinfo(data / name / "seqinfo.ini")
    dets = mot.read_detections(data / name / "det" / "det.txt")
    off = dets.frame_slices(info.length)
    return [np.c_[dets.tlwh[off[f]:off[f + 1]], dets.scores[off[f]:off[f + 1]]]
            for f in range(info.length)]


def time_batched(cfg, streams, num_frames, loop="host"):
    """Seconds for num_frames steps of len(streams) streams (per-frame detection lists,
    replayed from the start when shorter), on mptjax's host or device-resident loop."""
    tracker = Tracker(cfg.tracker, cfg.association, num_streams=len(streams))
    batches = [[s[k % len(s)] for s in streams] for k in range(num_frames)]
    start = time.perf_counter()
    if loop == "device":
        resident.run(tracker.program, [(batch, None, None, None) for batch in batches]).finished()
    else:
        for batch in batches:
            tracker.step(batch)
        tracker.finish()
    return time.perf_counter() - start


def _ours(loops, run):
    """{"mptjax": ..., "mptjax-device": ...}: run(loop) for each of loops."""
    return {OURS[loop]: (lambda loop=loop: run(loop)) for loop in loops}


OURS = {"host": "mptjax", "device": "mptjax-device"}


def _xyxy(d):
    """Detections [D, 5] (x, y, w, h, score) -> corners [D, 4] float64."""
    return np.c_[d[:, :2], d[:, :2] + d[:, 2:4]].astype(np.float64)


def _sort_peer():
    from sort import Sort  # optional peers, experiments only (pip install .[bench])

    # SORT takes rows x1, y1, x2, y2, score, original index.
    return Sort, lambda d: np.c_[_xyxy(d), d[:, 4], np.arange(len(d))], lambda t, x: t.update(x)


def _visiontrack_peer():
    import visiontrack_cpp

    return (visiontrack_cpp.ByteTracker, lambda d: (_xyxy(d), d[:, 4].astype(np.float64)),
            lambda t, x: t.update(*x))


def _ioutrack_peer():
    import ioutrack

    # The settings of SORT's reference code, as ../shared/PEERS.md gives them.
    return (lambda: ioutrack.Sort(max_age=1, min_hits=3, iou_threshold=0.3),
            lambda d: np.c_[_xyxy(d), d[:, 4]], lambda t, x: t.update(x, return_all=False))


# name -> () -> (new tracker, detections [D, 5] -> its input, (tracker, input) -> None)
PEERS = {"sort": _sort_peer, "visiontrack-cpp": _visiontrack_peer, "ioutrack-rs": _ioutrack_peer}


def time_peer_streams(name, streams, num_frames):
    """S instances of peer ``name`` run one after another over num_frames frames each."""
    new_tracker, convert, update = PEERS[name]()
    inputs = [[convert(s[k % len(s)]) for k in range(num_frames)] for s in streams]
    start = time.perf_counter()
    for stream in inputs:
        tracker = new_tracker()
        for x in stream:
            update(tracker, x)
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


def speedup(seconds, peer, ours="mptjax"):
    """Median over rounds of the peer's time / ours' time."""
    return statistics.median(p / m for m, p in zip(seconds[ours], seconds[peer]))


def with_peers(row, rates, seconds, peers, unit, loops):
    """Add each loop's and peer's rate (``<name>_<unit>``) and each loop's speed-up over
    each peer (``speedup_vs_<peer>``; the device loop's: ``device_speedup_vs_<peer>``, and
    over the host loop ``device_speedup_vs_host``) to row."""
    for loop in loops:
        row[f"{OURS[loop]}_{unit}"] = rates[OURS[loop]]
    prefix = {"host": "", "device": "device_"}
    for peer in peers:
        row[f"{peer}_{unit}"] = rates[peer]
        for loop in loops:
            row[f"{prefix[loop]}speedup_vs_{peer}"] = speedup(seconds, peer, OURS[loop])
    if len(loops) == 2:
        row["device_speedup_vs_host"] = speedup(seconds, "mptjax", "mptjax-device")
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent
                        / "shared" / "data" / "mot15")
    parser.add_argument("--config", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--streams", type=int, nargs="+", default=[1, 8, 64, 256])
    parser.add_argument("--batched-frames", type=int, default=200)
    parser.add_argument("--loops", nargs="+", default=["host"], choices=sorted(OURS),
                        help="mptjax's loops to time (tracker.loop)")
    parser.add_argument("--peers", nargs="+", default=[], choices=sorted(PEERS), help="also time these trackers")
    parser.add_argument("--sort", action="store_true", help="= --peers sort")
    parser.add_argument("--async-dispatch", action="store_true",
                        help="keep JAX's asynchronous CPU dispatch (the mptjax CLI turns it off)")
    parser.add_argument("--one-core", action="store_true",
                        help="pin the process to one core first (mptjax track --one-core)")
    args = parser.parse_args()
    peers = list(dict.fromkeys(args.peers + (["sort"] if args.sort else [])))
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
        fns = _ours(args.loops, lambda loop: time_batched(cfg, [frames], len(frames), loop))
        fns.update({peer: (lambda p=peer: time_peer_streams(p, [frames], len(frames))) for peer in peers})
        rates, seconds = median_rates(fns, len(frames), args.repeats)
        out["single_stream"][name] = with_peers({"frames": len(frames)}, rates, seconds, peers, "fps", args.loops)
    out["batched"] = {}
    pool = list(seqs.values())
    base_rss = peak_rss_mb()          # before any batch: what the process holds anyway
    for s in args.streams:
        # Stream i replays sequence i % 3 from offset 7 * i, so streams differ.
        streams = [pool[i % len(pool)][(7 * i) % len(pool[i % len(pool)]):]
                   + pool[i % len(pool)][:(7 * i) % len(pool[i % len(pool)])]
                   for i in range(s)]
        n = args.batched_frames
        fns = _ours(args.loops, lambda loop: time_batched(cfg, streams, n, loop))
        fns.update({peer: (lambda p=peer: time_peer_streams(p, streams, n)) for peer in peers})
        rates, seconds = median_rates(fns, n * s, args.repeats)
        row = {"peak_rss_mb": peak_rss_mb(),
               "rss_kb_per_stream": (peak_rss_mb() - base_rss) * 1024 / s}   # growth over the base, per stream
        out["batched"][str(s)] = with_peers(row, rates, seconds, peers, "stream_frames_per_s", args.loops)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
