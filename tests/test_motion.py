"""A motion model registered from outside the package: its own state shape and numbers,
tracked on both loops (the seam ``core.motion.MODELS`` promises: its functions and one entry)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mptjax import config
from mptjax.core.boxes import tlwh_to_xyah, xyah_to_tlwh
from mptjax.core.motion import MODELS, MotionModel
from mptjax.io import mot
from mptjax.io.sequence import MotSequence
from mptjax.runs.batch import track_sequences


@dataclasses.dataclass(frozen=True)
class StillNoise:
    """The toy's own numbers (a pytree): the spread of a box, as a fraction of its height."""

    spread: float
    jitter: float


jax.tree_util.register_dataclass(StillNoise, data_fields=["spread", "jitter"], meta_fields=[])


def _variances(x, p):
    """Measurement-sized variances [..., 4] of a box (cx, cy, a, h): (spread h)^2, aspect 0.1^2."""
    std = p.spread * jnp.maximum(x[..., 3], 1.0)
    return jnp.stack([std, std, jnp.full_like(std, 0.1), std], -1) ** 2


def constant_position() -> MotionModel:
    """A toy filter that believes people stand still: state (cx, cy, a, h) [S, T, 4] with one
    variance per axis [S, T, 4], a random walk between frames."""
    def empty(shape):
        return jnp.zeros(shape + (4,), jnp.float32), jnp.ones(shape + (4,), jnp.float32)

    def initiate(z, p):
        return z, 4 * _variances(z, p)

    def predict(mean, cov, mask, frames, p):
        steps = 1.0 if frames is None else frames[:, None, None]
        return mean, jnp.where(mask[..., None], cov + steps * _variances(mean, p), cov)

    def update(mean, cov, z, mask, p):
        r = _variances(mean, p) + p.jitter
        gain = cov / (cov + r)
        return (jnp.where(mask[..., None], mean + gain * (z - mean), mean),
                jnp.where(mask[..., None], cov * r / (cov + r), cov))

    def gating_distance(mean, cov, z, p, only_position=False):
        s = cov + _variances(mean, p) + p.jitter
        axes = 2 if only_position else 4
        return sum((z[..., None, :, i] - mean[..., :, None, i]) ** 2 / s[..., :, None, i] for i in range(axes))

    def extrapolate(mean, offsets):
        return jnp.broadcast_to(mean[..., None, :4], mean.shape[:2] + (offsets.shape[1], 4))

    def params(association):    # its numbers, from the association's: the config tunes them
        return StillNoise(association.kalman.std_weight_position, association.kalman.jitter)

    return MotionModel(tlwh_to_xyah, xyah_to_tlwh, empty, initiate, predict,
                       lambda mean, cov, transform, mask: (mean, cov), update, gating_distance, extrapolate,
                       params)


@pytest.fixture
def toy_model(monkeypatch):
    monkeypatch.setitem(MODELS, "constant_position", constant_position())
    return "constant_position"


def _walkers():
    """Two people 150 px apart walking 2 px a frame, missed every 7th frame, 40 frames."""
    frames = [k for k in range(1, 41) if k % 7]
    tlwh = [[100.0 + 2 * k + 150 * p, 100.0, 40.0, 100.0] for k in frames for p in range(2)]
    table = mot.Detections(np.repeat(frames, 2), np.array(tlwh), np.full(len(tlwh), 0.9), None)
    return MotSequence("walkers", mot.SeqInfo("walkers", 30.0, 40), table, None, 1, 40)


def test_a_motion_model_from_outside_tracks_on_both_loops(toy_model):
    rows = {}
    for loop in ("host", "device"):
        cfg = config.load(None, [f"association.motion={toy_model}", f"tracker.loop={loop}"])
        rows[loop] = track_sequences([_walkers()], cfg, progress=None)[0]["walkers"]
    np.testing.assert_array_equal(rows["host"], rows["device"])
    assert len(set(rows["host"][:, 1])) == 2 and len(rows["host"]) == 2 * 40     # gaps filled
    # the toy's state really is its own: 4 numbers a slot, not the Kalman filter's 8
    from mptjax.core.state import empty_state

    state = empty_state(1, 3, motion=toy_model)
    assert state.mean.shape == (1, 3, 4) and state.cov.shape == (1, 3, 4)


def test_an_unknown_motion_model_is_a_config_error():
    with pytest.raises(config.ConfigError, match="association.motion"):
        config.load(None, ["association.motion=constant_jerk"])


def test_the_model_takes_its_own_numbers_from_the_config(monkeypatch):
    """The toy's ``params`` makes its StillNoise from association.kalman: a spread too small for
    walkers moving 2 px a frame breaks their tracks (the gate refuses every step). (A name of
    its own: the jitted halves are traced once per model name.)"""
    seen, model = [], constant_position()
    monkeypatch.setitem(MODELS, "constant_position_seen",
                        model._replace(params=lambda a: seen.append(a) or model.params(a)))
    tight = config.load(None, ["association.motion=constant_position_seen",
                               "association.kalman.std_weight_position=0.0005"])
    rows = track_sequences([_walkers()], tight, progress=None)[0]["walkers"]
    assert seen and isinstance(model.params(seen[0]), StillNoise)
    assert len(set(rows[:, 1])) > 2          # the same walkers, many short tracks
