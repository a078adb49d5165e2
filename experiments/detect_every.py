"""The tracker side of --detect-every N on PETS09-S2L1, on one detection pass: the detections of
every frame are detected once, and each N tracks every N-th frame's of them (what `mptjax track
VIDEO --detect-every N` tracks: the detector sees each frame alone). Prints JSON: per N and
``tracker.between_detections`` mode the metrics, and per frame offset from the last detected frame
the share of written rows that overlap a person (IoU >= 0.5).

    mptjax detect ../shared/data/mot15/PETS09-S2L1 --video ../shared/data/video/PETS09-S2L1.avi \\
        --out /tmp/pets_yolox.txt
    python3 experiments/detect_every.py --dets /tmp/pets_yolox.txt --every 1 2 3 5 10 \\
        --between interpolate predict > /tmp/motion.json
    python3 experiments/detect_every.py --dets /tmp/pets_yolox.txt --every 3 5 10 \\
        --between interpolate predict --config configs/video_appearance.yaml > /tmp/appearance.json
    python3 experiments/detect_every.py --dets /tmp/pets_yolox.txt --every 1 3 5 --frames 1-300 \\
        --config configs/video_appearance.yaml         # tuning: frames 1-300 only

(experiments/results_between_detections_2026-12-16.json holds the first two, under their configs.)

Frames/s are not measured here (the detector ran once): `experiments/video_pipeline.py --every`
measures the whole pipeline.
"""

import argparse
import dataclasses
import json
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from mptjax import config
from mptjax.appearance.prepass import appearance_inputs
from mptjax.eval import score_tables
from mptjax.eval.data import box_iou
from mptjax.io import mot
from mptjax.io.sequence import load_sequence
from mptjax.runs.batch import track_sequences

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
PETS = DATA / "mot15" / "PETS09-S2L1"
VIDEO = DATA / "video" / "PETS09-S2L1.avi"
KEYS = ("HOTA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")


def every_nth(seq, every):
    """The sequence with only every `every`-th frame's detections (from its first frame), and
    the row mask that picks them."""
    d = seq.detections
    keep = (d.frames - seq.first_frame) % every == 0
    dets = mot.Detections(d.frames[keep], d.tlwh[keep], d.scores[keep], None)
    return dataclasses.replace(seq, detections=dets, frame_step=every), keep


def overlap_by_offset(rows, gt, every):
    """[every] shares of the rows k frames after a detected frame whose box overlaps a gt box
    of their frame with IoU >= 0.5 (k = 0: the detected frames)."""
    hits, total = np.zeros(every), np.zeros(every)
    frames = gt[:, 0].astype(int)
    for row in rows:
        k = int(row[0] - 1) % every
        truth = gt[frames == int(row[0]), 2:6]
        total[k] += 1
        hits[k] += bool(len(truth)) and box_iou(row[None, 2:6], truth).max() >= 0.5
    return [round(float(h / t), 3) if t else None for h, t in zip(hits, total)]


def score(seq, rows, first, last):
    """Metrics of rows on frames first..last, through a written result file (as `mptjax eval`)."""
    with tempfile.TemporaryDirectory() as tmp:
        mot.write_results(Path(tmp) / "r.txt", rows)
        written = mot.read_results(Path(tmp) / "r.txt")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # frames past the gt's 397 would warn; not scored here
        m = score_tables([(seq.name, mot.read_ground_truth(seq.gt_path), written, first, last)])["COMBINED"]
    return {k: round(100 * m[k], 2) if k in ("HOTA", "MOTA", "IDF1") else int(m[k]) for k in KEYS}, written


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dets", required=True, help="det.txt of every frame (`mptjax detect`)")
    parser.add_argument("--every", type=int, nargs="+", default=[1, 3, 5])
    parser.add_argument("--frames", default="1-397", help="PETS09-S2L1 frames FIRST-LAST")
    parser.add_argument("--config", help="a tracking config file (over the video defaults)")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="config overrides")
    parser.add_argument("--between", nargs="+", default=["interpolate"], choices=["interpolate", "predict"])
    args = parser.parse_args()
    first, last = (int(v) for v in args.frames.split("-"))
    seq = load_sequence(PETS, (first, last), args.dets, video=VIDEO)
    gt = mot.read_ground_truth(seq.gt_path)
    report = {"dets": args.dets, "frames": [first, last], "config": args.config, "overrides": args.set, "runs": {}}
    appearance = None
    for mode in args.between:
        cfg = config.load(args.config, [*args.set, f"tracker.between_detections={mode}"],
                          defaults=config.VIDEO_DEFAULTS)
        if appearance is None:                     # every frame's appearance, once: N picks rows of it
            appearance = appearance_inputs([seq], cfg)
        for every in args.every:
            sparse, keep = every_nth(seq, every)
            picked = appearance._replace(features=None if appearance.features is None
                                         else [appearance.features[0][keep]])
            rows, _ = track_sequences([sparse], cfg, progress=None, appearance=picked)
            metrics, written = score(seq, rows[seq.name], first, last)
            metrics["overlap_by_offset"] = overlap_by_offset(written, gt, every)
            report["runs"][f"{mode} N={every}"] = metrics
            print(mode, every, metrics, flush=True, file=sys.stderr)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
