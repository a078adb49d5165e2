"""Appearance: the re-ID net's Table 1 shapes, crops, the hand-made cues on hand-made crops,
cue fusion in the jitted step, training (loss falls, seed-determinism, resume) and metrics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import killed_then_resumed

from mptjax.appearance.crops import extract_crops
from mptjax.appearance.reid import ReIDNet
from mptjax.core import association, cues
from mptjax.core import state as track_state
from mptjax.core.association import AssociationParams, CueParams, CueTerm, Switches
from mptjax.core.costs import INFEASIBLE
from mptjax.core.terms import StateSizes
from mptjax.eval.reid import rank1_and_map, split_by_time
from mptjax.io.half_weights import load_half_weights, save_half_weights
from mptjax.training.reid import (
    ReIDOptim,
    ReIDTrainConfig,
    net_variables,
    train,
)
from mptjax.training.reid_data import IdentityCrops


@pytest.mark.slow
def test_reid_net_follows_table_1():
    net = ReIDNet()
    x = jnp.zeros((2, 128, 64, 3))
    variables = net.init(jax.random.key(0), x)
    shapes = {}
    captured = net.apply(variables, x, capture_intermediates=True, mutable=["intermediates"])[1]
    inter = captured["intermediates"]
    for name in ("conv_1", "conv_2"):
        shapes[name] = inter[name]["__call__"][0].shape
    for i in range(4, 10):
        shapes[f"residual_{i}"] = inter[f"residual_{i}"]["__call__"][0].shape
    assert shapes["conv_1"] == shapes["conv_2"] == (2, 128, 64, 32)
    assert shapes["residual_4"] == shapes["residual_5"] == (2, 64, 32, 32)   # after max-pool /2
    assert shapes["residual_6"] == shapes["residual_7"] == (2, 32, 16, 64)
    assert shapes["residual_8"] == shapes["residual_9"] == (2, 16, 8, 128)
    assert variables["params"]["dense_10"]["kernel"].shape == (16 * 8 * 128, 128)
    assert "bn_dense" in variables["batch_stats"]


@pytest.mark.slow
def test_features_are_unit_norm():
    net = ReIDNet()
    crops = jax.random.uniform(jax.random.key(1), (5, 128, 64, 3))
    variables = net.init(jax.random.key(0), crops)
    feats = net.apply(variables, crops)
    np.testing.assert_allclose(np.linalg.norm(feats, axis=1), 1.0, atol=1e-5)


def test_crops_cover_the_box_and_survive_boxes_outside_the_frame():
    frame = np.zeros((100, 200, 3), np.uint8)
    frame[20:60, 50:70] = (0, 0, 255)   # a red (BGR) person-shaped block
    crop = np.asarray(extract_crops(frame, np.array([[50, 20, 20, 40]], np.float32)))[0]
    assert crop.shape == (128, 64, 3)
    assert crop[64, 32, 0] > 0.9 and crop[64, 32, 2] < 0.1           # RGB: red in the middle
    outside = np.asarray(extract_crops(frame, np.array([[-50, -30, 40, 80], [190, 90, 0, 0]], np.float32)))
    assert np.isfinite(outside).all() and outside.min() >= 0 and outside.max() <= 1


def _solid(rgb, n=1, size=(128, 64)):
    return jnp.broadcast_to(jnp.asarray(rgb, jnp.float32), (n, *size, 3))


def _cue_vectors(crops):
    tlwh = jnp.tile(jnp.asarray([[10.0, 10.0, 32.0, 64.0]]), (len(crops), 1))
    return cues.describe(crops, tlwh, jnp.ones(len(crops), bool))


@pytest.mark.slow
def test_histogram_and_colour_cues_tell_colours_apart():
    rng = np.random.default_rng(0)
    noise = lambda: jnp.asarray(rng.normal(0, 0.03, (1, 128, 64, 3)), jnp.float32)
    red_a, red_b = jnp.clip(_solid((0.8, 0.1, 0.1)) + noise(), 0, 1), jnp.clip(_solid((0.8, 0.1, 0.1)) + noise(), 0, 1)
    blue = jnp.clip(_solid((0.1, 0.2, 0.8)) + noise(), 0, 1)
    track = _cue_vectors(red_a)
    dets = _cue_vectors(jnp.concatenate([red_b, blue]))
    for name in ("rgb", "hsv", "cbtf", "colour"):
        same, other = np.asarray(cues.COSTS[name](track, dets))[0]
        assert same < other, name
    dominant = np.asarray(dets[:, cues.CUE_SLICES["dominant"]])
    names = list(cues.NAMED_COLOURS)
    assert [names[i] for i in np.asarray(cues.nearest_named_colour(dominant))] == ["red", "blue"]


@pytest.mark.slow
def test_cbtf_makes_a_darkened_copy_match_its_original():
    ramp = jnp.linspace(0.2, 0.9, 128)[None, :, None, None] * jnp.asarray([1.0, 0.7, 0.4])
    original = jnp.broadcast_to(ramp, (1, 128, 64, 3))
    darker = original * 0.55
    track, det = _cue_vectors(original), _cue_vectors(darker)
    plain = float(cues.histogram_cost(track, det, "rgb")[0, 0])
    transferred = float(cues.cbtf_cost(track, det)[0, 0])
    assert transferred < 0.35 * plain
    # and a different colour stays far after the transfer
    other = _cue_vectors(jnp.broadcast_to(ramp[..., ::-1], (1, 128, 64, 3)) * 0.55)
    assert float(cues.cbtf_cost(track, other)[0, 0]) > 2 * transferred


@pytest.mark.slow
def test_area_and_neighbour_cues():
    boxes = jnp.asarray([[0, 0, 20, 40], [30, 0, 20, 40], [300, 0, 20, 40]], jnp.float32)
    pattern = cues.neighbour_pattern(boxes, jnp.ones(3, bool))
    np.testing.assert_allclose(pattern[0], [30 / 40, cues.FAR, cues.FAR], rtol=1e-5)
    alone = cues.neighbour_pattern(boxes[:1], jnp.ones(1, bool))
    np.testing.assert_allclose(alone, [[cues.FAR] * 3])
    crops = _solid((0.5, 0.5, 0.5), 3)
    vectors = cues.describe(crops, boxes, jnp.ones(3, bool))
    np.testing.assert_allclose(vectors[:, cues.CUE_SLICES["area"]][:, 0], 800.0)
    bigger = vectors.at[1, cues.CUE_SLICES["area"]].set(3200.0)
    area = np.asarray(cues.area_cost(vectors[:1], bigger))[0]
    np.testing.assert_allclose(area[:2], [0.0, np.log(4.0)], atol=1e-6)


@pytest.mark.slow
def test_fused_cost_is_the_weighted_sum_of_its_terms():
    rng = np.random.default_rng(3)
    s, t, d = 1, 3, 2
    state = track_state.empty_state(s, t, StateSizes(cue_dim=cues.CUE_DIM), terms=("rgb",))
    boxes = np.array([[[100, 100, 30, 60], [108, 102, 30, 60]]], np.float32)
    track_cues = rng.uniform(0.01, 1, (s, t, cues.CUE_DIM)).astype(np.float32)
    det_cues = rng.uniform(0.01, 1, (s, d, cues.CUE_DIM)).astype(np.float32)
    state = state.replace(terms={"cues": jnp.asarray(track_cues)})
    from mptjax.core.boxes import tlwh_to_xyah

    mean = np.zeros((s, t, 8), np.float32)
    mean[..., :4] = np.asarray(tlwh_to_xyah(jnp.asarray(np.repeat(boxes[:, :1], t, axis=1))))
    state = state.replace(mean=jnp.asarray(mean))
    valid, mask = np.ones((s, t), bool), np.ones((s, d), bool)
    weights = {"rgb": 0.3, "cbtf": 0.2, "area": 0.7, "neighbours": 0.1}
    base = AssociationParams(min_iou=0.0)
    with_cues = AssociationParams(min_iou=0.0, cues=CueParams(**{k: CueTerm(weight=w) for k, w in weights.items()}))
    dets = association.Detections(boxes, mask, det_cues)
    _, plain, _ = association.predict_and_cost(state, valid, dets, base, Switches.of(base))
    _, fused, _ = association.predict_and_cost(state, valid, dets, with_cues, Switches.of(with_cues))
    terms = cues.cue_costs(state.terms["cues"], jnp.asarray(det_cues))
    expected = np.asarray(plain) + sum(w * np.asarray(terms[k]) for k, w in weights.items())
    feasible = np.asarray(plain) < INFEASIBLE
    assert feasible.any()
    np.testing.assert_allclose(np.asarray(fused)[feasible], expected[feasible], rtol=1e-5)
    # a gate turns pairs whose term exceeds it infeasible
    gated = AssociationParams(min_iou=0.0, cues=CueParams(area=CueTerm(gate=1e-9)))
    _, cost, _ = association.predict_and_cost(state, valid, dets, gated, Switches.of(gated))
    assert (np.asarray(cost)[np.asarray(terms["area"]) > 1e-9] >= INFEASIBLE).all()


def _toy_identities(n_ids=4, per_id=6):
    rng = np.random.default_rng(0)
    colours = rng.uniform(0, 255, (n_ids, 3))
    crops = np.clip(colours[:, None, None, None, :] + rng.normal(0, 20, (n_ids, per_id, 128, 64, 3)), 0, 255)
    labels = np.repeat(np.arange(n_ids), per_id)
    frames = np.tile(np.arange(1, per_id + 1), n_ids)
    return IdentityCrops(crops.reshape(-1, 128, 64, 3).astype(np.uint8), labels, frames)


@pytest.mark.slow
@pytest.mark.parametrize("loss", ["cosine_softmax", "triplet"])
def test_training_lowers_the_loss_and_is_deterministic(tmp_path, loss):
    data = _toy_identities()
    cfg = ReIDTrainConfig(train=ReIDOptim(loss=loss, steps=6, identities_per_batch=4, crops_per_identity=2,
                                          warmup_steps=1, learning_rate=3e-3, log_every=1, checkpoint_every=3))
    state = train(cfg, data, tmp_path / "a", progress=None)
    log = [__import__("json").loads(line) for line in (tmp_path / "a" / "metrics.jsonl").read_text().splitlines()]
    assert len(log) == 6
    assert np.mean([r["loss"] for r in log[-2:]]) < np.mean([r["loss"] for r in log[:2]])
    again = train(cfg, data, tmp_path / "b", progress=None)
    same = jax.tree.map(lambda a, b: bool(np.array_equal(a, b)), net_variables(state), net_variables(again))
    assert all(jax.tree.leaves(same))


@pytest.mark.slow
def test_a_resumed_run_ends_where_an_uninterrupted_one_does(tmp_path, monkeypatch):
    from mptjax.training import reid as train_module

    data = _toy_identities()
    cfg = ReIDTrainConfig(train=ReIDOptim(steps=4, identities_per_batch=4, crops_per_identity=2,
                                          warmup_steps=1, checkpoint_every=2, log_every=1))
    whole = train(cfg, data, tmp_path / "whole", progress=None)
    resumed = killed_then_resumed(monkeypatch, train_module, "_train_step",
                                  lambda: train(cfg, data, tmp_path / "resumed", progress=None))
    assert int(resumed.step) == int(whole.step) == 4
    same = jax.tree.map(lambda x, y: bool(np.array_equal(x, y)), net_variables(whole), net_variables(resumed))
    assert all(jax.tree.leaves(same))
    steps = [__import__("json").loads(line)["step"]
             for line in (tmp_path / "resumed" / "metrics.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3, 4]


@pytest.mark.slow
def test_weights_round_trip_in_half_precision(tmp_path):
    net = ReIDNet()
    crops = jax.random.uniform(jax.random.key(1), (3, 128, 64, 3))
    variables = net.init(jax.random.key(0), crops)
    save_half_weights(tmp_path / "w.msgpack", variables, {"note": "test"})
    loaded, meta = load_half_weights(tmp_path / "w.msgpack")
    assert meta == {"note": "test"}
    np.testing.assert_allclose(net.apply(loaded, crops), net.apply(variables, crops), atol=2e-3)


def test_rank1_and_map_on_a_hand_case():
    q = np.array([[1.0, 0.0], [0.0, 1.0]])
    g = np.array([[0.9, 0.1], [0.1, 0.9], [0.95, 0.05]])
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    rank1, mean_ap = rank1_and_map(q, np.array([0, 1]), g, np.array([0, 1, 1]))
    # query 0 (label 0): g2 (label 1) ranks first, g0 second: AP 1/2.
    # query 1 (label 1): g1 (hit), g0 (miss), g2 (hit): AP (1 + 2/3) / 2 = 5/6.
    assert rank1 == 0.5 and mean_ap == pytest.approx((0.5 + 5 / 6) / 2)
    query, gallery = split_by_time(np.array([1, 2, 8, 9, 3]), np.array([0, 1, 0, 1, 2]), 5)
    assert query.tolist() == [True, True, False, False, False]
    assert gallery.tolist() == [False, False, True, True, False]


def test_track_with_appearance_needs_frames_and_uses_the_video(tmp_path, mot15, pets_video, capsys):
    from mptjax.cli import main
    from mptjax.io import mot

    pets = mot15 / "PETS09-S2L1"
    appearance = ["--config", "configs/appearance.yaml"]
    assert main(["track", str(pets), "--frames", "1-20", "--out", str(tmp_path / "a"), "--quiet", *appearance]) == 2
    assert "pass --video" in capsys.readouterr().err
    assert main(["track", str(pets), "--frames", "1-20", "--video", str(pets_video), "--out", str(tmp_path / "b"),
                 "--quiet", *appearance, "--set", "association.cues.area.weight=0.5"]) == 0
    rows = mot.read_results(tmp_path / "b" / "PETS09-S2L1.txt")
    assert len(rows) > 50 and set(rows[:, 0].astype(int)) <= set(range(1, 21))
    record = __import__("json").loads((tmp_path / "b" / "run.json").read_text())
    assert record["sequences"]["PETS09-S2L1"]["video"].endswith("PETS09-S2L1.avi")
    assert main(["track", str(pets), "--video", str(tmp_path / "none.avi"), "--out", str(tmp_path / "c"),
                 "--quiet", *appearance]) == 2
    assert "none.avi" in capsys.readouterr().err


def test_identity_sources_market_folder_and_tracklets(tmp_path, pets_video):
    import cv2

    from mptjax.io.frames import open_source
    from mptjax.training.reid_data import from_market_folder, from_tracklets

    for name, colour in (("0002_c1s1_000451_03.jpg", 40), ("0002_c2s1_000301_01.jpg", 60),
                         ("0007_c1s1_000551_01.jpg", 200), ("-1_c1s1_000401_03.jpg", 90)):
        cv2.imwrite(str(tmp_path / name), np.full((128, 64, 3), colour, np.uint8))
    market = from_market_folder(tmp_path)
    assert market.crops.shape == (3, 128, 64, 3) and market.labels.tolist() == [0, 0, 1]
    # two of our own tracks over frames 1-12; only the one lasting >= 10 frames is kept
    rows = [[f, 1, 100, 100, 30, 80, 1] for f in range(1, 13)] + [[f, 2, 300, 120, 30, 80, 1] for f in range(1, 5)]
    crops = from_tracklets(open_source(pets_video), np.array(rows, float), 1, 12, min_length=10)
    assert len(crops.crops) == 12 and crops.num_identities == 1 and crops.frames.tolist() == list(range(1, 13))
    assert crops.crops.std() > 0  # real pixels from the video


def test_train_reid_cli_writes_a_run_directory(tmp_path, mot15, pets_video):
    import json

    from mptjax.cli import main

    out = tmp_path / "run"
    assert main(["train-reid", "--config", "configs/reid.yaml", "--out", str(out), "--quiet",
                 "--set", f"data.sequence={mot15 / 'PETS09-S2L1'}", "--set", f"data.video={pets_video}",
                 "--set", "data.frames=1-40", "--set", "data.eval_frames=41-80", "--set", "data.copies=1",
                 "--set", "train.steps=2", "--set", "train.log_every=1"]) == 0
    for name in ("config.yaml", "metrics.jsonl", "checkpoint.msgpack", "reid.msgpack", "eval.json"):
        assert (out / name).is_file(), name
    result = json.loads((out / "eval.json").read_text())
    assert 0.0 <= result["rank1"] <= 1.0 and result["queries"] > 0
    variables, meta = load_half_weights(out / "reid.msgpack")
    assert meta["steps"] == 2 and "net" not in variables["params"]
