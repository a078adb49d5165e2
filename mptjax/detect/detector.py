"""The detector interface every detector implements, and the detectors behind it: YOLOX (the
default), SSDLite and the chapter's Faster R-CNN, each running padded power-of-two batches.

A detector takes a batch of images (uint8, `[B, H, W, 3]` or a list of `[H, W, 3]` of any
sizes, BGR as OpenCV decodes them or RGB) and returns `FrameDetections`: boxes in pixels of
each original image, scores and classes, padded to a fixed K with a validity mask.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from functools import partial
from typing import Protocol

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from mptjax import schema
from mptjax.core.arrays import padded_size
from mptjax.detect.anchors import ssd_anchors
from mptjax.detect.boxcoder import decode
from mptjax.detect.models.faster_rcnn import FasterRCNN, FasterRCNNSpec, infer, normalise
from mptjax.detect.models.ssdlite import SSDLite
from mptjax.detect.models.yolox import YOLOX, YOLOXSpec, padded_input_size
from mptjax.detect.models.yolox import decode as yolox_decode
from mptjax.detect.nms import batched_nms
from mptjax.detect.preprocess import to_model_input
from mptjax.errors import UserError
from mptjax.io import exported


class ImageError(UserError, ValueError):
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

    def __call__(self, images: np.ndarray | list, bgr: bool = True) -> FrameDetections: ...


def check_images(images: np.ndarray | list) -> list[np.ndarray] | np.ndarray:
    """Validates a batch: a uint8 array [B, H, W, 3] or a list of uint8 [H, W, 3]."""
    batch = images if isinstance(images, np.ndarray) and images.ndim == 4 else list(images)
    for i, image in enumerate(batch):
        image = np.asarray(image)
        if image.dtype != np.uint8:
            raise ImageError(f"image {i}: dtype {image.dtype}, expected uint8 (as decoded by OpenCV)")
        if image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < 1:
            raise ImageError(f"image {i}: shape {image.shape}, expected [H, W, 3]")
    return batch


def same_shape_groups(batch: np.ndarray | list) -> list[tuple[list[int], np.ndarray]]:
    """Splits a batch into (indices, stacked images) of equal shape, one jitted call each."""
    groups: dict[tuple[int, ...], list[int]] = {}
    for i, image in enumerate(batch):
        groups.setdefault(np.shape(image), []).append(i)
    return [(idx, np.stack([np.asarray(batch[i]) for i in idx])) for idx in groups.values()]


def in_padded_batches(forward: Callable, stacked: np.ndarray, batch_size: int) -> tuple[np.ndarray, ...]:
    """Runs `forward` (a jitted function of a batch returning arrays with a leading batch axis)
    over `stacked` in chunks of `batch_size`, each padded to a power of two (a handful of
    compiled shapes), and concatenates the outputs of the real images."""
    chunks = []
    for start in range(0, len(stacked), batch_size):
        chunk = stacked[start : start + batch_size]
        n = len(chunk)
        pad = min(padded_size(n), batch_size) - n
        if pad > 0:
            chunk = np.concatenate([chunk, np.repeat(chunk[-1:], pad, axis=0)])
        chunks.append([np.asarray(a)[:n] for a in forward(chunk)])
    return tuple(np.concatenate(parts) for parts in zip(*chunks, strict=True))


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

    def __init__(self, params: dict, meta: dict, batch_size: int = 8):
        self.params = jax.device_put(params)
        self.meta = dict(meta)
        self.batch_size = batch_size
        self._model = SSDLite(num_classes=meta["num_classes"])
        self._anchors = jnp.asarray(ssd_anchors())

    def _run(self, stacked: np.ndarray, bgr: bool) -> tuple[np.ndarray, ...]:
        h, w = stacked.shape[1:3]

        def forward(chunk):
            return _ssdlite_forward(
                self.params, jnp.asarray(chunk), self._anchors, self._model, tuple(self.meta["input_size"]),
                self.meta["max_detections"], bgr, self.meta["nms_iou_threshold"], self.meta["nms_score_threshold"],
            )

        boxes, scores, valid = in_padded_batches(forward, stacked, self.batch_size)
        boxes = boxes[..., [1, 0, 3, 2]] * np.asarray([w, h, w, h], np.float32)  # yxyx -> xyxy px
        return boxes, scores, valid

    def __call__(self, images: np.ndarray | list, bgr: bool = True) -> FrameDetections:
        batch = check_images(images)
        k = self.meta["max_detections"]
        boxes = np.zeros((len(batch), k, 4), np.float32)
        scores = np.zeros((len(batch), k), np.float32)
        valid = np.zeros((len(batch), k), bool)
        for idx, stacked in same_shape_groups(batch):
            boxes[idx], scores[idx], valid[idx] = self._run(stacked, bgr)
        return FrameDetections(boxes, scores, np.zeros_like(scores, np.int32), valid)


class FasterRCNNDetector:
    """The chapter's Faster R-CNN + ResNet-30 (`faster_rcnn.py`), trained by `mptjax train-detector`.

    Frames are resized to the trained input size (OpenCV area interpolation, as in training);
    boxes come back in frame pixels. By default only `body` detections scoring >= 0.7 (the
    chapter's threshold) are reported -- what the tracker follows; `classes` picks others.
    """

    name = "faster_rcnn"

    def __init__(self, variables: dict, meta: dict, batch_size: int = 8, score_threshold: float = 0.7,
                 classes: tuple[str, ...] = ("body",)):
        self.spec = schema.from_dict(FasterRCNNSpec, meta["spec"], where="weights spec")
        unknown = set(classes) - set(self.spec.classes)
        if unknown:
            raise ValueError(f"classes {sorted(unknown)}: this model has {', '.join(self.spec.classes)}")
        self.variables = jax.device_put(variables)
        self.meta, self.batch_size, self.score_threshold = dict(meta), batch_size, score_threshold
        self.classes = tuple(classes)
        self._model = FasterRCNN(self.spec)
        self._anchors = jnp.asarray(self.spec.anchors())
        # model class index -> index into self.classes (-1: not reported)
        self._ours = np.full(len(self.spec.classes), -1)
        self._ours[[self.spec.classes.index(c) for c in classes]] = np.arange(len(classes))

    def _run(self, stacked: np.ndarray, bgr: bool) -> tuple[np.ndarray, ...]:
        h, w = stacked.shape[1:3]
        in_h, in_w = self.spec.input_size
        resized = np.stack([cv2.resize(image, (in_w, in_h), interpolation=cv2.INTER_AREA) for image in stacked])

        def forward(chunk):
            return infer(self.variables, normalise(jnp.asarray(chunk), bgr), self._anchors, self._model)

        boxes, scores, classes, valid = in_padded_batches(forward, resized, self.batch_size)
        scale = np.asarray([w / in_w, h / in_h, w / in_w, h / in_h], np.float32)
        return boxes[..., [1, 0, 3, 2]] * scale, scores, classes, valid

    def __call__(self, images: np.ndarray | list, bgr: bool = True) -> FrameDetections:
        batch = check_images(images)
        k = len(self.spec.classes) * self.spec.max_per_class
        out = FrameDetections(np.zeros((len(batch), k, 4), np.float32), np.zeros((len(batch), k), np.float32),
                              np.zeros((len(batch), k), np.int32), np.zeros((len(batch), k), bool))
        for idx, stacked in same_shape_groups(batch):
            boxes, scores, classes, valid = self._run(stacked, bgr)
            ours = self._ours[classes]
            keep = valid & (ours >= 0) & (scores >= self.score_threshold)
            for row, i in enumerate(idx):
                n = int(keep[row].sum())
                out.boxes[i, :n], out.scores[i, :n] = boxes[row, keep[row]], scores[row, keep[row]]
                out.classes[i, :n], out.valid[i, :n] = ours[row, keep[row]], True
        return out


@partial(jax.jit, static_argnames=("model", "max_detections", "candidates"))
def _yolox_forward(params, images, class_ids, model, max_detections, candidates, iou_threshold, score_threshold):
    """uint8 [B, H, W, 3] BGR, letterboxed -> (boxes [B, K, 4] x0 y0 x1 y1 input px, scores [B, K],
    classes [B, K] (index into class_ids), valid [B, K]); per-class NMS, best first."""
    height, width = images.shape[1:3]
    boxes, scores = yolox_decode(model.apply({"params": params}, images.astype(jnp.float32)), height, width)
    scores = scores[..., class_ids]                                   # [B, N, c]
    n_classes = scores.shape[-1]
    top, index = jax.lax.top_k(scores.reshape(scores.shape[0], -1), candidates)  # best (cell, class) pairs
    cell, cls = index // n_classes, index % n_classes
    boxes = jnp.take_along_axis(boxes, cell[..., None], axis=1)
    # Per-class NMS in one pass: each class's boxes shifted apart so that classes never overlap.
    shifted = boxes + (cls * (height + width))[..., None].astype(boxes.dtype)
    keep, valid = batched_nms(shifted, top, max_detections, iou_threshold, score_threshold)
    take = partial(jnp.take_along_axis, axis=1)
    return take(boxes, keep[..., None]), take(top, keep), take(cls, keep), valid


class YOLOXDetector:
    """YOLOX (`yolox.py`), imported by `mptjax weights import-yolox`, run in JAX.

    Each frame is letterboxed as YOLOX does (scaled by `input_scale` keeping its aspect ratio,
    bilinear, padded with grey 114 at the bottom and right) to its own size rounded up to a
    multiple of 32, or to `input_size` (H, W); boxes come back in frame pixels, clipped to
    the frame. A detection's score is objectness x its class's score; `classes` picks the
    classes reported (default: person), each with its own NMS.
    """

    def __init__(self, params: dict, meta: dict, batch_size: int = 8, score_threshold: float = 0.01,
                 nms_iou: float = 0.45, input_scale: float = 1.0, input_size: tuple[int, int] | None = None,
                 max_detections: int = 200, classes: tuple[str, ...] = ("person",)):
        self.spec = schema.from_dict(YOLOXSpec, meta["spec"], where="weights spec")
        names = tuple(meta["classes"])
        unknown = [c for c in classes if c not in names]
        if unknown:
            listed = ", ".join(names[:10]) + ("..." if len(names) > 10 else "")
            raise ValueError(f"classes {unknown}: this model has {listed}")
        if input_scale <= 0 or (input_size is not None and (min(input_size) < 32 or any(v % 32 for v in input_size))):
            raise ValueError(f"YOLOX input: scale {input_scale} must be > 0, size {input_size} multiples of 32")
        self.name = f"yolox-{self.spec.size}"
        self.classes = tuple(classes)
        self.params = jax.device_put(params)       # one transfer, not a dispatched copy per leaf (~0.7 s)
        self.meta, self.batch_size = dict(meta), batch_size
        self.score_threshold, self.nms_iou, self.max_detections = score_threshold, nms_iou, max_detections
        self.input_scale, self.input_size = input_scale, input_size
        self._class_ids = jax.device_put(np.asarray([names.index(c) for c in classes], np.int32))
        self._model = YOLOX(self.spec)
        self._programs: dict = {}    # candidates -> forward; shared by with_input_scale's copies

    def with_input_scale(self, input_scale: float) -> YOLOXDetector:
        """The same detector (weights shared) at another input scale."""
        scaled = copy.copy(self)
        scaled.input_scale = input_scale
        return scaled

    def letterbox(self, stacked: np.ndarray, bgr: bool) -> tuple[np.ndarray, float]:
        """[B, h, w, 3] uint8 frames -> ([B, H, W, 3] uint8 BGR network input, scale r)."""
        h, w = stacked.shape[1:3]
        in_h, in_w = self.input_size or padded_input_size(h, w, self.input_scale)
        r = min(in_h / h, in_w / w)
        frames = stacked if bgr else np.ascontiguousarray(stacked[..., ::-1])
        if r != 1.0:
            size = (int(w * r), int(h * r))
            frames = np.stack([cv2.resize(f, size, interpolation=cv2.INTER_LINEAR) for f in frames])
        canvas = np.full((len(stacked), in_h, in_w, 3), 114, np.uint8)
        canvas[:, : frames.shape[1], : frames.shape[2]] = frames
        return canvas, r

    def _program(self, candidates: int) -> Callable:
        """The forward of letterboxed batches: (params, images, class ids, NMS IoU, score
        threshold) -> ``_yolox_forward``'s outputs; its traces kept across processes
        (``exported.kept``)."""
        if candidates not in self._programs:
            model, most = self._model, self.max_detections
            self._programs[candidates] = exported.kept(
                lambda p, x, c, iou, score: _yolox_forward(p, x, c, model, most, candidates, iou, score),
                ("yolox", self.spec, most, candidates))
        return self._programs[candidates]

    def _run(self, stacked: np.ndarray, bgr: bool) -> tuple[np.ndarray, ...]:
        h, w = stacked.shape[1:3]
        canvas, r = self.letterbox(stacked, bgr)
        candidates = min(1000, canvas.shape[1] * canvas.shape[2] // 64 * len(self.classes))

        def forward(chunk):
            program = self._program(candidates)
            # numpy in, not jnp: jnp.asarray and jnp.float32 each compile an eager program per process
            iou, score = np.float32(self.nms_iou), np.float32(self.score_threshold)
            return program(self.params, chunk, self._class_ids, iou, score)

        boxes, scores, classes, valid = in_padded_batches(forward, canvas, self.batch_size)
        boxes = np.clip(boxes / r, 0.0, np.asarray([w, h, w, h], np.float32))
        valid &= (boxes[..., 2] > boxes[..., 0]) & (boxes[..., 3] > boxes[..., 1])
        order = np.argsort(~valid, axis=1, kind="stable")  # valid first, score order kept
        take = partial(np.take_along_axis, axis=1)
        return take(boxes, order[..., None]), take(scores, order), take(classes, order), take(valid, order)

    def __call__(self, images: np.ndarray | list, bgr: bool = True) -> FrameDetections:
        batch = check_images(images)
        k = self.max_detections
        out = FrameDetections(np.zeros((len(batch), k, 4), np.float32), np.zeros((len(batch), k), np.float32),
                              np.zeros((len(batch), k), np.int32), np.zeros((len(batch), k), bool))
        for idx, stacked in same_shape_groups(batch):
            out.boxes[idx], out.scores[idx], out.classes[idx], out.valid[idx] = self._run(stacked, bgr)
        return out
