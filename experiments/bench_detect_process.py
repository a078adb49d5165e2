"""`mptjax detect` against onnxruntime as a user runs each: whole processes on the same frames
at the same input size, alternated.

    pip install onnx onnxruntime        # the peer (make install-test has both)
    python3 experiments/bench_detect_process.py --frames 1-400 --input-scale 1.0 --repeats 3

The peer is the pipeline a user would write around onnxruntime (this file, run with --peer):
OpenCV decodes the video, each frame is letterboxed as mptjax letterboxes it (scale, bilinear,
grey 114 padding to the frame's scaled size rounded up to 32), onnxruntime runs the same
YOLOX-Nano export (batch 1, its default threads), the raw output is decoded as YOLOX does
(person score = objectness x class score > 0.01, top 1000), OpenCV's NMS at IoU 0.45 keeps at
most 200, and the boxes go to a det.txt. mptjax's side is `mptjax detect VIDEO --frames ...
--input-scale S --out ...`, its compiled programs cached by one run before the timed ones (a
user's second run). Prints JSON: each run's seconds, the medians, mptjax's speed as a ratio of
onnxruntime's, and how many detections scoring >= 0.5 each wrote (they should agree closely).
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DATA = Path(os.environ.get("MPTJAX_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
ONNX = DATA.parent / "models" / "yolox_nano.onnx"
VIDEO = DATA / "video" / "PETS09-S2L1.avi"
PERSON = 0                      # COCO's class 0
STRIDES = (8, 16, 32)


def _session(path: Path):
    import onnx
    import onnxruntime

    model = onnx.load(str(path))
    for i, dim in enumerate(model.graph.input[0].type.tensor_type.shape.dim[2:]):
        dim.dim_param = "hw"[i]       # any input size (the export's is 416x416)
    model.graph.output[0].type.tensor_type.shape.dim[1].dim_param = "n"
    options = onnxruntime.SessionOptions()
    options.log_severity_level = 3
    return onnxruntime.InferenceSession(model.SerializeToString(), options)


def _grid(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    xy, stride = [], []
    for s in STRIDES:
        ys, xs = np.meshgrid(np.arange(height // s), np.arange(width // s), indexing="ij")
        xy.append(np.stack([xs.ravel(), ys.ravel()], -1))
        stride.append(np.full((xs.size, 1), s))
    return np.concatenate(xy).astype(np.float32), np.concatenate(stride).astype(np.float32)


def peer(video: Path, first: int, last: int, scale: float, out: Path) -> None:
    """The onnxruntime pipeline over frames first..last of video -> det.txt at out."""
    import cv2

    session, capture, lines, grids = _session(ONNX), cv2.VideoCapture(str(video)), [], {}
    frame_number = 0
    while frame_number < last:
        ok, frame = capture.read()
        if not ok:
            break
        frame_number += 1
        if frame_number < first:
            continue
        h, w = frame.shape[:2]
        in_h, in_w = (-(-int(np.ceil(h * scale)) // 32) * 32, -(-int(np.ceil(w * scale)) // 32) * 32)
        r = min(in_h / h, in_w / w)
        canvas = np.full((in_h, in_w, 3), 114, np.uint8)
        resized = cv2.resize(frame, (int(w * r), int(h * r)), interpolation=cv2.INTER_LINEAR) if r != 1 else frame
        canvas[: resized.shape[0], : resized.shape[1]] = resized
        raw = session.run(None, {"images": canvas.transpose(2, 0, 1)[None].astype(np.float32)})[0][0]
        xy, stride = grids.setdefault((in_h, in_w), _grid(in_h, in_w))
        centre, size = (raw[:, :2] + xy) * stride, np.exp(raw[:, 2:4]) * stride
        scores = raw[:, 4] * raw[:, 5 + PERSON]
        keep = np.argsort(-scores)[:1000]
        keep = keep[scores[keep] > 0.01]
        tlwh = np.concatenate([centre[keep] - size[keep] / 2, size[keep]], 1) / r
        chosen = cv2.dnn.NMSBoxes(tlwh.tolist(), scores[keep].tolist(), 0.01, 0.45, top_k=200)
        for k in np.asarray(chosen).reshape(-1):
            x, y, bw, bh = tlwh[k]
            lines.append(f"{frame_number},-1,{x:.2f},{y:.2f},{bw:.2f},{bh:.2f},{scores[keep][k]:.4f},-1,-1,-1\n")
    out.write_text("".join(lines))


def _timed(command: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def _confident(path: Path) -> int:
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    return int((rows[:, 6] >= 0.5).sum()) if len(rows) else 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", default="1-400", help="FIRST-LAST (default 1-400)")
    parser.add_argument("--input-scale", type=float, default=1.0, help="as `mptjax detect --input-scale`")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--video", type=Path, default=VIDEO)
    parser.add_argument("--peer", type=Path, metavar="OUT", help=argparse.SUPPRESS)   # run the peer alone
    args = parser.parse_args()
    first, last = (int(v) for v in args.frames.split("-"))
    if args.peer is not None:
        peer(args.video, first, last, args.input_scale, args.peer)
        return
    with tempfile.TemporaryDirectory() as tmp:
        ours_out, peer_out = Path(tmp) / "mptjax.txt", Path(tmp) / "peer.txt"
        ours = ["mptjax", "detect", str(args.video), "--frames", args.frames, "--input-scale",
                str(args.input_scale), "--out", str(ours_out), "--quiet"]
        theirs = [sys.executable, __file__, "--frames", args.frames, "--input-scale", str(args.input_scale),
                  "--video", str(args.video), "--peer", str(peer_out)]
        _timed(ours)                                   # compiles once, as a user's first run would
        seconds = {"mptjax": [], "onnxruntime": []}
        for _ in range(args.repeats):                  # alternated: both meet the machine's phases
            seconds["mptjax"].append(_timed(ours))
            seconds["onnxruntime"].append(_timed(theirs))
        medians = {k: float(np.median(v)) for k, v in seconds.items()}
        result = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
                  "frames": args.frames, "input_scale": args.input_scale, "seconds": seconds, "median_s": medians,
                  "mptjax_speed_over_onnxruntime": medians["onnxruntime"] / medians["mptjax"],
                  "detections_scoring_0.5": {"mptjax": _confident(ours_out), "onnxruntime": _confident(peer_out)}}
    json.dump(result, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
