"""OC-SORT's direction consistency: a cost term with per-track state.

A track keeps its last ``DELTA`` observed box centres and the unit direction it moved in between
the oldest of them and its newest (``velocity``; zero before its second observation). A
detection costs ``angle / pi`` in [0, 1]: the angle between that direction and the one from the
track's oldest kept centre to the detection's. Two people who cross keep their directions while
their boxes merge and part, where a Kalman filter fed the merged box has lost its velocity.

Differences from OC-SORT (its ``associate``): the kept centres are the last ``DELTA``
observations, not those of the last ``DELTA`` frames (the same while a track is seen every
frame; after a gap OC-SORT falls back to the last observation, this to the oldest of the last
three); the angle is not multiplied by the detection's score; the cost is ``angle / pi`` rather
than ``-(pi / 2 - angle) / pi``, the same up to a constant; a track without a direction costs
0.5 against every detection (OC-SORT's 0: no contribution). Centres move with the camera
(``warp``), which OC-SORT does not model.
"""

from typing import NamedTuple

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

DELTA = 3   # centres kept per track (OC-SORT's delta_t)


class Direction(NamedTuple):
    """Per-track state [S, T, ...]."""

    centres: Array    # [S, T, DELTA, 2] px, oldest first; the last ``count`` are observations
    count: Array      # [S, T] int32 observations kept (<= DELTA)
    velocity: Array   # [S, T, 2] unit direction of motion (zero: none yet)


def init(num_streams: int, capacity: int, sizes=None) -> Direction:
    """Free slots: nothing observed."""
    s, t = num_streams, capacity
    return Direction(jnp.zeros((s, t, DELTA, 2), jnp.float32), jnp.zeros((s, t), jnp.int32),
                     jnp.zeros((s, t, 2), jnp.float32))


def _centre(tlwh: ArrayLike) -> Array:
    return tlwh[..., :2] + tlwh[..., 2:4] / 2


def _unit(v: Array) -> Array:
    """v [..., 2] / its norm (OC-SORT's + 1e-6: a zero vector stays zero)."""
    return v / (jnp.linalg.norm(v, axis=-1, keepdims=True) + 1e-6)


def _oldest(state: Direction) -> Array:
    """[S, T, 2] the oldest kept centre (anything for slots with none)."""
    index = jnp.clip(DELTA - state.count, 0, DELTA - 1)
    return jnp.take_along_axis(state.centres, index[..., None, None], axis=2)[..., 0, :]


def update(state: Direction, seen, p=None) -> Direction:
    """Observe the boxes of the slots ``seen`` (``core.terms.Seen``) matched; those it started
    begin afresh from theirs."""
    matched, started = seen.matched, seen.started
    centre = _centre(seen.tlwh)
    moved = jnp.where((matched & (state.count > 0))[..., None], _unit(centre - _oldest(state)), state.velocity)
    shifted = jnp.concatenate([state.centres[..., 1:, :], centre[..., None, :]], axis=2)
    centres = jnp.where((matched | started)[..., None, None], shifted, state.centres)
    count = jnp.where(started, 1, jnp.where(matched, jnp.minimum(state.count + 1, DELTA), state.count))
    return Direction(centres, count, jnp.where(started[..., None], 0.0, moved))


def warp(state: Direction, transform: ArrayLike) -> Direction:
    """Move the kept centres by the camera's motion transform [S, 2, 3] (previous frame's
    pixels to this frame's) and turn the directions with it."""
    linear, shift = transform[:, None, :, :2], transform[:, None, :, 2]
    centres = jnp.einsum("stij,stkj->stki", linear, state.centres) + shift[:, :, None, :]
    velocity = _unit(jnp.einsum("stij,stj->sti", linear, state.velocity))
    return state._replace(centres=centres, velocity=velocity)


def cost(state: Direction, det_tlwh: ArrayLike) -> Array:
    """[S, T, D] in [0, 1]: the angle between each track's direction and the one from its
    oldest kept centre to each detection's centre (det_tlwh [S, D, 4] px), over pi."""
    towards = _unit(_centre(det_tlwh)[:, None, :, :] - _oldest(state)[:, :, None, :])   # [S, T, D, 2]
    cos = jnp.clip(jnp.sum(state.velocity[:, :, None, :] * towards, axis=-1), -1.0, 1.0)
    return jnp.arccos(cos) / jnp.pi
