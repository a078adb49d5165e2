"""Benchmark: the batched tracking pass of a sweep alone (no scoring, no run directories).

``bench_sweep.py``'s default grid, 64 settings x TUD-Campus, TUD-Stadtmitte, PETS09-S2L1 1-397,
as one batch of 192 streams through ``pipeline.track_sequences``, three passes in one process
(the first compiles). Prints JSON: per pass the tracker seconds and the wall seconds, which
also count preparing each frame's detections. To compare two commits, run it from each
checkout with the mptjax there first on the path:

    PYTHONPATH=. python3 experiments/bench_sweep_pass.py
"""

import dataclasses
import json
import time

from bench_sweep import DATA, GRID, SEQUENCES  # beside this script

from mptjax import config
from mptjax.io.sequence import load_sequence
from mptjax.runs import record as records
from mptjax.runs import sweep
from mptjax.runs.batch import track_sequences
from mptjax.runtime import use_synchronous_cpu_dispatch


def main():
    use_synchronous_cpu_dispatch()
    seqs = [load_sequence(DATA / name, (1, 397)) for name in SEQUENCES]
    cfgs = [config.load(None, combo) for combo in sweep.grid(GRID)]
    streams = [dataclasses.replace(s, name=f"{k}/{s.name}") for k in range(len(cfgs)) for s in seqs]
    passes = []
    for _ in range(3):
        start = time.perf_counter()
        _, timing = track_sequences(streams, cfgs[0], None, stream_configs=[c for c in cfgs for _ in seqs])
        passes.append({"tracker_s": timing.tracker_s, "wall_s": time.perf_counter() - start})
    print(json.dumps({"grid": GRID, "streams": len(streams), "passes": passes,
                      "environment": records.environment()}, indent=2))


if __name__ == "__main__":
    main()
