"""Maps the constants of the TF Object Detection API's SSDLite-MobileNetV2 frozen graph onto
the parameters of `mptjax.detect.models.ssdlite.SSDLite`, folding each batch norm into its conv.

The graph must be the API's `ssdlite_mobilenet_v2` export (node names
`FeatureExtractor/MobilenetV2/...`, `BoxPredictor_<i>/...`); anything else is refused with
the first node or shape that does not fit.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mptjax.detect.importers.graphdef import GraphDefError, Node, read_graphdef
from mptjax.detect.models.ssdlite import EXTRA_LAYERS, MOBILENET_V2_BLOCKS, SSDLite

MOBILENET = "FeatureExtractor/MobilenetV2"
POSTPROCESS_NMS = ("Postprocessor/BatchMultiClassNonMaxSuppression/map/while/MultiClassNonMaxSuppression/"
                   "non_max_suppression")


def _tf_names() -> dict[tuple[str, ...], str]:
    """Flax module path -> TF scope of the conv (weights) and its BatchNorm or biases."""
    names = {("features", "Conv", "conv"): f"{MOBILENET}/Conv"}
    for i, (expansion, _, _) in enumerate(MOBILENET_V2_BLOCKS):
        scope = f"{MOBILENET}/expanded_conv" + (f"_{i}" if i else "")
        parts = ("expand", "depthwise", "project") if expansion != 1 else ("depthwise", "project")
        for part in parts:
            names[("features", f"block_{i}", part, "conv")] = f"{scope}/{part}"
    names[("features", "Conv_1", "conv")] = f"{MOBILENET}/Conv_1"
    for k, (bottleneck, features) in enumerate(EXTRA_LAYERS):
        layer = k + 2
        names[("features", f"extra_{k}_1x1", "conv")] = f"{MOBILENET}/layer_19_1_Conv2d_{layer}_1x1_{bottleneck}"
        stem = f"{MOBILENET}/layer_19_2_Conv2d_{layer}_3x3_s2_{features}"
        names[("features", f"extra_{k}_depthwise", "conv")] = f"{stem}_depthwise"
        names[("features", f"extra_{k}_3x3", "conv")] = stem
    for i in range(6):
        for ours, theirs in (("box", "BoxEncodingPredictor"), ("class", "ClassPredictor")):
            names[(f"{ours}_{i}", "depthwise", "conv")] = f"BoxPredictor_{i}/{theirs}_depthwise"
            names[(f"{ours}_{i}", "conv")] = f"BoxPredictor_{i}/{theirs}"
    return names


def _const(nodes: dict[str, Node], name: str, path: Path) -> np.ndarray:
    node = nodes.get(name)
    if node is None or node.op != "Const":
        raise GraphDefError(f"{path}: not an SSDLite-MobileNetV2 graph: no constant {name!r}")
    return np.asarray(node.attr["value"], np.float32)


def _folded(nodes, scope, path, epsilon) -> tuple[np.ndarray, np.ndarray]:
    """(kernel [kh, kw, in, out] with depthwise as [kh, kw, 1, C], bias [out])."""
    depthwise = f"{scope}/depthwise_weights" in nodes
    kernel = _const(nodes, f"{scope}/depthwise_weights" if depthwise else f"{scope}/weights", path)
    if depthwise:  # TF [kh, kw, C, 1] -> Flax grouped conv [kh, kw, 1, C]
        kernel = kernel.reshape(kernel.shape[0], kernel.shape[1], 1, -1)
    if f"{scope}/biases" in nodes:
        return kernel, _const(nodes, f"{scope}/biases", path)
    bn = f"{scope}/BatchNorm"
    mean, var = _const(nodes, f"{bn}/moving_mean", path), _const(nodes, f"{bn}/moving_variance", path)
    gamma = _const(nodes, f"{bn}/gamma", path) if f"{bn}/gamma" in nodes else np.ones_like(mean)
    beta = _const(nodes, f"{bn}/beta", path) if f"{bn}/beta" in nodes else np.zeros_like(mean)
    scale = gamma / np.sqrt(var + epsilon)
    return kernel * scale, beta - mean * scale


def _epsilon(nodes) -> float:
    eps = {round(float(n.attr.get("epsilon", 1e-3)), 9) for n in nodes.values() if n.op == "FusedBatchNorm"}
    return eps.pop() if len(eps) == 1 else 1e-3


def _scalar(nodes, name, default):
    node = nodes.get(name)
    return float(node.attr["value"]) if node is not None and node.op == "Const" else default


def import_ssdlite(pb_path: str | Path) -> tuple[dict, dict]:
    """Reads the frozen graph -> (Flax params of `SSDLite`, metadata from the graph).

    Metadata: number of classes, input size, and the graph's own NMS settings.
    Raises GraphDefError naming the file for an unreadable or foreign graph.
    """
    path = Path(pb_path)
    nodes = read_graphdef(path)
    num_classes = _const(nodes, "BoxPredictor_0/ClassPredictor/biases", path).shape[0] // 3 - 1
    model = SSDLite(num_classes=num_classes)
    size = _const(nodes, "Preprocessor/map/while/ResizeImage/stack", path).astype(int).tolist()
    expected = jax.eval_shape(model.init, jax.random.key(0), jnp.zeros((1, *size, 3)))["params"]
    epsilon = _epsilon(nodes)
    params: dict = {}
    for module_path, scope in _tf_names().items():
        kernel, bias = _folded(nodes, scope, path, epsilon)
        want = expected
        for key in module_path:
            want = want[key]
        if kernel.shape != want["kernel"].shape or bias.shape != want["bias"].shape:
            raise GraphDefError(
                f"{path}: {scope} has shape {kernel.shape}, expected {want['kernel'].shape}: "
                "not the SSDLite-MobileNetV2 this importer knows"
            )
        leaf = params
        for key in module_path:
            leaf = leaf.setdefault(key, {})
        leaf["kernel"], leaf["bias"] = kernel, bias
    meta = {
        "model": "ssdlite_mobilenet_v2",
        "num_classes": int(num_classes),
        "input_size": size,
        "nms_iou_threshold": _scalar(nodes, f"{POSTPROCESS_NMS}/iou_threshold", 0.6),
        "nms_score_threshold": _scalar(nodes, f"{POSTPROCESS_NMS}/score_threshold", 1e-8),
        "max_detections": int(_scalar(nodes, f"{POSTPROCESS_NMS[: -len('/non_max_suppression')]}/Minimum/x", 100)),
    }
    return params, meta
