"""MOT17 first halves: mptjax configs on the public FRCNN detections, MOT17 protocol.

  python experiments/mot17.py [--config FILE] [--set k=v ...] [--label NAME]
                              [--compare-cmc] [--json OUT.json]

Tracks the seven train sequences of ../shared/data/mot17 whole, as one batch (each with its
gmc.txt unless --set camera_motion.source=none), and scores frames 1 .. n//2+1 (the ground
truth there) with TrackEval's MOT17 rules (mptjax.eval: pedestrians only, distractors removed
by matching, zero-marked boxes ignored). --compare-cmc also runs the same config with camera
motion off and prints the moving sequences (05, 10, 11, 13) with and without it. Prints a
Markdown table and, last, the same as JSON.
"""

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

from common import DATA

from mptjax import config
from mptjax.eval import score_tables
from mptjax.io import mot
from mptjax.io.sequence import load_sequence
from mptjax.runs.batch import track_sequences

MOT17 = DATA.parent / "mot17"
SEQUENCES = ("MOT17-02", "MOT17-04", "MOT17-05", "MOT17-09", "MOT17-10", "MOT17-11", "MOT17-13")
MOVING = ("MOT17-05", "MOT17-10", "MOT17-11", "MOT17-13")
FIELDS = ("HOTA", "DetA", "AssA", "MOTA", "MOTP", "IDF1", "IDSW", "FP", "FN")


def first_halves(cfg, names=SEQUENCES):
    """Track the sequences whole with cfg (one batch) and score their first halves:
    -> ({sequence or COMBINED: metrics}, tracker seconds)."""
    seqs = [load_sequence(MOT17 / name) for name in names]
    results, timing = track_sequences(seqs, cfg, progress=None)
    tables = [(s.name, mot.read_ground_truth(s.gt_path), results[s.name], 1, s.info.length // 2 + 1)
              for s in seqs]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # "the gt ends at frame ...": the halves, as meant
        return score_tables(tables, benchmark="MOT17"), timing.tracker_s


def row(label, metrics):
    cells = [f"{100 * metrics[f]:.2f}" if f not in ("IDSW", "FP", "FN") else str(int(metrics[f]))
             for f in FIELDS]
    return f"| {label} | " + " | ".join(cells) + " |"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path, default=None)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--label", default=None)
    parser.add_argument("--compare-cmc", action="store_true")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    label = args.label or " ".join(["mptjax", args.config.name if args.config else "defaults", *args.overrides])
    runs = {label: args.overrides}
    if args.compare_cmc:
        runs[f"{label}, camera motion none"] = args.overrides + ["camera_motion.source=none"]
    out = {"date": time.strftime("%Y-%m-%d"), "command": " ".join(["python"] + sys.argv), "runs": {}}
    print("| run | " + " | ".join(FIELDS) + " |\n" + "|---" * (len(FIELDS) + 1) + "|")
    for name, overrides in runs.items():
        metrics, seconds = first_halves(config.load(args.config, overrides))
        out["runs"][name] = {"overrides": overrides, "tracker_s": seconds, "metrics": metrics}
        print(row(name, metrics["COMBINED"]))
    if args.compare_cmc:
        print("\nHOTA / IDF1 / IDSW of the moving sequences:")
        for seq in MOVING:
            print(seq, "   ".join(f"{n}: {100 * r['metrics'][seq]['HOTA']:.2f} / {100 * r['metrics'][seq]['IDF1']:.2f}"
                                  f" / {int(r['metrics'][seq]['IDSW'])}" for n, r in out["runs"].items()))
    print(json.dumps(out, indent=1, default=float))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
