"""Small people: AP50 of YOLOX on 3x3 mosaics of PETS09-S2L1 frames, by input scale.

    python3 experiments/small_people.py --scales 1.0 1.25 1.5 2.0 auto [--frames 1-396] [--weights yolox_humanart]

Nine consecutive frames of PETS09-S2L1 1-396 make one mosaic of the video's own size (576x768:
each frame shrunk to 192x256, a third, so its people are 18-39 px tall, as far people are in
a wide shot); their ground truth is shrunk and shifted the same way (44 mosaics). Each scale
runs `load_detector("yolox", input_scale=S)` (the letterbox of `mptjax detect --input-scale S`)
over the mosaics ("auto": the scale `--input-scale auto` chooses from the first batch); AP50 /
AP50:95 / recall at 0.5 with `mptjax eval-det`'s matching, and the detector's frames/s after a
warm-up (2-core CPU: compare scales with each other, in one run).
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from mptjax.detect import load_detector
from mptjax.detect.weights import cache_dir
from mptjax.eval.detection import score_detections
from mptjax.io import mot
from mptjax.io.frames import open_source

DATA = Path(os.environ.get("MPTJAX_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
VIDEO = DATA / "video" / "PETS09-S2L1.avi"
GT = DATA / "mot15" / "PETS09-S2L1" / "gt" / "gt.txt"
TILES = 3


def mosaics(first: int = 1, last: int = 396) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mosaics of frames first..last -> (images [M, H, W, 3], gt frames [G] (mosaic numbers from
    1), gt tlwh [G, 4], ignore [G])."""
    frames = [image for _, image in open_source(VIDEO).frames(first, last)]
    gt = mot.read_ground_truth(GT)
    h, w = frames[0].shape[:2]
    th, tw = h // TILES, w // TILES
    images, gt_frames, gt_tlwh, ignore = [], [], [], []
    for m in range(len(frames) // TILES ** 2):
        canvas = np.zeros((th * TILES, tw * TILES, 3), np.uint8)
        for k in range(TILES ** 2):
            number = first + m * TILES ** 2 + k
            row, col = divmod(k, TILES)
            canvas[row * th:(row + 1) * th, col * tw:(col + 1) * tw] = cv2.resize(
                frames[number - first], (tw, th), interpolation=cv2.INTER_AREA)
            here = gt[gt[:, 0] == number]
            box = here[:, 2:6] / TILES + np.array([col * tw, row * th, 0, 0])
            gt_frames += [m + 1] * len(here)
            gt_tlwh.append(box)
            ignore.append(here[:, 6] == 0)
        images.append(canvas)
    return np.stack(images), np.array(gt_frames), np.concatenate(gt_tlwh), np.concatenate(ignore)


def measure(images, gt, scale: float | str, weights: str | None) -> dict:
    detector = load_detector("yolox", input_scale=scale, weights=weights, batch_size=4)
    detector(images[:4])                               # compile (and, auto, choose)
    start = time.perf_counter()
    found = [detector(images[i:i + 4]) for i in range(0, len(images), 4)]
    seconds = time.perf_counter() - start
    frames, tlwh, scores = [], [], []
    for i, batch in enumerate(found):
        for j in range(len(batch.valid)):
            t, s = batch.tlwh(j)[:2]
            frames.append(np.full(len(t), 4 * i + j + 1))
            tlwh.append(t)
            scores.append(s)
    result = score_detections(np.concatenate(frames), np.concatenate(tlwh), np.concatenate(scores), *gt).as_dict()
    chosen = {"chosen_scale": detector.chosen} if scale == "auto" else {}
    return {**result, **chosen, "frames_per_s": len(images) / seconds}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scales", type=lambda s: s if s == "auto" else float(s), nargs="+",
                        default=[1.0, 1.25, 1.5, 2.0, "auto"])
    parser.add_argument("--weights", help="a cached model name (e.g. yolox_humanart) instead of the default")
    parser.add_argument("--frames", default="1-396", help="FIRST-LAST: the frames the mosaics are made of")
    args = parser.parse_args()
    images, *gt = mosaics(*(int(v) for v in args.frames.split("-")))
    weights = str(cache_dir() / f"{args.weights}.msgpack") if args.weights else None
    out = {"frames": args.frames, "mosaics": len(images), "size": list(images.shape[1:3]),
           "weights": args.weights or "yolox (COCO)",
           "by_scale": {str(s): measure(images, gt, s, weights) for s in args.scales}}
    json.dump(out, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
