"""Training the re-ID net: a pure `train_step` over a `TrainState`, cosine-softmax or triplet loss.

    mptjax train-reid --config configs/reid.yaml [--set train.steps=200] [--out DIR]

The run directory gets `config.yaml`, `metrics.jsonl` (one JSON object per logged step),
`checkpoint.msgpack` (resumed from when present: same seed, same batches, same result) and,
at the end, `reid.msgpack` (the network's variables only) and `eval.json` (rank-1, mAP).
Batches are P identities x K crops drawn by a NumPy generator seeded with (seed, step), so a
resumed run draws exactly the batches an uninterrupted one would.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Literal, TextIO

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from mptjax import schema
from mptjax.appearance.reid import ReIDNet, embed_crops
from mptjax.io.atomic import write_json, write_text
from mptjax.io.half_weights import save_half_weights
from mptjax.training.loop import TrainState, run_steps, warmup_cosine
from mptjax.training.reid_data import IdentityCrops


@dataclasses.dataclass(frozen=True)
class ReIDData:
    """Where identity crops come from: a MOT sequence's gt (frames from img1/ or video), a
    Market-1501-style folder (`market`), or -- self-supervised -- the tracks of our own results
    file on that sequence's frames (`tracklets`, no gt needed)."""

    sequence: str = "../shared/data/mot15/PETS09-S2L1"
    video: str = "../shared/data/video/PETS09-S2L1.avi"
    frames: str = "1-300"
    eval_frames: str = "301-397"   # query/gallery split by time inside this range
    market: str = ""               # a folder of <pid>_c<cam>*.jpg crops instead
    tracklets: str = ""            # or a results file of ours: each long track is an identity
    min_track_length: int = 10     # frames a track needs to count as an identity
    min_height: float = 20.0
    copies: int = 1                # crops per gt box: the box itself plus jittered copies
    box_jitter: float = 0.0        # jitter of the copies, as a fraction of the box size


@dataclasses.dataclass(frozen=True)
class ReIDOptim:
    loss: Literal["cosine_softmax", "triplet"] = "cosine_softmax"
    steps: int = 600
    identities_per_batch: int = 8   # P
    crops_per_identity: int = 4     # K
    learning_rate: float = 1e-3
    warmup_steps: int = 50
    weight_decay: float = 1e-4
    triplet_margin: float = 0.3
    log_every: int = 20
    checkpoint_every: int = 100


@dataclasses.dataclass(frozen=True)
class ReIDTrainConfig:
    seed: int = 0
    data: ReIDData = dataclasses.field(default_factory=ReIDData)
    train: ReIDOptim = dataclasses.field(default_factory=ReIDOptim)


class CosineSoftmaxHead(nn.Module):
    """Logits = kappa * cos(feature, class direction), kappa learned (Wojke & Bewley 2018)."""

    num_classes: int

    @nn.compact
    def __call__(self, features: jax.Array) -> jax.Array:
        weights = self.param("weights", nn.initializers.normal(0.01), (features.shape[-1], self.num_classes))
        raw_scale = self.param("raw_scale", nn.initializers.constant(3.0), ())
        directions = weights / jnp.maximum(jnp.linalg.norm(weights, axis=0, keepdims=True), 1e-12)
        return nn.softplus(raw_scale) * features @ directions


class ReIDTrainer(nn.Module):
    """The network plus its training head; only `net`'s variables ship."""

    num_classes: int

    def setup(self):
        self.net = ReIDNet()
        self.head = CosineSoftmaxHead(self.num_classes)

    def __call__(self, crops, train: bool = False):
        features = self.net(crops, train)
        return features, self.head(features)


def batch_hard_triplet(features, labels, margin):
    """Hardest positive and negative per anchor, cosine distance; mean hinge loss."""
    dist = 1.0 - features @ features.T
    same = labels[:, None] == labels[None, :]
    hardest_pos = jnp.max(jnp.where(same, dist, -jnp.inf), axis=1)
    hardest_neg = jnp.min(jnp.where(same, jnp.inf, dist), axis=1)
    return jnp.mean(jax.nn.relu(margin + hardest_pos - hardest_neg))


