"""Faster R-CNN + ResNet-30: anchors and IoU labelling on hand-made cases, the box coder, RoI
Align against a NumPy reference, training on a tiny synthetic scene (loss falls, resume is
exact, checkpoints restore identical outputs), datasets and the detector interface."""

import dataclasses
import json

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import killed_then_resumed

from mptjax.core.boxes import corner_iou
from mptjax.detect import WeightsError, load_detector
from mptjax.detect.anchors import rpn_anchors
from mptjax.detect.boxcoder import decode, encode
from mptjax.detect.models.faster_rcnn import (
    HEAD_SCALES,
    RPN_SCALES,
    FasterRCNN,
    FasterRCNNSpec,
    infer,
    normalise,
)
from mptjax.detect.models.resnet import ResNet
from mptjax.detect.roi_align import roi_align
from mptjax.io.half_weights import load_half_weights, save_half_weights
from mptjax.training import detection_data as ds
from mptjax.training.anchor_targets import (
    IGNORE,
    label_anchors,
    roi_targets,
    sample_labels,
)
from mptjax.training.detector import (
    DetectorOptim,
    DetectorTrainConfig,
    create_state,
    model_variables,
    train,
)
from mptjax.training.loop import restore_checkpoint

TINY = FasterRCNNSpec(width=0.125, input_size=(64, 96), anchor_scales=(8.0, 16.0, 32.0), rpn_channels=16,
                      head_dim=32, pre_nms=100, post_nms=20, max_per_class=10)
TINY_OPTIM = DetectorOptim(steps=30, batch_size=2, learning_rate=3e-3, warmup_steps=3, rpn_batch=64,
                           train_proposals=32, roi_batch=16, log_every=1, checkpoint_every=10)


def test_rpn_anchors_sit_at_cell_centres_with_the_asked_scale_and_ratio():
    anchors = rpn_anchors((1, 2), 16, scales=(16.0,), aspect_ratios=(1.0, 4.0))
    np.testing.assert_allclose(anchors, [[0, 0, 16, 16], [-8, 4, 24, 12], [0, 16, 16, 32], [-8, 20, 24, 28]])
    spec = FasterRCNNSpec()
    assert spec.anchors().shape == (27 * 36 * 9, 4)  # 9 anchors a position on the stride-16 map


@pytest.mark.slow
def test_anchor_labels_follow_the_iou_rules():
    gt = jnp.asarray([[0.0, 0.0, 10.0, 10.0], [50.0, 50.0, 60.0, 60.0], [0.0, 0.0, 0.0, 0.0]])
    valid = jnp.asarray([True, True, False])
    anchors = jnp.asarray([
        [0.0, 0.0, 10.0, 9.0],     # IoU 0.9 with box 0: object
        [0.0, 0.0, 10.0, 5.0],     # IoU 0.5: ignored
        [100.0, 100.0, 110.0, 110.0],  # IoU 0: background
        [50.0, 50.0, 70.0, 70.0],  # IoU 0.25 with box 1, but its best anchor: object
        [0.0, 0.0, 10.0, 2.0],     # IoU 0.2: background
    ])
    labels, matched = label_anchors(anchors, gt, valid)
    np.testing.assert_array_equal(labels, [1, IGNORE, 0, 1, 0])
    assert matched[0] == 0 and matched[3] == 1
    np.testing.assert_allclose(corner_iou(anchors[:1], gt[:1]), [[0.9]], rtol=1e-6)


@pytest.mark.slow
def test_sampling_caps_positives_and_fills_with_background():
    labels = jnp.asarray([1] * 10 + [0] * 100 + [IGNORE] * 5)
    out = sample_labels(jax.random.key(0), labels, size=16, positive_fraction=0.25)
    assert int(jnp.sum(out == 1)) == 4 and int(jnp.sum(out == 0)) == 12
    assert bool(jnp.all(out[labels == IGNORE] == IGNORE))
    assert bool(jnp.all((out != 1) | (labels == 1))) and bool(jnp.all((out != 0) | (labels == 0)))
    few = sample_labels(jax.random.key(1), jnp.asarray([1, 0, 0, IGNORE]), size=16, positive_fraction=0.5)
    np.testing.assert_array_equal(few, [1, 0, 0, IGNORE])


