"""Detector quality and speed on PETS09-S2L1 (frames 1-397), printed as JSON.

    mptjax weights import-ssdlite
    python3 experiments/bench_detector.py --baselines /tmp/base > experiments/results_bench_detector.json

Quality: AP50, AP50:95 and recall (VOC matching, `mptjax eval-det`'s code) of our SSDLite
on whole frames and with 2x2 tiles, of the public Faster R-CNN detections, and of every
det file in --baselines (TensorFlow's run of the same graph and OpenCV 4.x HOG, made by
`experiments/scratch_baselines.py` in a scratch venv). Speed: images per second at batch
1 and 8 on frames already decoded (jitted, after warm-up), as the TF baseline measures.
"""

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import numpy as np

from mptjax.detect import load_detector
from mptjax.eval.detection import score_detections
from mptjax.io import mot
from mptjax.io.frames import open_source
from mptjax.runs.detection import detect_frames

DATA = Path(os.environ.get("MPTJAX_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
LAST_FRAME = 397
SPEED_FRAMES = 64


def score(frames, tlwh, scores, gt):
    keep = frames <= LAST_FRAME
    return score_detections(frames[keep], tlwh[keep], scores[keep], gt[:, 0], gt[:, 2:6], gt[:, 6] == 0).as_dict()


def run_ours(detector, source):
    rows = list(detect_frames(detector, source, 1, LAST_FRAME))
    frames = np.concatenate([np.full(len(s), n) for n, _, s in rows])
    return frames, np.concatenate([t for _, t, _ in rows]), np.concatenate([s for _, _, s in rows])


def speed(detector, images):
    out = {}
    for batch in (1, 8):
        detector.batch_size = batch
        detector(images[:batch])  # compile
        start = time.perf_counter()
        for i in range(0, SPEED_FRAMES, batch):
            detector(images[i : i + batch])
        out[f"batch_{batch}_fps"] = SPEED_FRAMES / (time.perf_counter() - start)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baselines", type=Path, help="folder of det files from scratch_baselines.py")
    parser.add_argument("--skip-tiles", action="store_true")
    args = parser.parse_args()
    source = open_source(DATA / "video" / "PETS09-S2L1.avi")
    gt = mot.read_ground_truth(DATA / "mot15" / "PETS09-S2L1" / "gt" / "gt.txt")
    gt = gt[gt[:, 0] <= LAST_FRAME]
    images = np.stack([image for _, image in source.frames(1, SPEED_FRAMES)])
    report = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                          "jax": jax.__version__, "device": str(jax.devices()[0])}, "detectors": {}}
    for name, tiles in (("ssdlite", None), ("ssdlite+tiles2x2", (2, 2))):
        if tiles and args.skip_tiles:
            continue
        detector = load_detector("ssdlite", tiles=tiles)
        entry = score(*run_ours(detector, source), gt)
        if tiles is None:
            entry.update(speed(detector, images))
        report["detectors"][name] = entry
        print(name, "done", file=sys.stderr)
    public = mot.read_detections(DATA / "mot15" / "PETS09-S2L1" / "det" / "det.txt")
    report["detectors"]["public_faster_rcnn"] = score(public.frames, public.tlwh, public.scores, gt)
    for path in sorted(args.baselines.glob("*.txt")) if args.baselines else []:
        dets = mot.read_detections(path)
        report["detectors"][path.stem] = score(dets.frames, dets.tlwh, dets.scores, gt)
        info = path.with_suffix(".json")
        if info.is_file():
            report["detectors"][path.stem].update(json.loads(info.read_text()))
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
