"""Peer trackers on the dev splits, scored by mptjax.eval (TrackEval-exact).

  pip install --no-deps simple-online-realtime-tracking && pip install filterpy lap
  python experiments/peers.py [--splits tud pets-tune pets-test pets-dev]

SORT with its default parameters (max_age=1, min_hits=3, iou_threshold=0.3), on the same
public detections, as ../shared/PEERS.md measures it.
"""

import argparse
import json

import numpy as np

from common import DATA, SPLITS
from mptjax.eval import evaluate_sequences
from mptjax.eval.evaluate import SequenceInput, crop_frames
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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--splits", nargs="+", default=list(SPLITS), choices=SPLITS)
    args = parser.parse_args()
    out = {}
    for split in args.splits:
        inputs = []
        for name, first, last in SPLITS[split]:
            info = mot.read_seqinfo(DATA / name / "seqinfo.ini")
            rows = run_sort(name, info.length)
            gt = mot.read_ground_truth(DATA / name / "gt" / "gt.txt")
            inputs.append(SequenceInput(name, crop_frames(gt, first, last),
                                        crop_frames(rows, first, last), last - first + 1))
        m = evaluate_sequences(inputs, benchmark="MOT15")["COMBINED"]
        out[split] = {k: m[k] for k in ("HOTA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")}
        print(split, " ".join(f"{k}={v:.4g}" for k, v in out[split].items()))
    print(json.dumps({"SORT": out}))


if __name__ == "__main__":
    main()
