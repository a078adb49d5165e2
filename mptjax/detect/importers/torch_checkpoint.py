"""Reads PyTorch checkpoints (`torch.save`'s zip format) into NumPy arrays, without torch.

A checkpoint is a zip holding `<name>/data.pkl` (the pickled object; tensors refer to
storages by key) and `<name>/data/<key>` (each storage's raw little-endian bytes). The
unpickler admits only what a state dict is made of -- dicts, lists, numbers, strings and
tensors -- so that a checkpoint can never run code (as `torch.load(weights_only=True)`).
"""

from __future__ import annotations

import collections
import pickle
import zipfile
from pathlib import Path

import numpy as np

from mptjax.errors import UserError


class CheckpointError(UserError, ValueError):
    """The file is not a PyTorch checkpoint this reader can read; the message says why."""


_STORAGES = {
    "FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16,
    "LongStorage": np.int64, "IntStorage": np.int32, "ShortStorage": np.int16,
    "CharStorage": np.int8, "ByteStorage": np.uint8, "BoolStorage": np.bool_,
}  # fmt: skip


def _rebuild_tensor(storage, offset, size, stride, *_):
    """torch._utils._rebuild_tensor_v2: a strided view of a storage -> a NumPy copy."""
    if not size:
        return np.array(storage[offset])
    itemsize = storage.dtype.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=tuple(size),
                                           strides=tuple(s * itemsize for s in stride))
    return np.array(view)


def _rebuild_parameter(data, *_):
    return data


class _StateDictUnpickler(pickle.Unpickler):
    def __init__(self, file, archive: zipfile.ZipFile, prefix: str):
        super().__init__(file)
        self.archive, self.prefix = archive, prefix

    def find_class(self, module, name):
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if (module, name) == ("torch._utils", "_rebuild_parameter"):
            return _rebuild_parameter
        if module == "torch" and name in _STORAGES:
            return np.dtype(_STORAGES[name])
        raise CheckpointError(f"holds a {module}.{name}, which a weights file does not need (refused: "
                              "unpickling it could run code)")

    def persistent_load(self, pid):
        kind, dtype, key, _location, numel = pid
        if kind != "storage" or not isinstance(dtype, np.dtype):
            raise CheckpointError(f"unknown storage record {pid!r}")
        try:
            raw = self.archive.read(f"{self.prefix}/data/{key}")
        except KeyError:
            raise CheckpointError(f"storage {key} is missing (truncated file?)") from None
        if len(raw) < numel * dtype.itemsize:
            raise CheckpointError(f"storage {key} is shorter than its {numel} values (truncated file?)")
        return np.frombuffer(raw, dtype=dtype.newbyteorder("<"), count=numel).astype(dtype)


def read_checkpoint(path: str | Path) -> object:
    """`torch.save`'s zip file -> the saved object, tensors as NumPy arrays.

    Raises CheckpointError naming the file for anything else (the pre-1.6 legacy format, a
    truncated or corrupt zip, objects other than state-dict parts).
    """
    path = Path(path)
    try:
        archive = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise CheckpointError(f"{path}: not a PyTorch zip checkpoint (truncated, corrupt, or saved in the "
                              "pre-1.6 legacy format: re-save it with a current torch.save)") from None
    except OSError as err:
        raise CheckpointError(f"{path}: cannot read: {err.strerror}") from None
    with archive:
        pickles = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
        if len(pickles) != 1:
            raise CheckpointError(f"{path}: not a PyTorch checkpoint (no single data.pkl inside the zip)")
        prefix = pickles[0].split("/")[0]
        try:
            with archive.open(pickles[0]) as file:
                return _StateDictUnpickler(file, archive, prefix).load()
        except CheckpointError as err:
            raise CheckpointError(f"{path}: {err}") from None
        except (pickle.UnpicklingError, EOFError, ValueError, TypeError, zipfile.BadZipFile) as err:
            raise CheckpointError(f"{path}: corrupt checkpoint ({type(err).__name__}: {err})") from None
