"""YOLOX weights from an ONNX export or a PyTorch checkpoint -> Flax parameters (`yolox.YOLOX`).

Both sources become one list of convolutions in the Flax model's execution order, each a
PyTorch-layout kernel [O, I / groups, k, k] and bias [O] with batch norm folded in, checked
against the model's shapes (`_assemble`):
- ONNX: each Conv node mapped to the model's layer at its place in the network
  (`conv_graph.match`: what feeds it and what it feeds, never its position in the file, which
  exporters order differently), so official YOLOX exports and mmdeploy's end-to-end ones (a
  Reshape/Transpose Focus, an NMS tail, which are ignored) both import; a BatchNormalization
  after a Conv (an export without constant folding) is folded here. No node names are used.
- PyTorch (the official `yolox_*.pth`, ByteTrack's `*.pth.tar`): the state dict's names,
  which are the official code's module paths (the Flax modules carry the same names).
The model size and the number of classes are read from the source, never assumed.
"""

from __future__ import annotations

import hashlib
import os
import re
import urllib.error
import urllib.request
from functools import cache
from pathlib import Path

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from mptjax.detect.importers.conv_graph import ConvGraph, jaxpr_conv_graph, match, onnx_conv_graph
from mptjax.detect.importers.onnx_graph import OnnxError, read_onnx
from mptjax.detect.importers.torch_checkpoint import CheckpointError, read_checkpoint
from mptjax.detect.models.layers import DepthwiseConv, PointwiseConv
from mptjax.detect.models.yolox import BN_EPS, SIZES, YOLOX, YOLOXSpec
from mptjax.detect.weights import WeightsError, cache_dir
from mptjax.io.atomic import write_bytes

COCO_CLASSES = (
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat", "traffic light",
    "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog", "horse", "sheep", "cow",
    "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella", "handbag", "tie", "suitcase", "frisbee",
    "skis", "snowboard", "sports ball", "kite", "baseball bat", "baseball glove", "skateboard", "surfboard",
    "tennis racket", "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple",
    "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "couch",
    "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote", "keyboard",
    "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book", "clock", "vase", "scissors",
    "teddy bear", "hair drier", "toothbrush",
)  # fmt: skip


# Megvii's release files; MPTJAX_YOLOX_URL replaces the base (a mirror, or the tests' local server).
RELEASE_URL = "https://github.com/Megvii-BaseDetection/YOLOX/releases/download/0.1.1rc0"
RELEASES = tuple(f"yolox_{size}" for size in SIZES)


def class_names(num_classes: int) -> tuple[str, ...]:
    """COCO's names for an 80-class model; 'person' for a one-class model (ByteTrack's)."""
    if num_classes == len(COCO_CLASSES):
        return COCO_CLASSES
    if num_classes == 1:
        return ("person",)
    return tuple(f"class_{i}" for i in range(num_classes))


@cache
def conv_layers(spec: YOLOXSpec) -> tuple[tuple[tuple[str, ...], int, int, tuple[int, ...]], ...]:
    """(parameter path, groups, stride, kernel shape HWIO) of every convolution, in execution order.

    Flax stores parameters sorted by name, so the order is recorded by intercepting the
    convolutions' calls while the model is traced on a small input (shapes only, no arithmetic);
    the same trace gives the kernel shapes.
    """
    calls = []

    def record(next_fun, args, kwargs, context):
        module = context.module
        if context.method_name == "__call__" and isinstance(module, (DepthwiseConv, PointwiseConv, nn.Conv)):
            groups, stride = 1, 1
            if isinstance(module, DepthwiseConv):
                groups, stride = args[0].shape[-1], module.stride
            elif isinstance(module, nn.Conv):
                stride = module.strides if isinstance(module.strides, int) else module.strides[0]
            calls.append((tuple(module.scope.path), groups, stride))
        return next_fun(*args, **kwargs)

    with nn.intercept_methods(record):
        variables = jax.eval_shape(YOLOX(spec).init, jax.random.key(0), jnp.zeros((1, 64, 64, 3), jnp.float32))
    flat = jax.tree_util.tree_flatten_with_path(variables["params"])[0]
    kernels = {tuple(k.key for k in path[:-1]): leaf.shape for path, leaf in flat if path[-1].key == "kernel"}
    return tuple((path, groups, stride, kernels[path]) for path, groups, stride in calls)


