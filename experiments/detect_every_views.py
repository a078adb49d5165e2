"""Choosing what ``--detect-every 3`` tracks with: candidate settings on every PETS09-S2L1 view
of the peers harness (the full frame, the still windows, the panned window; ``experiments/peers.py
prepare`` made them, with one YOLOX-Nano pass each), each tracked from every 3rd frame's
detections, scored on frames 1-300 (where the choice is made) and 301-397 (held out), beside plain
``track`` (N = 1, the video defaults). The rule: the largest mean HOTA over the views on frames
1-300; checked leaving each view out. The crowd clip is scored whole as a check only: its tiles
mix frames of both splits.

    python experiments/peers.py prepare --out /tmp/peercases
    python experiments/detect_every_views.py /tmp/peercases --json OUT.json \\
        --candidate t0.7:association.gating_threshold=6 --candidate buffer:association.iou_buffer=0.2 ...

A candidate is NAME:KEY=VALUE,KEY=VALUE over the video defaults, or, where NAME starts with
``t0.7``, over the video defaults' thresholds before the peers issue (``FIRST_THRESHOLDS``: tracks
kept and started from 0.7, no birth threshold; ``configs/video_sparse.yaml`` until 2026-12-24 was
them with a gate of 6). Camera motion is estimated once per view from its frames, as
``mptjax track VIDEO`` does, and shared by the candidates.
"""

import argparse
import dataclasses
import datetime
import json
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import peers  # noqa: E402
from detect_every import every_nth  # noqa: E402

from mptjax import config  # noqa: E402
from mptjax.eval import score_tables  # noqa: E402
from mptjax.io import mot  # noqa: E402
from mptjax.io.sequence import load_sequence  # noqa: E402
from mptjax.runs.batch import camera_motions, track_sequences  # noqa: E402

VIEWS = ("pets-full", "pets-window-640x480-centre", "pets-window-512x384-top-left",
         "pets-window-512x384-bottom-right", "pets-window-384x288-centre", "pets-pan-640x480")
CHECK = "pets-crowd-2x2"
SPLITS = ((1, 300), (301, 397))
FIRST_THRESHOLDS = {"detections": {"min_confidence": 0.7, "low_confidence": 0.2},
                    "tracker": {"output_boxes": "detection"}}


def load_view(root, name, params):
    """(sequence with its camera motion estimated once, ground truth)."""
    s = peers.sequences(root, peers.CASES[name])[0]
    seq = load_sequence(s.folder, (s.first, s.last), detections=s.detections, video=s.video)
    seq = dataclasses.replace(seq, camera_motion=camera_motions([seq], params)[0])
    return seq, mot.read_ground_truth(s.folder / "gt" / "gt.txt")


def hota(seq, gt, rows, first, last):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return round(100 * score_tables([(seq.name, gt, rows, first, last)])["COMBINED"]["HOTA"], 2)


def run(views, every, sets, base):
    """{view: [HOTA 1-300, HOTA 301-397]} (the crowd: its whole clip, twice)."""
    cfg = config.load(None, sets, defaults=base)
    out = {}
    for name, (seq, gt) in views.items():
        sparse, _ = every_nth(seq, every)
        rows = track_sequences([sparse], cfg, progress=None)[0][seq.name]
        splits = SPLITS if name != CHECK else ((seq.first_frame, seq.last_frame),) * 2
        out[name] = [hota(seq, gt, rows, a, b) for a, b in splits]
    return out


def choose(report, views):
    """The candidate with the largest mean 1-300 HOTA over ``views``."""
    return max(report["candidates"], key=lambda c: np.mean([report["candidates"][c][v][0] for v in views]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", type=Path, help="the peers harness's folder (peers.py prepare)")
    parser.add_argument("--candidate", action="append", default=[], metavar="NAME:K=V,...")
    parser.add_argument("--every", type=int, default=3)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    frames = config.load(None, [], defaults={**config.VIDEO_DEFAULTS, "camera_motion": {"source": "frames"}})
    views = {name: load_view(args.root, name, frames.camera_motion) for name in (*VIEWS, CHECK)}
    report = {"date": datetime.date.today().isoformat(), "command": " ".join(sys.argv), "every": args.every,
              "plain": run(views, 1, [], config.VIDEO_DEFAULTS), "candidates": {}}
    for candidate in args.candidate:
        name, _, sets = candidate.partition(":")
        base = FIRST_THRESHOLDS if name.startswith("t0.7") else config.VIDEO_DEFAULTS
        report["candidates"][name] = run(views, args.every, [s for s in sets.split(",") if s], base)
        print(name, report["candidates"][name], flush=True, file=sys.stderr)
    plain = report["plain"]
    print("| candidate | mean 1-300 | mean 301-397 | " + " | ".join(VIEWS) + f" | {CHECK} |")
    print("|---" * (len(VIEWS) + 4) + "|")
    for name, r in [("plain track (N = 1)", plain), *report["candidates"].items()]:
        means = [np.mean([r[v][i] for v in VIEWS]) for i in (0, 1)]
        cells = [f"{r[v][0]:.2f} / {r[v][1]:.2f}" for v in VIEWS]
        print(f"| {name} | {means[0]:.2f} | {means[1]:.2f} | " + " | ".join(cells) + f" | {r[CHECK][0]:.2f} |")
    chosen = choose(report, VIEWS)
    print(f"\nChosen on all views' frames 1-300: {chosen}\n\n| left out | chosen on the others | "
          "its change on the left-out view 1-300 / 301-397, against plain |\n|---|---|---|")
    for out in VIEWS:
        c = choose(report, [v for v in VIEWS if v != out])
        r = report["candidates"][c][out]
        print(f"| {out} | {c} | {r[0] - plain[out][0]:+.2f} / {r[1] - plain[out][1]:+.2f} |")
    report["chosen"] = chosen
    if args.json:
        args.json.write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
