"""From video to trajectories on PETS09-S2L1 frames 1-397 with our own detector, and the
effect of --detect-every and of offline tracklet linking. Prints JSON (+ Markdown tables).

    mptjax weights import-ssdlite
    python3 experiments/video_pipeline.py > experiments/results_video_pipeline_2026-12-13.json
    mptjax weights import-yolox ../shared/models/yolox_nano.onnx
    python3 experiments/video_pipeline.py --yolox > experiments/results_video_pipeline_yolox_2026-12-16.json
    python3 experiments/video_pipeline.py --every 1 2 3 5 10 > experiments/results_detect_every_2026-12-16.json
    python3 experiments/video_pipeline.py --every 1 2 3 5 10 --config configs/video_appearance.yaml \
        > experiments/results_detect_every_appearance_2026-12-16.json

Each row is one `mptjax track` run (runs.track_run, as the CLI does it): decode, detect
(SSDLite, whole frame + 2x2 tiles unless said, with configs/ssdlite_video.yaml; with --yolox:
YOLOX-Nano with the video defaults, as a bare `mptjax track VIDEO` runs, and the shipped Faster
R-CNN with the same tracker config), track, interpolate; frames per second are for the whole
pipeline on this CPU, JIT compilation included.
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

from mptjax import config, runs

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
PETS = DATA / "mot15" / "PETS09-S2L1"
VIDEO = DATA / "video" / "PETS09-S2L1.avi"
KEYS = ("HOTA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")


def row(record):
    m = record.metrics["COMBINED"]
    out = {k: round(100 * m[k], 2) if k in ("HOTA", "MOTA", "IDF1") else int(m[k]) for k in KEYS}
    out["pipeline_fps"] = round(record.timing.get("pipeline_fps", record.timing["tracker_fps"]), 2)
    return out


def track(cfg, sources, frames, detector=None, video=None):
    with tempfile.TemporaryDirectory() as tmp:
        spec = runs.RunSpec(tuple(map(str, sources)), frames, str(video) if video else None, detector, score=True)
        return row(runs.track_run(spec, cfg, tmp))


def yolox_rows():
    video_cfg = config.load(defaults=config.VIDEO_DEFAULTS)   # what a bare `mptjax track VIDEO` uses
    report = {"end_to_end": {}}
    report["end_to_end"]["YOLOX-Nano (defaults)"] = track(video_cfg, [PETS], (1, 397),
                                                          runs.DetectorSpec("yolox"), VIDEO)
    print(report, file=sys.stderr)
    report["end_to_end"]["Faster R-CNN (shipped, same tracker config)"] = track(
        video_cfg, [PETS], (1, 397), runs.DetectorSpec("faster_rcnn"), VIDEO)
    return report


def every_rows(steps, frames=(1, 397), config_path=None, overrides=()):
    """YOLOX-Nano detecting every n-th frame, with the video defaults under the config file
    and the overrides: what `mptjax track VIDEO --detect-every N [--config F] [--set K=V]` does."""
    video_cfg = config.load(config_path, overrides, defaults=config.VIDEO_DEFAULTS)
    report = {"detect_every": {}}
    for every in steps:
        report["detect_every"][every] = track(video_cfg, [PETS], frames, runs.DetectorSpec("yolox", every=every),
                                              VIDEO)
        print("detect-every", every, report["detect_every"][every], file=sys.stderr)
    return report


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--yolox", action="store_true", help="only the YOLOX and Faster R-CNN rows")
    parser.add_argument("--every", type=int, nargs="+", help="only YOLOX-Nano detecting every N-th frame, these N")
    parser.add_argument("--frames", default="1-397", help="with --every: PETS09-S2L1 frames FIRST-LAST")
    parser.add_argument("--config", help="with --every: a tracking config file (over the video defaults)")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="with --every: config overrides")
    args = parser.parse_args()
    if args.every:
        report = every_rows(args.every, tuple(int(v) for v in args.frames.split("-")), args.config, args.set)
        report["config"], report["overrides"] = args.config, args.set
        print(json.dumps(report, indent=2))
        return
    if args.yolox:
        report = yolox_rows()
        print(json.dumps(report, indent=2))
        print(markdown(report), file=sys.stderr)
        return
    video_cfg = config.load(ROOT / "configs" / "ssdlite_video.yaml")
    report = {"end_to_end": {}, "detect_every": {}, "linking": {}}
    report["end_to_end"]["public detections (det.txt)"] = track(config.load(None), [PETS], (1, 397))
    report["end_to_end"]["SSDLite whole frame"] = track(
        video_cfg, [PETS], (1, 397), runs.DetectorSpec("ssdlite"), VIDEO)
    for every in (1, 2, 3, 5):
        report["detect_every"][every] = track(video_cfg, [PETS], (1, 397),
                                              runs.DetectorSpec("ssdlite", (2, 2), every), VIDEO)
        print("detect-every", every, report["detect_every"][every], file=sys.stderr)
    report["end_to_end"]["SSDLite + 2x2 tiles"] = report["detect_every"][1]
    for name, sources, frames in (("PETS09-S2L1 1-397", [PETS], (1, 397)),
                                  ("TUD-Campus + TUD-Stadtmitte", [DATA / "mot15" / "TUD-Campus",
                                                                   DATA / "mot15" / "TUD-Stadtmitte"], None)):
        report["linking"][name] = {
            "without": track(config.load(None), sources, frames),
            "with --link": track(config.load(None, ["linking.enabled=true"]), sources, frames)}
    print(json.dumps(report, indent=2))
    print(markdown(report), file=sys.stderr)


def markdown(report):
    head = "| {} | " + " | ".join(KEYS) + " | frames/s |"
    rule = "|---" * (len(KEYS) + 2) + "|"
    fmt = lambda name, m: f"| {name} | " + " | ".join(str(m[k]) for k in KEYS) + f" | {m['pipeline_fps']} |"
    lines = [head.format("PETS09-S2L1 1-397"), rule] + [fmt(n, m) for n, m in report["end_to_end"].items()]
    if "detect_every" in report:
        lines += ["", head.format("--detect-every (tiles)"), rule]
        lines += [fmt(n, m) for n, m in report["detect_every"].items()]
        lines += ["", head.format("linking (public detections)"), rule]
        lines += [fmt(f"{seq}, {mode}", m) for seq, modes in report["linking"].items() for mode, m in modes.items()]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
