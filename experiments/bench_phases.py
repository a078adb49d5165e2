"""Where the time of a whole command goes, and what `--detect-every 3` buys: `mptjax detect`,
`mptjax track` and `mptjax track --detect-every 3` on a video, each as a user runs it (its own
process, defaults), timed from outside (wall) and by phase (summary.json's seconds).
Prints JSON; with --gt, HOTA of both track runs on frames --score (e.g. PETS09-S2L1 301-397).

    python experiments/make_crowd.py --out /tmp/crowd
    python experiments/bench_phases.py ../shared/data/video/PETS09-S2L1.avi --frames 1-397 \\
        --gt ../shared/data/mot15 --score 301-397 > experiments/results_bench_phases_pets_DATE.json
    python experiments/bench_phases.py /tmp/crowd/PETS09-S2L1-crowd.avi --frames 1-300 \\
        > experiments/results_bench_phases_crowd_DATE.json

Each command runs once on --warmup frames first (its JIT programs then come from the
compilation cache, as on a user's second run), then the three alternate --repeats times;
the JSON gives every wall time and the medians' ratios.
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = {"detect": ["detect"], "track": ["track"], "track --detect-every 3": ["track", "--detect-every", "3"],
            # every frame's camera motion estimated (the default checks a camera found still every 5th frame)
            "track, every frame's camera motion": ["track", "--set", "camera_motion.still_frames=0"]}


def run(video, words, frames, out):
    out_flag = ["--out", str(out / "det.txt")] if words[0] == "detect" else ["--out", str(out), "--overwrite"]
    command = ["mptjax", words[0], str(video), *words[1:], "--frames", frames, *out_flag, "--quiet"]
    began = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - began
    summary = out / "summary.json"
    return wall, json.loads(summary.read_text())["seconds"] if words[0] == "track" else None


def hota(out, gt, frames):
    done = subprocess.run(["mptjax", "eval", str(out), "--gt", str(gt), "--frames", frames, "--json",
                           str(out / "scored.json")], check=True, capture_output=True, text=True)
    del done
    return round(100 * json.loads((out / "scored.json").read_text())["COMBINED"]["HOTA"], 2)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("video", type=Path)
    parser.add_argument("--frames", default="1-397")
    parser.add_argument("--warmup", default="1-30")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--gt", type=Path, help="ground-truth root (e.g. ../shared/data/mot15)")
    parser.add_argument("--score", default="301-397", help="frames to score with --gt")
    args = parser.parse_args()
    report = {"video": str(args.video), "frames": args.frames, "walls_s": {}, "phases_s": {}}
    with tempfile.TemporaryDirectory() as tmp:
        outs = {name: Path(tmp) / name.replace(" ", "_") for name in COMMANDS}
        for name, words in COMMANDS.items():
            outs[name].mkdir()
            run(args.video, words, args.warmup, outs[name])
        for _ in range(args.repeats):
            for name, words in COMMANDS.items():
                wall, phases = run(args.video, words, args.frames, outs[name])
                report["walls_s"].setdefault(name, []).append(round(wall, 2))
                report["phases_s"][name] = phases
                print(name, round(wall, 2), phases, file=sys.stderr)
        if args.gt is not None:
            report["hota"] = {name: hota(outs[name], args.gt, args.score) for name in COMMANDS if name != "detect"}
            report["hota_frames"] = args.score
    median = {name: statistics.median(w) for name, w in report["walls_s"].items()}
    report["median_wall_s"] = median
    report["track_over_detect"] = round(median["track"] / median["detect"], 3)
    report["speedup_detect_every_3"] = round(median["track"] / median["track --detect-every 3"], 3)
    report["every_frame_motion_over_detect"] = round(median["track, every frame's camera motion"] / median["detect"], 3)
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
