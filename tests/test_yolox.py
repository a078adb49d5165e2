"""YOLOX in Flax against its references: onnxruntime on the shared YOLOX-Nano export (real
PETS09-S2L1 frames) and the official PyTorch code (`yolox` from PyPI) for every size; the
importers' errors; the release download (from a local server)."""

import hashlib
import http.server
import json
import os
import sys
import threading
import types
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from mptjax.cli import main
from mptjax.detect import WeightsError, load_detector
from mptjax.detect.importers.yolox import import_yolox
from mptjax.detect.models.yolox import SIZES, YOLOX, YOLOXSpec
from mptjax.io.frames import open_source

DATA = Path(os.environ.get("MPTJAX_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
ONNX = DATA.parent / "models" / "yolox_nano.onnx"


@pytest.fixture(scope="module")
def onnx_path():
    if not ONNX.is_file():
        pytest.fail(f"shared YOLOX-Nano export not found at {ONNX}")
    return ONNX


@pytest.fixture(scope="module")
def onnx_session(onnx_path):
    """onnxruntime on the export with its input size made symbolic (the graph declares 416x416)."""
    import onnx
    import onnxruntime

    model = onnx.load(str(onnx_path))
    for i, dim in enumerate(model.graph.input[0].type.tensor_type.shape.dim[2:]):
        dim.dim_param = "hw"[i]
    model.graph.output[0].type.tensor_type.shape.dim[1].dim_param = "n"
    options = onnxruntime.SessionOptions()
    options.log_severity_level = 3
    return onnxruntime.InferenceSession(model.SerializeToString(), options)


@pytest.fixture(scope="module")
def pets_frames(pets_video):
    frames = [image for number, image in open_source(pets_video).frames(1, 120) if number in (1, 120)]
    return np.stack(frames)


def _nms(boxes, scores, iou_threshold):
    """Plain greedy NMS, the reference: indices kept, best first."""
    order, keep = list(np.argsort(-scores, kind="stable")), []
    while order:
        best, order = order[0], order[1:]
        keep.append(best)
        x0 = np.maximum(boxes[best, 0], boxes[order, 0])
        y0 = np.maximum(boxes[best, 1], boxes[order, 1])
        x1 = np.minimum(boxes[best, 2], boxes[order, 2])
        y1 = np.minimum(boxes[best, 3], boxes[order, 3])
        inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
        area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
        iou = inter / (area[best] + area[order] - inter)
        order = [o for o, v in zip(order, iou, strict=True) if v <= iou_threshold]
    return np.asarray(keep, int)


def test_flax_nano_equals_onnxruntime_on_pets_frames(onnx_path, onnx_session, pets_frames, tmp_path, monkeypatch):
    import jax

    params, meta = import_yolox(onnx_path)
    assert meta["spec"] == {"size": "nano", "num_classes": 80} and meta["classes"][0] == "person"
    raw = jax.jit(partial(YOLOX(YOLOXSpec("nano", 80)).apply))({"params": params}, pets_frames.astype(np.float32))
    ref = np.concatenate([onnx_session.run(None, {"images": frame[None].astype(np.float32).transpose(0, 3, 1, 2)})[0]
                          for frame in pets_frames])   # the export's batch is 1
    assert ref.shape == (2, 9072, 85)   # 576x768: 72*96 + 36*48 + 18*24 cells
    np.testing.assert_allclose(np.asarray(raw), ref, atol=1e-4, rtol=0)

    # Final detections through the detector interface, imported by the CLI into a fresh cache,
    # equal YOLOX's decoding + NMS of onnxruntime's raw output.
    monkeypatch.setenv("MPTJAX_CACHE", str(tmp_path / "cache"))
    assert main(["weights", "import-yolox", str(onnx_path)]) == 0
    found = load_detector("yolox", score_threshold=0.1)(pets_frames)
    for b in range(2):
        rows = ref[b]
        grid = np.concatenate([np.stack(np.meshgrid(np.arange(768 // s), np.arange(576 // s)), -1).reshape(-1, 2)
                               for s in (8, 16, 32)])
        stride = np.concatenate([np.full(576 * 768 // s // s, s) for s in (8, 16, 32)])[:, None]
        centre, size = (rows[:, :2] + grid) * stride, np.exp(rows[:, 2:4]) * stride
        boxes = np.concatenate([centre - size / 2, centre + size / 2], 1)
        scores = rows[:, 4] * rows[:, 5]        # objectness x person
        above = np.flatnonzero(scores > 0.1)
        kept = above[_nms(boxes[above], scores[above], 0.45)]
        expected = np.clip(boxes[kept], 0, [768, 576, 768, 576])
        assert found.valid[b].sum() == len(kept) >= 4
        np.testing.assert_allclose(found.boxes[b, : len(kept)], expected, atol=2e-3)
        np.testing.assert_allclose(found.scores[b, : len(kept)], scores[kept], atol=1e-5)
        assert not found.valid[b, len(kept):].any()


def _official_model(size, num_classes, seed):
    """The official PyTorch YOLOX with random weights and batch-norm statistics."""
    sys.modules.setdefault("torchvision", types.ModuleType("torchvision"))  # yolox.utils imports it for
    import torch  # its NMS, which we never call
    from yolox.exp import get_exp

    torch.manual_seed(seed)
    exp = get_exp(None, f"yolox-{size}")
    exp.num_classes = num_classes
    model = exp.get_model()
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, torch.nn.BatchNorm2d):
                module.weight.uniform_(0.5, 1.5)
                module.bias.uniform_(-0.2, 0.2)
                module.running_mean.uniform_(-0.2, 0.2)
                module.running_var.uniform_(0.5, 1.5)
    model.eval()
    model.head.decode_in_inference = False
    return model


@pytest.mark.external
@pytest.mark.slow
@pytest.mark.parametrize("size", list(SIZES))
def test_checkpoint_import_equals_official_pytorch_code(size, tmp_path):
    import jax
    import torch

    num_classes = 1 if size == "s" else 80   # a ByteTrack-style one-class model too
    model = _official_model(size, num_classes, seed=len(size))
    suffix = ".pth.tar" if num_classes == 1 else ".pth"
    path = tmp_path / f"yolox_{size}{suffix}"
    torch.save({"start_epoch": 300, "model": model.state_dict()}, path)   # as the release files
    params, meta = import_yolox(path)
    assert meta["spec"] == {"size": size, "num_classes": num_classes}
    assert meta["classes"][0] == "person" and len(meta["classes"]) == num_classes
    images = np.random.default_rng(0).uniform(0, 255, (2, 64, 96, 3)).astype(np.float32)
    with torch.no_grad():
        theirs = model(torch.from_numpy(images.transpose(0, 3, 1, 2).copy())).numpy()
    ours = np.asarray(jax.jit(YOLOX(YOLOXSpec(size, num_classes)).apply)({"params": params}, images))
    assert ours.shape == theirs.shape == (2, 8 * 12 + 4 * 6 + 2 * 3, 5 + num_classes)
    np.testing.assert_allclose(ours[..., 4:], theirs[..., 4:], atol=1e-4)   # sigmoid scores
    scale = np.abs(theirs[..., :4]).max()
    np.testing.assert_allclose(ours[..., :4], theirs[..., :4], atol=1e-4 * max(scale, 1.0))


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    """Files that are not YOLOX weights, each in its own way."""
    import onnx
    import torch
    from onnx import TensorProto, helper, numpy_helper

    tmp_path = tmp_path_factory.mktemp("bad")
    weight = numpy_helper.from_array(np.ones((4, 3, 3, 3), np.float32), "w")
    graph = helper.make_graph([helper.make_node("Conv", ["x", "w"], ["y"], pads=[1, 1, 1, 1])], "not-yolox",
                              [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, 8, 8])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1, 4, 8, 8])], [weight])
    onnx.save(helper.make_model(graph), tmp_path / "conv.onnx")
    torch.save({"model": {"fc.weight": torch.ones(2, 2)}}, tmp_path / "resnet.pth")
    (tmp_path / "truncated.onnx").write_bytes(ONNX.read_bytes()[:100_000])
    nano = _official_model("nano", 80, seed=0)
    torch.save({"model": nano.state_dict()}, tmp_path / "nano.pth")
    (tmp_path / "truncated.pth").write_bytes((tmp_path / "nano.pth").read_bytes()[:200_000])
    import zipfile
    with zipfile.ZipFile(tmp_path / "evil.pth", "w") as z:   # a pickle that would call os.system
        z.writestr("evil/data.pkl", b"cos\nsystem\n(S'echo pwned'\ntR.")
    (tmp_path / "text.onnx").write_text("hello\n")
    return tmp_path


@pytest.mark.parametrize("name,message", [
    ("conv.onnx", "not a YOLOX export"),
    ("resnet.pth", "not a YOLOX checkpoint"),
    ("truncated.onnx", "not a readable ONNX model"),
    ("truncated.pth", "not a PyTorch zip checkpoint"),
    ("evil.pth", "refused: unpickling it could run code"),
    ("text.onnx", "not a readable ONNX model"),
    ("missing.onnx", "no such file"),
])
@pytest.mark.external
def test_bad_weight_files_are_one_line_errors_and_leave_no_cache(name, message, bad_files, tmp_path, monkeypatch,
                                                                 capsys):
    monkeypatch.setenv("MPTJAX_CACHE", str(tmp_path / "cache"))
    assert main(["weights", "import-yolox", str(bad_files / name)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(bad_files / name) in err[0], err
    assert not (tmp_path / "cache").exists() or not list((tmp_path / "cache").glob("yolox*"))


def test_class_count_mismatch_and_missing_weights(tmp_path, monkeypatch, capsys, pets_video):
    monkeypatch.setenv("MPTJAX_CACHE", str(tmp_path / "cache"))
    assert main(["weights", "import-yolox", str(ONNX), "--num-classes", "1"]) == 2
    assert "the model has 80 classes, --num-classes says 1" in capsys.readouterr().err
    with pytest.raises(WeightsError, match="mptjax weights import-yolox"):
        load_detector("yolox")
    # A bare `track VIDEO` with an empty cache says what to run, before decoding anything.
    assert main(["track", str(pets_video), "--out", str(tmp_path / "run")]) == 2
    assert "mptjax weights import-yolox" in capsys.readouterr().err


class _Release(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.mark.external
def test_download_release_from_a_local_server(tmp_path, monkeypatch, capsys):
    import torch

    served = tmp_path / "served"
    served.mkdir()
    torch.save({"model": _official_model("nano", 80, seed=1).state_dict()}, served / "yolox_nano.pth")
    digest = hashlib.sha256((served / "yolox_nano.pth").read_bytes()).hexdigest()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), partial(_Release, directory=str(served)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        monkeypatch.setenv("MPTJAX_YOLOX_URL", f"http://127.0.0.1:{server.server_port}")
        monkeypatch.setenv("MPTJAX_CACHE", str(tmp_path / "cache"))
        assert main(["weights", "import-yolox", "--download", "yolox_nano", "--sha256", "0" * 64]) == 2
        assert "expected " + "0" * 64 in capsys.readouterr().err
        assert not (tmp_path / "cache" / "yolox.msgpack").exists()
        assert main(["weights", "import-yolox", "--download", "yolox_s"]) == 2   # not on this server
        assert "could not download" in capsys.readouterr().err
        assert main(["weights", "import-yolox", "--download", "yolox_nano", "--sha256", digest]) == 0
        record = json.loads((tmp_path / "cache" / "yolox.json").read_text())
        assert record["source_sha256"] == digest and record["spec"]["size"] == "nano"
        assert load_detector("yolox").name == "yolox-nano"
    finally:
        server.shutdown()


def test_letterbox_pads_to_multiples_of_32_and_boxes_come_back_in_frame_pixels(onnx_path, pets_frames):
    params, meta = import_yolox(onnx_path)
    from mptjax.detect.detector import YOLOXDetector

    odd = np.ascontiguousarray(pets_frames[:, 100:460, 64:704])         # 360 x 640, people in it
    native = YOLOXDetector(params, meta, score_threshold=0.5)
    canvas, r = native.letterbox(odd, bgr=True)
    assert canvas.shape == (2, 384, 640, 3) and r == 1.0
    assert (canvas[:, 360:] == 114).all() and (canvas[:, :360] == odd).all()
    scaled = YOLOXDetector(params, meta, score_threshold=0.5, input_scale=1.5)
    canvas, r = scaled.letterbox(odd[..., ::-1], bgr=False)                # RGB in: flipped to BGR
    assert canvas.shape == (2, 544, 960, 3) and r == 1.5
    a, b = native(odd), scaled(odd)
    for i in range(2):
        boxes_a, boxes_b = a.boxes[i, a.valid[i]], b.boxes[i, b.valid[i]]
        assert len(boxes_a) >= 3 and (boxes_b[:, 2] <= 640).all() and (boxes_b[:, 3] <= 360).all()
        # Each person found at native size is found at 1.5x in the same frame pixels.
        nearest = np.abs(boxes_a[:, None, :] - boxes_b[None, :, :]).max(axis=2).min(axis=1)
        assert np.median(nearest) < 4.0


def test_yolox_options_are_refused_for_other_detectors(ssdlite_cache, pets_video, tmp_path, capsys):
    with pytest.raises(WeightsError, match="input_scale: options of the yolox detector, not ssdlite"):
        load_detector("ssdlite", input_scale=1.5)
    assert main(["detect", str(pets_video), "--detector", "ssdlite", "--input-scale", "2",
                 "--out", str(tmp_path / "d.txt")]) == 2
    assert "options of the yolox detector" in capsys.readouterr().err


HUMANART = ONNX.with_name("yolox_nano_humanart.onnx")


@pytest.mark.external
def test_the_importer_follows_the_graph_not_the_file_order(onnx_path, tmp_path):
    """The official export with its nodes in a random order imports to the same weights."""
    import jax
    import onnx

    model = onnx.load(str(onnx_path))
    nodes = list(model.graph.node)
    np.random.default_rng(0).shuffle(nodes)
    del model.graph.node[:]
    model.graph.node.extend(nodes)
    onnx.save(model, tmp_path / "shuffled.onnx")
    want, _ = import_yolox(onnx_path)
    got, meta = import_yolox(tmp_path / "shuffled.onnx")
    assert meta["spec"] == {"size": "nano", "num_classes": 80}
    assert all(jax.tree.leaves(jax.tree.map(np.array_equal, got, want)))


@pytest.mark.external
def test_an_mmdeploy_export_imports_and_equals_onnxruntime_at_the_head(pets_frames, tmp_path):
    """OpenMMLab's person-trained YOLOX-Nano (mmdeploy end-to-end: Reshape/Transpose Focus,
    CSP branches and head convolutions in another order, NMS in the graph): imported by the
    graph, its raw head equals onnxruntime's on the graph cut at the prediction convolutions."""
    import cv2
    import jax
    import onnx
    import onnxruntime

    if not HUMANART.is_file():
        pytest.fail(f"shared person-trained YOLOX-Nano export not found at {HUMANART}")
    params, meta = import_yolox(HUMANART)
    assert meta["spec"] == {"size": "nano", "num_classes": 80}
    model = onnx.load(str(HUMANART))
    weights = {w.name: tuple(w.dims) for w in model.graph.initializer}
    # the prediction convolutions: 1x1 with 4, 1 or 80 outputs (no other Nano layer has those widths)
    heads = [node.output[0] for node in model.graph.node
             if node.op_type == "Conv" and weights[node.input[1]][0] in (1, 4, 80) and weights[node.input[1]][2] == 1]
    assert len(heads) == 9
    onnx.utils.extract_model(str(HUMANART), str(tmp_path / "head.onnx"), ["input"], heads)
    image = cv2.resize(pets_frames[0], (416, 416)).astype(np.float32)     # the export's fixed size
    session = onnxruntime.InferenceSession(str(tmp_path / "head.onnx"))
    outs = session.run(None, {"input": image.transpose(2, 0, 1)[None]})
    sigmoid = lambda x: 1 / (1 + np.exp(-x))                                # noqa: E731
    levels = {}
    for out in outs:                                 # per level (by its cells): box 4, objectness 1, classes 80
        levels.setdefault(out.shape[2] * out.shape[3], {})[out.shape[1]] = out.reshape(out.shape[1], -1).T
    ref = np.concatenate([np.concatenate([p[4], sigmoid(p[1]), sigmoid(p[80])], 1)
                          for _, p in sorted(levels.items(), reverse=True)])
    raw = np.asarray(jax.jit(YOLOX(YOLOXSpec("nano", 80)).apply)({"params": params}, image[None]))[0]
    assert ref.shape == raw.shape == (3549, 85)
    np.testing.assert_allclose(raw, ref, atol=1e-4, rtol=0)


def test_convolutions_the_graph_cannot_tell_apart_are_refused():
    from mptjax.detect.importers.conv_graph import ConvGraph, match

    # two same-shaped convolutions on the same input, both feeding one concatenation: no
    # structure says which is which (a swap would go unnoticed), so the match is refused
    k, j = (8, 8, 1, 1, 1, 1), (8, 16, 1, 1, 1, 1)
    model = ConvGraph((k, k, j), ((), (), (frozenset({0, 1}),)))
    with pytest.raises(ValueError, match="2 convolutions that the graph cannot tell apart"):
        match(model, model)
    ordered = ConvGraph((k, k, j), ((), (frozenset({0}),), (frozenset({0}), frozenset({1}))))
    shuffled = ConvGraph((k, k, j), ((frozenset({1}),), (), (frozenset({1}), frozenset({0}))))
    assert match(shuffled, ordered) == [1, 0, 2]             # the concatenation's order tells them apart
