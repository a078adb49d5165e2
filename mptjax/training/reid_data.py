"""Identity crops for re-ID training and evaluation.

  from_mot_sequence   crops of a MOTChallenge sequence's gt boxes, labelled by gt id
                      (frames from `img1/` or a video)
  from_market_folder  a Market-1501-style folder of crops named `<pid>_c<cam>...jpg`
  from_tracklets      self-supervised: identities from confident tracklets of our own tracker

An `IdentityCrops` holds uint8 RGB crops [N, 128, 64, 3], identity labels [N] (0..K-1) and
the frame [N] each crop came from (0 where unknown).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import cv2
import numpy as np

from mptjax.appearance.crops import extract_crops
from mptjax.io import mot
from mptjax.io.frames import FrameSource, FrameSourceError


@dataclasses.dataclass(frozen=True)
class IdentityCrops:
    crops: np.ndarray    # [N, 128, 64, 3] uint8 RGB
    labels: np.ndarray   # [N] int, 0..num_identities-1
    frames: np.ndarray   # [N] int, the frame of each crop (1-based; 0 if unknown)

    @property
    def num_identities(self) -> int:
        return int(self.labels.max()) + 1 if len(self.labels) else 0

    def select(self, keep: np.ndarray) -> IdentityCrops:
        """A subset, with labels renumbered 0..K'-1."""
        _, labels = np.unique(self.labels[keep], return_inverse=True)
        return IdentityCrops(self.crops[keep], labels, self.frames[keep])


def _to_uint8(crops) -> np.ndarray:
    return np.clip(np.asarray(crops) * 255.0 + 0.5, 0, 255).astype(np.uint8)


def crops_of_boxes(source: FrameSource, frames: np.ndarray, tlwh: np.ndarray, first: int, last: int):
    """Crops [N, 128, 64, 3] uint8 RGB of boxes (frames [N], tlwh [N, 4]) read from `source`."""
    out = np.zeros((len(frames), 128, 64, 3), np.uint8)
    for number, image in source.frames(first, last):
        rows = np.flatnonzero(frames == number)
        if len(rows):
            out[rows] = _to_uint8(extract_crops(image, tlwh[rows].astype(np.float32)))
    return out


def jitter_boxes(tlwh: np.ndarray, amount: float, rng: np.random.Generator) -> np.ndarray:
    """Moves each box's centre and scales its size by up to `amount` of its size: detector-like
    boxes from gt boxes, so that the net learns from crops as loose as those it will see."""
    centre = tlwh[:, :2] + tlwh[:, 2:] / 2 + rng.uniform(-amount, amount, (len(tlwh), 2)) * tlwh[:, 2:]
    size = tlwh[:, 2:] * np.exp(rng.uniform(-amount, amount, (len(tlwh), 2)))
    return np.concatenate([centre - size / 2, size], axis=1)


def from_mot_sequence(source: FrameSource, gt_path: Path, first: int, last: int, min_height: float = 20.0,
                      min_visible: float = 0.0, copies: int = 1, box_jitter: float = 0.0,
                      seed: int = 0) -> IdentityCrops:
    """Crops of the gt boxes of frames first..last (flag != 0, height >= min_height).

    `copies` > 1 adds jittered copies of every box (`jitter_boxes`, seeded by `seed`).
    """
    gt = mot.read_ground_truth(gt_path)
    keep = (gt[:, 0] >= first) & (gt[:, 0] <= last) & (gt[:, 6] != 0) & (gt[:, 5] >= min_height)
    if gt.shape[1] > 8 and min_visible > 0:
        keep &= gt[:, 8] >= min_visible
    gt = gt[keep]
    if len(gt) == 0:
        raise FrameSourceError(f"{gt_path}: no usable gt boxes in frames {first}-{last}")
    rng = np.random.default_rng(seed)
    boxes = [gt[:, 2:6]] + [jitter_boxes(gt[:, 2:6], box_jitter, rng) for _ in range(copies - 1)]
    frames = np.tile(gt[:, 0].astype(int), copies)
    crops = crops_of_boxes(source, frames, np.concatenate(boxes), first, last)
    _, labels = np.unique(np.tile(gt[:, 1].astype(int), copies), return_inverse=True)
    return IdentityCrops(crops, labels, frames)


MARKET_NAME = re.compile(r"^(-?\d+)_c(\d+)")


def from_market_folder(folder: Path) -> IdentityCrops:
    """Market-1501-style crops `<pid>_c<cam>...jpg`; pids -1 and 0 (junk, distractors) skipped."""
    crops, pids = [], []
    for path in sorted(Path(folder).glob("*.jpg")):
        match = MARKET_NAME.match(path.name)
        if not match or int(match.group(1)) <= 0:
            continue
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise FrameSourceError(f"{path}: not a readable image")
        h, w = image.shape[:2]
        box = np.array([[0, 0, w, h]], np.float32)
        crops.append(_to_uint8(extract_crops(image, box, keep_aspect=False))[0])
        pids.append(int(match.group(1)))
    if not crops:
        raise FrameSourceError(f"{folder}: no <pid>_c<cam>*.jpg crops")
    _, labels = np.unique(pids, return_inverse=True)
    return IdentityCrops(np.stack(crops), labels, np.zeros(len(crops), int))


def from_tracklets(source: FrameSource, rows: np.ndarray, first: int, last: int, min_length: int = 10,
                   min_score: float = 0.0) -> IdentityCrops:
    """Self-supervised identities: each track of our own results (rows: frame, id, x, y, w, h,
    score) lasting at least `min_length` frames is one identity."""
    rows = rows[(rows[:, 0] >= first) & (rows[:, 0] <= last) & (rows[:, 6] >= min_score)]
    ids, counts = np.unique(rows[:, 1].astype(int), return_counts=True)
    rows = rows[np.isin(rows[:, 1].astype(int), ids[counts >= min_length])]
    if len(rows) == 0:
        raise FrameSourceError(f"no tracklet of {min_length}+ frames in frames {first}-{last}")
    frames = rows[:, 0].astype(int)
    crops = crops_of_boxes(source, frames, rows[:, 2:6], first, last)
    _, labels = np.unique(rows[:, 1].astype(int), return_inverse=True)
    return IdentityCrops(crops, labels, frames)