def augment(key, crops):
    """uint8 crops [N, H, W, 3] -> float [0, 1] with random flip, shift (+-4 px) and colour jitter."""
    n, h, w, _ = crops.shape
    k_flip, k_shift, k_gain, k_bias = jax.random.split(key, 4)
    x = crops.astype(jnp.float32) / 255.0
    flip = jax.random.bernoulli(k_flip, 0.5, (n,))
    x = jnp.where(flip[:, None, None, None], x[:, :, ::-1], x)
    padded = jnp.pad(x, ((0, 0), (4, 4), (4, 4), (0, 0)), mode="edge")
    offsets = jax.random.randint(k_shift, (n, 2), 0, 9)
    x = jax.vmap(lambda img, o: jax.lax.dynamic_slice(img, (o[0], o[1], 0), (h, w, 3)))(padded, offsets)
    gain = jax.random.uniform(k_gain, (n, 1, 1, 3), minval=0.7, maxval=1.3)
    bias = jax.random.uniform(k_bias, (n, 1, 1, 1), minval=-0.1, maxval=0.1)
    return jnp.clip(x * gain + bias, 0.0, 1.0)


def create_state(cfg: ReIDTrainConfig, num_classes: int, key) -> TrainState:
    model = ReIDTrainer(num_classes)
    variables = model.init(key, jnp.zeros((2, 128, 64, 3)), train=False)
    o = cfg.train
    tx = optax.adamw(warmup_cosine(o.learning_rate, o.warmup_steps, o.steps), weight_decay=o.weight_decay)
    return TrainState.create(apply_fn=model.apply, params=variables["params"], tx=tx,
                             batch_stats=variables["batch_stats"])


def train_step(state: TrainState, crops, labels, key, loss: str, margin: float):
    """One optimiser step on uint8 crops [N, 128, 64, 3] and labels [N] -> (state, metrics)."""
    k_aug, k_drop = jax.random.split(key)
    x = augment(k_aug, crops)

    def objective(params):
        (features, logits), updates = state.apply_fn(
            {"params": params, "batch_stats": state.batch_stats}, x, train=True,
            rngs={"dropout": k_drop}, mutable=["batch_stats"])
        if loss == "triplet":
            value = batch_hard_triplet(features, labels, margin)
        else:
            value = optax.softmax_cross_entropy_with_integer_labels(logits, labels).mean()
        accuracy = jnp.mean(jnp.argmax(logits, -1) == labels)
        return value, (updates["batch_stats"], accuracy)

    (value, (batch_stats, accuracy)), grads = jax.value_and_grad(objective, has_aux=True)(state.params)
    state = state.apply_gradients(grads=grads, batch_stats=batch_stats)
    return state, {"loss": value, "accuracy": accuracy}


_train_step = jax.jit(train_step, static_argnames=("loss", "margin"))


def sample_batch(data: IdentityCrops, seed: int, step: int, p: int, k: int) -> np.ndarray:
    """Indices of P identities x K crops (with replacement where an identity has < K)."""
    rng = np.random.default_rng([seed, step])
    ids = rng.choice(data.num_identities, size=min(p, data.num_identities), replace=False)
    out = []
    for i in ids:
        members = np.flatnonzero(data.labels == i)
        out.append(rng.choice(members, size=k, replace=len(members) < k))
    return np.concatenate(out)


def net_variables(state: TrainState) -> dict:
    """The shippable part: the network's params and batch statistics."""
    return {"params": state.params["net"], "batch_stats": state.batch_stats["net"]}