def _assemble(spec: YOLOXSpec, convs: list[tuple[np.ndarray, np.ndarray]], source: Path) -> dict:
    """Kernels [O, I / g, k, k] and biases [O] in execution order -> the Flax parameter tree."""
    layers = conv_layers(spec)
    if len(convs) != len(layers):
        raise WeightsError(f"{source}: {len(convs)} convolutions, YOLOX-{spec.size} has {len(layers)}")
    params: dict = {}
    for index, ((path, _, _, expected), (kernel, bias)) in enumerate(zip(layers, convs, strict=True)):
        hwio = np.ascontiguousarray(np.transpose(kernel, (2, 3, 1, 0)), dtype=np.float32)
        if hwio.shape != expected or bias.shape != (hwio.shape[-1],):
            raise WeightsError(f"{source}: convolution {index} ({'/'.join(path)}) has kernel {tuple(kernel.shape)}, "
                               f"YOLOX-{spec.size} expects {expected} (HWIO): not this YOLOX model")
        node = params
        for key in path:
            node = node.setdefault(key, {})
        node["kernel"], node["bias"] = hwio, np.asarray(bias, np.float32)
    return params


def _fold(kernel, bias, gamma, beta, mean, var, eps):
    """Batch norm after a convolution, folded into it: -> (kernel, bias)."""
    scale = gamma / np.sqrt(var + eps)
    return kernel * scale[:, None, None, None], beta + ((bias if bias is not None else 0.0) - mean) * scale


def _meta(spec: YOLOXSpec, source_format: str) -> dict:
    return {"model": "yolox", "spec": {"size": spec.size, "num_classes": spec.num_classes},
            "classes": list(class_names(spec.num_classes)), "source_format": source_format}


_MARKER = "mptjax_conv_"
_CONVS = (DepthwiseConv, PointwiseConv, nn.Conv)


def _normalised(hwio: tuple[int, ...], groups: int, stride: int) -> tuple[int, ...]:
    """A Flax kernel shape HWIO -> ``conv_graph``'s (out, in / groups, kh, kw, groups, stride)."""
    return (hwio[3], hwio[2], hwio[0], hwio[1], groups, stride)


@cache
def model_conv_graph(spec: YOLOXSpec) -> ConvGraph:
    """The Flax model's convolutions as a ``conv_graph.ConvGraph`` (in ``conv_layers`` order):
    traced once on a small input with every convolution's input and output marked."""
    def marked(tag, index, x):
        def identity(y):
            return y
        identity.__name__ = f"{_MARKER}{tag}_{index}"
        return jax.jit(identity)(x)

    calls = []

    def mark(next_fun, args, kwargs, context):
        if context.method_name != "__call__" or not isinstance(context.module, _CONVS):
            return next_fun(*args, **kwargs)
        index = len(calls)
        calls.append(index)
        return marked("out", index, next_fun(marked("in", index, args[0]), *args[1:], **kwargs))

    model, image = YOLOX(spec), jnp.zeros((1, 64, 64, 3), jnp.float32)
    variables = jax.eval_shape(model.init, jax.random.key(0), image)
    with nn.intercept_methods(mark):
        jaxpr = jax.make_jaxpr(model.apply)(variables, image).jaxpr
    return jaxpr_conv_graph(jaxpr, [_normalised(k, g, s) for _, g, s, k in conv_layers(spec)], _MARKER)


