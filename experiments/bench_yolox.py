"""YOLOX in mptjax: speed beside onnxruntime in the same process, and quality on PETS09-S2L1.

    mptjax weights import-yolox ../shared/models/yolox_nano.onnx
    pip install onnx onnxruntime        # the peer (make install-test has both)
    python3 experiments/bench_yolox.py > experiments/results_bench_yolox.json

Speed: frames per second through the detector interface (`load_detector("yolox")`: letterbox,
network, decoding, NMS) on decoded PETS09-S2L1 frames at their native 576x768, after
warm-up, at batch 1, 4 and 8; onnxruntime on the same export and frames (network only, batch
1, as it was exported) alternating with it; and the tiny and s sizes at the same input (random
weights: the same arithmetic as trained ones; no release file of theirs is here).
Quality (--quality): AP50 / AP50:95 / recall over frames 1-397 (VOC matching, `mptjax
eval-det`'s code) at input scales 1.0 and 1.5.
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
from mptjax.detect.detector import YOLOXDetector
from mptjax.detect.importers.yolox import class_names
from mptjax.detect.models.yolox import YOLOX, YOLOXSpec
from mptjax.eval.detection import score_detections
from mptjax.io import mot
from mptjax.io.frames import open_source
from mptjax.runs.detection import detect_frames

DATA = Path(os.environ.get("MPTJAX_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
ONNX = DATA.parent / "models" / "yolox_nano.onnx"
VIDEO = DATA / "video" / "PETS09-S2L1.avi"
GT = DATA / "mot15" / "PETS09-S2L1" / "gt" / "gt.txt"
SPEED_FRAMES = 32


def onnx_session():
    import onnx
    import onnxruntime

    model = onnx.load(str(ONNX))
    for i, dim in enumerate(model.graph.input[0].type.tensor_type.shape.dim[2:]):
        dim.dim_param = "hw"[i]
    model.graph.output[0].type.tensor_type.shape.dim[1].dim_param = "n"
    options = onnxruntime.SessionOptions()
    options.log_severity_level = 3
    return onnxruntime.InferenceSession(model.SerializeToString(), options)


def frames_per_s(run, images, batch, repeats):
    run(images[:batch])  # compile / warm up
    best = []
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(0, len(images), batch):
            run(images[i : i + batch])
        best.append(len(images) / (time.perf_counter() - start))
    return float(np.median(best))


def random_detector(size):
    spec = YOLOXSpec(size, 80)
    params = YOLOX(spec).init(jax.random.key(0), np.zeros((1, 64, 64, 3), np.float32))["params"]
    meta = {"spec": {"size": size, "num_classes": 80}, "classes": list(class_names(80))}
    return YOLOXDetector(params, meta)


def speed(images, repeats):
    session = onnx_session()
    nano = load_detector("yolox")
    ort = lambda batch: [session.run(None, {"images": im[None].astype(np.float32).transpose(0, 3, 1, 2)})
                         for im in batch]
    out = {"onnxruntime_batch_1_fps": [], "nano_batch_1_fps": []}
    for _ in range(repeats):   # alternate, so both meet the same phases of a shared machine
        out["onnxruntime_batch_1_fps"].append(frames_per_s(ort, images, 1, 1))
        nano.batch_size = 1
        out["nano_batch_1_fps"].append(frames_per_s(nano, images, 1, 1))
    out = {k: float(np.median(v)) for k, v in out.items()}
    out["nano_over_onnxruntime_batch_1"] = out["nano_batch_1_fps"] / out["onnxruntime_batch_1_fps"]
    for batch in (4, 8):
        nano.batch_size = batch
        out[f"nano_batch_{batch}_fps"] = frames_per_s(nano, images, batch, repeats)
    for size in ("tiny", "s"):
        detector = random_detector(size)
        for batch in (1, 8):
            detector.batch_size = batch
            out[f"{size}_batch_{batch}_fps"] = frames_per_s(detector, images, batch, repeats)
    return out


def quality(scale):
    detector = load_detector("yolox", input_scale=scale)
    rows = list(detect_frames(detector, open_source(VIDEO), 1, 397))
    frames = np.concatenate([np.full(len(s), n) for n, _, s in rows])
    tlwh, scores = np.concatenate([t for _, t, _ in rows]), np.concatenate([s for _, _, s in rows])
    gt = mot.read_ground_truth(GT)
    return score_detections(frames, tlwh, scores, gt[:, 0], gt[:, 2:6], gt[:, 6] == 0).as_dict()


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quality", action="store_true", help="also AP50 on frames 1-397 at scales 1 and 1.5")
    args = parser.parse_args()
    images = np.stack([im for _, im in open_source(VIDEO).frames(1, SPEED_FRAMES)])
    result = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                          "devices": [str(d) for d in jax.devices()]},
              "input": "576x768 (native)", "speed": speed(images, args.repeats)}
    if args.quality:
        result["quality"] = {f"scale_{s}": quality(s) for s in (1.0, 1.5)}
    json.dump(result, sys.stdout, indent=2)
    print()


if __name__ == "__main__":
    main()
