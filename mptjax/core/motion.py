"""The motion model behind the step: the one place the jitted step learns how tracks move.

A ``MotionModel`` bundles the functions the step calls on track moments, the two that turn
boxes (tlwh px) into its measurements and its means back into boxes, the one that makes
the moments of free slots (``init``) and the one that picks its numbers from the association's
(``params``): the model owns the shape of its state (``core.kalman``'s: means [S, T, 8],
covariances [S, T, 3, 4]; another model's may differ), which ``core.state`` asks it for, and
the pytree of numbers its functions take (``core.kalman.KalmanParams``, the config's
``association.kalman``, for the Kalman filters; another model's may differ). A
new model (another state, another filter) is a new ``MotionModel``; the step's costs, gates and
life cycle do not change. ``MODELS`` names them for the config (``association.motion``): a new
model is its functions and one entry there, from inside the package or out.

  constant_velocity       Deep SORT's filter on (cx, cy, a, h): the aspect ratio is a state
                          with small fixed noise, so a box whose width changes fast (cut by
                          the image border, a person turning) is followed slowly.
  constant_velocity_xywh  BoT-SORT's filter on (cx, cy, w, h): width and height each their
                          own state, noise scaled by the width for cx, w and by the height for
                          cy, h.
"""

from collections.abc import Callable
from functools import partial
from operator import attrgetter
from typing import NamedTuple

from mptjax.core import kalman
from mptjax.core.boxes import cxywh_to_tlwh, tlwh_to_cxywh, tlwh_to_xyah, xyah_to_tlwh


class MotionModel(NamedTuple):
    """What the step needs of a motion model (each pure and jittable)."""

    measure: Callable           # boxes tlwh [..., 4] -> measurements [..., 4]
    box: Callable               # means' first four [..., 4] (or measurements) -> boxes tlwh [..., 4]
    init: Callable              # (S, T) -> (mean, cov) of T free slots: the state's shapes, well-posed
    initiate: Callable          # (measurement [..., 4], noise) -> (mean, cov)
    predict: Callable           # (mean, cov, mask [S, T], frames [S] or None, noise) -> (mean, cov)
    warp: Callable              # (mean, cov, transform [S, 2, 3], mask [S, T]) -> (mean, cov)
    update: Callable            # (mean, cov, measurement [..., 4], mask, noise) -> (mean, cov)
    gating_distance: Callable   # (mean, cov, measurements [..., D, 4], noise, only_position) -> [..., T, D]
    extrapolate: Callable       # (mean [S, T, 8], offsets [S, J]) -> measurements [S, T, J, 4]
    params: Callable = attrgetter("kalman")   # AssociationParams -> the numbers (a pytree) passed as noise


def constant_velocity(box: str) -> MotionModel:
    """``core.kalman``'s filter in the box layout ``box`` ("xyah" or "xywh")."""
    measure, to_tlwh = {"xyah": (tlwh_to_xyah, xyah_to_tlwh), "xywh": (tlwh_to_cxywh, cxywh_to_tlwh)}[box]
    return MotionModel(measure, to_tlwh, kalman.empty, partial(kalman.initiate, box=box),
                       partial(kalman.predict_frames, box=box), partial(kalman.warp, box=box),
                       partial(kalman.update, box=box), partial(kalman.gating_distance, box=box),
                       kalman.extrapolate)


MODELS = {"constant_velocity": constant_velocity("xyah"), "constant_velocity_xywh": constant_velocity("xywh")}
