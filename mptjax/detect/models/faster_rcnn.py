"""The chapter's detector: Faster R-CNN (Ren et al. 2015) on a ResNet-30 backbone, as Flax modules
and pure jitted functions.

    images [B, H, W, 3] -> ResNet (stride 16) -> RPN (3x3 window, 9 anchors a cell) -> proposals
    -> RoI Align 7x7 -> two dense layers -> class scores (background, head, shoulder, body) and
    per-class box deltas -> per-class NMS -> detections scoring >= 0.7 (the chapter's threshold).

Boxes are (ymin, xmin, ymax, xmax) px in the model's input; `FasterRCNNDetector` (in
`detector.py`) maps them to the caller's frames. Shapes stay static: proposals, RoIs and
detections are padded with validity masks.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from mptjax.detect.anchors import rpn_anchors
from mptjax.detect.boxcoder import decode
from mptjax.detect.models.resnet import ResNet
from mptjax.detect.nms import non_max_suppression
from mptjax.detect.roi_align import roi_align

CLASSES = ("head", "shoulder", "body")
RPN_SCALES = (1.0, 1.0, 1.0, 1.0)        # RPN deltas are unscaled (t_y, t_x, t_h, t_w)
HEAD_SCALES = (10.0, 10.0, 5.0, 5.0)     # second-stage deltas, as Fast R-CNN's target normalisation


@dataclasses.dataclass(frozen=True)
class FasterRCNNSpec:
    """The architecture and its fixed inference settings (stored beside trained weights)."""

    depth: int = 30
    width: float = 0.25               # channels x this (0.25: 16-32-64-128)
    input_size: tuple[int, int] = (432, 576)   # (height, width) images are resized to
    anchor_scales: tuple[float, ...] = (12.0, 24.0, 48.0)  # sqrt(area), input px
    anchor_ratios: tuple[float, ...] = (1.0, 2.0, 3.0)     # height / width
    rpn_channels: int = 128
    head_dim: int = 256
    roi_size: int = 7
    classes: tuple[str, ...] = CLASSES
    pre_nms: int = 600                # proposals ranked before the RPN's NMS
    post_nms: int = 100               # proposals kept at inference (training: TrainSpec's)
    rpn_nms_iou: float = 0.7
    nms_iou: float = 0.5              # final per-class NMS
    max_per_class: int = 50
    min_score: float = 0.05           # NMS candidates (detector output is then cut at 0.7)

    stride = 16

    @property
    def feature_shape(self) -> tuple[int, int]:
        h, w = self.input_size
        return -(-h // self.stride), -(-w // self.stride)

    def anchors(self) -> np.ndarray:
        """[A, 4] px yxyx, A = Hf * Wf * 9 by default."""
        return rpn_anchors(self.feature_shape, self.stride, self.anchor_scales, self.anchor_ratios)

    @property
    def anchors_per_cell(self) -> int:
        return len(self.anchor_scales) * len(self.anchor_ratios)


class RPNHead(nn.Module):
    """3x3 sliding window, then per anchor an objectness logit and 4 box deltas.

    features [B, Hf, Wf, C] -> (logits [B, A], deltas [B, A, 4]), A = Hf * Wf * anchors.
    """

    channels: int
    anchors_per_cell: int

    @nn.compact
    def __call__(self, features: ArrayLike) -> tuple:
        x = nn.relu(nn.Conv(self.channels, (3, 3), padding="SAME", name="window")(features))
        logits = nn.Conv(self.anchors_per_cell, (1, 1), name="objectness",
                         kernel_init=nn.initializers.normal(0.01))(x)
        deltas = nn.Conv(4 * self.anchors_per_cell, (1, 1), name="deltas",
                         kernel_init=nn.initializers.normal(0.01))(x)
        b = features.shape[0]
        return logits.reshape(b, -1), deltas.reshape(b, -1, 4)


class BoxHead(nn.Module):
    """Two dense layers on pooled RoIs, then class logits and per-class box deltas.

    pooled [N, S, S, C] -> (logits [N, 1 + K], deltas [N, K, 4]), K = num_classes.
    """

    num_classes: int
    dim: int

    @nn.compact
    def __call__(self, pooled: ArrayLike) -> tuple:
        x = pooled.reshape(pooled.shape[0], -1)
        x = nn.relu(nn.Dense(self.dim, name="fc1")(x))
        x = nn.relu(nn.Dense(self.dim, name="fc2")(x))
        logits = nn.Dense(1 + self.num_classes, name="classes", kernel_init=nn.initializers.normal(0.01))(x)
        deltas = nn.Dense(4 * self.num_classes, name="boxes", kernel_init=nn.initializers.normal(0.001))(x)
        return logits, deltas.reshape(-1, self.num_classes, 4)


class FasterRCNN(nn.Module):
    """Backbone + RPN (`__call__`) and the second stage (`classify`)."""

    spec: FasterRCNNSpec

    def setup(self) -> None:
        self.backbone = ResNet(self.spec.depth, self.spec.width, self.spec.stride)
        self.rpn = RPNHead(self.spec.rpn_channels, self.spec.anchors_per_cell)
        self.head = BoxHead(len(self.spec.classes), self.spec.head_dim)

    def __call__(self, images: ArrayLike, train: bool = False) -> tuple:
        """images [B, H, W, 3] floats in [-1, 1] -> (features, rpn logits [B, A], deltas [B, A, 4])."""
        features = self.backbone(images, train)
        return (features, *self.rpn(features))

    def classify(self, pooled: ArrayLike) -> tuple:
        return self.head(pooled)

    def init_all(self, images: ArrayLike) -> tuple:
        """Touches every submodule (for `init`)."""
        features, _, _ = self(images)
        pooled = jnp.zeros((1, self.spec.roi_size, self.spec.roi_size, features.shape[-1]))
        return self.classify(pooled)


def clip_boxes(boxes: ArrayLike, size: tuple[int, int]) -> Array:
    """boxes [..., 4] yxyx -> clipped to an image of (height, width)."""
    h, w = size
    return jnp.clip(boxes, 0.0, jnp.asarray([h, w, h, w], boxes.dtype))


def propose(logits: ArrayLike, deltas: ArrayLike, anchors: ArrayLike, spec: FasterRCNNSpec, count: int,
            min_size: float = 2.0) -> tuple[Array, Array]:
    """One image's proposals: logits [A], deltas [A, 4], anchors [A, 4] -> (boxes [count, 4],
    valid [count]), best objectness first, after NMS at `spec.rpn_nms_iou`."""
    top_scores, top = jax.lax.top_k(logits, min(spec.pre_nms, logits.shape[0]))
    boxes = clip_boxes(decode(deltas[top], anchors[top], RPN_SCALES), spec.input_size)
    big = ((boxes[:, 2] - boxes[:, 0]) >= min_size) & ((boxes[:, 3] - boxes[:, 1]) >= min_size)
    scores = jnp.where(big & jnp.isfinite(top_scores), top_scores, -jnp.inf)
    keep, valid = non_max_suppression(boxes, scores, count, spec.rpn_nms_iou, -jnp.inf)
    return jax.lax.stop_gradient(boxes[keep]), valid


def normalise(images: ArrayLike, bgr: bool) -> Array:
    """uint8 images [B, H, W, 3] -> float32 RGB in [-1, 1] (no resize)."""
    x = images.astype(jnp.float32)
    return (x[..., ::-1] if bgr else x) * (2.0 / 255.0) - 1.0


def pool_rois(features: ArrayLike, rois: ArrayLike, spec: FasterRCNNSpec) -> Array:
    """features [B, Hf, Wf, C], rois [B, R, 4] -> pooled [B * R, S, S, C]."""
    pooled = jax.vmap(roi_align, in_axes=(0, 0, None, None))(features, rois, float(spec.stride), spec.roi_size)
    return pooled.reshape(-1, *pooled.shape[2:])


def _final_nms(probs, deltas, rois, roi_valid, spec: FasterRCNNSpec):
    """One image: probs [R, 1 + K], deltas [R, K, 4], rois [R, 4] -> per class NMS, merged:
    (boxes [K * M, 4], scores, classes (0..K-1), valid), best first. M = spec.max_per_class."""
    k = len(spec.classes)
    boxes = clip_boxes(decode(deltas, rois[:, None, :], HEAD_SCALES), spec.input_size)  # [R, K, 4]
    scores = jnp.where(roi_valid[:, None], probs[:, 1:], 0.0)  # [R, K]

    def one_class(c):
        keep, valid = non_max_suppression(boxes[:, c], scores[:, c], spec.max_per_class, spec.nms_iou, spec.min_score)
        return boxes[keep, c], scores[keep, c], valid

    cls_boxes, cls_scores, cls_valid = jax.vmap(one_class)(jnp.arange(k))  # [K, M, ...]
    classes = jnp.broadcast_to(jnp.arange(k)[:, None], cls_scores.shape)
    flat = lambda a: a.reshape(-1, *a.shape[2:])
    cls_boxes, cls_scores, cls_valid, classes = map(flat, (cls_boxes, cls_scores, cls_valid, classes))
    order = jnp.argsort(jnp.where(cls_valid, -cls_scores, jnp.inf))
    return cls_boxes[order], cls_scores[order], classes[order], cls_valid[order]


@partial(jax.jit, static_argnames=("model",))
def infer(variables: dict, images: ArrayLike, anchors: ArrayLike, model: FasterRCNN) -> tuple:
    """images [B, h, w, 3] floats in [-1, 1] at the spec's input size -> (boxes [B, D, 4] px yxyx,
    scores [B, D], classes [B, D], valid [B, D]), D = classes * max_per_class, best first."""
    spec = model.spec
    features, logits, deltas = model.apply(variables, images)
    rois, roi_valid = jax.vmap(lambda lo, de: propose(lo, de, anchors, spec, spec.post_nms))(logits, deltas)
    head_logits, head_deltas = model.apply(variables, pool_rois(features, rois, spec), method=FasterRCNN.classify)
    b, r = rois.shape[:2]
    probs = jax.nn.softmax(head_logits).reshape(b, r, -1)
    return jax.vmap(lambda p, d, ro, va: _final_nms(p, d, ro, va, spec))(
        probs, head_deltas.reshape(b, r, *head_deltas.shape[1:]), rois, roi_valid)