def train(cfg: ReIDTrainConfig, data: IdentityCrops, out: Path, progress=sys.stderr) -> TrainState:
    """Trains (or resumes) into `out`; returns the final state. Writes metrics as it goes."""
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config.yaml", schema.dump(cfg))
    o = cfg.train
    state = create_state(cfg, data.num_identities, jax.random.key(cfg.seed))

    def step_fn(state, step):
        idx = sample_batch(data, cfg.seed, step, o.identities_per_batch, o.crops_per_identity)
        key = jax.random.fold_in(jax.random.key(cfg.seed), step)
        return _train_step(state, jnp.asarray(data.crops[idx]), jnp.asarray(data.labels[idx]), key,
                           o.loss, o.triplet_margin)

    return run_steps(state, step_fn, o.steps, out, o.log_every, o.checkpoint_every, progress)


def training_crops(cfg: ReIDTrainConfig) -> tuple[IdentityCrops, IdentityCrops | None]:
    """The identity crops the data section names, and the held-out ones (its sequence's gt
    on `eval_frames`, when both exist) for rank-1 / mAP; None when there are none."""
    from mptjax.io import mot
    from mptjax.io.frames import open_source
    from mptjax.io.sequence import parse_frame_range
    from mptjax.training import reid_data as reid_data

    d = cfg.data
    if d.market:
        return reid_data.from_market_folder(Path(d.market)), None
    source = open_source(d.sequence, video=d.video or None)
    gt = Path(d.sequence) / "gt" / "gt.txt"
    first, last = parse_frame_range(d.frames)
    if d.tracklets:
        crops = reid_data.from_tracklets(source, mot.read_results(d.tracklets), first, last or 10**9,
                                         d.min_track_length)
    else:
        crops = reid_data.from_mot_sequence(source, gt, first, last, d.min_height,
                                            copies=d.copies, box_jitter=d.box_jitter, seed=cfg.seed)
    held_out = None
    if gt.is_file() and d.eval_frames:
        held_out = reid_data.from_mot_sequence(source, gt, *parse_frame_range(d.eval_frames), d.min_height)
    return crops, held_out


def held_out_scores(variables: dict, held_out: IdentityCrops, eval_frames: str) -> dict:
    """Rank-1 and mAP on held-out crops, queries from the first half of `eval_frames` and the
    gallery from the second (so a query never finds itself a frame away)."""
    from mptjax.eval.reid import rank1_and_map, split_by_time
    from mptjax.io.sequence import parse_frame_range

    first, last = parse_frame_range(eval_frames)
    query, gallery = split_by_time(held_out.frames, held_out.labels, (first + (last or first)) // 2 + 1)
    feats = embed_crops(variables, held_out.crops)
    rank1, mean_ap = rank1_and_map(feats[query], held_out.labels[query], feats[gallery], held_out.labels[gallery])
    return {"eval_frames": eval_frames, "rank1": rank1, "mAP": mean_ap, "queries": int(query.sum()),
            "gallery": int(gallery.sum())}


def train_and_save(cfg: ReIDTrainConfig, out: Path, progress: TextIO | None = None,
                   log: TextIO | None = None) -> dict:
    """Train (or resume) into `out` and save OUT/reid.msgpack; OUT/eval.json gets what it was
    trained on and, with held-out crops, rank-1 and mAP. `log` gets the size of the data,
    `progress` the steps. Returns that record."""
    crops, held_out = training_crops(cfg)
    if log is not None:
        print(f"{len(crops.crops)} crops of {crops.num_identities} identities", file=log)
    variables = net_variables(train(cfg, crops, out, progress=progress))
    d = cfg.data
    meta = {"trained_on": d.market or d.tracklets or f"{d.sequence} frames {d.frames}", "loss": cfg.train.loss,
            "steps": cfg.train.steps, "seed": cfg.seed}
    if held_out is not None:
        meta.update(held_out_scores(variables, held_out, d.eval_frames))
    save_half_weights(out / "reid.msgpack", variables, meta)
    write_json(out / "eval.json", meta)
    return meta
