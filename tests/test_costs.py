"""Cost terms, fusion, gating and the jitted predict-and-cost step."""

import jax.numpy as jnp
import numpy as np

from mptjax.core import association, costs
from mptjax.core.association import AssociationParams, Detections, Switches
from mptjax.core.boxes import iou_matrix, tlwh_to_xyah, xyah_to_tlwh
from mptjax.core.state import empty_state


def test_iou_matrix_hand_values():
    a = jnp.array([[0.0, 0.0, 10.0, 10.0], [0.0, 0.0, 0.0, 0.0]])
    b = jnp.array([[0.0, 0.0, 10.0, 10.0], [5.0, 0.0, 10.0, 10.0], [20.0, 20.0, 5.0, 5.0]])
    iou = np.asarray(iou_matrix(a, b))
    np.testing.assert_allclose(iou[0], [1.0, 50 / 150, 0.0], rtol=1e-6)
    np.testing.assert_array_equal(iou[1], [0.0, 0.0, 0.0])   # no area: 0, not NaN


def test_box_format_round_trip():
    tlwh = jnp.array([[10.0, 20.0, 30.0, 60.0]])
    np.testing.assert_allclose(xyah_to_tlwh(tlwh_to_xyah(tlwh)), tlwh, rtol=1e-6)
    np.testing.assert_allclose(tlwh_to_xyah(tlwh), [[25.0, 50.0, 0.5, 60.0]])


def test_appearance_cost_is_min_over_gallery():
    gallery = jnp.array([[[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]])     # [T=1, B=3, F=2]
    mask = jnp.array([[True, True, False]])
    feats = jnp.array([[0.6, 0.8], [-1.0, 0.0]])
    cost = np.asarray(costs.appearance_cost(gallery, mask, feats))
    np.testing.assert_allclose(cost, [[1 - 0.8, 1.0]], rtol=1e-6)
    empty = costs.appearance_cost(gallery, jnp.zeros((1, 3), bool), feats)
    np.testing.assert_array_equal(empty, [[1.0, 1.0]])


def test_fused_cost_is_weighted_sum_and_gate_is_finite():
    a, b = jnp.array([[0.2, 0.4]]), jnp.array([[0.5, 0.1]])
    fused = costs.fuse({"a": a, "b": b}, {"a": 2.0, "b": 0.5})
    np.testing.assert_allclose(fused, 2 * a + 0.5 * b)
    gated = np.asarray(costs.gate(fused, jnp.array([[True, False]])))
    assert gated[0, 1] == costs.INFEASIBLE and np.isfinite(gated).all()


def _one_track_state(tlwh):
    from mptjax.core import kalman

    state = empty_state(1, 4)
    mean, cov = kalman.initiate(tlwh_to_xyah(jnp.asarray(tlwh, jnp.float32)))
    return state.replace(mean=state.mean.at[0, 0].set(mean), cov=state.cov.at[0, 0].set(cov))


def test_predict_and_cost_gates_far_pairs_and_padding():
    state = _one_track_state([100.0, 100.0, 40.0, 100.0])
    valid = np.array([[True, False, False, False]])
    dets = np.zeros((1, 4, 4), np.float32)
    dets[0, 0] = [102, 101, 40, 100]      # near the track
    dets[0, 1] = [400, 100, 40, 100]      # far away: outside the Mahalanobis gate
    det_mask = np.array([[True, True, False, False]])
    _, cascade, iou_stage = association.predict_and_cost(state, valid,
                                                  Detections(dets, det_mask, np.zeros((1, 4, 0), np.float32)),
                                                  AssociationParams(), Switches.of(AssociationParams()))
    cascade, iou_stage = np.asarray(cascade), np.asarray(iou_stage)
    assert cascade[0, 0, 0] < 1.0
    assert cascade[0, 0, 1] == costs.INFEASIBLE
    assert (cascade[0, 1:] == costs.INFEASIBLE).all()      # padded tracks
    assert (cascade[0, :, 2:] == costs.INFEASIBLE).all()   # padded detections
    assert iou_stage[0, 0, 0] < 0.2 and iou_stage[0, 0, 1] == costs.INFEASIBLE


def test_cascade_cost_equals_weighted_terms():
    state = _one_track_state([100.0, 100.0, 40.0, 100.0])
    valid = np.array([[True, False, False, False]])
    dets = np.array([[[104, 102, 40, 100]]], np.float32)
    params = AssociationParams(weight_motion=0.3, weight_iou=2.0)
    pred, cascade, iou_stage = association.predict_and_cost(state, valid, Detections(dets, np.ones((1, 1), bool)),
                                                     params, Switches.of(params))
    from mptjax.core import kalman

    d2 = kalman.gating_distance(pred.mean, pred.cov, tlwh_to_xyah(jnp.asarray(dets)))
    expected = 0.3 * d2[0, 0, 0] / params.gating_threshold + 2.0 * iou_stage[0, 0, 0]
    np.testing.assert_allclose(cascade[0, 0, 0], expected, rtol=1e-5)


def test_score_fusion_costs_one_minus_iou_times_the_score_and_gates_on_the_iou():
    state = _one_track_state([100.0, 100.0, 40.0, 100.0])
    valid = np.array([[True, False, False, False]])
    dets = np.zeros((1, 4, 4), np.float32)
    dets[0, :2] = [[100, 100, 40, 100], [100, 100, 40, 100]]     # the same box, scored 0.9 and 0.3
    det_mask = np.array([[True, True, False, False]])
    scores = np.array([[0.9, 0.3, 0.0, 0.0]], np.float32)
    fused = AssociationParams(fuse_score=True, weight_motion=0.0)
    _, cascade, iou_stage = association.predict_and_cost(state, valid, Detections(dets, det_mask, scores=scores),
                                                  fused, Switches.of(fused))
    plain_params = AssociationParams(weight_motion=0.0)
    _, plain, _ = association.predict_and_cost(state, valid, Detections(dets, det_mask), plain_params,
                                        Switches.of(plain_params))
    iou = 1.0 - np.asarray(plain)[0, 0, :2]
    np.testing.assert_allclose(np.asarray(cascade)[0, 0, :2], 1.0 - iou * [0.9, 0.3], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(iou_stage)[0, 0, :2], 1.0 - iou * [0.9, 0.3], rtol=1e-5)
    assert iou[0] > 0.9             # gated on the IoU itself: a low score keeps the pair feasible
