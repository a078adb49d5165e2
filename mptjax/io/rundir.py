"""Run directories that never mix two runs: one writer at a time (a lock file holding its
PID), a directory holding another run's results refused unless that run is to be replaced,
and the temporaries of a killed run cleaned up."""

import json
import os
import warnings
from contextlib import contextmanager
from pathlib import Path

from mptjax.errors import UserError
from mptjax.io.atomic import stale_temporaries

LOCK = ".mptjax.lock"
RECORD = "run.json"
# What a run writes besides its per-sequence files (<name>.txt, <name>.det.txt, ...).
RUN_FILES = ("run.json", "config.yaml", "summary.json", "metrics.json", "results.csv", "results.json")
SEQUENCE_SUFFIXES = (".txt", ".det.txt", ".partial.det.txt", ".target.csv", ".target.json")


class RunDirError(UserError, ValueError):
    """An output folder that cannot take this run; the message says why and what to do."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:     # another user's live process
        return True
    return True


def _lock(folder: Path) -> Path:
    """Take ``folder``'s lock (a stale one, of a process that is gone, with a warning)."""
    path = folder / LOCK
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(path.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and _alive(pid):
                raise RunDirError(f"{folder}: another mptjax run (PID {pid}) is writing here; wait for "
                                  f"it or choose another --out") from None
            warnings.warn(f"{folder}: taking over the lock of a run that is gone (PID {pid or '?'})",
                          stacklevel=3)
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        return path
    raise RunDirError(f"{folder}: cannot take the lock {path}")  # a third process raced us twice


def previous_run_files(folder: Path, record: dict) -> list[Path]:
    """The files a run directory's earlier run wrote (from its run.json), those that exist."""
    names = list(record.get("sequences", {}))
    candidates = [folder / f for f in RUN_FILES] + [folder / f"{n}{s}" for n in names for s in SEQUENCE_SUFFIXES]
    return [p for p in candidates if p.is_file()]


def _prepare(folder: Path) -> None:
    if folder.exists() and not folder.is_dir():
        raise RunDirError(f"--out {folder}: a file is in the way (the output must be a folder)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunDirError(f"--out {folder}: cannot create the folder: {err.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise RunDirError(f"--out {folder}: not writable (read-only, or not yours)")


@contextmanager
def claim(folder, overwrite: bool = False):
    """Hold ``folder`` for one run: create it, lock it, remove stale temporaries, and refuse
    (or, with ``overwrite``, remove exactly) the files of a run that wrote there before. A
    folder created here and left empty (the run failed first) is removed again."""
    folder = Path(folder)
    created = not folder.exists()
    _prepare(folder)
    lock = _lock(folder)
    try:
        for tmp in stale_temporaries(folder):
            tmp.unlink(missing_ok=True)
        record_path = folder / RECORD
        if record_path.exists() or (folder / "metrics.json").exists():
            if not overwrite:
                raise RunDirError(f"--out {folder}: holds the results of another run ({RECORD}); pass "
                                  "--overwrite to replace them, or choose another --out")
            try:
                record = json.loads(record_path.read_text())
            except (OSError, ValueError):
                record = {}
            for path in previous_run_files(folder, record):
                path.unlink()
        yield folder
    finally:
        lock.unlink(missing_ok=True)
        if created and not any(folder.iterdir()):    # a run that failed before writing anything
            folder.rmdir()
