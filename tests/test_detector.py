"""The imported SSDLite against TensorFlow's golden outputs, the weights cache, the detector
interface, tiling, and `mptjax detect` / `eval-det` end to end. No TensorFlow needed."""

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import cache_at

from mptjax.cli import main
from mptjax.detect import (
    FrameDetections,
    ImageError,
    TiledDetector,
    WeightsError,
    load_detector,
)
from mptjax.detect.anchors import ssd_anchors
from mptjax.detect.boxcoder import decode
from mptjax.detect.models.ssdlite import SSDLite
from mptjax.detect.preprocess import to_model_input
from mptjax.io import mot
from mptjax.io.frames import FrameSourceError, open_source

GOLDEN = Path(__file__).parent / "data" / "ssdlite_golden.npz"


@pytest.fixture(scope="module")
def golden():
    return dict(np.load(GOLDEN))


@pytest.fixture(scope="module")
def golden_frames(golden, pets_video):
    wanted = set(golden["frame"].tolist())
    frames = dict(f for f in open_source(pets_video).frames(1, max(wanted)) if f[0] in wanted)
    images = np.stack([frames[n] for n in golden["frame"]])
    for image, n, md5 in zip(images, golden["frame"], golden["md5"], strict=True):
        assert hashlib.md5(image.tobytes()).hexdigest() == md5, (
            f"frame {n} decodes differently from the golden run's OpenCV: a video decoder "
            "difference, not a model one")
    return images


@pytest.fixture(scope="module")
def detector(weights_cache):
    with cache_at(weights_cache):
        return load_detector("ssdlite")


def test_flax_port_matches_tensorflow_per_anchor(golden, golden_frames, detector):
    x = to_model_input(golden_frames, 300, 300, bgr=True)
    codes, logits = SSDLite().apply({"params": detector.params}, x)
    boxes = np.asarray(decode(codes, ssd_anchors()))
    scores = 1 / (1 + np.exp(-np.asarray(logits[..., 1])))
    assert np.abs(boxes - golden["boxes"]).max() < 1e-3
    assert np.abs(scores - golden["scores"]).max() < 1e-3


def test_final_detections_match_tensorflow(golden, golden_frames, detector):
    found = detector(golden_frames)
    h, w = golden_frames.shape[1:3]
    for b in range(len(golden_frames)):
        n = int(golden["num_detections"][b])
        assert found.valid[b].sum() == n
        theirs = golden["detection_boxes"][b, :n][:, [1, 0, 3, 2]] * [w, h, w, h]
        np.testing.assert_allclose(found.boxes[b, :n] / [w, h, w, h], theirs / [w, h, w, h], atol=1e-3)
        np.testing.assert_allclose(found.scores[b, :n], golden["detection_scores"][b, :n], atol=1e-3)


def test_any_size_any_batch_and_rgb(golden_frames, detector):
    frame = golden_frames[0]
    small = cv2.resize(frame, (400, 300))
    mixed = detector([frame, small, frame[:, :, ::-1].copy()])
    alone = detector(frame[None])
    np.testing.assert_allclose(mixed.boxes[0], alone.boxes[0], atol=1e-3)
    rgb = detector(frame[None, :, :, ::-1].copy(), bgr=False)
    np.testing.assert_allclose(rgb.boxes[0], alone.boxes[0], atol=1e-3)
    # boxes are pixels of each original image
    assert mixed.boxes[1][mixed.valid[1]].max() <= 400 + 1e-3


@pytest.mark.parametrize("bad,match", [
    (np.zeros((2, 50, 50, 3), np.float32), "dtype float32"),
    (np.zeros((2, 50, 50), np.uint8), "shape"),
    ([np.zeros((50, 50, 4), np.uint8)], "shape"),
])
def test_wrong_images_are_refused(detector, bad, match):
    with pytest.raises(ImageError, match=match):
        detector(bad)


def test_corrupted_or_missing_weights_say_what_to_run(tmp_path, monkeypatch, ssdlite_cache):
    monkeypatch.setenv("MPTJAX_CACHE", str(tmp_path))
    with pytest.raises(WeightsError, match="import-ssdlite"):
        load_detector("ssdlite")
    for name in ("ssdlite.msgpack", "ssdlite.json"):
        (tmp_path / name).write_bytes((ssdlite_cache / name).read_bytes())
    data = bytearray((tmp_path / "ssdlite.msgpack").read_bytes())
    data[1000] ^= 0xFF
    (tmp_path / "ssdlite.msgpack").write_bytes(bytes(data))
    with pytest.raises(WeightsError, match="checksum mismatch"):
        load_detector("ssdlite")


