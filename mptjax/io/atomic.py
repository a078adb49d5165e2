"""Atomic file writes: write a temporary file beside the target, then rename over it.

A crash or Ctrl-C mid-write leaves the old file (or none), never a half-written one; the
temporaries of a killed process are named so that ``stale_temporaries`` finds them. Files
get the mode the umask gives (0644 under the usual 022), as ``open`` would.
"""

import json
import os
import re
import tempfile
from pathlib import Path

from mptjax.errors import UserError

# .<target name>.<8 random characters>.tmp<the target's suffix>: the suffix kept last for
# writers that choose a format by it (OpenCV's video writer).
_TEMPORARY = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")


def _umask() -> int:
    """The process umask, read without changing it where the OS says it (Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def temporary(path: Path) -> tuple[int, str]:
    """(fd, name) of a new temporary file beside ``path``, with the mode a new file gets."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.chmod(tmp, 0o666 & ~_umask())
    return fd, tmp


def stale_temporaries(folder: Path) -> list[Path]:
    """Temporaries of this module's writers left in ``folder`` by a process that was killed."""
    return [p for p in Path(folder).iterdir() if p.is_file() and _TEMPORARY.match(p.name)]


class WriteFailed(OSError):
    """Writing an output failed part-way (a full disk, a quota, a file size limit, the device)
    or a writer found it incomplete; nothing of it was kept. Its message (``strerror``) names
    the file."""


def write_bytes(path, data):
    """Atomically replace ``path`` with ``data`` (bytes). Creates parent folders. A folder that
    refuses the file is an OSError naming ``path`` (not its temporary); a write that fails
    part-way (no room: a full disk, a quota, a file size limit; or the device) a ``WriteFailed``
    naming it, its temporary removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = temporary(path)
    except OSError as err:
        raise OSError(err.errno, err.strerror, str(path)) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise WriteFailed(err.errno, f"{path}: not written: {err.strerror or err}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path, text):
    """Atomically replace ``path`` with ``text`` (UTF-8)."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path, data):
    """Atomically replace ``path`` with ``data`` as indented JSON (NumPy scalars as floats)."""
    write_text(path, json.dumps(data, indent=2, sort_keys=False, default=float) + "\n")


class OutputError(UserError, ValueError):
    """An output path that cannot be written; the message names it and says why."""


def check_writable(path, what: str = "--out", inputs=()) -> Path:
    """Fail now, naming ``path``, if a file cannot be written there (before any long work):
    a folder in the way, a file above it, a folder that is not writable, or one of the files
    the command reads (``inputs``: paths, any that do not exist skipped), which it would replace."""
    path = Path(path)
    if path.exists():
        for source in map(Path, inputs):
            if source.is_file() and path.samefile(source):
                raise OutputError(f"{what} {path}: is {'an input' if source == path else f'the input {source}'} "
                                  "of this command; it would be overwritten: name another file")
    if path.is_dir():
        raise OutputError(f"{what} {path}: is a folder; name a file")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{what} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {path}: {parent} is not writable")
    return path


class LineAppender:
    """A file of complete lines, appended to as a live run goes (``append``): created empty
    (replacing one there), each append written through to the OS at once. A write that fails
    part-way (a full disk, a quota) is cut back to the lines before it -- the file never ends
    in half a line -- and is a ``WriteFailed`` naming the file and the lines it keeps. A
    context manager (closes the file)."""

    def __init__(self, path):
        self.path, self.lines, self._size = Path(path), 0, 0
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)

    def append(self, text: str) -> None:
        """Append ``text``: whole lines, each ending in a newline."""
        data = memoryview(text.encode("utf-8"))
        written = 0
        try:
            while written < len(data):
                written += os.write(self._fd, data[written:])
        except OSError as err:
            os.ftruncate(self._fd, self._size)
            raise WriteFailed(err.errno, f"{self.path}: writing failed after {self.lines} lines "
                                         f"({err.strerror or err}); it holds those lines, each complete") from None
        self._size += len(data)
        self.lines += text.count("\n")

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "LineAppender":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
