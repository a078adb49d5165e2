"""The association's settings and the two jitted halves of a frame around the assignment.

``predict_and_cost``: Kalman-predict every live track and build the gated cost matrices.
``correct``: Kalman-update matched tracks, start new tracks, append features to galleries.
(``tracker.frame.advance`` fuses the two into the tracker's one device call a frame.)

Between the two the tracker turns cost matrices into pairs (``mptjax.assign``). All take padded
arrays with a leading stream axis S, track slots T and detection slots D, and the association
in two parts: its ``Switches`` (static: which gates, cues and terms are computed) and its
numbers (traced: one value per stream, so the streams of a batch may each have their own
thresholds, weights and noise and get what they would alone).
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from functools import cache, partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from mptjax.core import costs, terms
from mptjax.core.boxes import buffered
from mptjax.core.kalman import CHI2INV95, KalmanParams
from mptjax.core.motion import MODELS
from mptjax.core.state import TrackState
from mptjax.io import exported


@dataclass(frozen=True)
class CueTerm:
    """One hand-made cue in the association: its weight in the fused cascade cost (0: not
    added) and its gate (pairs whose term exceeds it are infeasible; 0: no gate)."""

    weight: float = 0.0
    gate: float = 0.0

    @property
    def used(self) -> bool:
        return terms.on(self.weight) or terms.on(self.gate)


@dataclass(frozen=True)
class CueParams:
    """The cues of ``core.cues``, each a ``CueTerm``, and how fast the running cues follow."""

    rgb: CueTerm = field(default_factory=CueTerm)         # Bhattacharyya distance, RGB histograms
    hsv: CueTerm = field(default_factory=CueTerm)         # ... of HSV histograms
    cbtf: CueTerm = field(default_factory=CueTerm)        # RGB histograms after the brightness transfer
    colour: CueTerm = field(default_factory=CueTerm)      # dominant colour and its nearest named colour
    area: CueTerm = field(default_factory=CueTerm)        # |log area ratio| to the running area
    neighbours: CueTerm = field(default_factory=CueTerm)  # distances to the nearest people, in heights
    momentum: float = 0.8   # running cue = momentum * running + (1 - momentum) * detection


@dataclass(frozen=True)
class AssociationParams:
    """The config's ``association`` section. A pytree: its numbers are the leaves, which the
    jitted halves take as arrays (one value per stream, ``stream_values``); what it computes
    at all is their ``Switches``, its static part."""

    kalman: KalmanParams = field(default_factory=KalmanParams)
    motion: str = "constant_velocity"               # how tracks move (``core.motion.MODELS``)
    gating_threshold: float = CHI2INV95[4]   # squared Mahalanobis gate
    only_position: bool = False                     # gate on (cx, cy) alone
    weight_motion: float = 1.0                      # fused cascade cost = sum of weight * term
    weight_iou: float = 1.0
    weight_appearance: float = 0.0
    weight_direction: float = 0.0                   # OC-SORT's direction consistency (0: off)
    min_iou: float = 0.05                           # cascade gate: IoU > this (0: no gate)
    max_appearance_distance: float = 0.2            # cascade gate when features are given
    max_iou_distance: float = 0.7                   # IoU stage gate: 1 - IoU at most this
    iou_buffer: float = 0.0                         # IoUs of boxes grown by this x (w, h) a side (C-BIoU)
    iou_stage_appearance: bool = False              # also apply the appearance gate there
    fuse_score: bool = False                        # BoT-SORT: IoU terms use IoU x the detection's score
    byte_max_iou_distance: float = 0.5              # low-score stage (BYTE): 1 - IoU at most this
    unmatched_cost: float = 2.1                     # first stage: a track and a detection left unmatched
                                                    # cost this (lapjv's cost_limit; 0: the most pairs)
    stale_cost: float = 0.5                         # first stage: a track's pairs cost this x the part of
                                                    # its life (max_age) spent unmatched more (0: off)
    cues: CueParams = field(default_factory=CueParams)


# ``correct``'s matched index for a slot whose stream had no frame at that step (-1: it had one,
# and the slot no detection).
NOT_STEPPED = -2


def _register(cls, meta=()):
    """Make cls a pytree: its numbers are leaves (traced in the jitted halves), ``meta`` static."""
    jax.tree_util.register_dataclass(cls, data_fields=[f.name for f in fields(cls) if f.name not in meta],
                                     meta_fields=list(meta))


_register(CueTerm)
_register(CueParams)
_register(AssociationParams, meta=("motion", "only_position", "iou_stage_appearance", "fuse_score"))


@dataclass(frozen=True)
class Switches:
    """What the association computes, as opposed to the numbers it computes with: the static
    part of the jitted halves (a compile-cache key). The streams of one batch share it; every
    number of ``AssociationParams`` may differ between them."""

    motion: str = "constant_velocity"            # the motion model (``core.motion.MODELS``)
    only_position: bool = False
    iou_stage_appearance: bool = False
    fuse_score: bool = False
    terms: tuple[str, ...] = ("motion", "iou")   # the cost terms computed (``core.terms.TERMS``)
    gates: tuple[str, ...] = ("motion", "iou")   # those whose gate applies

    @classmethod
    def of(cls, params: AssociationParams) -> "Switches":
        computed = tuple(t.name for t in terms.TERMS if t.computed(params))
        return cls(params.motion, params.only_position, params.iou_stage_appearance, params.fuse_score, computed,
                   tuple(name for name in computed if terms.BY_NAME[name].gated(params)))

    @property
    def cues(self) -> tuple[str, ...]:
        """The hand-made cues computed (``core.cues``): the tracker is fed them."""
        return tuple(name for name in self.terms if terms.BY_NAME[name].keeps == "cues")

    @property
    def stateful(self) -> tuple[str, ...]:
        """The terms computed that keep per-track state (``core.terms.TermState``)."""
        return tuple(name for name in self.terms if terms.BY_NAME[name].state is not None)

    @property
    def reid(self) -> bool:
        """Whether re-ID features are compared: the tracker is fed them."""
        return "appearance" in self.terms


def shared_switches(params: Sequence[AssociationParams]) -> Switches:
    """The ``Switches`` of every stream's params; ValueError naming them where they differ
    (a number that turns a term or its gate on or off: such streams cannot share a batch)."""
    switches = [Switches.of(p) for p in params]
    differing = []
    for f in fields(Switches):
        values = {getattr(s, f.name) for s in switches}
        if len(values) > 1:
            named = set.union(*map(set, values)) - set.intersection(*map(set, values)) \
                if isinstance(next(iter(values)), tuple) else ()
            differing.append(f.name + (f" ({', '.join(sorted(named))})" if named else ""))
    if differing:
        raise ValueError("the streams of one batch must agree on what the association computes; "
                         f"they differ in: {'; '.join(differing)} (a weight or gate > 0 turns its term or "
                         "gate on: min_iou the IoU gate, a cue's weight or gate the cue, weight_appearance "
                         "re-ID)")
    return switches[0]


def stream_values(params: Sequence[AssociationParams]) -> np.ndarray:
    """Every stream's numbers as one array [S, P] float32 (P: the leaves of
    ``AssociationParams``): what the tracker hands its bound halves (``bind``).
    The params must share their switches (``shared_switches`` checks it)."""
    return np.array([jax.tree.leaves(p) for p in params], np.float32)


def unpacked(values: ArrayLike, switches: Switches) -> AssociationParams:
    """``stream_values``' array [S, P] -> ``AssociationParams`` whose leaves are [S]."""
    like = AssociationParams(motion=switches.motion, only_position=switches.only_position,
                             iou_stage_appearance=switches.iou_stage_appearance, fuse_score=switches.fuse_score)
    return jax.tree.unflatten(jax.tree.structure(like), [values[:, i] for i in range(values.shape[1])])


