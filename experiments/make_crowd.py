"""A crowd clip from PETS09-S2L1: R x C copies of its video, each starting at another frame
and scaled to fit, tiled into one frame, so that one frame holds R x C times the people.

  python experiments/make_crowd.py --out /tmp/crowd [--grid 2x2] [--frames 300] [--size 768x576]
                                   [--source-frames 795]

Writes OUT/PETS09-S2L1-crowd.avi (MJPG) and the sequence folder OUT/PETS09-S2L1-crowd/ with
seqinfo.ini and gt/gt.txt (each tile's ground truth scaled and moved with it; tile i's
identities are the source's plus 1000 i). Tile i (row-major) shows the video from frame
1 + i * (L - frames) // (R C - 1) on, L = --source-frames (the whole video by default; 397
keeps to the dev frames): 2x2 tiles of 384x288 show 20-30 people a frame, ~50 px tall. For
speed benchmarks (`experiments/bench_phases.py`) and the peers' crowd case
(`experiments/peers.py`: 100 frames of 1-397).
"""

import argparse
from pathlib import Path

import cv2
import numpy as np
from make_pan import write_seqinfo, write_table

from mptjax.io import mot

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
VIDEO = SHARED / "video" / "PETS09-S2L1.avi"
SEQUENCE = SHARED / "mot15" / "PETS09-S2L1"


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


def write_sequence(folder, sequence, starts, length, scale, tile, cols):
    """The clip's seqinfo.ini and gt/gt.txt: tile i's rows from source frame starts[i] + k + 1
    become frame k + 1, boxes scaled by ``scale`` (sx, sy) and moved to the tile's corner."""
    info = mot.read_seqinfo(sequence / "seqinfo.ini")
    gt = mot.read_ground_truth(sequence / "gt" / "gt.txt")
    parts = []
    for i, start in enumerate(starts):
        r, c = divmod(i, cols)
        rows = gt[(gt[:, 0] > start) & (gt[:, 0] <= start + length)].copy()
        rows[:, 0] -= start
        rows[:, 1] += 1000 * i
        rows[:, [2, 4]] *= scale[0]
        rows[:, [3, 5]] *= scale[1]
        rows[:, 2] += c * tile[0]
        rows[:, 3] += r * tile[1]
        parts.append(rows)
    table = np.concatenate(parts)
    table = table[np.lexsort((table[:, 1], table[:, 0]))]
    write_table(folder / "gt" / "gt.txt", table, {0, 1, 6})
    write_seqinfo(folder, info.frame_rate, length, (tile[0] * cols, tile[1] * (len(starts) // cols)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--video", type=Path, default=VIDEO)
    parser.add_argument("--grid", default="2x2")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--size", default="768x576")
    parser.add_argument("--source-frames", type=int, default=None,
                        help="tiles start within the video's first L frames (default: all)")
    parser.add_argument("--sequence", type=Path, default=SEQUENCE, help="the video's gt and seqinfo")
    args = parser.parse_args()
    rows, cols = (int(v) for v in args.grid.split("x"))
    width, height = (int(v) for v in args.size.split("x"))
    frames = read_all(args.video)
    frames = frames[:args.source_frames] if args.source_frames else frames
    if args.frames > len(frames):
        raise SystemExit(f"--frames {args.frames}: {args.video} has {len(frames)} to draw from")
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
    write_sequence(args.out / f"{args.video.stem}-crowd", args.sequence, starts, args.frames,
                   (tw / frames[0].shape[1], th / frames[0].shape[0]), (tw, th), cols)
    print(f"wrote {path} ({args.frames} frames, {tw * cols}x{th * rows}, tiles from frames "
          f"{', '.join(str(s + 1) for s in starts)})")


if __name__ == "__main__":
    main()