def _onnx_weights(node, weights: dict, consumers: dict) -> tuple[np.ndarray, np.ndarray]:
    """A Conv node's (kernel, bias; its weights constant: checked by ``import_onnx``'s
    ``kernel_of``), a batch norm after it folded in."""
    kernel = weights[node.inputs[1]].astype(np.float32)
    bias = weights[node.inputs[2]].astype(np.float32) if len(node.inputs) > 2 and node.inputs[2] else None
    after = consumers.get(node.outputs[0], [])
    if len(after) == 1 and after[0].op == "BatchNormalization":
        gamma, beta, mean, var = (weights[name].astype(np.float32) for name in after[0].inputs[1:5])
        kernel, bias = _fold(kernel, bias, gamma, beta, mean, var, after[0].attrs.get("epsilon", 1e-5))
    return kernel, np.zeros(kernel.shape[0], np.float32) if bias is None else bias


def _class_count(graph: ConvGraph) -> int:
    """The classes of a YOLOX head: of its 3 x 3 prediction convolutions (those feeding no
    other), 4 outputs (box), 1 (objectness) and C (classes)."""
    fed = {j for parts in graph.inputs for part in parts for j in part}
    outs = sorted(graph.kernels[i][0] for i in range(len(graph.kernels)) if i not in fed)
    if outs.count(1) == 6:
        return 1
    if outs.count(4) == 6:
        return 4
    return next((o for o in outs if o not in (1, 4)), 1)


def import_onnx(path: str | Path) -> tuple[dict, dict]:
    """A YOLOX ONNX export -> (params, metadata); the size is the one whose graph matches."""
    path = Path(path)
    try:
        graph = read_onnx(path)
    except OnnxError as err:
        raise WeightsError(str(err)) from None
    weights = graph.initializers

    def kernel_of(node):
        if node.inputs[1] not in weights:
            raise WeightsError(f"{path}: Conv node {node.name or node.outputs[0]} has no constant weights")
        shape = tuple(int(d) for d in weights[node.inputs[1]].shape)
        return (*shape, int(node.attrs.get("group", 1)), int(node.attrs.get("strides", (1, 1))[0]))

    source, nodes = onnx_conv_graph(graph.nodes, kernel_of)
    consumers: dict[str, list] = {}
    for node in graph.nodes:
        for name in node.inputs:
            consumers.setdefault(name, []).append(node)
    num_classes, why = _class_count(source), None
    for size in SIZES:
        spec = YOLOXSpec(size, num_classes)
        try:
            mapping = match(source, model_conv_graph(spec))
        except ValueError as err:
            why = why or (str(err) if len(conv_layers(spec)) == len(nodes) else None)
            continue
        convs = [_onnx_weights(nodes[j], weights, consumers) for j in mapping]
        return _assemble(spec, convs, path), _meta(spec, "onnx")
    raise WeightsError(f"{path}: an ONNX model with {len(nodes)} convolutions that map onto no YOLOX size "
                       f"({', '.join(SIZES)}){f': {why}' if why else ''}: not a YOLOX export this reads")


def _torch_name(path: tuple[str, ...]) -> str:
    """Flax path -> the official module path: list indices `name_3` become `name.3`."""
    return ".".join(re.sub(r"_(\d+)(?=_\d|$)", r".\1", key) for key in path)


def _checkpoint_spec(state: dict, path: Path) -> YOLOXSpec:
    stem = state.get("backbone.backbone.stem.conv.conv.weight")
    preds = state.get("head.cls_preds.0.weight")
    if stem is None or preds is None:
        raise WeightsError(f"{path}: not a YOLOX checkpoint (no backbone.backbone.stem or head.cls_preds weights)")
    depthwise = "backbone.backbone.dark2.0.dconv.conv.weight" in state
    bottlenecks = len({k.split(".")[5] for k in state if k.startswith("backbone.backbone.dark3.1.m.")})
    for size, (_, _, dw) in SIZES.items():
        spec = YOLOXSpec(size, int(preds.shape[0]))
        if spec.channels(64) == stem.shape[0] and dw == depthwise and spec.repeats(3) * 3 == bottlenecks:
            return spec
    raise WeightsError(f"{path}: a YOLOX-like checkpoint of no known size (stem width {stem.shape[0]}, "
                       f"depthwise {depthwise}, {bottlenecks} bottlenecks in dark3)")


