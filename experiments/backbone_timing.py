"""The chapter's Table 3 on this machine: inference time per image of the same Faster R-CNN with
ResNet-30, -34, -50, -101 and -152 backbones at the same input size; plus frames per second of
the trained detector (shipped weights) at batch 1 and 8, through the detector interface.

    python3 experiments/backbone_timing.py [--width 0.25] [--repeats 5] [--out results.json]

Timings are jitted calls after a warm-up call (compilation excluded), weights random for the
Table 3 rows (the time does not depend on them: every shape is static); FLOPs are XLA's own
count of the compiled program. Prints JSON.
"""

import argparse
import dataclasses
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from mptjax.detect import load_detector
from mptjax.detect.models.faster_rcnn import FasterRCNN, FasterRCNNSpec, infer
from mptjax.io.atomic import write_text

DEPTHS = (30, 34, 50, 101, 152)


def seconds_per_call(repeats, fn, *args):
    jax.block_until_ready(fn(*args))
    start = time.perf_counter()
    for _ in range(repeats):
        jax.block_until_ready(fn(*args))
    return (time.perf_counter() - start) / repeats


def table3(width, repeats):
    rows = []
    for depth in DEPTHS:
        spec = dataclasses.replace(FasterRCNNSpec(), depth=depth, width=width)
        model = FasterRCNN(spec)
        images = jnp.zeros((1, *spec.input_size, 3))
        variables = model.init(jax.random.key(0), images, method=FasterRCNN.init_all)
        anchors = jnp.asarray(spec.anchors())
        t = seconds_per_call(repeats, infer, variables, images, anchors, model)
        params = sum(int(np.prod(p.shape)) for p in jax.tree.leaves(variables["params"]))
        cost = infer.lower(variables, images, anchors, model).compile().cost_analysis()
        cost = cost[0] if isinstance(cost, list) else cost  # older jax: one dict per device
        rows.append({"backbone": f"ResNet-{depth}", "ms_per_image": round(1000 * t, 1), "params": params,
                     "gflops_per_image": round(cost["flops"] / 1e9, 2)})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def trained_fps(repeats):
    detector = load_detector("faster_rcnn")
    frame = np.random.default_rng(0).integers(0, 256, (576, 768, 3), dtype=np.uint8)
    out = {}
    for batch in (1, 8):
        detector.batch_size = batch
        seconds = seconds_per_call(repeats, lambda frames: detector(frames).boxes, [frame] * batch)
        out[f"batch_{batch}_frames_per_s"] = round(batch / seconds, 2)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--width", type=float, default=FasterRCNNSpec().width,
                        help="channel multiplier of every backbone (default: the trained model's)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", help="also write the JSON here")
    args = parser.parse_args()
    spec = FasterRCNNSpec()
    report = {
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "device": str(jax.devices()[0]), "jax": jax.__version__},
        "input_size": list(spec.input_size), "width": args.width,
        "table3": table3(args.width, args.repeats),
        "trained_detector_768x576_frames": trained_fps(args.repeats),
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.out:
        write_text(args.out, text + "\n")


if __name__ == "__main__":
    main()