def _lifted(values, ndim: int):
    """values' leaves (scalars, or [S] per stream) shaped to broadcast against [S, ...]
    arrays of ``ndim`` axes: [S] -> [S, 1, ..., 1]."""
    return jax.tree.map(lambda v: jnp.reshape(v, jnp.shape(v) + (1,) * (ndim - 1)) if jnp.ndim(v) else v,
                        values)


class Detections(NamedTuple):
    """One frame's detections of S streams, padded to D, as the jitted halves read them."""

    tlwh: ArrayLike                    # [S, D, 4] px
    mask: ArrayLike                    # [S, D] bool: real detections (the rest is padding)
    features: ArrayLike | None = None  # [S, D, F + C]: re-ID features (F may be 0) then cues
                                       #   (C = ``state.sizes.cue_dim``, may be 0); None: neither
    scores: ArrayLike | None = None    # [S, D]: scores, where the IoU terms fuse them (``fuse_score``)


@partial(jax.jit, static_argnames="switches")
def predict_and_cost(state: TrackState, valid: ArrayLike, dets: Detections, values: AssociationParams,
                     switches: Switches, frames: ArrayLike | None = None, warps: ArrayLike | None = None,
                     iou_gated: ArrayLike | None = None) -> tuple[TrackState, Array, Array]:
    """Predict and cost.

    state: TrackState [S, T, ...]; valid [S, T] bool; dets: the frame's ``Detections``; values:
    the association's numbers, each one value or [S] (``stream_values``); switches: what is
    computed (``Switches.of(params)``); frames [S]: frames since each stream's last step
    (None: 1); warps [S, 2, 3]: the camera's motion since each stream's last step, previous
    frame's pixels to this frame's (None: a static camera), applied to the tracks before
    predicting; iou_gated [S, T] bool: the tracks the cascade's ``min_iou`` gate applies to
    (None: all). Returns (predicted state, cascade cost [S, T, D], IoU-stage cost [S, T, D]);
    disallowed pairs are ``costs.INFEASIBLE``.
    """
    det_tlwh, det_mask, features, det_scores = dets
    mean, cov, motion = state.mean, state.cov, MODELS[switches.motion]
    noise, p = _lifted(motion.params(values), 2), _lifted(values, 3)     # against [S, T] and [S, T, D]
    if warps is not None:
        mean, cov = motion.warp(mean, cov, warps, valid)
        kept = terms.kept_states(state.stateful)
        state = state.replace(terms={key: kept[key].warp(part, warps) for key, part in state.terms.items()})
    mean, cov = motion.predict(mean, cov, valid, frames, noise)
    state = state.replace(mean=mean, cov=cov)
    d2 = motion.gating_distance(mean, cov, motion.measure(det_tlwh), noise, switches.only_position)
    grow = _lifted(values.iou_buffer, 2)                           # [S, 1] against [S, T] boxes
    iou_cost = costs.iou_cost(buffered(motion.box(mean[..., :4]), grow), buffered(det_tlwh, grow))
    pairs = costs.pair_mask(valid, det_mask)
    embedding, det_cues = split_features(state, features, det_tlwh)
    cascade, computed = terms.fused_and_gated(
        terms.Pairs(state, det_tlwh, d2, iou_cost, embedding, det_cues, iou_gated, det_scores), p,
        switches.terms, switches.gates, pairs)
    iou_allowed = pairs & (iou_cost <= p.max_iou_distance)
    if switches.iou_stage_appearance and "appearance" in computed:
        iou_allowed &= computed["appearance"] <= p.max_appearance_distance
    return state, cascade, costs.gate(costs.score_fused(iou_cost, det_scores), iou_allowed)


