"""How close mptjax's line counts come to the ground truth's, and the band that chose
``outputs.counts.MARGIN`` (docs/results.md, "Counts").

  python experiments/counts.py [--frames 1-300] [--video]

Tracks PETS09-S2L1 from its public detections with the det.txt defaults (with --video: the
video, YOLOX-Nano, the video defaults; needs `mptjax weights import-yolox`), then counts five
lines across the square with each band (``CountLine.margin``, in box heights) on mptjax's rows
and the ground truth's (its people in view), the truth with a band of 0.1 (hand-placed boxes
jitter too). The error of a line: |in - true in| + |out - true out|. Prints the table, the
band with the least error on all lines and on each four of them (leave one line out), and a
zone's counts beside the truth's.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from mptjax import config
from mptjax.io import mot
from mptjax.io.sequence import load_sequence, parse_frame_range
from mptjax.outputs.counts import Counter, CountLine, Zone, summary
from mptjax.runs.batch import track_sequences

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
LINES = {"y = 330": ((100.0, 330.0), (700.0, 330.0)), "y = 250": ((100.0, 250.0), (700.0, 250.0)),
         "x = 400": ((400.0, 100.0), (400.0, 550.0)), "diagonal": ((150.0, 150.0), (650.0, 450.0)),
         "x = 250": ((250.0, 100.0), (250.0, 550.0))}
ZONE = Zone(((300.0, 150.0), (500.0, 150.0), (500.0, 400.0), (300.0, 400.0)))
BANDS = (0.0, 0.1, 0.2, 0.3, 0.5)
TRUTH_BAND = 0.1


def crossings(rows, ends, band):
    """(in, out) of rows [K, 7] over the line ``ends`` with the band ``band``."""
    events = Counter([CountLine(*ends, margin=band)]).add(np.asarray(rows, float))
    return sum(e.what == "in" for e in events), sum(e.what == "out" for e in events)


def tracked(frames, video):
    folder = DATA / "mot15" / "PETS09-S2L1"
    if not video:
        return load_sequence(folder, frames), config.load()
    from mptjax.runs.detection import DetectorSpec, detected_sequences

    (seq,), _ = detected_sequences([str(DATA / "video" / "PETS09-S2L1.avi")], frames, None, DetectorSpec(),
                                   Path(tempfile.mkdtemp()))
    return seq, config.load(defaults=config.VIDEO_DEFAULTS)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=parse_frame_range, default=(1, 300))   # the tuning frames
    parser.add_argument("--video", action="store_true", help="detect in the video (YOLOX-Nano) instead")
    args = parser.parse_args()
    seq, cfg = tracked(args.frames, args.video)
    results, _ = track_sequences([seq], cfg, progress=None)
    ours = next(iter(results.values()))
    first, last = seq.first_frame, seq.last_frame
    gt = mot.read_ground_truth(DATA / "mot15" / "PETS09-S2L1" / "gt" / "gt.txt")
    gt = gt[(gt[:, 0] >= first) & (gt[:, 0] <= last) & (gt[:, 6] != 0)][:, :7]
    errors = np.zeros((len(LINES), len(BANDS)), int)
    print(f"PETS09-S2L1 {first}-{last}, {'the video (YOLOX-Nano)' if args.video else 'public detections'}: "
          f"in / out (truth: band {TRUTH_BAND})\n")
    print("| line | truth | " + " | ".join(f"band {b}" for b in BANDS) + " |\n|---|---|" + "---|" * len(BANDS))
    for i, (name, ends) in enumerate(LINES.items()):
        truth = crossings(gt, ends, TRUTH_BAND)
        counted = [crossings(ours, ends, b) for b in BANDS]
        errors[i] = [abs(c[0] - truth[0]) + abs(c[1] - truth[1]) for c in counted]
        print(f"| {name} | {truth[0]} / {truth[1]} | " + " | ".join(f"{a} / {b}" for a, b in counted) + " |")
    print("| error, all lines | | " + " | ".join(str(e) for e in errors.sum(axis=0)) + " |\n")
    for i, name in enumerate(LINES):
        others = np.delete(errors, i, axis=0).sum(axis=0)
        chosen = int(np.argmin(others))
        print(f"leaving {name} out: band {BANDS[chosen]} (error {others[chosen]} on the others, "
              f"{errors[i, chosen]} on {name})")
    print(f"\n| {ZONE.name} | most inside | mean inside | people | median time inside (s) |\n|---|---|---|---|---|")
    for label, rows in (("truth", gt), ("mptjax", ours)):
        z = summary(np.asarray(rows, float), [], [ZONE], (first, last), seq.info.frame_rate)["zones"][0]
        print(f"| {label} | {z['max_inside']} | {z['mean_inside']:.2f} | {z['tracks']} | "
              f"{z['dwell_s']['median']:.2f} |")


if __name__ == "__main__":
    main()
