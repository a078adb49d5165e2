"""A minimal reader for ONNX models (`.onnx`), without the `onnx` package.

Only what an importer needs: the graph's nodes in file order (ONNX stores them
topologically sorted; exporters write them in execution order), their integer and float
attributes, and the initializers as NumPy arrays. Field numbers are those of onnx/onnx.proto
(ModelProto, GraphProto, NodeProto, AttributeProto, TensorProto).
"""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path
from typing import Any

import numpy as np

from mptjax.detect.importers.protobuf import WireError, fields, packed_or_scalar, signed
from mptjax.errors import UserError


class OnnxError(UserError, ValueError):
    """The file is not a readable ONNX model."""


# TensorProto.DataType -> NumPy dtype, for the types weights use.
_DTYPES = {1: np.float32, 2: np.uint8, 3: np.int8, 6: np.int32, 7: np.int64, 9: np.bool_, 10: np.float16,
           11: np.float64}


@dataclasses.dataclass(frozen=True)
class OnnxNode:
    op: str
    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    attrs: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class OnnxGraph:
    nodes: tuple[OnnxNode, ...]
    initializers: dict[str, np.ndarray]
    inputs: tuple[str, ...]


def _tensor(buf: bytes) -> tuple[str, np.ndarray]:
    dims: list[int] = []
    dtype_code, name, raw = 1, "", None
    values: list = []
    for number, wire, value in fields(buf):
        if number == 1:
            dims += packed_or_scalar(wire, value, "q")
        elif number == 2:
            dtype_code = value
        elif number == 4:
            values += packed_or_scalar(wire, value, "f")
        elif number in (5, 7):  # int32_data, int64_data
            values += packed_or_scalar(wire, value, "q")
        elif number == 8:
            name = value.decode()
        elif number == 9:
            raw = value
        elif number == 10:
            values += packed_or_scalar(wire, value, "d")
        elif number == 14 and value == 1:
            raise OnnxError(f"tensor {name or '?'} is stored in an external file (not supported)")
    if dtype_code not in _DTYPES:
        return name, np.zeros(0)  # strings and other types: not needed by the importer
    dtype = np.dtype(_DTYPES[dtype_code])
    size = int(np.prod(dims)) if dims else 1
    array = np.frombuffer(raw, dtype=dtype.newbyteorder("<")).astype(dtype) if raw is not None \
        else np.asarray(values, dtype=dtype)
    if array.size != size:
        raise OnnxError(f"tensor {name or '?'} of shape {dims} holds {array.size} values")
    return name, array.reshape(dims)


def _attribute(buf: bytes) -> tuple[str, Any]:
    name, value_out = "", None
    ints: list[int] = []
    floats: list[float] = []
    for number, wire, value in fields(buf):
        if number == 1:
            name = value.decode()
        elif number == 2:
            value_out = struct.unpack("<f", value)[0]
        elif number == 3:
            value_out = signed(value)
        elif number == 4:
            value_out = bytes(value)
        elif number == 5:
            value_out = _tensor(value)[1]
        elif number == 7:
            floats += packed_or_scalar(wire, value, "f")
        elif number == 8:
            ints += packed_or_scalar(wire, value, "q")
    if ints or floats:
        value_out = tuple(ints or floats)
    return name, value_out


def _node(buf: bytes) -> OnnxNode:
    inputs, outputs, attrs = [], [], {}
    name = op = ""
    for number, _, value in fields(buf):
        if number == 1:
            inputs.append(value.decode())
        elif number == 2:
            outputs.append(value.decode())
        elif number == 3:
            name = value.decode()
        elif number == 4:
            op = value.decode()
        elif number == 5:
            key, val = _attribute(value)
            attrs[key] = val
    return OnnxNode(op, name, tuple(inputs), tuple(outputs), attrs)


def _value_info_name(buf: bytes) -> str:
    return next((v.decode() for n, _, v in fields(buf) if n == 1), "")


def read_onnx(path: str | Path) -> OnnxGraph:
    """Reads an ONNX model's graph. Raises OnnxError naming the file when it is unreadable,
    truncated or not an ONNX model."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise OnnxError(f"{path}: cannot read: {err.strerror}") from None
    try:
        graphs = [value for number, wire, value in fields(data) if number == 7 and wire == 2]
        if len(graphs) != 1:
            raise OnnxError("no graph")
        nodes, initializers, inputs = [], {}, []
        for number, _, value in fields(graphs[0]):
            if number == 1:
                nodes.append(_node(value))
            elif number == 5:
                name, array = _tensor(value)
                initializers[name] = array
            elif number == 11:
                inputs.append(_value_info_name(value))
    except (OnnxError, WireError, UnicodeDecodeError, struct.error, ValueError) as err:
        raise OnnxError(f"{path}: not a readable ONNX model ({err})") from None
    if not nodes or not all(n.op for n in nodes):
        raise OnnxError(f"{path}: not a readable ONNX model (no nodes with ops)")
    return OnnxGraph(tuple(nodes), initializers, tuple(i for i in inputs if i not in initializers))
