"""The detector's building blocks on hand-made cases: GraphDef decoding, anchors, box coder,
NMS, TF1 resize, depthwise conv, tiling windows, detection AP."""

import struct

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mptjax.core.boxes import greedy_nms
from mptjax.detect.anchors import SSDAnchorSpec, ssd_anchors
from mptjax.detect.boxcoder import decode, encode
from mptjax.detect.importers.graphdef import GraphDefError, read_graphdef
from mptjax.detect.importers.ssdlite import import_ssdlite
from mptjax.detect.models.layers import DepthwiseConv
from mptjax.detect.nms import non_max_suppression
from mptjax.detect.preprocess import resize_bilinear_tf1
from mptjax.detect.tiling import tile_windows
from mptjax.eval.detection import score_detections


# --- protobuf encoding, written from the wire format spec, to make GraphDefs by hand ---
def _varint(n):
    out = b""
    while True:
        byte, n = n & 0x7F, n >> 7
        out += bytes([byte | (0x80 if n else 0)])
        if not n:
            return out


def _field(number, payload):
    if isinstance(payload, int):
        return _varint(number << 3) + _varint(payload)
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _fixed32_float(number, value):
    return _varint(number << 3 | 5) + struct.pack("<f", value)


def _node(name, op, attrs=(), inputs=()):
    body = _field(1, name.encode()) + _field(2, op.encode())
    for i in inputs:
        body += _field(3, i.encode())
    for key, value in attrs:
        body += _field(5, _field(1, key.encode()) + _field(2, value))
    return _field(1, body)


def _float_tensor(array):
    shape = b"".join(_field(2, _field(1, d)) for d in array.shape)
    return _field(8, _field(1, 1) + _field(2, shape) + _field(4, array.astype("<f4").tobytes()))


def test_graphdef_decodes_constants_and_attributes(tmp_path):
    weights = np.arange(24, dtype=np.float32).reshape(2, 3, 4)
    strides = _field(1, _field(3, _varint(1) + _varint(2) + _varint(2) + _varint(1)))  # packed list
    data = (_node("w", "Const", [("value", _float_tensor(weights))])
            + _node("conv", "Conv2D", [("strides", strides), ("padding", _field(2, b"SAME")),
                                       ("epsilon", _fixed32_float(4, 0.5))],
                    inputs=["x", "w"]))
    path = tmp_path / "g.pb"
    path.write_bytes(data)
    nodes = read_graphdef(path)
    np.testing.assert_array_equal(nodes["w"].attr["value"], weights)
    assert nodes["conv"].op == "Conv2D" and nodes["conv"].inputs == ("x", "w")
    assert nodes["conv"].attr["strides"] == [1, 2, 2, 1]
    assert nodes["conv"].attr["padding"] == b"SAME"
    assert nodes["conv"].attr["epsilon"] == 0.5


def test_foreign_files_are_refused_with_their_name(tmp_path):
    text = tmp_path / "notes.pb"
    text.write_text("hello, this is not a graph\n" * 10)
    with pytest.raises(GraphDefError, match="notes.pb"):
        read_graphdef(text)
    with pytest.raises(GraphDefError, match="cannot read"):
        read_graphdef(tmp_path / "missing.pb")
    other = tmp_path / "other.pb"  # a valid GraphDef, but not SSDLite
    other.write_bytes(_node("w", "Const", [("value", _float_tensor(np.ones(3)))]))
    with pytest.raises(GraphDefError, match="not an SSDLite-MobileNetV2 graph"):
        import_ssdlite(other)


def test_ssd_anchors_layout():
    anchors = ssd_anchors()
    assert anchors.shape == (19 * 19 * 3 + (100 + 25 + 9 + 4 + 1) * 6, 4) == (1917, 4)
    c = 0.5 / 19  # first cell's centre; first anchor: scale 0.1, ratio 1
    np.testing.assert_allclose(anchors[0], [c - 0.05, c - 0.05, c + 0.05, c + 0.05], atol=1e-7)
    # second anchor: scale 0.2, ratio 2 -> h = 0.2 / sqrt 2, w = 0.2 * sqrt 2
    h, w = 0.2 / np.sqrt(2), 0.2 * np.sqrt(2)
    np.testing.assert_allclose(anchors[1], [c - h / 2, c - w / 2, c + h / 2, c + w / 2], atol=1e-6)
    # last anchor: the 1x1 map's interpolated one, sqrt(0.95 * 1.0), centred
    s = np.sqrt(0.95)
    np.testing.assert_allclose(anchors[-1], [0.5 - s / 2, 0.5 - s / 2, 0.5 + s / 2, 0.5 + s / 2], atol=1e-6)
    assert [len(s) for s in SSDAnchorSpec().box_specs()] == [3, 6, 6, 6, 6, 6]


def test_box_coder_round_trip():
    rng = np.random.default_rng(0)
    lo = rng.uniform(0, 0.8, (50, 2))
    boxes = np.concatenate([lo, lo + rng.uniform(0.01, 0.2, (50, 2))], axis=1).astype(np.float32)
    anchors = ssd_anchors()[:50]
    np.testing.assert_allclose(decode(encode(boxes, anchors), anchors), boxes, atol=1e-5)
    np.testing.assert_allclose(encode(anchors, anchors), 0.0, atol=1e-5)