def split_features(state: TrackState, features: ArrayLike | None, det_tlwh: ArrayLike) -> tuple[Array, Array]:
    """[..., D, F + C] -> (re-ID part [..., D, F], cue part [..., D, C]), sizes from the state;
    None (no features) counts as [..., D, 0]."""
    if features is None:
        features = jnp.zeros(det_tlwh.shape[:-1] + (0,), jnp.float32)
    cue_dim = state.sizes.cue_dim
    split = features.shape[-1] - cue_dim
    return features[..., :split], features[..., split:]


@partial(jax.jit, static_argnames="switches")
def correct(state: TrackState, matched_det: ArrayLike, new_det: ArrayLike, det_tlwh: ArrayLike,
            features: ArrayLike | None, values: AssociationParams, switches: Switches) -> TrackState:
    """Update matched tracks and start new ones.

    matched_det [S, T] int: detection index that updates slot t, or -1 (the track coasts: the
    motion model's ``update`` without a measurement), or ``NOT_STEPPED`` (its stream had no frame
    this step: its moments stay exactly as they are).
    new_det [S, T] int: detection index that starts a new track in slot t, or -1.
    det_tlwh [S, D, 4]; features [S, D, F + C], or None; values, switches: as
    ``predict_and_cost``'s. Returns the new TrackState.
    """
    motion = MODELS[switches.motion]
    noise = _lifted(motion.params(values), 2)
    gather = jax.vmap(lambda rows, idx: rows[jnp.maximum(idx, 0)])   # per stream: [D, k] -> [T, k]
    matched, started = matched_det >= 0, new_det >= 0

    def per_slot(where, new, old):      # [S, T] -> moments of the model's trailing shape
        return jnp.where(jnp.expand_dims(where, tuple(range(2, old.ndim))), new, old)

    measured = motion.measure(det_tlwh)
    mean, cov = motion.update(state.mean, state.cov, gather(measured, matched_det), matched, noise)
    stepped = matched_det != NOT_STEPPED
    mean, cov = per_slot(stepped, mean, state.mean), per_slot(stepped, cov, state.cov)
    init_mean, init_cov = motion.initiate(gather(measured, new_det), noise)
    mean, cov = per_slot(started, init_mean, mean), per_slot(started, init_cov, cov)
    embedding, det_cues = split_features(state, features, det_tlwh)
    source = jnp.where(started, new_det, matched_det)                       # [S, T]: what each slot saw
    seen = terms.Seen(gather(det_tlwh, source), gather(embedding, source), gather(det_cues, source),
                      matched, started)
    kept = terms.kept_states(state.stateful)
    p = _lifted(values, 3)                                                  # against [S, T, ...]
    return state.replace(mean=mean, cov=cov, terms={key: kept[key].update(part, seen, p)
                                                    for key, part in state.terms.items()})


