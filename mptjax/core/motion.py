"""The motion model behind the step: the one place the jitted step learns how tracks move.

A ``MotionModel`` bundles the functions the step calls on track moments, with the shapes of
``core.kalman`` (means [S, T, 8], covariances [S, T, 3, 4], measurements (cx, cy, a, h)). A new
model (another state, another filter) is a new ``MotionModel``; the step's costs, gates and
life cycle do not change. ``CONSTANT_VELOCITY`` is Deep SORT's Kalman filter. ``MODELS`` names
them for the config (``association.motion``): a new model is its functions and one entry there.
"""

from collections.abc import Callable
from typing import NamedTuple

from mptjax.core import kalman


class MotionModel(NamedTuple):
    """What the step needs of a motion model (each pure and jittable)."""

    initiate: Callable          # (measurement [..., 4], noise) -> (mean, cov)
    predict: Callable           # (mean, cov, mask [S, T], frames [S] or None, noise) -> (mean, cov)
    warp: Callable              # (mean, cov, transform [S, 2, 3], mask [S, T]) -> (mean, cov)
    update: Callable            # (mean, cov, measurement [..., 4], mask, noise) -> (mean, cov)
    gating_distance: Callable   # (mean, cov, measurements [..., D, 4], noise, only_position) -> [..., T, D]
    extrapolate: Callable       # (mean [S, T, 8], offsets [S, J]) -> (cx, cy, a, h) [S, T, J, 4]


CONSTANT_VELOCITY = MotionModel(kalman.initiate, kalman.predict_frames, kalman.warp, kalman.update,
                                kalman.gating_distance, kalman.extrapolate)

MODELS = {"constant_velocity": CONSTANT_VELOCITY}