@pytest.mark.slow
def test_roi_targets_take_the_gt_boxes_as_foreground():
    gt = jnp.asarray([[10.0, 10.0, 50.0, 30.0], [0.0, 0.0, 0.0, 0.0]])
    rois, classes, codes, weight = roi_targets(
        jax.random.key(0), jnp.asarray([[100.0, 100.0, 120.0, 120.0]]), jnp.asarray([True]),
        gt, jnp.asarray([3, 0]), jnp.asarray([True, False]), size=4, positive_fraction=0.5)
    np.testing.assert_array_equal(classes, [3, 0, 0, 0])
    np.testing.assert_array_equal(weight, [1, 1, 0, 0])  # one gt, one background proposal, padding
    np.testing.assert_allclose(rois[0], gt[0])
    np.testing.assert_allclose(codes[0], 0.0, atol=1e-5)


@pytest.mark.parametrize("scales", [RPN_SCALES, HEAD_SCALES])
def test_box_codes_round_trip(scales):
    rng = np.random.default_rng(0)
    anchors = np.concatenate([rng.uniform(0, 200, (50, 2)), rng.uniform(0, 200, (50, 2))], 1)
    anchors[:, 2:] = anchors[:, :2] + rng.uniform(5, 80, (50, 2))
    boxes = anchors + rng.normal(0, 5, (50, 4))
    boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2] + 1)
    codes = encode(jnp.asarray(boxes, jnp.float32), jnp.asarray(anchors, jnp.float32), scales)
    np.testing.assert_allclose(decode(codes, jnp.asarray(anchors, jnp.float32), scales), boxes, atol=1e-3)


def _roi_align_reference(features, roi, stride, size, ratio):
    """RoI Align from its definition, float64 loops: bilinear samples on a ratio x ratio grid
    per bin, averaged; points more than a cell outside read 0, others clamp to the edge."""
    h, w, c = features.shape
    y0, x0, y1, x1 = np.asarray(roi, np.float64) / stride - 0.5
    out = np.zeros((size, size, c))
    for i in range(size):
        for j in range(size):
            acc = np.zeros(c)
            for a in range(ratio):
                for b in range(ratio):
                    y = y0 + (i * ratio + a + 0.5) / (size * ratio) * (y1 - y0)
                    x = x0 + (j * ratio + b + 0.5) / (size * ratio) * (x1 - x0)
                    if y < -1 or y > h or x < -1 or x > w:
                        continue
                    y, x = min(max(y, 0), h - 1), min(max(x, 0), w - 1)
                    yl, xl = int(np.floor(y)), int(np.floor(x))
                    yh, xh = min(yl + 1, h - 1), min(xl + 1, w - 1)
                    fy, fx = y - yl, x - xl
                    acc += ((1 - fy) * (1 - fx) * features[yl, xl] + (1 - fy) * fx * features[yl, xh]
                            + fy * (1 - fx) * features[yh, xl] + fy * fx * features[yh, xh])
            out[i, j] = acc / ratio**2
    return out


def test_roi_align_matches_a_numpy_reference():
    rng = np.random.default_rng(1)
    features = rng.normal(size=(9, 12, 3))
    rois = np.asarray([[8.0, 16.0, 100.0, 60.0], [0.0, 0.0, 16.0, 16.0], [-20.0, 150.0, 40.0, 200.0],
                       [30.5, 40.25, 33.0, 44.0]])
    pooled = roi_align(jnp.asarray(features, jnp.float32), jnp.asarray(rois, jnp.float32), 16.0, 7, 2)
    for k, roi in enumerate(rois):
        np.testing.assert_allclose(pooled[k], _roi_align_reference(features, roi, 16, 7, 2), atol=1e-5)


