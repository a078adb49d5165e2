"""Re-ID speed on this machine: crops per second through the network at batch 32 (jitted,
after warm-up), and through crop extraction + network + hand-made cues for a frame's boxes.

    python3 experiments/bench_reid.py
"""

import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from mptjax.appearance.crops import extract_crops
from mptjax.appearance.describe import reid_variables
from mptjax.appearance.reid import embed_uint8
from mptjax.core import cues

REPEATS = 10


def rate(fn, count):
    jax.block_until_ready(fn())
    start = time.perf_counter()
    for _ in range(REPEATS):
        jax.block_until_ready(fn())
    return REPEATS * count / (time.perf_counter() - start)


def main():
    variables = reid_variables("builtin")
    rng = np.random.default_rng(0)
    crops = jnp.asarray(rng.integers(0, 256, (32, 128, 64, 3), dtype=np.uint8))
    frame = rng.integers(0, 256, (576, 768, 3), dtype=np.uint8)
    boxes = np.c_[rng.uniform(0, 700, (8, 2)), np.full((8, 1), 30.0), np.full((8, 1), 80.0)].astype(np.float32)
    mask = jnp.ones(8, bool)

    def per_frame():
        c = extract_crops(frame, boxes)
        return embed_uint8(variables, (c * 255).astype(jnp.uint8)), cues.describe(c, jnp.asarray(boxes), mask)

    report = {
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "jax": jax.__version__},
        "reid_crops_per_s_batch_32": rate(lambda: embed_uint8(variables, crops), 32),
        "cues_crops_per_s_batch_32": rate(lambda: cues.describe(crops / 255.0, jnp.asarray(np.tile(boxes, (4, 1))),
                                                                jnp.ones(32, bool)), 32),
        "frame_of_8_people_per_s": rate(per_frame, 1),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
