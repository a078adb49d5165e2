"""The protobuf wire format, decoded directly: enough to read TensorFlow GraphDefs and ONNX
models without the `protobuf` package or any generated schema.

A message is a sequence of (field number, wire type, value); nested messages are
length-delimited bytes decoded again by `fields`.
"""

import struct
from collections.abc import Iterator

from mptjax.errors import UserError


class WireError(UserError, ValueError):
    """The bytes are not a well-formed protobuf message."""


def varint(buf: bytes, pos: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        if pos >= len(buf):
            raise WireError("truncated varint")
        byte = buf[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return result, pos
        shift += 7
        if shift > 63:
            raise WireError("varint longer than 64 bits")


def fields(buf: bytes) -> Iterator[tuple[int, int, int | bytes]]:
    """Yields (field number, wire type, value) of one message; value is int or bytes."""
    pos = 0
    while pos < len(buf):
        key, pos = varint(buf, pos)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = varint(buf, pos)
        elif wire == 1:
            value, pos = buf[pos : pos + 8], pos + 8
        elif wire == 2:
            size, pos = varint(buf, pos)
            if pos + size > len(buf):
                raise WireError("length-delimited field runs past the end of its message")
            value, pos = buf[pos : pos + size], pos + size
        elif wire == 5:
            value, pos = buf[pos : pos + 4], pos + 4
        else:
            raise WireError(f"unsupported protobuf wire type {wire}")
        yield number, wire, value


def signed(value: int) -> int:
    return value - (1 << 64) if value >= 1 << 63 else value


def packed_or_scalar(wire: int, value: int | bytes, fmt: str) -> list:
    """Repeated numeric fields come packed (wire 2) or one per field."""
    if wire == 2:
        if fmt in "fd":
            return list(struct.unpack(f"<{len(value) // struct.calcsize(fmt)}{fmt}", value))
        out, pos = [], 0
        while pos < len(value):
            v, pos = varint(value, pos)
            out.append(signed(v))
        return out
    if fmt in "fd":
        return [struct.unpack("<" + fmt, value)[0]]
    return [signed(value)]


