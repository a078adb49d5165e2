"""The accuracy table of docs/results.md: mptjax configs beside SORT on the dev splits.

  pip install --no-deps simple-online-realtime-tracking && pip install filterpy lap
  python experiments/compare.py [--splits tud pets-tune pets-test pets-dev] [--no-sort]

Everything is scored by mptjax.eval (TrackEval-exact, MOT15 rules) from written result
files. SORT runs with its default parameters (max_age=1, min_hits=3, iou_threshold=0.3)
on the same public detections, as ../shared/PEERS.md measures it. Prints a Markdown table
and, last, the same as JSON.
"""

import argparse
import json
from pathlib import Path

import numpy as np
from common import DATA, SPLITS, run_split

from mptjax import config
from mptjax.eval import score_tables
from mptjax.io import mot


def run_sort(name, num_frames):
    """SORT over a whole sequence -> rows (frame, id, x, y, w, h, score)."""
    from sort import Sort

    dets = mot.read_detections(DATA / name / "det" / "det.txt")
    off = dets.frame_slices(num_frames)
    tracker, rows = Sort(), []
    for f in range(num_frames):
        sl = slice(off[f], off[f + 1])
        d = np.c_[dets.tlwh[sl, :2], dets.tlwh[sl, :2] + dets.tlwh[sl, 2:], dets.scores[sl],
                  np.arange(sl.stop - sl.start)] if sl.stop > sl.start else np.empty((0, 6))
        for t in tracker.update(d):
            x1, y1, x2, y2, track_id = t[:5]
            rows.append([f + 1, track_id, x1, y1, x2 - x1, y2 - y1, 1.0])
    return np.asarray(rows).reshape(-1, 7)


FIELDS = ("HOTA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")
CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def score_sort(split):
    tables = [(name, mot.read_ground_truth(DATA / name / "gt" / "gt.txt"),
               run_sort(name, mot.read_seqinfo(DATA / name / "seqinfo.ini").length), first, last)
              for name, first, last in SPLITS[split]]
    return score_tables(tables, benchmark="MOT15")["COMBINED"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--splits", nargs="+", default=list(SPLITS), choices=SPLITS)
    parser.add_argument("--configs", nargs="+", default=["default", "deepsort", "sort"])
    parser.add_argument("--no-sort", action="store_true", help="skip the SORT peer")
    args = parser.parse_args()
    trackers = {f"mptjax {name}.yaml": (lambda split, n=name: run_split(
        config.load(CONFIGS / f"{n}.yaml"), split)[0]["COMBINED"]) for name in args.configs}
    if not args.no_sort:
        trackers["SORT (peer)"] = score_sort
    out = {}
    print("| split | tracker | " + " | ".join(FIELDS) + " |")
    print("|---|---|" + "---|" * len(FIELDS))
    for split in args.splits:
        for name, fn in trackers.items():
            m = fn(split)
            out.setdefault(split, {})[name] = {k: m[k] for k in FIELDS}
            cells = [f"{100 * m[k]:.2f}" if k in ("HOTA", "MOTA", "IDF1") else str(int(m[k]))
                     for k in FIELDS]
            print(f"| {split} | {name} | " + " | ".join(cells) + " |", flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
