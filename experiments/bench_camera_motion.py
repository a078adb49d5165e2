"""What camera motion from frames costs, against the detector, per frame, same process.

  python experiments/bench_camera_motion.py [--frames 120] [--sizes 640x480 1920x1080] [--json OUT]

PETS09-S2L1's first frames resized to each size; per frame the estimate as a run makes it
(``io.camera_motion.FrameMotion``: downscale, corners away from the people, LK flow, RANSAC;
the frame's YOLOX detections masked) and the default detector (YOLOX-Nano, batches of 8,
imported once with `mptjax weights import-yolox`). Medians of per-frame times after a warm-up
batch; the ratio is the one to quote (machines differ).
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from mptjax.detect import load_detector
from mptjax.io.camera_motion import CameraMotionParams, FrameMotion
from mptjax.io.frames import open_source

VIDEO = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "video" / "PETS09-S2L1.avi"
BATCH = 8


def measure(frames, detector):
    """-> (median ms a frame of the detector, of the camera motion, fallbacks)."""
    detect_ms, people = [], []
    for i in range(0, len(frames), BATCH):
        batch = frames[i:i + BATCH]
        start = time.perf_counter()
        found = detector(batch)
        elapsed = (time.perf_counter() - start) * 1000 / len(batch)
        people += [found.tlwh(b)[0] for b in range(len(batch))]
        if i:                                           # the first batch compiles
            detect_ms += [elapsed] * len(batch)
    motion, motion_ms = FrameMotion(CameraMotionParams()), []
    for k, (image, boxes) in enumerate(zip(frames, people)):
        start = time.perf_counter()
        motion.add(motion.shrink(image), boxes)
        if k >= BATCH:
            motion_ms.append((time.perf_counter() - start) * 1000)
    return statistics.median(detect_ms), statistics.median(motion_ms), motion.fallbacks


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--sizes", nargs="+", default=["640x480", "1920x1080"])
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    source = [image for _, image in open_source(VIDEO).frames(1, args.frames)]
    detector = load_detector("yolox", batch_size=BATCH)
    out = {"date": time.strftime("%Y-%m-%d"), "command": " ".join(["python"] + sys.argv), "sizes": {}}
    print("| size | detector ms/frame | camera motion ms/frame | ratio |\n|---|---|---|---|")
    for size in args.sizes:
        w, h = (int(v) for v in size.split("x"))
        frames = [cv2.resize(image, (w, h), interpolation=cv2.INTER_LINEAR) for image in source]
        detect_ms, motion_ms, fallbacks = measure(np.stack(frames), detector)
        out["sizes"][size] = {"detector_ms": detect_ms, "camera_motion_ms": motion_ms,
                              "ratio": motion_ms / detect_ms, "fallbacks": fallbacks}
        print(f"| {size} | {detect_ms:.1f} | {motion_ms:.2f} | {motion_ms / detect_ms:.3f} |", flush=True)
    print(json.dumps(out, indent=1))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
