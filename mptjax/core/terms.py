"""The cascade's cost terms as a menu: each term one function with its weight and its gate.

``core.association.predict_and_cost`` fuses the terms the association switches on (``TERMS``, in
order: cost = sum of weight * term) and gates by those whose gate applies. A new term is a
function ``(pairs, params) -> [S, T, D]`` and one ``Term`` in ``TERMS``; its numbers go in
``core.association.AssociationParams``. Which terms are computed is static (``core.association.Switches``),
decided by ``on``: a number of 0 switches its computation off.

A term may keep per-track state (optax's protocol: each part owns its state, the step only
carries it): its ``TermState``'s ``init`` makes the free slots' state, ``update`` folds in what
each slot was matched to or started from (``Seen``), ``warp`` moves it with the camera. The
track state carries it under the term's ``keeps`` name (``TrackState.terms``), only while a
term that keeps it is computed; terms may share one (the hand-made cues share the running
cues). Its cost reads it as ``pairs.kept(name)``. Deep SORT's gallery, the running cues and
OC-SORT's direction are such states.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from jax import Array

from mptjax.core import costs, cues, direction, gallery


def on(number: float) -> bool:
    """The switch rule, everywhere: a weight, gate or threshold of 0 switches its computation off."""
    return number > 0


class StateSizes(NamedTuple):
    """The sizes a term's state may need that no parameter gives: the tracker's."""

    budget: int = 0         # B, gallery rows per track (0: no gallery)
    feature_dim: int = 0    # F, re-ID feature size (0: none)
    cue_dim: int = 0        # C, hand-made cue vector size (0: none)


class Pairs(NamedTuple):
    """What a term may look at: the predicted tracks [S, T] against the detections [S, D]."""

    state: Any                 # ``core.state.TrackState``, predicted
    det_tlwh: Array            # [S, D, 4] px
    d2: Array                  # [S, T, D] squared Mahalanobis distance (the motion model's)
    iou_cost: Array            # [S, T, D] 1 - IoU with the predicted box
    embedding: Array           # [S, D, F] unit re-ID features (F may be 0)
    det_cues: Array            # [S, D, C] hand-made cues (C may be 0)
    iou_gated: Array | None    # [S, T] bool: the tracks the IoU gate applies to (None: all)
    det_scores: Array | None = None   # [S, D] detection scores, where the IoU term fuses them (else None)

    def kept(self, name: str) -> Any:
        """The per-track state kept under ``name`` (``Term.keeps``)."""
        return self.state.terms[name]


class Seen(NamedTuple):
    """What the tracks [S, T] were corrected with, for the terms' ``update``; a slot's rows are
    its detection's where it was matched or started (anything elsewhere)."""

    tlwh: Array             # [S, T, 4] px: the box
    embedding: Array        # [S, T, F] its unit re-ID feature (F may be 0)
    cues: Array             # [S, T, C] its hand-made cues (C may be 0)
    matched: Array          # [S, T] bool: slots matched (updated)
    started: Array          # [S, T] bool: slots a new track started in (their state begins afresh)


class TermState(NamedTuple):
    """A term's per-track state: each function pure and jittable, the state a pytree of
    [S, T, ...] arrays."""

    init: Callable                                       # (S, T, StateSizes) -> T free slots' state,
                                                         #   or None (nothing to keep: term skipped)
    update: Callable                                     # (state, Seen, params) -> state
    warp: Callable = lambda state, transform: state      # (state, camera motion [S, 2, 3]) -> state


@dataclass(frozen=True)
class Term:
    """One cost term: ``cost`` [S, T, D], its ``weight`` in the fused cost, the pairs its gate
    ``allows`` (given the term), and, from the association's numbers, whether it is computed
    and whether its gate applies (static). ``state``: its per-track state, if any, kept under
    ``keeps`` (default: its name); without it (``init`` gave None) the term is skipped."""

    name: str
    cost: Callable[[Pairs, Any], Array]
    weight: Callable[[Any], Any]
    allows: Callable[[Array, Pairs, Any], Array]
    computed: Callable[[Any], bool] = lambda p: True
    gated: Callable[[Any], bool] = lambda p: True
    state: TermState | None = None
    keeps: str | None = None

    def __post_init__(self):
        if self.state is not None and self.keeps is None:
            object.__setattr__(self, "keeps", self.name)

    def available(self, pairs: Pairs) -> bool:
        return self.keeps is None or self.keeps in pairs.state.terms