class _OneBoxPerImage:
    """A fake detector: one box, the central half of every image it is given."""

    name, classes = "fake", ("person",)

    def __call__(self, images, bgr=True):
        boxes = np.array([[[w / 4, h / 4, 3 * w / 4, 3 * h / 4]] for h, w, _ in map(np.shape, images)], np.float32)
        ones = np.ones((len(images), 1))
        return FrameDetections(boxes, ones.astype(np.float32) * 0.9, ones.astype(np.int32) * 0, ones.astype(bool))


def test_tiling_maps_tile_boxes_back_to_frame_pixels():
    image = np.zeros((200, 400, 3), np.uint8)
    found = TiledDetector(_OneBoxPerImage(), rows=1, cols=2, overlap=0.0)([image])
    boxes = found.boxes[0][found.valid[0]]
    expected = {(100, 50, 300, 150), (50, 50, 150, 150), (250, 50, 350, 150)}  # frame, left, right
    assert {tuple(np.round(b).astype(int)) for b in boxes} == expected


def test_detect_and_eval_det_cli(tmp_path, pets_video, ssdlite_cache, mot15, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    for n, image in open_source(pets_video).frames(1, 3):
        cv2.imwrite(str(folder / f"{n:06d}.png"), image)
    out = tmp_path / "det.txt"
    assert main(["detect", str(folder), "--detector", "ssdlite", "--out", str(out), "--min-score", "0.3",
                 "--quiet"]) == 0
    dets = mot.read_detections(out)
    assert set(dets.frames.tolist()) == {1, 2, 3} and (dets.scores >= 0.3).all()
    video_out = tmp_path / "video.txt"
    assert main(["detect", str(pets_video), "--detector", "ssdlite", "--frames", "1-3", "--out", str(video_out),
                 "--quiet"]) == 0
    assert len(mot.read_detections(video_out)) == 300  # 100 per frame at all scores
    gt = mot15 / "PETS09-S2L1" / "gt" / "gt.txt"
    assert main(["eval-det", str(video_out), "--gt", str(gt), "--frames", "1-3",
                 "--json", str(tmp_path / "s.json")]) == 0
    scores = json.loads((tmp_path / "s.json").read_text())
    assert 0.3 < scores["ap50"] <= 1.0 and scores["num_gt"] > 0
    assert "AP50" in capsys.readouterr().out


def test_bad_sources_are_user_errors(tmp_path, capsys, yolox_cache, mot15):
    junk = tmp_path / "clip.avi"
    junk.write_text("not a video")
    assert main(["detect", str(junk), "--out", str(tmp_path / "d.txt"), "--quiet"]) == 2
    assert "clip.avi" in capsys.readouterr().err
    assert not (tmp_path / "d.txt").exists()
    with pytest.raises(FrameSourceError, match="pass --video"):
        open_source(mot15 / "TUD-Campus")
    with pytest.raises(FrameSourceError, match="no images"):
        open_source(tmp_path)


@pytest.mark.external
def test_weights_cli_converts_into_the_cache_and_refuses_foreign_graphs(tmp_path, monkeypatch, capsys):
    from mptjax.detect.weights import installed_ssdlite_pb, load_weights

    monkeypatch.setenv("MPTJAX_CACHE", str(tmp_path / "cache"))
    assert main(["weights", "import-ssdlite"]) == 0  # finds the installed wheel's graph
    _, meta = load_weights("ssdlite")
    assert meta["source"] == str(installed_ssdlite_pb()) and meta["num_classes"] == 1
    foreign = tmp_path / "foreign.pb"
    foreign.write_bytes(b"\x00\x01garbage" * 100)
    assert main(["weights", "import-ssdlite", "--pb", str(foreign)]) == 2
    assert "foreign.pb" in capsys.readouterr().err
    assert main(["weights", "import-ssdlite", "--pb", str(tmp_path / "nowhere.pb")]) == 2
    assert "no such file" in capsys.readouterr().err
