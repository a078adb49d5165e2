"""A crowd clip from PETS09-S2L1: R x C copies of its video, each starting at another frame
and scaled to fit, tiled into one frame, so that one frame holds R x C times the people.

  python experiments/make_crowd.py --out /tmp/crowd [--grid 2x2] [--frames 300] [--size 768x576]

Writes OUT/PETS09-S2L1-crowd.avi (MJPG). Tile i (row-major) shows the video from frame
1 + i * (795 - frames) // (R C - 1) on: 2x2 tiles of 384x288 show 20-30 people a frame,
~50 px tall. For speed benchmarks (`experiments/bench_phases.py`); it has no ground truth.
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

VIDEO = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "video" / "PETS09-S2L1.avi"


def read_all(path):
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(image)
    capture.release()
    if not frames:
        raise SystemExit(f"{path}: no frame could be decoded")
    return frames


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--video", type=Path, default=VIDEO)
    parser.add_argument("--grid", default="2x2")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--size", default="768x576")
    args = parser.parse_args()
    rows, cols = (int(v) for v in args.grid.split("x"))
    width, height = (int(v) for v in args.size.split("x"))
    frames = read_all(args.video)
    if args.frames > len(frames):
        raise SystemExit(f"--frames {args.frames}: {args.video} has {len(frames)}")
    tiles = rows * cols
    starts = [i * (len(frames) - args.frames) // max(tiles - 1, 1) for i in range(tiles)]
    tw, th = width // cols, height // rows
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{args.video.stem}-crowd.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 7, (tw * cols, th * rows))
    for k in range(args.frames):
        canvas = np.zeros((th * rows, tw * cols, 3), np.uint8)
        for i, start in enumerate(starts):
            r, c = divmod(i, cols)
            canvas[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = cv2.resize(frames[start + k], (tw, th),
                                                                          interpolation=cv2.INTER_AREA)
        writer.write(canvas)
    writer.release()
    print(f"wrote {path} ({args.frames} frames, {tw * cols}x{th * rows}, tiles from frames "
          f"{', '.join(str(s + 1) for s in starts)})")


if __name__ == "__main__":
    main()