def _iou_allows(term, pairs, p):
    """IoU with the predicted box > min_iou, for the tracks the gate applies to."""
    near = pairs.iou_cost < 1.0 - p.min_iou                # the IoU itself, fused with scores or not
    return near if pairs.iou_gated is None else near | ~pairs.iou_gated[..., None]


RUNNING_CUES = TermState(cues.init_running, cues.update_running)


def _cue(name: str) -> Term:
    """The hand-made cue ``name`` of ``core.cues``, with its ``CueTerm`` (weight, gate)."""
    setting = lambda p: getattr(p.cues, name)
    return Term(name, lambda pairs, p: cues.COSTS[name](pairs.kept("cues"), pairs.det_cues),
                lambda p: setting(p).weight, lambda term, pairs, p: term <= setting(p).gate,
                computed=lambda p: setting(p).used, gated=lambda p: on(setting(p).gate),
                state=RUNNING_CUES, keeps="cues")


TERMS: tuple[Term, ...] = (
    # squared Mahalanobis distance, scaled so that its gate sits at 1
    Term("motion", lambda pairs, p: costs.motion_cost(pairs.d2, p.gating_threshold), lambda p: p.weight_motion,
         lambda term, pairs, p: pairs.d2 <= p.gating_threshold),
    # 1 - IoU with the predicted box (x the detection's score, with ``fuse_score``)
    Term("iou", lambda pairs, p: costs.score_fused(pairs.iou_cost, pairs.det_scores), lambda p: p.weight_iou,
         _iou_allows, gated=lambda p: on(p.min_iou)),
    # smallest cosine distance to the track's gallery of re-ID features
    Term("appearance", lambda pairs, p: gallery.cost(pairs.kept("gallery"), pairs.embedding),
         lambda p: p.weight_appearance, lambda term, pairs, p: term <= p.max_appearance_distance,
         computed=lambda p: on(p.weight_appearance),
         state=TermState(gallery.init, gallery.update), keeps="gallery"),
    *(_cue(name) for name in cues.COST_NAMES),
    # OC-SORT's direction consistency: the angle to the track's own direction of motion, over pi
    Term("direction", lambda pairs, p: direction.cost(pairs.kept("direction"), pairs.det_tlwh),
         lambda p: p.weight_direction, lambda term, pairs, p: term <= 1.0, computed=lambda p: on(p.weight_direction),
         gated=lambda p: False, state=TermState(direction.init, direction.update, direction.warp)),
)
BY_NAME = {term.name: term for term in TERMS}


def kept_states(names: tuple[str, ...]) -> dict[str, TermState]:
    """{keeps name: its TermState} of the terms ``names`` that keep per-track state."""
    return {BY_NAME[n].keeps: BY_NAME[n].state for n in names if BY_NAME[n].state is not None}


def fused_and_gated(pairs: Pairs, p, computed: tuple[str, ...], gated: tuple[str, ...],
                    allowed: Array) -> tuple[Array, dict]:
    """The weighted sum of the ``computed`` terms, INFEASIBLE where ``allowed`` [S, T, D] or
    a ``gated`` term's gate says no. Returns (cascade cost [S, T, D], {name: term})."""
    terms, weights = {}, {}
    for term in TERMS:
        if term.name in computed and term.available(pairs):
            terms[term.name], weights[term.name] = term.cost(pairs, p), term.weight(p)
            if term.name in gated:
                allowed = allowed & term.allows(terms[term.name], pairs, p)
    return costs.gate(costs.fuse(terms, weights), allowed), terms