@pytest.mark.slow
def test_resnet30_has_the_documented_layers_and_output_stride():
    model = ResNet(30, width=0.25, output_stride=16)
    variables = model.init(jax.random.key(0), jnp.zeros((1, 64, 96, 3)))
    kernels = [leaf.shape for path, leaf in jax.tree_util.tree_flatten_with_path(variables["params"])[0]
               if path[-1].key == "kernel"]
    main_path = [k for k in kernels if k[0] > 1]  # 1x1 kernels are the projection shortcuts
    assert len(main_path) == 1 + 2 * (3 + 4 + 4 + 3)  # stem + two convs a block; + classifier = 30
    assert len(kernels) - len(main_path) == 3  # projections where the width changes (stages 2-4)
    assert model.apply(variables, jnp.zeros((1, 64, 96, 3))).shape == (1, 4, 6, 128)
    assert ResNet(30, 0.25, 32).apply(ResNet(30, 0.25, 32).init(jax.random.key(0), jnp.zeros((1, 64, 96, 3))),
                                      jnp.zeros((1, 64, 96, 3))).shape == (1, 2, 3, 128)
    with pytest.raises(ValueError, match="depth 31"):
        ResNet(31).init(jax.random.key(0), jnp.zeros((1, 32, 32, 3)))


def _synthetic_scene(n=8, seed=0):
    """Grey noisy images with 1-3 'people' (tall coloured rectangles with a lighter head)."""
    rng = np.random.default_rng(seed)
    h, w = TINY.input_size
    images, labelled = [], []
    for _ in range(n):
        image = rng.integers(90, 130, (h, w, 3)).astype(np.uint8)
        bodies = []
        for _ in range(rng.integers(1, 4)):
            bh = rng.uniform(24, 40)
            bw, x, y = bh / 2.5, rng.uniform(0, w - bh / 2.5), rng.uniform(0, h - bh)
            image[int(y) : int(y + bh), int(x) : int(x + bw)] = rng.integers(0, 255, 3)
            image[int(y) : int(y + bh * 0.15), int(x + bw * 0.3) : int(x + bw * 0.7)] = 230
            bodies.append([x, y, bw, bh])
        images.append(image)
        labelled.append(ds.with_parts(np.asarray(bodies, np.float32)))
    return ds.pack(images, labelled, TINY.input_size, max_boxes=12, rgb=True)


def _tiny_config(**optim):
    return DetectorTrainConfig(model=TINY, train=dataclasses.replace(TINY_OPTIM, **optim))


@pytest.mark.slow
def test_training_on_a_tiny_scene_lowers_the_loss_and_is_deterministic(tmp_path):
    data = _synthetic_scene()
    cfg = _tiny_config()
    state = train(cfg, data, tmp_path / "a", progress=None)
    log = [json.loads(line) for line in (tmp_path / "a" / "metrics.jsonl").read_text().splitlines()]
    assert len(log) == 30
    assert np.mean([r["loss"] for r in log[-5:]]) < 0.7 * np.mean([r["loss"] for r in log[:5]])
    again = train(cfg, data, tmp_path / "b", progress=None)
    same = jax.tree.map(lambda a, b: bool(np.array_equal(a, b)), model_variables(state), model_variables(again))
    assert all(jax.tree.leaves(same))


@pytest.mark.slow
def test_a_resumed_detector_run_ends_where_an_uninterrupted_one_does(tmp_path, monkeypatch):
    from mptjax.training import detector as train_module

    data = _synthetic_scene(4)
    cfg = _tiny_config(steps=4, checkpoint_every=2)
    whole = train(cfg, data, tmp_path / "whole", progress=None)
    resumed = killed_then_resumed(monkeypatch, train_module, "train_step",
                                  lambda: train(cfg, data, tmp_path / "resumed", progress=None))
    same = jax.tree.map(lambda x, y: bool(np.array_equal(x, y)), model_variables(whole), model_variables(resumed))
    assert all(jax.tree.leaves(same))

    # A checkpoint restored into a fresh state gives the same detections as the live state.
    fresh, step = restore_checkpoint(tmp_path / "whole" / "checkpoint.msgpack", create_state(cfg, jax.random.key(9)))
    images = normalise(jnp.asarray(data.images[:2]), bgr=False)
    anchors = jnp.asarray(TINY.anchors())
    live = infer(model_variables(whole), images, anchors, FasterRCNN(TINY))
    restored = infer(model_variables(fresh), images, anchors, FasterRCNN(TINY))
    assert step == 4
    for a, b in zip(live, restored, strict=True):
        np.testing.assert_array_equal(a, b)


def _saved_tiny_weights(path):
    variables = FasterRCNN(TINY).init(jax.random.key(0), jnp.zeros((1, *TINY.input_size, 3)),
                                      method=FasterRCNN.init_all)
    from mptjax import config

    save_half_weights(path, variables, {"spec": config.to_dict(TINY)})
    return path


