"""Anchor boxes: SSD's multi-scale grid anchors (TF Object Detection API layout) and the
Faster R-CNN region proposal network's single-map anchors.

Anchors are `[A, 4]` (ymin, xmin, ymax, xmax), ordered by feature map, then row, then
column, then the anchor's (scale, aspect ratio) spec -- the order in which the box
predictors emit their outputs. SSD anchors are normalised to the image, RPN anchors in pixels.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class SSDAnchorSpec:
    """`create_ssd_anchors` settings: scales spread linearly from min to max over the maps.

    Every map gets one anchor per aspect ratio at its scale, plus one of ratio 1 at the
    geometric mean of its scale and the next one; the lowest map gets only (0.1, 1),
    (min_scale, 2) and (min_scale, 0.5), as `reduce_boxes_in_lowest_layer` does.
    """

    feature_map_sizes: tuple[int, ...] = (19, 10, 5, 3, 2, 1)
    min_scale: float = 0.2
    max_scale: float = 0.95
    aspect_ratios: tuple[float, ...] = (1.0, 2.0, 0.5, 3.0, 0.3333)
    reduce_lowest: bool = True

    def box_specs(self) -> list[list[tuple[float, float]]]:
        """Per feature map, the (scale, aspect ratio) of each anchor at a cell."""
        n = len(self.feature_map_sizes)
        scales = [self.min_scale + (self.max_scale - self.min_scale) * i / (n - 1) for i in range(n)] + [1.0]
        specs = []
        for layer in range(n):
            if layer == 0 and self.reduce_lowest:
                specs.append([(0.1, 1.0), (scales[0], 2.0), (scales[0], 0.5)])
                continue
            layer_specs = [(scales[layer], ratio) for ratio in self.aspect_ratios]
            layer_specs.append((float(np.sqrt(scales[layer] * scales[layer + 1])), 1.0))
            specs.append(layer_specs)
        return specs


def ssd_anchors(spec: SSDAnchorSpec = SSDAnchorSpec()) -> np.ndarray:
    """All anchors of the spec -> [A, 4] float32 yxyx, normalised (A = 1917 by default)."""
    out = []
    for size, layer_specs in zip(spec.feature_map_sizes, spec.box_specs(), strict=True):
        scale, ratio = np.asarray(layer_specs, np.float32).T
        heights = scale / np.sqrt(ratio)
        widths = scale * np.sqrt(ratio)
        centres = (np.arange(size, dtype=np.float32) + 0.5) / size
        cy, cx = np.meshgrid(centres, centres, indexing="ij")  # [size, size]
        cy, cx = cy[..., None], cx[..., None]  # broadcast against the cell's anchors
        boxes = np.stack(np.broadcast_arrays(cy - heights / 2, cx - widths / 2, cy + heights / 2, cx + widths / 2), -1)
        out.append(boxes.reshape(-1, 4))
    return np.concatenate(out).astype(np.float32)


def rpn_anchors(feature_shape: tuple[int, int], stride: int, scales: tuple[float, ...],
                aspect_ratios: tuple[float, ...]) -> np.ndarray:
    """Anchors of a region proposal network -> [Hf * Wf * len(scales) * len(ratios), 4] px yxyx.

    One anchor per (scale, ratio) at the centre of every feature cell, ((i + 0.5) * stride).
    `scales` are sqrt(area) in input pixels; `aspect_ratios` are height / width (people are
    tall: 1 for heads and shoulders, 2-3 for bodies).
    """
    scale, ratio = (a.ravel() for a in np.meshgrid(np.asarray(scales, np.float32),
                                                    np.asarray(aspect_ratios, np.float32), indexing="ij"))
    heights, widths = scale * np.sqrt(ratio), scale / np.sqrt(ratio)
    cy, cx = np.meshgrid((np.arange(feature_shape[0], dtype=np.float32) + 0.5) * stride,
                         (np.arange(feature_shape[1], dtype=np.float32) + 0.5) * stride, indexing="ij")
    cy, cx = cy[..., None], cx[..., None]
    boxes = np.stack(np.broadcast_arrays(cy - heights / 2, cx - widths / 2, cy + heights / 2, cx + widths / 2), -1)
    return boxes.reshape(-1, 4).astype(np.float32)