def import_checkpoint(path: str | Path) -> tuple[dict, dict]:
    """A YOLOX / ByteTrack PyTorch checkpoint -> (params, metadata). Needs no torch."""
    path = Path(path)
    try:
        saved = read_checkpoint(path)
    except CheckpointError as err:
        raise WeightsError(str(err)) from None
    state = saved.get("model", saved) if isinstance(saved, dict) else None
    if not isinstance(state, dict) or not all(isinstance(v, np.ndarray) for v in state.values()):
        raise WeightsError(f"{path}: not a YOLOX checkpoint (no state dict under 'model')")
    spec = _checkpoint_spec(state, path)
    convs = []
    for layer, *_ in conv_layers(spec):
        name = _torch_name(layer)
        if layer[-1] == "conv":  # a BaseConv's convolution; its batch norm is the sibling `bn`
            parent = name.rsplit(".", 1)[0]
            keys = [f"{name}.weight", *(f"{parent}.bn.{k}" for k in ("weight", "bias", "running_mean", "running_var"))]
        else:  # a plain prediction convolution with a bias
            keys = [f"{name}.weight", f"{name}.bias"]
        missing = [k for k in keys if k not in state]
        if missing:
            raise WeightsError(f"{path}: not a YOLOX-{spec.size} checkpoint (missing {missing[0]})")
        arrays = [state[k].astype(np.float32) for k in keys]
        convs.append(_fold(arrays[0], None, *arrays[1:], BN_EPS) if len(arrays) == 5 else tuple(arrays))
    return _assemble(spec, convs, path), _meta(spec, "pytorch")


def import_yolox(path: str | Path, num_classes: int | None = None) -> tuple[dict, dict]:
    """An ONNX export or a PyTorch checkpoint (told apart by content) -> (params, metadata).

    `num_classes`, when given, must be the source's: a mismatch is an error, not a guess.
    """
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: no such file")
    with path.open("rb") as file:
        is_zip = file.read(4) == b"PK\x03\x04"
    if not is_zip and path.suffix.lower() in (".pth", ".pt", ".tar"):
        raise WeightsError(f"{path}: not a PyTorch checkpoint in torch.save's zip format (the one this "
                           "reads), and a .pth is not an ONNX export")
    params, meta = import_checkpoint(path) if is_zip else import_onnx(path)
    found = meta["spec"]["num_classes"]
    if num_classes is not None and num_classes != found:
        raise WeightsError(f"{path}: the model has {found} classes, --num-classes says {num_classes}")
    return params, meta


def download_release(name: str, sha256: str | None = None) -> Path:
    """Downloads the official release checkpoint `name` (e.g. yolox_s) into the cache's
    sources folder, atomically, checking `sha256` when given -> the file's path."""
    if name not in RELEASES:
        raise WeightsError(f"--download {name!r}: choose from {', '.join(RELEASES)}")
    url = f"{os.environ.get('MPTJAX_YOLOX_URL', RELEASE_URL).rstrip('/')}/{name}.pth"
    try:
        with urllib.request.urlopen(url, timeout=60) as response:
            data = response.read()
    except (urllib.error.URLError, OSError) as err:
        raise WeightsError(f"could not download {url}: {getattr(err, 'reason', err)} (no internet? "
                           "download it elsewhere and run `mptjax weights import-yolox FILE`)") from None
    digest = hashlib.sha256(data).hexdigest()
    if sha256 is not None and digest != sha256.lower():
        raise WeightsError(f"{url}: SHA-256 {digest}, expected {sha256}: not the file you asked for (nothing saved)")
    target = cache_dir() / "sources" / "yolox" / f"{name}.pth"
    write_bytes(target, data)
    return target