def test_nms_matches_the_host_reference_and_pads():
    rng = np.random.default_rng(1)
    lo = rng.uniform(0, 0.7, (200, 2))
    boxes = np.concatenate([lo, lo + rng.uniform(0.05, 0.3, (200, 2))], axis=1).astype(np.float32)
    scores = rng.uniform(0, 1, 200).astype(np.float32)
    idx, valid = non_max_suppression(jnp.asarray(boxes), jnp.asarray(scores), 150, 0.5, 0.3)
    idx, valid = np.asarray(idx), np.asarray(valid)
    tlwh = np.concatenate([boxes[:, [1, 0]], boxes[:, [3, 2]] - boxes[:, [1, 0]]], axis=1)
    above = np.flatnonzero(scores > 0.3)
    expected = above[greedy_nms(tlwh[above], scores[above], 0.5)]
    assert valid.sum() == len(expected) < 150
    np.testing.assert_array_equal(idx[valid], expected)
    assert not valid[len(expected):].any()  # padding at the end


def test_tf1_resize_follows_its_formula():
    image = np.random.default_rng(2).uniform(0, 255, (1, 7, 5, 3)).astype(np.float32)
    out = np.asarray(resize_bilinear_tf1(jnp.asarray(image), 3, 4))

    def reference(img, oh, ow):
        h, w = img.shape[:2]
        res = np.zeros((oh, ow, img.shape[2]))
        for y in range(oh):
            sy = y * h / oh
            y0, y1, fy = int(np.floor(sy)), min(int(np.floor(sy)) + 1, h - 1), sy - np.floor(sy)
            for x in range(ow):
                sx = x * w / ow
                x0, x1, fx = int(np.floor(sx)), min(int(np.floor(sx)) + 1, w - 1), sx - np.floor(sx)
                top = img[y0, x0] + (img[y0, x1] - img[y0, x0]) * fx
                bottom = img[y1, x0] + (img[y1, x1] - img[y1, x0]) * fx
                res[y, x] = top + (bottom - top) * fy
        return res

    np.testing.assert_allclose(out[0], reference(image[0], 3, 4), rtol=1e-5)
    np.testing.assert_array_equal(np.asarray(resize_bilinear_tf1(jnp.asarray(image), 7, 5)), image)


@pytest.mark.parametrize("padding", [None, 1])  # TensorFlow's SAME, PyTorch's padding=1
@pytest.mark.parametrize("size,stride", [((9, 7), 1), ((9, 7), 2), ((10, 10), 2)])
def test_depthwise_conv_equals_grouped_convolution(size, stride, padding):
    x = jax.random.normal(jax.random.key(0), (2, *size, 5))
    module = DepthwiseConv(3, stride, padding)
    params = module.init(jax.random.key(1), x)
    params = jax.tree.map(lambda p: jax.random.normal(jax.random.key(2), p.shape), params)
    ours = module.apply(params, x)
    kernel, bias = params["params"]["kernel"], params["params"]["bias"]
    theirs = jax.lax.conv_general_dilated(x, kernel, (stride, stride), "SAME" if padding is None else ((1, 1), (1, 1)),
                                          dimension_numbers=("NHWC", "HWIO", "NHWC"),
                                          feature_group_count=5) + bias
    np.testing.assert_allclose(ours, theirs, atol=1e-5)


def test_tile_windows_cover_the_frame_with_overlap():
    windows = tile_windows(576, 768, 2, 2, 0.25)
    assert len(windows) == 4
    covered = np.zeros((576, 768), bool)
    for y0, x0, y1, x1 in windows:
        assert 0 <= y0 < y1 <= 576 and 0 <= x0 < x1 <= 768
        covered[y0:y1, x0:x1] = True
    assert covered.all()
    (a, b) = windows[0], windows[1]
    assert a[3] - b[1] >= 0.2 * (a[3] - a[1])  # neighbours share about a quarter of a tile
    assert tile_windows(100, 50, 1, 1, 0.25) == [(0, 0, 100, 50)]


def test_average_precision_on_a_hand_case():
    # Frame 1: two gt boxes; detections 0.9 (hits gt A), 0.8 (miss), 0.7 (hits gt B).
    gt_tlwh = np.array([[0, 0, 10, 10], [50, 50, 10, 10], [100, 100, 10, 10]], float)
    gt_frames, ignore = np.array([1, 1, 1]), np.array([False, False, True])
    det_tlwh = np.array([[0, 0, 10, 10], [200, 200, 10, 10], [51, 51, 10, 10], [100, 100, 10, 10]], float)
    scores = np.array([0.9, 0.8, 0.7, 0.95])
    s = score_detections(np.ones(4, int), det_tlwh, scores, gt_frames, gt_tlwh, ignore, score_threshold=0.75)
    # The 0.95 detection sits on an ignored box: neither TP nor FP. Precision/recall points:
    # (1.0, 0.5), (0.5, 0.5), (0.667, 1.0) -> AP = 0.5 * 1 + 0.5 * 0.667
    assert s.ap50 == pytest.approx(0.5 + 0.5 * 2 / 3)
    assert s.max_recall == 1.0 and s.recall == 0.5 and s.precision == 0.5
    assert s.num_gt == 2
    # IoU of the 0.7 detection with gt B is 81/119 = 0.68: a hit at 0.5-0.65, a miss from 0.7 on.
    assert s.ap50_95 < s.ap50
