"""A moving-camera clip from a static one: a W x H window panning over the frames of a
MOTChallenge sequence's video, its ground truth and detections shifted with it.

  python experiments/make_pan.py --out /tmp/pan [--frames 397] [--size 640x480]
                                 [--amplitude 128x96] [--periods 50x70] [--static]

Writes OUT/<NAME>.avi (MJPG, the window's frames) and the sequence folder OUT/<NAME>/ with
seqinfo.ini, gt/gt.txt, det/det.txt (the public detections, shifted) and gmc.txt (the true
camera motion, BoT-SORT's format). The window's top-left corner moves by
(A_x (1 - cos(2 pi k / P_x)) / 2, A_y (1 - cos(2 pi k / P_y)) / 2) px at frame k (from 0), rounded
to whole pixels (a crop: no resampling), so it sweeps 0..A px at most pi A / P px a frame (8
and 4.3 px with the defaults). --static keeps it at the centre of that range: the same window
size without motion, to compare with. NAME: PETS09-S2L1-pan (PETS09-S2L1-static).

Then, e.g. (the video defaults, camera motion estimated from the frames):
  mptjax track /tmp/pan/PETS09-S2L1-pan.avi --out /tmp/pan/cmc
  mptjax eval /tmp/pan/cmc --gt /tmp/pan
  mptjax track /tmp/pan/PETS09-S2L1-pan.avi --out /tmp/pan/plain --set camera_motion.source=none
"""

import argparse
from pathlib import Path

import cv2
import numpy as np

from mptjax.io import mot

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def offsets(frames, amplitude, periods, static=False):
    """Top-left corner of the window at each frame [frames, 2] int px."""
    k = np.arange(frames)[:, None]
    amplitude, periods = np.asarray(amplitude, float), np.asarray(periods, float)
    if static:
        return np.broadcast_to(np.round(amplitude / 2), (frames, 2)).astype(int)
    return np.round(amplitude * (1 - np.cos(2 * np.pi * k / periods)) / 2).astype(int)


def shifted(table, corner, size):
    """MOT rows [N, >= 6] moved into the window (x, y minus the frame's corner); rows whose
    box lies wholly outside it are dropped, and frames past the window's are too."""
    frames = table[:, 0].astype(int)
    keep = frames <= len(corner)
    table, frames = table[keep].copy(), frames[keep]
    table[:, 2:4] -= corner[frames - 1]
    x, y, w, h = table[:, 2], table[:, 3], table[:, 4], table[:, 5]
    inside = (x < size[0]) & (y < size[1]) & (x + w > 0) & (y + h > 0)
    return table[inside]


def write_table(path, table, integer_columns):
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [",".join(str(int(v)) if i in integer_columns else f"{v:.2f}" for i, v in enumerate(row))
             for row in table]
    path.write_text("".join(line + "\n" for line in lines))


def write_seqinfo(folder, frame_rate, length, size):
    """folder/seqinfo.ini of a clip named after its folder: length frames of size (W, H)."""
    (folder / "seqinfo.ini").write_text(
        f"[Sequence]\nname={folder.name}\nimDir=img1\nframeRate={frame_rate:g}\nseqLength={length}\n"
        f"imWidth={size[0]}\nimHeight={size[1]}\nimExt=.jpg\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--sequence", type=Path, default=SHARED / "mot15" / "PETS09-S2L1")
    parser.add_argument("--video", type=Path, default=SHARED / "video" / "PETS09-S2L1.avi")
    parser.add_argument("--frames", type=int, default=397)
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--amplitude", default="128x96")
    parser.add_argument("--periods", default="50x70")
    parser.add_argument("--static", action="store_true")
    args = parser.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    amplitude = tuple(int(v) for v in args.amplitude.split("x"))
    periods = tuple(float(v) for v in args.periods.split("x"))
    name = f"{args.sequence.name}-{'static' if args.static else 'pan'}"
    corner = offsets(args.frames, amplitude, periods, args.static)

    info = mot.read_seqinfo(args.sequence / "seqinfo.ini")
    capture = cv2.VideoCapture(str(args.video))
    args.out.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(args.out / f"{name}.avi"), cv2.VideoWriter_fourcc(*"MJPG"), info.frame_rate, size)
    for k in range(args.frames):
        ok, image = capture.read()
        if not ok:
            raise SystemExit(f"{args.video}: ends at frame {k}, before --frames {args.frames}")
        x, y = corner[k]
        if x + size[0] > image.shape[1] or y + size[1] > image.shape[0]:
            raise SystemExit(f"the window leaves the {image.shape[1]}x{image.shape[0]} frame at frame {k + 1}")
        writer.write(np.ascontiguousarray(image[y:y + size[1], x:x + size[0]]))
    writer.release()

    folder = args.out / name
    gt = mot.read_ground_truth(args.sequence / "gt" / "gt.txt")
    write_table(folder / "gt" / "gt.txt", shifted(gt, corner, size), {0, 1, 6})
    dets = mot.read_detections(args.sequence / "det" / "det.txt")
    table = np.c_[dets.frames, -np.ones(len(dets)), dets.tlwh, dets.scores]
    write_table(folder / "det" / "det.txt", shifted(table, corner, size), {0, 1})
    step = np.diff(corner, axis=0, prepend=corner[:1])           # frame k-1 -> k: x' = x - step
    (folder / "gmc.txt").write_text("".join(f"{k}\t1.0\t0.0\t{-dx:.1f}\t0.0\t1.0\t{-dy:.1f}\n"
                                            for k, (dx, dy) in enumerate(step)))
    write_seqinfo(folder, info.frame_rate, args.frames, size)
    speed = np.abs(np.diff(corner, axis=0)).max(axis=0) if args.frames > 1 else (0, 0)
    print(f"wrote {args.out / f'{name}.avi'} and {folder}/ ({args.frames} frames, {size[0]}x{size[1]}, "
          f"corner within {corner.min(0).tolist()}-{corner.max(0).tolist()}, at most {speed.tolist()} px a frame)")


if __name__ == "__main__":
    main()
