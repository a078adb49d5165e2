"""A simulated scene with known ground truth: people walking and crossing, noisy detections.

Used by ``mptjax demo`` (the built-in default job) and by the tests. Deterministic given
the seed. Everything is in MOTChallenge tables (frame, id, x, y, w, h, ...), 1-based frames.
"""

from dataclasses import dataclass

import numpy as np

from mptjax.io import mot
from mptjax.io.sequence import MotSequence


@dataclass(frozen=True)
class SceneSpec:
    num_people: int = 12
    num_frames: int = 200
    width: int = 640
    height: int = 480
    miss_rate: float = 0.08          # per box and frame
    false_positives: float = 0.5     # mean per frame (Poisson)
    box_noise: float = 0.04          # std of box jitter, relative to box height
    speed: float = 2.5               # mean walking speed, px per frame


def simulate(spec=SceneSpec(), seed=0):
    """Returns (gt [N, 10], detections [M, 10]) as MOTChallenge tables."""
    rng = np.random.default_rng(seed)
    gt_rows, det_rows = [], []
    for pid in range(1, spec.num_people + 1):
        h = rng.uniform(80, 160)
        w = h * rng.uniform(0.35, 0.45)
        start = int(rng.integers(1, spec.num_frames // 2))
        length = int(rng.integers(spec.num_frames // 3, spec.num_frames))
        # Enter from the left or right and walk across (so paths cross), with some drift.
        direction = rng.choice([-1.0, 1.0])
        x0 = -w / 2 if direction > 0 else spec.width - w / 2
        y0 = rng.uniform(0.1, 0.9) * (spec.height - h)
        vx = direction * rng.uniform(0.5, 1.5) * spec.speed
        vy = rng.normal(0, 0.3)
        for k in range(length):
            frame = start + k
            if frame > spec.num_frames:
                break
            x, y = x0 + vx * k, y0 + vy * k
            if x + w < 0 or x > spec.width:
                continue
            gt_rows.append([frame, pid, x, y, w, h, 1, -1, -1, -1])
            if rng.random() < spec.miss_rate:
                continue
            jitter = rng.normal(0, spec.box_noise * h, size=4)
            det_rows.append([frame, -1, x + jitter[0], y + jitter[1], max(w + jitter[2], 2),
                             max(h + jitter[3], 4), rng.uniform(0.6, 1.0), -1, -1, -1])
    for frame in range(1, spec.num_frames + 1):
        for _ in range(rng.poisson(spec.false_positives)):
            h = rng.uniform(40, 160)
            det_rows.append([frame, -1, rng.uniform(0, spec.width - h / 2),
                             rng.uniform(0, spec.height - h), h * 0.4, h,
                             rng.uniform(0.3, 0.8), -1, -1, -1])
    gt, dets = np.asarray(gt_rows), np.asarray(det_rows)
    return gt[np.lexsort((gt[:, 1], gt[:, 0]))], dets[np.argsort(dets[:, 0], kind="stable")]


def simulated_sequence(spec=SceneSpec(), seed=0, name="simulated"):
    """The simulated scene as a ``MotSequence`` (for the tracker) and its gt table."""
    gt, dets = simulate(spec, seed)
    detections = mot.Detections(dets[:, 0].astype(np.int64), dets[:, 2:6], dets[:, 6], None)
    info = mot.SeqInfo(name, 25.0, spec.num_frames, spec.width, spec.height)
    return MotSequence(name, info, detections, None, 1, spec.num_frames), gt
