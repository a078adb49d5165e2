"""Tiling for small people in large frames: detect on overlapping tiles and the whole frame,
map tile boxes back to frame pixels, and merge duplicates by NMS.

SSDLite sees every input at 300x300, so a 576-pixel frame shrinks people about twofold;
a 2x2 grid of tiles halves that shrinkage.
"""

from __future__ import annotations

import math

import numpy as np

from mptjax.core.boxes import greedy_nms
from mptjax.detect.detector import Detector, FrameDetections, check_images

# A tile box this close (px) to a tile edge inside the frame is a cut-off person: the
# neighbouring tile or the whole frame sees them whole.
EDGE_MARGIN = 2.0


def tile_windows(height: int, width: int, rows: int, cols: int, overlap: float) -> list[tuple[int, int, int, int]]:
    """(y0, x0, y1, x1) of a rows x cols grid of tiles overlapping by `overlap` of a tile."""
    def spans(size, n):
        if n == 1:
            return [(0, size)]
        tile = math.ceil(size / (n - (n - 1) * overlap))
        step = (size - tile) / (n - 1)
        return [(round(i * step), round(i * step) + tile) for i in range(n)]

    return [(y0, x0, y1, x1) for y0, y1 in spans(height, rows) for x0, x1 in spans(width, cols)]


class TiledDetector:
    """Runs `inner` on the whole frame plus a grid of tiles; same interface as any detector."""

    def __init__(self, inner: Detector, rows: int = 2, cols: int = 2, overlap: float = 0.25, merge_iou: float = 0.5):
        if rows < 1 or cols < 1 or not 0.0 <= overlap < 1.0:
            raise ValueError(f"tiling {rows}x{cols} with overlap {overlap}: need rows, cols >= 1, 0 <= overlap < 1")
        self.inner, self.rows, self.cols, self.overlap, self.merge_iou = inner, rows, cols, overlap, merge_iou
        self.name = f"{inner.name}+tiles{rows}x{cols}"
        self.classes = inner.classes

    def with_input_scale(self, input_scale: float) -> TiledDetector:
        """The same tiling over ``inner.with_input_scale(input_scale)`` (``scene_scale``)."""
        return TiledDetector(self.inner.with_input_scale(input_scale), self.rows, self.cols, self.overlap,
                             self.merge_iou)

    def __call__(self, images: np.ndarray | list, bgr: bool = True) -> FrameDetections:
        batch = check_images(images)
        crops, owners, offsets, inner_edges = [], [], [], []
        for b, image in enumerate(batch):
            h, w = np.shape(image)[:2]
            crops.append(np.asarray(image))
            owners.append(b), offsets.append((0, 0)), inner_edges.append((-np.inf, -np.inf, np.inf, np.inf))
            for y0, x0, y1, x1 in tile_windows(h, w, self.rows, self.cols, self.overlap):
                crops.append(np.asarray(image)[y0:y1, x0:x1])
                owners.append(b), offsets.append((x0, y0))
                # Edges of the tile that lie inside the frame (frame borders do not cut people).
                inner_edges.append((x0 if x0 > 0 else -np.inf, y0 if y0 > 0 else -np.inf,
                                    x1 if x1 < w else np.inf, y1 if y1 < h else np.inf))
        found = self.inner(crops, bgr=bgr)
        k = found.boxes.shape[1] * (1 + self.rows * self.cols)  # room for every crop's boxes
        out = FrameDetections(np.zeros((len(batch), k, 4), np.float32), np.zeros((len(batch), k), np.float32),
                              np.zeros((len(batch), k), np.int32), np.zeros((len(batch), k), bool))
        per_image: list[list] = [[] for _ in batch]
        for c, (b, (dx, dy), edges) in enumerate(zip(owners, offsets, inner_edges, strict=True)):
            keep = found.valid[c]
            boxes = found.boxes[c, keep] + np.asarray([dx, dy, dx, dy], np.float32)
            whole = ((boxes[:, 0] > edges[0] + EDGE_MARGIN) & (boxes[:, 1] > edges[1] + EDGE_MARGIN)
                     & (boxes[:, 2] < edges[2] - EDGE_MARGIN) & (boxes[:, 3] < edges[3] - EDGE_MARGIN))
            per_image[b].append((boxes[whole], found.scores[c, keep][whole], found.classes[c, keep][whole]))
        for b, parts in enumerate(per_image):
            boxes, scores, classes = (np.concatenate(p) for p in zip(*parts, strict=True))
            tlwh = np.concatenate([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]], axis=1)
            kept = greedy_nms(tlwh, scores, self.merge_iou)
            n = len(kept)
            out.boxes[b, :n], out.scores[b, :n], out.classes[b, :n] = boxes[kept], scores[kept], classes[kept]
            out.valid[b, :n] = True
        return out