@pytest.mark.slow
def test_detector_interface_maps_boxes_to_frame_pixels_and_filters_classes(tmp_path):
    weights = _saved_tiny_weights(tmp_path / "tiny.msgpack")
    every = load_detector("faster_rcnn", weights=weights, score_threshold=0.0)
    frames = [np.full((128, 192, 3), 100, np.uint8), np.full((64, 96, 3), 50, np.uint8)]
    found = every(frames)
    assert found.boxes.shape == (2, 3 * TINY.max_per_class, 4)
    assert every.classes == ("body",)
    for b, (h, w) in enumerate([(128, 192), (64, 96)]):
        boxes = found.boxes[b, found.valid[b]]
        assert np.all(boxes >= 0) and np.all(boxes[:, [0, 2]] <= w) and np.all(boxes[:, [1, 3]] <= h)
    assert every([frames[1]]).valid.sum() == found.valid[1].sum()  # same image alone or in a batch
    strict = load_detector("faster_rcnn", weights=weights)  # 0.7 by default: an untrained net finds none
    assert strict.score_threshold == 0.7 and not strict(frames).valid.any()
    with pytest.raises(ValueError, match="feet"):
        from mptjax.detect import FasterRCNNDetector

        variables, meta = load_half_weights(weights)
        FasterRCNNDetector(variables, meta, classes=("feet",))


def test_missing_or_damaged_weights_are_named(tmp_path):
    with pytest.raises(WeightsError, match="--weights .*nope.msgpack: no such file"):
        load_detector("faster_rcnn", weights=tmp_path / "nope.msgpack")
    (tmp_path / "bad.msgpack").write_bytes(b"\x00garbage")
    with pytest.raises(WeightsError, match="bad.msgpack: not a detector weights file"):
        load_detector("faster_rcnn", weights=tmp_path / "bad.msgpack")


def test_shipped_weights_load_by_default():
    detector = load_detector("faster_rcnn")
    assert detector.spec.depth == 30 and detector.meta["trained_on"].endswith("frames 1-300")


def test_parts_are_derived_inside_the_body_box():
    head, shoulder = ds.derive_parts(np.asarray([[10.0, 20.0, 40.0, 100.0]]))
    np.testing.assert_allclose(head, [[23.5, 20.0, 13.0, 15.0]])
    np.testing.assert_allclose(shoulder, [[15.0, 20.0, 30.0, 30.0]])
    narrow, _ = ds.derive_parts(np.asarray([[0.0, 0.0, 5.0, 100.0]]))
    assert narrow[0, 2] == 5.0  # never wider than the body


def test_annotation_files_csv_json_and_their_errors(tmp_path):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((60, 80, 3), np.uint8))
    (tmp_path / "boxes.csv").write_text("image,x,y,w,h,class\na.png,10,5,20,50,body\n")
    data = ds.from_annotations(tmp_path / "boxes.csv", tmp_path, (30, 40))
    assert data.valid.sum() == 3  # the body plus a derived head and shoulder
    np.testing.assert_allclose(data.boxes[0, 2], [2.5, 5.0, 27.5, 15.0])  # body, yxyx at half size
    (tmp_path / "boxes.json").write_text(json.dumps({"a.png": [{"box": [10, 5, 20, 50], "class": "body"},
                                                                {"box": [15, 5, 8, 8], "class": "head"}]}))
    assert ds.from_annotations(tmp_path / "boxes.json", tmp_path, (30, 40)).valid.sum() == 2  # nothing derived
    (tmp_path / "bad.csv").write_text("a.png,10,5,20,50,body\na.png,10,5,-3,50,body\n")
    with pytest.raises(ds.AnnotationError, match=r"bad.csv:2: box .*w > 0"):
        ds.from_annotations(tmp_path / "bad.csv", tmp_path, (30, 40))
    (tmp_path / "short.csv").write_text("a.png,10,5,20\n")
    with pytest.raises(ds.AnnotationError, match="short.csv:1: 4 fields"):
        ds.from_annotations(tmp_path / "short.csv", tmp_path, (30, 40))
    (tmp_path / "cls.csv").write_text("a.png,10,5,20,50,dog\n")
    with pytest.raises(ds.AnnotationError, match="unknown class"):
        ds.from_annotations(tmp_path / "cls.csv", tmp_path, (30, 40))


