"""Appearance ablation on PETS09-S2L1 with the public detections: motion only, + re-ID, + each
hand-made cue alone, all together. Prints JSON (and a Markdown table with --markdown).

    python3 experiments/appearance.py --markdown            # the docs/results.md table
    python3 experiments/appearance.py --tune                # the grid searched on frames 1-300

Re-ID features (the shipped weights, trained on frames 1-300) and cues are computed once from
the video for every detection, then each variant tracks the splits with them. Variants and
their settings are the configs in configs/ablation/*.yaml (the full one is
configs/appearance.yaml); settings were chosen with --tune on frames 1-300 only.
"""

import argparse
import dataclasses
import itertools
import json
import sys
import tempfile
import time
from pathlib import Path

from mptjax import config
from mptjax.appearance.prepass import NO_APPEARANCE, AppearanceInputs, appearance_inputs
from mptjax.core.association import Switches
from mptjax.core.cues import CUE_DIM
from mptjax.eval import score_tables
from mptjax.io import mot
from mptjax.io.sequence import load_sequence
from mptjax.runs.batch import track_sequences

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
SPLITS = {"1-300": (1, 300), "301-397": (301, 397), "1-397": (1, 397)}
VARIANTS = ("motion", "reid", "rgb", "hsv", "cbtf", "colour", "area", "neighbours", "all, no linking", "all")


def variant_config(name):
    if name.startswith("all"):
        return config.load(ROOT / "configs" / "appearance.yaml",
                           ["linking.enabled=false"] if name == "all, no linking" else [])
    return config.load(ROOT / "configs" / "ablation" / f"{name}.yaml")


def columns(cfg):
    """Which columns of the full [re-ID | cues] rows a config uses -> (slice, F, C)."""
    reid = cfg.association.weight_appearance > 0
    cues = bool(Switches.of(cfg.association).cues)
    if reid and cues:
        return slice(0, 128 + CUE_DIM), 128, CUE_DIM
    if reid:
        return slice(0, 128), 128, 0
    if cues:
        return slice(128, 128 + CUE_DIM), 0, CUE_DIM
    return None, 0, 0


def score(seq, rows):
    with tempfile.TemporaryDirectory() as tmp:
        mot.write_results(Path(tmp) / "r.txt", rows)
        table = [(seq.name, mot.read_ground_truth(seq.gt_path), mot.read_results(Path(tmp) / "r.txt"),
                  seq.first_frame, seq.last_frame)]
        return score_tables(table, benchmark="MOT15")


def run(cfg, seq, full_rows, first, last):
    part = dataclasses.replace(seq, first_frame=first, last_frame=last)
    cols, f, c = columns(cfg)
    appearance = NO_APPEARANCE if cols is None else AppearanceInputs([full_rows[:, cols]], f, c)
    results, timing = track_sequences([part], cfg, progress=None, appearance=appearance)
    return score(part, results[part.name]), timing


def summary(metrics, timing):
    m = metrics["COMBINED"]
    keys = ("HOTA", "IDF1", "MOTA", "IDSW", "Frag")
    return {k: float(m[k]) if isinstance(m[k], float) else int(m[k]) for k in keys} | {"tracker_fps": timing.fps}


def full_appearance(seq, reid_weights="builtin"):
    """[re-ID | cues] rows for every detection of frames 1-397, the seconds it took, and how
    many detections were described (those above the score threshold)."""
    everything = config.load(None, [f"appearance.reid_weights={reid_weights}", "association.weight_appearance=1.0"]
                             + [f"association.cues.{n}.weight=1.0" for n in
                                ("rgb", "hsv", "cbtf", "colour", "area", "neighbours")])
    start = time.perf_counter()
    rows = appearance_inputs([seq], everything).features
    d = seq.detections
    wanted = int(((d.scores >= everything.detections.min_confidence) & (d.frames <= seq.last_frame)).sum())
    return rows[0], time.perf_counter() - start, wanted


def tune(seq, full_rows):
    """Grid over the re-ID and cue settings on frames 1-300 (printed, best by IDSW then IDF1)."""
    grid = {
        "reid": [["association.weight_appearance=" + str(w), "association.max_appearance_distance=" + str(g),
                  "association.min_iou=" + str(i)]
                 for w, g, i in itertools.product((0.5, 1.0, 2.0), (0.2, 0.3, 0.4), (0.0, 0.05))],
    }
    for cue in ("rgb", "hsv", "cbtf", "colour", "area", "neighbours"):
        grid[cue] = [[f"association.cues.{cue}.weight={w}", f"association.cues.{cue}.gate={g}"]
                     for w, g in itertools.product((0.0, 0.5, 1.0), (0.0, 0.3, 0.5, 1.0)) if w or g]
    out = {}
    for name, options in grid.items():
        rows = []
        for overrides in options:
            cfg = config.load(None, overrides)
            metrics, timing = run(cfg, seq, full_rows, 1, 300)
            rows.append((overrides, summary(metrics, timing)))
        rows.sort(key=lambda r: (r[1]["IDSW"], -r[1]["IDF1"]))
        out[name] = rows[:5]
        print(name, json.dumps(rows[:3]), file=sys.stderr)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tune", action="store_true")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--reid-weights", default="builtin", help="reid.msgpack to use (default: shipped)")
    args = parser.parse_args()
    seq = load_sequence(DATA / "mot15" / "PETS09-S2L1", (1, 397), video=DATA / "video" / "PETS09-S2L1.avi")
    full_rows, seconds, wanted = full_appearance(seq, args.reid_weights)
    report = {"appearance": {"detections": wanted, "seconds": seconds, "detections_per_s": wanted / seconds}}
    if args.tune:
        report["tune"] = tune(seq, full_rows)
        print(json.dumps(report, indent=2))
        return
    report["variants"] = {}
    for name in VARIANTS:
        cfg = variant_config(name)
        report["variants"][name] = {split: summary(*run(cfg, seq, full_rows, *span)) for split, span in SPLITS.items()}
        print(name, "done", file=sys.stderr)
    print(json.dumps(report, indent=2))
    if args.markdown:
        print(markdown(report), file=sys.stderr)


def markdown(report):
    a = report["appearance"]
    lines = [f"appearance of {a['detections']} detections in {a['seconds']:.1f} s "
             f"({a['detections_per_s']:.0f} detections/s: crops, re-ID net, cues)"]
    for split in SPLITS:
        lines += [f"\nPETS09-S2L1 frames {split}:\n", "| variant | HOTA | IDF1 | MOTA | IDSW | Frag | tracker fps |",
                  "|---|---|---|---|---|---|---|"]
        for name, by_split in report["variants"].items():
            m = by_split[split]
            lines.append(f"| {name} | {100 * m['HOTA']:.2f} | {100 * m['IDF1']:.2f} | {100 * m['MOTA']:.2f} | "
                         f"{m['IDSW']} | {m['Frag']} | {m['tracker_fps']:.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
