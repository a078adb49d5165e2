"""`mptjax tune` beside roboflow trackers' `trackers tune` (Optuna, ByteTrack) on the same budget:
the same sequences and frames, the same number of trials, HOTA; whole processes, trials a second.

  /tmp/peers/bin/pip install optuna          # the peers' venv (../shared/PEERS.md), never beside mptjax
  python experiments/bench_tune.py [--trials 32] [--peer-python /tmp/peers/bin/python]

Sequences: TUD-Campus, TUD-Stadtmitte and PETS09-S2L1 frames 1-300 (the dev splits), their
public detections. mptjax searches four ranges (max_age, the gate, the keep and BYTE
thresholds), trackers its ByteTrack's own search space (five). Each tool scores with its own
scorer; the HOTA printed is each one's best trial as it reports it.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mot15"
SEQUENCES = {"TUD-Campus": None, "TUD-Stadtmitte": None, "PETS09-S2L1": 300}   # name: last frame (None: all)
SPACE = ["tracker.max_age=10:150", "association.gating_threshold=4:20", "detections.min_confidence=0.3:0.95",
         "detections.low_confidence=0.05:0.5"]


def _cut(src: Path, dst: Path, last: int | None) -> None:
    lines = src.read_text().splitlines(keepends=True)
    dst.write_text("".join(line for line in lines if last is None or int(float(line.split(",")[0])) <= last))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=32)
    parser.add_argument("--peer-python", default="/tmp/peers/bin/python")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp())
    for folder in ("det", "gt"):
        (work / folder).mkdir()
    for name, last in SEQUENCES.items():
        _cut(DATA / name / "det" / "det.txt", work / "det" / f"{name}.txt", last)
        _cut(DATA / name / "gt" / "gt.txt", work / "gt" / f"{name}.txt", last)

    runs = {}
    ours = ["mptjax", "tune", *(str(DATA / n) for n in SEQUENCES), "--frames", "1-300",
            *(f"--space={s}" for s in SPACE), "--trials", str(args.trials), "--out", str(work / "mptjax"), "--quiet"]
    theirs = [args.peer_python, "-m", "trackers.scripts", "tune", "--tracker", "bytetrack", "--gt-dir",
              str(work / "gt"), "--detections-dir", str(work / "det"), "--objective", "HOTA", "--metrics", "HOTA",
              "--n-trials", str(args.trials), "--seed", "0", "--output", str(work / "trackers.json")]
    for label, command in (("mptjax tune", ours), ("trackers tune (ByteTrack, Optuna TPE)", theirs)):
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True)
        wall = time.perf_counter() - start
        if done.returncode:
            sys.exit(f"{label} failed:\n{done.stderr[-2000:]}")
        runs[label] = wall
    found = json.loads((work / "mptjax" / "tune.json").read_text())
    best = 100 * found["trials"][found["best"]]["all"]
    print(f"{args.trials} trials over {', '.join(SEQUENCES)} (PETS09-S2L1 frames 1-300), whole processes:\n")
    print("| tuner | wall (s) | trials / s | best HOTA (its own scorer) |\n|---|---|---|---|")
    print(f"| mptjax tune | {runs['mptjax tune']:.1f} | {args.trials / runs['mptjax tune']:.2f} | {best:.2f} |")
    label = "trackers tune (ByteTrack, Optuna TPE)"
    print(f"| {label} | {runs[label]:.1f} | {args.trials / runs[label]:.2f} | see {work / 'trackers.json'} |")
    print(f"\nmptjax tune: {runs[label] / runs['mptjax tune']:.1f}x the trials a second")


if __name__ == "__main__":
    main()