def test_crowdhuman_records_map_head_and_full_boxes(tmp_path):
    cv2.imwrite(str(tmp_path / "img1.jpg"), np.zeros((100, 100, 3), np.uint8))
    people = [{"tag": "person", "fbox": [10, 10, 30, 80], "hbox": [20, 10, 10, 12], "extra": {}},
              {"tag": "person", "fbox": [60, 10, 30, 80], "extra": {"ignore": 1}},
              {"tag": "mask", "fbox": [0, 0, 10, 10]}]
    (tmp_path / "train.odgt").write_text(json.dumps({"ID": "img1", "gtboxes": people}) + "\n")
    data = ds.from_crowdhuman(tmp_path / "train.odgt", tmp_path, (100, 100))
    assert sorted(data.classes[0, data.valid[0]].tolist()) == [1, 2, 3]
    (tmp_path / "bad.odgt").write_text("{not json\n")
    with pytest.raises(ds.AnnotationError, match="bad.odgt:1"):
        ds.from_crowdhuman(tmp_path / "bad.odgt", tmp_path, (100, 100))


@pytest.mark.slow
def test_cli_trains_from_a_csv_folder_and_detects_with_the_weights(tmp_path, capsys):
    from mptjax.cli import main

    data = _synthetic_scene(4)
    lines = ["image,x,y,w,h,class"]
    for i in range(len(data)):
        cv2.imwrite(str(tmp_path / f"{i:06d}.png"), data.images[i][..., ::-1])
        for (y0, x0, y1, x1), c in zip(data.boxes[i][data.valid[i]], data.classes[i][data.valid[i]], strict=True):
            if c == ds.CLASS_IDS["body"]:
                lines.append(f"{i:06d}.png,{x0},{y0},{x1 - x0},{y1 - y0},body")
    (tmp_path / "boxes.csv").write_text("\n".join(lines) + "\n")
    from mptjax import config

    cfg = _tiny_config(steps=3, checkpoint_every=3)
    (tmp_path / "tiny.yaml").write_text(config.dump(dataclasses.replace(
        cfg, data=dataclasses.replace(cfg.data, sequence="", annotations=str(tmp_path / "boxes.csv"),
                                      images=str(tmp_path)))))
    assert main(["train-detector", "--config", str(tmp_path / "tiny.yaml"), "--out", str(tmp_path / "run"),
                 "--quiet"]) == 0
    run = tmp_path / "run"
    assert {"config.yaml", "metrics.jsonl", "checkpoint.msgpack", "detector.msgpack"} <= {p.name for p in run.iterdir()}
    assert "4 images" in capsys.readouterr().err
    assert main(["detect", str(tmp_path), "--detector", "faster_rcnn", "--weights", str(run / "detector.msgpack"),
                 "--min-score", "0.0", "--out", str(tmp_path / "det.txt"), "--quiet"]) == 0
    rows = [line.split(",") for line in (tmp_path / "det.txt").read_text().splitlines()]
    assert rows and {int(r[0]) for r in rows} <= {1, 2, 3, 4}
    # --weights alone means --detector faster_rcnn; the run records which weights it used.
    assert main(["track", str(tmp_path), "--weights", str(run / "detector.msgpack"), "--out",
                 str(tmp_path / "tracked"), "--quiet"]) == 0
    summary = json.loads((tmp_path / "tracked" / "run.json").read_text())
    assert summary["spec"]["detector"]["name"] == "faster_rcnn"
    assert summary["spec"]["detector"]["weights"] == str(run / "detector.msgpack")


def test_shipped_weights_find_the_people_of_held_out_pets_frames(mot15, pets_video):
    from mptjax.detect import FASTER_RCNN_WEIGHTS
    from mptjax.training.detector import DetectorData, evaluate

    scores = evaluate(FASTER_RCNN_WEIGHTS, DetectorData(sequence=str(mot15 / "PETS09-S2L1"), video=str(pets_video),
                                                        eval_frames="301-320"))
    assert scores["ap50"] > 0.7 and scores["num_gt"] > 100
