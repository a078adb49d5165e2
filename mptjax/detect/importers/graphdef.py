"""A minimal reader for TensorFlow frozen GraphDef files (`.pb`), without TensorFlow.

Only what an importer needs: node names, ops, inputs, and the attributes that carry
constants (`value` tensors), strides, padding and similar scalars. The protobuf wire
format is decoded directly (`protobuf.py`), which keeps the `protobuf` package and
TensorFlow's generated schema out of our dependencies.

Field numbers are those of tensorflow/core/framework/{graph,node_def,attr_value,tensor,
tensor_shape,types}.proto.
"""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path
from typing import Any

import numpy as np

from mptjax.detect.importers.protobuf import WireError, fields, packed_or_scalar, signed
from mptjax.errors import UserError


class GraphDefError(UserError, ValueError):
    """The file is not a readable TensorFlow GraphDef."""


# tensorflow DataType enum -> NumPy dtype, for the types constants use.
_DTYPES = {1: np.float32, 2: np.float64, 3: np.int32, 4: np.uint8, 6: np.int8, 9: np.int64, 10: np.bool_}


@dataclasses.dataclass(frozen=True)
class Node:
    """One NodeDef: `attr` maps names to decoded values (numbers, bytes, lists, arrays)."""

    name: str
    op: str
    inputs: tuple[str, ...]
    attr: dict[str, Any]


def _shape(buf: bytes) -> tuple[int, ...]:
    dims = []
    for number, _, value in fields(buf):
        if number == 2:  # Dim
            size = 0
            for n, _, v in fields(value):
                if n == 1:
                    size = signed(v)
            dims.append(size)
    return tuple(dims)


def _tensor(buf: bytes) -> np.ndarray:
    dtype_code, shape, content = 1, (), None
    values: list = []
    for number, wire, value in fields(buf):
        if number == 1:
            dtype_code = value
        elif number == 2:
            shape = _shape(value)
        elif number == 4:
            content = value
        elif number == 5:
            values += packed_or_scalar(wire, value, "f")
        elif number == 6:
            values += packed_or_scalar(wire, value, "d")
        elif number in (7, 10, 11):  # int_val, int64_val, bool_val
            values += packed_or_scalar(wire, value, "q")
    if dtype_code not in _DTYPES:
        return np.zeros(0)  # string and other tensors: not needed by the importer
    dtype = np.dtype(_DTYPES[dtype_code])
    size = int(np.prod(shape)) if shape else 1
    if content is not None:
        array = np.frombuffer(content, dtype=dtype.newbyteorder("<")).astype(dtype)
    elif len(values) == size or not values:
        array = np.asarray(values, dtype=dtype)
    else:  # one value stands for the whole (splat) tensor
        array = np.full(size, values[-1], dtype=dtype)
    if array.size != size:
        raise GraphDefError(f"tensor of shape {shape} holds {array.size} values")
    return array.reshape(shape)


def _attr_value(buf: bytes) -> Any:
    for number, wire, value in fields(buf):
        if number == 1:  # ListValue
            items: list = []
            for n, w, v in fields(value):
                if n == 2:
                    items.append(bytes(v))
                elif n == 3:
                    items += packed_or_scalar(w, v, "q")
                elif n == 4:
                    items += packed_or_scalar(w, v, "f")
            return items
        if number == 2:
            return bytes(value)
        if number in (3, 6):
            return signed(value)
        if number == 4:
            return struct.unpack("<f", value)[0]
        if number == 5:
            return bool(value)
        if number == 7:
            return _shape(value)
        if number == 8:
            return _tensor(value)
    return None


def _node(buf: bytes) -> Node:
    name = op = ""
    inputs: list[str] = []
    attr: dict[str, Any] = {}
    for number, _, value in fields(buf):
        if number == 1:
            name = value.decode()
        elif number == 2:
            op = value.decode()
        elif number == 3:
            inputs.append(value.decode())
        elif number == 5:  # map entry: key = 1, value = 2
            key, val = "", None
            for n, _, v in fields(value):
                if n == 1:
                    key = v.decode()
                elif n == 2:
                    val = _attr_value(v)
            attr[key] = val
    return Node(name, op, tuple(inputs), attr)


def read_graphdef(path: str | Path) -> dict[str, Node]:
    """Reads a frozen GraphDef: node name -> Node, in file order.

    Raises GraphDefError naming the file when it is unreadable or not a GraphDef.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise GraphDefError(f"{path}: cannot read: {err.strerror}") from None
    nodes: dict[str, Node] = {}
    try:
        for number, wire, value in fields(data):
            if number == 1 and wire == 2:
                node = _node(value)
                nodes[node.name] = node
    except (GraphDefError, WireError, UnicodeDecodeError, struct.error) as err:
        raise GraphDefError(f"{path}: not a TensorFlow GraphDef ({err})") from None
    if not nodes or not all(n.op for n in nodes.values()):
        raise GraphDefError(f"{path}: not a TensorFlow GraphDef (no nodes with ops)")
    return nodes
