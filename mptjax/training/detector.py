"""Training the Faster R-CNN detector: a pure `train_step` over a `TrainState`, with optax.

    mptjax train-detector --config configs/detector.yaml --out DIR

Losses are the chapter's Eq. 4 for the RPN (binary cross-entropy over the sampled anchors +
lambda * smooth L1 on the positives' box deltas, both divided by the number sampled) and the
same pair for the second stage (softmax cross-entropy over background + classes, smooth L1
on the foreground RoIs' deltas of their own class). Batches and random keys come from
(seed, step), so runs are deterministic and a resumed run ends where an uninterrupted one does.
"""

from __future__ import annotations

import dataclasses
import sys
from functools import partial
from pathlib import Path
from typing import TextIO

import jax
import jax.numpy as jnp
import numpy as np
import optax
from jax import Array
from jax.typing import ArrayLike

from mptjax import schema
from mptjax.detect import load_detector
from mptjax.detect.boxcoder import encode
from mptjax.detect.models.faster_rcnn import (
    RPN_SCALES,
    FasterRCNN,
    FasterRCNNSpec,
    pool_rois,
    propose,
)
from mptjax.eval.detection import score_frame_range
from mptjax.io import mot
from mptjax.io.atomic import write_json, write_text
from mptjax.io.frames import open_source
from mptjax.io.half_weights import save_half_weights
from mptjax.io.sequence import parse_frame_range
from mptjax.runs.detection import detect_frames
from mptjax.training import detection_data as datasets
from mptjax.training.anchor_targets import label_anchors, roi_targets, sample_labels
from mptjax.training.detection_data import DetectionData
from mptjax.training.loop import TrainState, run_steps, warmup_cosine


@dataclasses.dataclass(frozen=True)
class DetectorData:
    """Training images: a MOT sequence's frames (gt bodies, derived heads and shoulders), plus
    optionally CrowdHuman (`crowdhuman` .odgt + `crowdhuman_images`) and a CSV/JSON folder."""

    sequence: str = "../shared/data/mot15/PETS09-S2L1"
    video: str = "../shared/data/video/PETS09-S2L1.avi"
    frames: str = "1-300"
    eval_frames: str = "301-397"     # scored (body AP50) at the end of training; '' to skip
    crowdhuman: str = ""
    crowdhuman_images: str = ""
    annotations: str = ""            # CSV or JSON of boxes for the images in `images`
    images: str = ""
    max_boxes: int = 64


@dataclasses.dataclass(frozen=True)
class DetectorOptim:
    steps: int = 3000
    batch_size: int = 4
    learning_rate: float = 2e-3
    warmup_steps: int = 200
    weight_decay: float = 1e-4
    clip_norm: float = 10.0
    rpn_batch: int = 256              # anchors sampled per image
    rpn_positive_fraction: float = 0.5
    rpn_positive_iou: float = 0.7
    rpn_negative_iou: float = 0.3
    train_proposals: int = 300        # RPN proposals per image feeding the second stage
    roi_batch: int = 128              # RoIs sampled per image
    roi_positive_fraction: float = 0.25
    box_loss_weight: float = 1.0      # lambda of Eq. 4
    flip: bool = True
    scale_jitter: float = 0.2         # zoom by a factor in [1 - j, 1 + j]
    colour_jitter: float = 0.2        # per-channel gain in [1 - j, 1 + j], brightness +- j / 2
    log_every: int = 20
    checkpoint_every: int = 100


@dataclasses.dataclass(frozen=True)
class DetectorTrainConfig:
    seed: int = 0
    model: FasterRCNNSpec = dataclasses.field(default_factory=FasterRCNNSpec)
    data: DetectorData = dataclasses.field(default_factory=DetectorData)
    train: DetectorOptim = dataclasses.field(default_factory=DetectorOptim)


