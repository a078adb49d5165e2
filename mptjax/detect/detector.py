"""The detector interface every detector implements, and the SSDLite pedestrian detector.

A detector takes a batch of images (uint8, `[B, H, W, 3]` or a list of `[H, W, 3]` of any
sizes, BGR as OpenCV decodes them or RGB) and returns `FrameDetections`: boxes in pixels of
each original image, scores and classes, padded to a fixed K with a validity mask.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Protocol

import jax
import jax.numpy as jnp
import numpy as np

from mptjax.core.state import padded_size
from mptjax.detect.anchors import ssd_anchors
from mptjax.detect.boxcoder import decode
from mptjax.detect.nms import batched_nms
from mptjax.detect.preprocess import to_model_input
from mptjax.detect.ssdlite import SSDLite


class ImageError(ValueError):
    """Images of the wrong type or shape for a detector."""


@dataclasses.dataclass(frozen=True)
class FrameDetections:
    """Detections of a batch of B images, padded to K per image (NumPy, on the host).

    boxes [B, K, 4] (x0, y0, x1, y1) px; scores [B, K]; classes [B, K] int (index into the
    detector's `classes`); valid [B, K] bool. Valid entries come first, best score first.
    """

    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    valid: np.ndarray

    def __len__(self) -> int:
        return len(self.boxes)

    def tlwh(self, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Image b's valid detections -> (tlwh [N, 4] px, scores [N], classes [N])."""
        keep = self.valid[b]
        x0y0, x1y1 = self.boxes[b, keep, :2], self.boxes[b, keep, 2:]
        return np.concatenate([x0y0, x1y1 - x0y0], axis=1), self.scores[b, keep], self.classes[b, keep]


class Detector(Protocol):
    """What `mptjax detect`, `mptjax track VIDEO` and the experiments need of a detector."""

    name: str
    classes: tuple[str, ...]

    def __call__(self, images, bgr: bool = True) -> FrameDetections: ...


def check_images(images) -> list[np.ndarray] | np.ndarray:
    """Validates a batch: a uint8 array [B, H, W, 3] or a list of uint8 [H, W, 3]."""
    batch = images if isinstance(images, np.ndarray) and images.ndim == 4 else list(images)
    for i, image in enumerate(batch):
        image = np.asarray(image)
        if image.dtype != np.uint8:
            raise ImageError(f"image {i}: dtype {image.dtype}, expected uint8 (as decoded by OpenCV)")
        if image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < 1:
            raise ImageError(f"image {i}: shape {image.shape}, expected [H, W, 3]")
    return batch


def same_shape_groups(batch) -> list[tuple[list[int], np.ndarray]]:
    """Splits a batch into (indices, stacked images) of equal shape, one jitted call each."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, image in enumerate(batch):
        groups.setdefault(np.shape(image), []).append(i)
    return [(idx, np.stack([np.asarray(batch[i]) for i in idx])) for idx in groups.values()]


@partial(jax.jit, static_argnames=("model", "input_size", "max_detections", "bgr"))
def _ssdlite_forward(params, images, anchors, model, input_size, max_detections, bgr, iou_threshold, score_threshold):
    """uint8 [B, H, W, 3] -> (boxes [B, K, 4] yxyx normalised, scores [B, K], valid [B, K])."""
    x = to_model_input(images, *input_size, bgr)
    codes, logits = model.apply({"params": params}, x)
    boxes = decode(codes, anchors)
    scores = jax.nn.sigmoid(logits[..., 1])  # one class after the background
    keep, valid = batched_nms(boxes, scores, max_detections, iou_threshold, score_threshold)
    boxes = jnp.take_along_axis(boxes, keep[..., None], axis=1)
    scores = jnp.take_along_axis(scores, keep, axis=1)
    # As the TF API: clip to the image, then drop boxes left without area.
    boxes = jnp.clip(boxes, 0.0, 1.0)
    valid &= (boxes[..., 2] > boxes[..., 0]) & (boxes[..., 3] > boxes[..., 1])
    order = jnp.argsort(~valid, axis=1, stable=True)  # valid first, score order kept
    take = partial(jnp.take_along_axis, axis=1)
    return take(boxes, order[..., None]), take(scores, order), take(valid, order)


class SSDLiteDetector:
    """The TF Object Detection API's SSDLite-MobileNetV2 pedestrian model, run in JAX.

    Whole images are resized to the model's 300x300 input (aspect ratio not kept, as the
    model was trained); `batch_size` images go through one jitted call.
    """

    name = "ssdlite"
    classes = ("person",)

    def __init__(self, params, meta: dict, batch_size: int = 8):
        self.params = jax.tree.map(jnp.asarray, params)
        self.meta = dict(meta)
        self.batch_size = batch_size
        self._model = SSDLite(num_classes=meta["num_classes"])
        self._anchors = jnp.asarray(ssd_anchors())

    def _run(self, stacked: np.ndarray, bgr: bool) -> tuple[np.ndarray, ...]:
        h, w = stacked.shape[1:3]
        out = [[], [], []]
        for start in range(0, len(stacked), self.batch_size):
            chunk = stacked[start : start + self.batch_size]
            # Pad to a power of two: a handful of compiled batch shapes per image size.
            pad = min(padded_size(len(chunk)), self.batch_size) - len(chunk)
            if pad > 0:
                chunk = np.concatenate([chunk, np.repeat(chunk[-1:], pad, axis=0)])
            result = _ssdlite_forward(
                self.params, jnp.asarray(chunk), self._anchors, self._model, tuple(self.meta["input_size"]),
                self.meta["max_detections"], bgr, self.meta["nms_iou_threshold"], self.meta["nms_score_threshold"],
            )
            n = len(stacked[start : start + self.batch_size])
            for acc, array in zip(out, result, strict=True):
                acc.append(np.asarray(array)[:n])
        boxes, scores, valid = (np.concatenate(a) for a in out)
        boxes = boxes[..., [1, 0, 3, 2]] * np.asarray([w, h, w, h], np.float32)  # yxyx -> xyxy px
        return boxes, scores, valid

    def __call__(self, images, bgr: bool = True) -> FrameDetections:
        batch = check_images(images)
        k = self.meta["max_detections"]
        boxes = np.zeros((len(batch), k, 4), np.float32)
        scores = np.zeros((len(batch), k), np.float32)
        valid = np.zeros((len(batch), k), bool)
        for idx, stacked in same_shape_groups(batch):
            boxes[idx], scores[idx], valid[idx] = self._run(stacked, bgr)
        return FrameDetections(boxes, scores, np.zeros_like(scores, np.int32), valid)
