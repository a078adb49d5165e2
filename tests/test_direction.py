"""Cost terms with per-track state (``core.terms.TermState``): OC-SORT's direction term by hand,
through the tracker on both loops, and a stateful term registered from outside the package."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from mptjax import config
from mptjax.core import direction, terms
from mptjax.core.association import AssociationParams, Switches
from mptjax.tracker import Tracker


def _seen(tlwh, matched=True, started=False):
    t, nothing = len(tlwh), jnp.zeros((1, len(tlwh), 0), jnp.float32)
    return terms.Seen(jnp.asarray([tlwh], jnp.float32), nothing, nothing, jnp.full((1, t), matched),
                      jnp.full((1, t), started))


def _walked(xs):
    """One slot started at x = xs[0] (a 20x40 box at y 0) and matched at the others."""
    state = direction.update(direction.init(1, 1, terms.StateSizes()), _seen([[xs[0], 0.0, 20.0, 40.0]], False, True))
    for x in xs[1:]:
        state = direction.update(state, _seen([[x, 0.0, 20.0, 40.0]]))
    return state


def test_the_direction_is_from_the_oldest_kept_centre_to_the_newest():
    state = _walked([0.0])
    np.testing.assert_array_equal(state.velocity, [[[0.0, 0.0]]])          # one observation: none
    state = _walked([0.0, 3.0, 6.0, 9.0, 12.0])
    assert int(state.count[0, 0]) == direction.DELTA
    np.testing.assert_allclose(state.velocity, [[[1.0, 0.0]]], atol=1e-6)
    np.testing.assert_allclose(state.centres[0, 0, :, 0], [16.0, 19.0, 22.0])   # the last three centres
    restarted = direction.update(state, _seen([[100.0, 0.0, 20.0, 40.0]], False, True))
    assert int(restarted.count[0, 0]) == 1 and not restarted.velocity.any()


def test_the_cost_is_the_angle_over_pi():
    state = _walked([0.0, 3.0, 6.0, 9.0])          # moving right; oldest kept centre x = 13
    dets = jnp.asarray([[[30.0, 0.0, 20.0, 40.0],      # ahead
                         [-30.0, 0.0, 20.0, 40.0],     # behind
                         [3.0, 50.0, 20.0, 40.0]]])    # straight below the oldest centre
    np.testing.assert_allclose(direction.cost(state, dets), [[[0.0, 1.0, 0.5]]], atol=1e-3)
    np.testing.assert_allclose(direction.cost(_walked([0.0]), dets), [[[0.5, 0.5, 0.5]]], atol=1e-6)


def test_the_kept_centres_and_the_direction_move_with_the_camera():
    state = _walked([0.0, 3.0, 6.0])
    quarter_turn = jnp.asarray([[[0.0, -1.0, 5.0], [1.0, 0.0, 0.0]]])     # x' = -y + 5, y' = x
    warped = direction.warp(state, quarter_turn)
    np.testing.assert_allclose(warped.velocity, [[[0.0, 1.0]]], atol=1e-6)
    np.testing.assert_allclose(warped.centres[0, 0, -1], [5.0 - 20.0, 16.0], atol=1e-5)


def _crossing(frames=30):
    """Two people walking right 4 px a frame, 200 px apart: S = 1 steps [D, 5]."""
    return [np.array([[50.0 + 4 * k + 200 * p, 100.0, 40.0, 100.0, 0.9] for p in range(2)]) for k in range(frames)]


def test_the_tracker_carries_a_terms_state_only_while_the_term_is_on():
    assert Tracker().state.terms == {}
    on = AssociationParams(weight_direction=0.5)
    assert Switches.of(on).stateful == ("direction",)
    tracker = Tracker(association=on, capacity=1)       # grows: the term's state grows with it
    for dets in _crossing():
        tracker.step([dets])
    kept = tracker.flush().terms["direction"]
    assert tracker.capacity >= 2 and kept.velocity.shape == (1, tracker.capacity, 2)
    live = tracker.carry.slots.track_id[0] > 0
    np.testing.assert_allclose(kept.velocity[0][live], [[1.0, 0.0]] * 2, atol=1e-4)


def test_the_direction_term_agrees_on_both_loops():
    from mptjax.io import mot
    from mptjax.io.sequence import MotSequence
    from mptjax.runs.batch import track_sequences

    # two walkers in opposite directions whose paths cross, one of them missed now and then
    rows = []
    for k in range(40):
        rows.append((k + 1, [60.0 + 5 * k, 100.0, 40.0, 100.0]))
        if k % 5:
            rows.append((k + 1, [260.0 - 5 * k, 104.0, 40.0, 100.0]))
    table = mot.Detections(np.array([f for f, _ in rows]), np.array([b for _, b in rows]),
                           np.full(len(rows), 0.9), None)
    seq = MotSequence("cross", mot.SeqInfo("cross", 30.0, 40), table, None, 1, 40)
    out = {}
    for loop in ("host", "device"):
        cfg = config.load(None, ["association.weight_direction=1.0", f"tracker.loop={loop}"])
        out[loop] = track_sequences([seq], cfg, progress=None)[0]["cross"]
    np.testing.assert_array_equal(out["host"], out["device"])
    assert len(out["host"]) > 0


def test_a_stateful_term_from_outside_counts_its_tracks_matches(monkeypatch):
    """The seam: one ``Term`` with a ``TermState``, registered; no other file changes."""
    hits = terms.Term("hits", lambda pairs, p: jnp.zeros(pairs.iou_cost.shape), lambda p: 0.0,
                      lambda term, pairs, p: term <= 0.0,
                      state=terms.TermState(lambda s, t, sizes: jnp.zeros((s, t), jnp.int32),
                                            lambda kept, seen, p: jnp.where(seen.started, 1, kept + seen.matched)))
    monkeypatch.setattr(terms, "TERMS", terms.TERMS + (hits,))
    monkeypatch.setitem(terms.BY_NAME, "hits", hits)
    switches = Switches.of(AssociationParams())
    assert "hits" in switches.stateful
    tracker = Tracker()
    assert tracker.program.switches == switches
    steps = _crossing(12)
    for dets in steps:
        tracker.step([dets])
    counted = np.asarray(tracker.flush().terms["hits"][0])
    live = tracker.carry.slots.track_id[0] > 0
    np.testing.assert_array_equal(counted[live], [len(steps)] * 2)
    # the device-resident loop carries it the same way
    from mptjax.tracker import resident

    ran = resident.run(Tracker().program, [([dets], None, None, None) for dets in steps], chunk=8)
    assert ran.steps == len(steps)
    np.testing.assert_array_equal(np.asarray(ran.tracker.flush().terms["hits"][0])[live], counted[live])


def test_a_negative_direction_weight_is_a_config_error():
    with pytest.raises(config.ConfigError, match="weight_"):
        config.load(None, ["association.weight_direction=-1"])
    assert dataclasses.asdict(config.Config().association)["weight_direction"] == 0.0