def create_state(cfg: DetectorTrainConfig, key: ArrayLike) -> TrainState:
    model = FasterRCNN(cfg.model)
    h, w = cfg.model.input_size
    variables = model.init(key, jnp.zeros((1, h, w, 3)), method=FasterRCNN.init_all)
    o = cfg.train
    tx = optax.chain(optax.clip_by_global_norm(o.clip_norm),
                     optax.adamw(warmup_cosine(o.learning_rate, o.warmup_steps, o.steps), weight_decay=o.weight_decay))
    return TrainState.create(apply_fn=model.apply, params=variables["params"], tx=tx,
                             batch_stats=variables["batch_stats"])


def augment(key: ArrayLike, images: ArrayLike, boxes: ArrayLike, valid: ArrayLike, o: DetectorOptim) -> tuple:
    """uint8 RGB [B, H, W, 3], boxes [B, G, 4] yxyx px -> (floats in [-1, 1], boxes, valid):
    colour jitter, horizontal flip and a random zoom (uncovered parts mid-grey). A box keeps its
    label if at least 40% of it stays in the image."""
    b, h, w, _ = images.shape
    k_gain, k_bias, k_flip, k_scale, k_shift = jax.random.split(key, 5)
    x = images.astype(jnp.float32) / 255.0
    gain = jax.random.uniform(k_gain, (b, 1, 1, 3), minval=1 - o.colour_jitter, maxval=1 + o.colour_jitter)
    bias = jax.random.uniform(k_bias, (b, 1, 1, 1), minval=-o.colour_jitter / 2, maxval=o.colour_jitter / 2)
    x = jnp.clip(x * gain + bias, 0.0, 1.0) * 2.0 - 1.0
    if o.flip:
        flip = jax.random.bernoulli(k_flip, 0.5, (b,))
        x = jnp.where(flip[:, None, None, None], x[:, :, ::-1], x)
        flipped = jnp.stack([boxes[..., 0], w - boxes[..., 3], boxes[..., 2], w - boxes[..., 1]], -1)
        boxes = jnp.where(flip[:, None, None], flipped, boxes)
    scale = jax.random.uniform(k_scale, (b,), minval=1 - o.scale_jitter, maxval=1 + o.scale_jitter)
    shift = jax.random.uniform(k_shift, (b, 2)) * (jnp.asarray([h, w]) * (1 - scale[:, None]))

    def zoom(image, s, t):
        return jax.image.scale_and_translate(image, image.shape, (0, 1), jnp.stack([s, s]), t, "linear",
                                             antialias=False)

    x = jax.vmap(zoom)(x, scale, shift)
    moved = boxes * scale[:, None, None] + jnp.tile(shift, 2)[:, None, :]
    clipped = jnp.clip(moved, 0.0, jnp.asarray([h, w, h, w], jnp.float32))
    area = lambda a: jnp.prod(jnp.clip(a[..., 2:] - a[..., :2], 0.0), axis=-1)
    valid = valid & (area(clipped) >= 0.4 * area(moved)) & jnp.all(clipped[..., 2:] - clipped[..., :2] >= 2.0, -1)
    return x, clipped, valid


def smooth_l1(x: ArrayLike, beta: float = 1.0 / 9.0) -> Array:
    """Huber-like loss of Fast R-CNN (beta 1/9 as Detectron's RPN), summed over the last axis."""
    ax = jnp.abs(x)
    return jnp.sum(jnp.where(ax < beta, 0.5 * ax**2 / beta, ax - 0.5 * beta), axis=-1)


