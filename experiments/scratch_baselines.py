"""Baselines that need packages we do not depend on; run in a scratch venv (dev-only).

  tf    TensorFlow running the SSDLite frozen graph (the reference for our port)
  hog   OpenCV 4.x's HOG people detector (`HOGDescriptor` is gone from OpenCV 5.x)

    python3 -m venv /tmp/tfvenv
    /tmp/tfvenv/bin/pip install tensorflow-cpu 'opencv-python-headless<5' numpy
    /tmp/tfvenv/bin/python experiments/scratch_baselines.py tf --pb PB --video VIDEO --out DIR
    /tmp/tfvenv/bin/python experiments/scratch_baselines.py hog --video VIDEO --out DIR

Writes DIR/<name>.txt (MOTChallenge det lines, frames 1-397, all scores) and prints JSON
with frames per second: `tf` on frames already decoded, batch 1 and 8, after warm-up, as
`experiments/bench_detector.py` measures ours; `hog` over the same frames at native size.
"""

import argparse
import json
import os
import platform
import time

import cv2
import numpy as np

LAST_FRAME = 397
SPEED_FRAMES = 64


def read_frames(video, last):
    capture, frames = cv2.VideoCapture(video), []
    while len(frames) < last:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    return frames


def det_line(number, x, y, w, h, score):
    return f"{number},-1,{x:.2f},{y:.2f},{w:.2f},{h:.2f},{score:.5f},-1,-1,-1\n"


def run_tf(args, frames):
    import tensorflow as tf

    graph_def = tf.compat.v1.GraphDef()
    with open(args.pb, "rb") as f:
        graph_def.ParseFromString(f.read())
    graph = tf.Graph()
    with graph.as_default():
        tf.import_graph_def(graph_def, name="")
    session = tf.compat.v1.Session(graph=graph)
    fetch = ["detection_boxes:0", "detection_scores:0", "num_detections:0"]

    def detect(batch):
        return session.run(fetch, {"image_tensor:0": np.stack(batch)[..., ::-1]})

    lines = []
    for number, frame in enumerate(frames, 1):
        h, w = frame.shape[:2]
        boxes, scores, count = detect([frame])
        for k in range(int(count[0])):
            y0, x0, y1, x1 = boxes[0, k]
            lines.append(det_line(number, x0 * w, y0 * h, (x1 - x0) * w, (y1 - y0) * h, scores[0, k]))
    speed = {}
    for batch in (1, 8):
        detect(frames[:batch])  # warm-up
        start = time.perf_counter()
        for i in range(0, SPEED_FRAMES, batch):
            detect(frames[i : i + batch])
        speed[f"batch_{batch}_fps"] = SPEED_FRAMES / (time.perf_counter() - start)
    return "tf_ssdlite", lines, dict(speed, tensorflow=tf.__version__)


def run_hog(args, frames):
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    lines, start = [], time.perf_counter()
    for number, frame in enumerate(frames, 1):
        rects, weights = hog.detectMultiScale(frame, winStride=(8, 8), padding=(8, 8), scale=1.05)
        for (x, y, w, h), score in zip(rects, np.ravel(weights), strict=True):
            lines.append(det_line(number, x, y, w, h, float(score)))
    fps = len(frames) / (time.perf_counter() - start)
    return "hog", lines, {"fps": fps, "opencv": cv2.__version__}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("which", choices=("tf", "hog"))
    parser.add_argument("--pb")
    parser.add_argument("--video", required=True)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    frames = read_frames(args.video, LAST_FRAME)
    name, lines, info = (run_tf if args.which == "tf" else run_hog)(args, frames)
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, f"{name}.txt"), "w") as f:
        f.writelines(lines)
    info.update(name=name, frames=len(frames), cpu=platform.processor() or platform.machine(),
                cores=os.cpu_count())
    print(json.dumps(info, indent=2))


if __name__ == "__main__":
    main()