@partial(jax.jit, static_argnames="switches")
def correct_and_box(state: TrackState, matched_det: ArrayLike, new_det: ArrayLike, det_tlwh: ArrayLike,
                    features: ArrayLike | None, values: AssociationParams,
                    switches: Switches) -> tuple[TrackState, Array]:
    """``correct``, also returning every slot's corrected box [S, T, 4] (tlwh)."""
    state = correct(state, matched_det, new_det, det_tlwh, features, values, switches)
    return state, MODELS[switches.motion].box(state.mean[..., :4])


@partial(jax.jit, static_argnames="motion")
def coast_boxes(mean: ArrayLike, offsets: ArrayLike, motion: str = "constant_velocity") -> Array:
    """Boxes tlwh [S, T, J, 4] of every track ``offsets`` [S, J] frames from its mean's time:
    the rows of frames without detections (the motion model's ``extrapolate``)."""
    model = MODELS[motion]
    return model.box(model.extrapolate(mean, offsets))


@cache
def bind(fn: Callable, switches: Switches, keep: bool = False) -> Callable:
    """fn jitted with its static ``switches`` bound, taking the association's numbers as
    ``values=`` one array [S, P] (``stream_values``): JAX then neither hashes the switches
    nor flattens the ~30 leaves of ``AssociationParams`` on every call (measured: ~30 us of
    a single stream's ~1 ms frame). keep: its traces kept across processes where XLA's cache is
    on (``exported.kept``; programs on one device)."""
    def bound(*args, values, **kwargs):
        return fn(*args, values=unpacked(values, switches), switches=switches, **kwargs)

    jitted = jax.jit(bound)
    return exported.kept(jitted, (fn.__module__, fn.__qualname__, switches)) if keep else jitted