def detection_losses(variables: dict, images: ArrayLike, gt_boxes: ArrayLike, gt_classes: ArrayLike,
                     gt_valid: ArrayLike, key: ArrayLike, anchors: ArrayLike, spec: FasterRCNNSpec,
                     o: DetectorOptim, model: FasterRCNN) -> tuple:
    """-> (total loss, (updated batch stats, {rpn_cls, rpn_box, cls, box, accuracy}))."""
    b = images.shape[0]
    k_rpn, k_roi = jax.random.split(key)
    (features, logits, deltas), updates = model.apply(variables, images, train=True, mutable=["batch_stats"])

    labels, matched = jax.vmap(lambda g, v: label_anchors(anchors, g, v, o.rpn_positive_iou, o.rpn_negative_iou))(
        gt_boxes, gt_valid)
    labels = jax.vmap(lambda k, lab: sample_labels(k, lab, o.rpn_batch, o.rpn_positive_fraction))(
        jax.random.split(k_rpn, b), labels)
    sampled, positive = labels >= 0, labels == 1
    n_anchors = jnp.maximum(jnp.sum(sampled), 1)
    rpn_cls = jnp.sum(jnp.where(sampled, optax.sigmoid_binary_cross_entropy(logits, positive), 0.0)) / n_anchors
    anchor_targets = encode(jnp.take_along_axis(gt_boxes, matched[..., None], axis=1), anchors[None], RPN_SCALES)
    rpn_box = jnp.sum(jnp.where(positive, smooth_l1(deltas - anchor_targets), 0.0)) / n_anchors

    rois, roi_valid = jax.vmap(lambda lo, de: propose(lo, de, anchors, spec, o.train_proposals))(logits, deltas)
    rois, classes, codes, weight = jax.vmap(
        lambda k, r, rv, g, c, v: roi_targets(k, r, rv, g, c, v, o.roi_batch, o.roi_positive_fraction))(
        jax.random.split(k_roi, b), rois, roi_valid, gt_boxes, gt_classes, gt_valid)
    head_logits, head_deltas = model.apply(variables, pool_rois(features, rois, spec), method=FasterRCNN.classify)
    classes, codes, weight = classes.reshape(-1), codes.reshape(-1, 4), weight.reshape(-1)
    n_rois = jnp.maximum(jnp.sum(weight), 1.0)
    cls = jnp.sum(optax.softmax_cross_entropy_with_integer_labels(head_logits, classes) * weight) / n_rois
    own = jnp.take_along_axis(head_deltas, jnp.maximum(classes - 1, 0)[:, None, None], axis=1)[:, 0]
    box = jnp.sum(jnp.where(classes > 0, smooth_l1(own - codes, 1.0), 0.0) * weight) / n_rois
    accuracy = jnp.sum((jnp.argmax(head_logits, -1) == classes) * weight) / n_rois
    total = rpn_cls + o.box_loss_weight * rpn_box + cls + o.box_loss_weight * box
    metrics = {"loss": total, "rpn_cls": rpn_cls, "rpn_box": rpn_box, "cls": cls, "box": box, "accuracy": accuracy}
    return total, (updates["batch_stats"], metrics)


@partial(jax.jit, static_argnames=("spec", "o"))
def train_step(state: TrainState, images: ArrayLike, gt_boxes: ArrayLike, gt_classes: ArrayLike,
               gt_valid: ArrayLike, key: ArrayLike, anchors: ArrayLike, spec: FasterRCNNSpec,
               o: DetectorOptim) -> tuple:
    """One optimiser step on uint8 RGB images [B, H, W, 3] and padded gt -> (state, metrics)."""
    k_aug, k_loss = jax.random.split(key)
    x, gt_boxes, gt_valid = augment(k_aug, images, gt_boxes, gt_valid, o)
    model = FasterRCNN(spec)

    def objective(params):
        variables = {"params": params, "batch_stats": state.batch_stats}
        return detection_losses(variables, x, gt_boxes, gt_classes, gt_valid, k_loss, anchors, spec, o, model)

    (_, (batch_stats, metrics)), grads = jax.value_and_grad(objective, has_aux=True)(state.params)
    return state.apply_gradients(grads=grads, batch_stats=batch_stats), metrics


def sample_images(n: int, seed: int, step: int, batch: int) -> np.ndarray:
    """The step's image indices, from (seed, step) alone."""
    return np.random.default_rng([seed, step]).choice(n, size=min(batch, n), replace=False)


def model_variables(state: TrainState) -> dict:
    return {"params": state.params, "batch_stats": state.batch_stats}


