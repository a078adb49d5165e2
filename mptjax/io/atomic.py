"""Atomic file writes: write a temporary file beside the target, then rename over it.

A crash or Ctrl-C mid-write leaves the old file (or none), never a half-written one.
"""

import json
import os
import tempfile
from pathlib import Path


def write_bytes(path, data):
    """Atomically replace ``path`` with ``data`` (bytes). Creates parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path, text):
    """Atomically replace ``path`` with ``text`` (UTF-8)."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path, data):
    """Atomically replace ``path`` with ``data`` as indented JSON (NumPy scalars as floats)."""
    write_text(path, json.dumps(data, indent=2, sort_keys=False, default=float) + "\n")