def train(cfg: DetectorTrainConfig, data: DetectionData, out: Path, progress: TextIO | None = sys.stderr) -> TrainState:
    """Trains (or resumes) into `out`; returns the final state."""
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config.yaml", schema.dump(cfg))
    if data.images.shape[1:3] != tuple(cfg.model.input_size):
        raise ValueError(f"training images are {data.images.shape[1:3]}, the model's input is {cfg.model.input_size}")
    o = cfg.train
    state = create_state(cfg, jax.random.key(cfg.seed))
    anchors = jnp.asarray(cfg.model.anchors())

    def step_fn(state, step):
        idx = np.sort(sample_images(len(data), cfg.seed, step, o.batch_size))
        key = jax.random.fold_in(jax.random.key(cfg.seed), step)
        return train_step(state, jnp.asarray(data.images[idx]), jnp.asarray(data.boxes[idx]),
                          jnp.asarray(data.classes[idx]), jnp.asarray(data.valid[idx]), key, anchors, cfg.model, o)

    return run_steps(state, step_fn, o.steps, out, o.log_every, o.checkpoint_every, progress)




def training_data(d: DetectorData, input_size: tuple[int, int]) -> DetectionData:
    """Every source the data section names, resized to `input_size` and concatenated."""
    parts = []
    if d.sequence:
        source = open_source(d.sequence, video=d.video or None)
        first, last = parse_frame_range(d.frames)
        parts.append(datasets.from_mot_sequence(source, Path(d.sequence) / "gt" / "gt.txt", first, last,
                                                input_size, d.max_boxes))
    if d.crowdhuman:
        parts.append(datasets.from_crowdhuman(Path(d.crowdhuman), Path(d.crowdhuman_images), input_size))
    if d.annotations:
        parts.append(datasets.from_annotations(Path(d.annotations), Path(d.images), input_size, d.max_boxes))
    if not parts:
        raise datasets.AnnotationError("data: name a sequence, crowdhuman or annotations to train on")
    return datasets.concatenate(parts)


def evaluate(weights: Path, d: DetectorData, score_threshold: float = 0.7) -> dict:
    """Body AP50 (VOC, all-point) etc. of saved weights on the sequence's `eval_frames`.

    The detector reports everything down to the model's NMS floor (`min_score`) so that AP
    covers the whole precision-recall curve; recall and precision are read at `score_threshold`.
    """
    detector = load_detector("faster_rcnn", weights=weights, score_threshold=0.0)
    first, last = parse_frame_range(d.eval_frames)
    rows = list(detect_frames(detector, open_source(d.sequence, video=d.video or None), first, last))
    frames = np.concatenate([np.full(len(t), n) for n, t, _ in rows])
    tlwh, scores = np.concatenate([t for _, t, _ in rows]), np.concatenate([s for _, _, s in rows])
    gt = mot.read_ground_truth(Path(d.sequence) / "gt" / "gt.txt")
    result = score_frame_range(frames, tlwh, scores, gt, first, last, score_threshold)
    return dict(result.as_dict(), frames=d.eval_frames, weights=str(weights))


def train_and_save(cfg: DetectorTrainConfig, out: Path, progress: TextIO | None = None,
                   log: TextIO | None = None) -> dict:
    """Train (or resume) into `out`, save OUT/detector.msgpack and, with held-out frames,
    score it into OUT/eval.json. `log` gets the size of the data, `progress` the steps.
    Returns {"weights": path, "eval": scores or None}."""
    data = training_data(cfg.data, cfg.model.input_size)
    if log is not None:
        print(f"{len(data)} images, {int(data.valid.sum())} boxes", file=log)
    state = train(cfg, data, out, progress=progress)
    meta = {"spec": schema.to_dict(cfg.model), "trained_on": f"{cfg.data.sequence} frames {cfg.data.frames}",
            "steps": cfg.train.steps, "seed": cfg.seed}
    path = out / "detector.msgpack"
    save_half_weights(path, model_variables(state), meta)
    scores = None
    if cfg.data.eval_frames and cfg.data.sequence:
        scores = evaluate(path, cfg.data)
        write_json(out / "eval.json", scores)
    return {"weights": path, "eval": scores}
