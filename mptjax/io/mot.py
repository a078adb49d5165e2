"""MOTChallenge files: ``det.txt``, ``gt.txt``, results, ``seqinfo.ini``; and BoT-SORT's
camera motion file ``gmc.txt`` beside them.

Rows are comma separated, frames 1-based, boxes tlwh in pixels:

  det.txt   frame, -1, x, y, w, h, score, -1, -1, -1 [, f_1 ... f_F]   (features optional)
  gt.txt    frame, id, x, y, w, h, conf/zero-marked [, class, visibility | , x, y, z]
  results   frame, id, x, y, w, h, score, -1, -1, -1
  gmc.txt   index a11 a12 tx a21 a22 ty   (whitespace separated, one line a frame: line k maps
            frame k's pixels to frame k + 1's; line 0, frame 1, is the identity)

Deep SORT's ``.npy`` detection files (N x (10 + F)) are read too. Every reader raises
``MotFormatError`` naming the file, line and field of the first bad value.
"""

import configparser
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mptjax.errors import UserError
from mptjax.io.atomic import write_text
from mptjax.rows import ROW_WIDTH  # files hold at least the seven columns of a row

DET_FIELDS = ("frame", "id", "x", "y", "w", "h", "score", "x3d", "y3d", "z3d")
GT_FIELDS = ("frame", "id", "x", "y", "w", "h", "zero_marked", "class", "visibility")


class MotFormatError(UserError, ValueError):
    """A MOTChallenge file that cannot be read; the message says where and why."""


@dataclass(frozen=True)
class SeqInfo:
    name: str
    frame_rate: float
    length: int
    width: int | None = None
    height: int | None = None
    im_dir: str = "img1"
    im_ext: str = ".jpg"


@dataclass(frozen=True)
class Detections:
    """All detections of a sequence, sorted by frame."""

    frames: np.ndarray            # [N] int, 1-based
    tlwh: np.ndarray              # [N, 4] px
    scores: np.ndarray            # [N]
    features: np.ndarray | None   # [N, F] or None

    def __len__(self):
        return len(self.frames)

    def frame_slices(self, num_frames):
        """[num_frames + 1] offsets: rows of frame k are ``offsets[k-1]:offsets[k]``."""
        return np.searchsorted(self.frames, np.arange(1, num_frames + 2), side="left")


def _field_name(fields, column):
    return fields[column] if column < len(fields) else f"column {column + 1}"


def _read_text(path: Path) -> str:
    """A data file's text (a UTF-8 byte-order mark is not a field); MotFormatError otherwise."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as err:
        raise MotFormatError(f"cannot read {path}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise MotFormatError(f"{path}: not a text file") from None


def _parse_rows(path, min_columns, fields):
    """Read a comma-separated numeric table [N, C]; precise errors for bad lines."""
    path = Path(path)
    text = _read_text(path)
    lines = [(n, ln) for n, ln in enumerate(text.splitlines(), 1) if ln.strip()]
    if not lines:
        return np.zeros((0, min_columns))
    rows, width = [], None
    for number, line in lines:
        parts = [p.strip() for p in line.replace(" ", "").rstrip(",").split(",")]
        if width is None:
            width = len(parts)
        where = f"{path}:{number}"
        if len(parts) < min_columns:
            raise MotFormatError(f"{where}: expected at least {min_columns} comma-separated "
                                 f"fields, found {len(parts)}")
        if len(parts) != width:
            raise MotFormatError(f"{where}: {len(parts)} fields, but earlier lines have {width}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            column = next(i for i, p in enumerate(parts) if not _is_float(p))
            raise MotFormatError(f"{where}: field '{_field_name(fields, column)}' is not a "
                                 f"number: {parts[column]!r}") from None
        bad = [i for i, v in enumerate(values) if not np.isfinite(v)]
        if bad:
            raise MotFormatError(f"{where}: field '{_field_name(fields, bad[0])}' is not "
                                 f"finite: {parts[bad[0]]!r}")
        rows.append(values)
    return np.asarray(rows, dtype=np.float64)


def _is_float(text):
    try:
        float(text)
        return True
    except ValueError:
        return False


# px: no image is this large; beyond it a box is a unit or export error (and float32 filter
# state would lose whole pixels of its position).
MAX_COORDINATE = 1e6


def _check_rows(path, table, fields, line_numbers=None):
    """Frame numbers must be integers >= 1, widths and heights >= 0, and box values at most
    ``MAX_COORDINATE`` px in size."""
    numbers = np.arange(1, len(table) + 1) if line_numbers is None else line_numbers
    checks = [
        ((table[:, 0] < 1) | (table[:, 0] != np.round(table[:, 0])), 0,
         "must be an integer >= 1"),
        (table[:, 4] < 0, 4, "must be >= 0"),
        (table[:, 5] < 0, 5, "must be >= 0"),
    ] + [(np.abs(table[:, c]) > MAX_COORDINATE, c, f"must be at most {MAX_COORDINATE:g} px in size")
         for c in (2, 3, 4, 5)]
    for bad, column, rule in checks:
        if bad.any():
            i = int(np.argmax(bad))
            raise MotFormatError(f"{path}:{numbers[i]}: field '{fields[column]}' {rule}, "
                                 f"got {table[i, column]:g}")


def read_detections(path):
    """``det.txt`` (or Deep SORT ``.npy``) -> ``Detections``; columns past 10 are features."""
    path = Path(path)
    if path.suffix == ".npy":
        try:
            table = np.load(path)
        except (OSError, ValueError) as err:
            raise MotFormatError(f"cannot read {path}: {err}") from None
        if table.ndim != 2 or table.shape[1] < 7:
            raise MotFormatError(f"{path}: expected an N x (10 + F) array, got {table.shape}")
        table = table.astype(np.float64)
        bad = ~np.isfinite(table[:, :7])
        if bad.any():
            row, column = np.argwhere(bad)[0]
            raise MotFormatError(f"{path}: row {row}: field '{DET_FIELDS[column]}' is not finite")
    else:
        table = _parse_rows(path, ROW_WIDTH, DET_FIELDS)
    _check_rows(path, table, DET_FIELDS)
    order = np.argsort(table[:, 0], kind="stable")
    table = table[order]
    repeats = len(table) - len(np.unique(table, axis=0)) if len(table) else 0
    if repeats:
        warnings.warn(f"{path}: {repeats} detection row(s) repeat an earlier row exactly; each copy "
                      "can start a track of its own (kept as they are)", stacklevel=2)
    features = table[:, 10:] if table.shape[1] > 10 else None
    return Detections(table[:, 0].astype(np.int64), table[:, 2:6], table[:, 6], features)


def read_ground_truth(path):
    """``gt.txt`` -> float64 array [N, C] (C >= 7), as in the file; see ``GT_FIELDS``."""
    table = _parse_rows(path, ROW_WIDTH, GT_FIELDS)
    _check_rows(path, table, GT_FIELDS)
    return table


def read_results(path):
    """A tracker's results file -> float64 array [N, C] (C >= 7)."""
    table = _parse_rows(path, ROW_WIDTH, DET_FIELDS)
    _check_rows(path, table, DET_FIELDS)
    return table


def write_results(path, rows):
    """Write rows [N, >= 7] (frame, id, x, y, w, h, score) as MOTChallenge results, atomically.

    Rows are sorted by frame then id; the three trailing columns are -1.
    """
    rows = np.asarray(rows, dtype=np.float64).reshape(-1, rows.shape[1] if len(rows) else ROW_WIDTH)
    write_text(path, "".join(result_lines(file_order(rows))))


def file_order(rows):
    """Rows [N, >= 2] by frame, then id: the order result files hold them in."""
    return rows[np.lexsort((rows[:, 1], rows[:, 0]))]


def result_lines(rows) -> list[str]:
    """Rows [N, >= 7] as MOTChallenge result lines, in the given order (``write_results``' format)."""
    return [f"{int(r[0])},{int(r[1])},{r[2]:.2f},{r[3]:.2f},{r[4]:.2f},{r[5]:.2f},{r[6]:.6g},-1,-1,-1\n"
            for r in rows]


GMC_FIELDS = ("index", "a11", "a12", "tx", "a21", "a22", "ty")


def read_camera_motion(path, length):
    """``gmc.txt`` of a sequence of ``length`` frames -> float64 [length, 2, 3]: row f - 1 maps
    frame f - 1's pixels to frame f's (row 0 as in the file: frame 1, the identity). One line
    per frame, numbered 0..length-1 in order, each map finite and invertible; anything else is
    a ``MotFormatError`` naming the file and line."""
    path = Path(path)
    lines = _read_text(path).splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if len(lines) != length:
        raise MotFormatError(f"{path}: {len(lines)} lines, but the sequence has {length} frames "
                             "(one line a frame)")
    warps = np.empty((length, 2, 3))
    for number, line in enumerate(lines, 1):
        where, parts = f"{path}:{number}", line.split()
        if len(parts) != len(GMC_FIELDS):
            raise MotFormatError(f"{where}: expected {len(GMC_FIELDS)} fields ({' '.join(GMC_FIELDS)}), "
                                 f"found {len(parts)}")
        bad = next((i for i, p in enumerate(parts) if not _is_float(p) or not np.isfinite(float(p))), None)
        if bad is not None:
            raise MotFormatError(f"{where}: field '{GMC_FIELDS[bad]}' is not a finite number: {parts[bad]!r}")
        values = [float(p) for p in parts]
        if values[0] != number - 1:
            raise MotFormatError(f"{where}: field 'index' should be {number - 1} (lines in frame order), "
                                 f"got {parts[0]!r}")
        warp = np.reshape(values[1:], (2, 3))
        if abs(np.linalg.det(warp[:, :2])) < 1e-6:
            raise MotFormatError(f"{where}: the map is singular (a11 a22 - a12 a21 = "
                                 f"{np.linalg.det(warp[:, :2]):.3g}): no frame maps to a point")
        warps[number - 1] = warp
    return warps


def safe_name(text: str) -> str:
    """A name taken from a file or an address as a plain file name: every character but
    letters, digits, '-', '_' and '.' becomes '_', and so does a leading '.' (no '..', no hidden
    file), so that ``<name>.txt`` stays inside the folder it is written to."""
    name = "".join(c if c.isalnum() or c in "-_." else "_" for c in text)
    return "_" + name[1:] if name.startswith(".") else name


def read_seqinfo(path):
    """``seqinfo.ini`` -> ``SeqInfo``."""
    path = Path(path)
    parser = configparser.ConfigParser()
    try:
        parser.read_string(path.read_text(encoding="utf-8-sig"), source=str(path))
    except OSError as err:
        raise MotFormatError(f"cannot read {path}: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise MotFormatError(f"{path}: not UTF-8 text (byte {err.start}: {err.object[err.start:err.start + 1]!r}); "
                             "save it as UTF-8") from None
    except configparser.Error as err:
        raise MotFormatError(f"{path}: not a valid ini file: {err}") from None
    if "Sequence" not in parser:
        raise MotFormatError(f"{path}: no [Sequence] section")
    sec = parser["Sequence"]

    def get(key, kind, default=None):
        if key not in sec:
            if default is not None or kind is None:
                return default
            raise MotFormatError(f"{path}: [Sequence] has no '{key}'")
        try:
            return kind(sec[key])
        except ValueError:
            raise MotFormatError(f"{path}: '{key}' is not a valid {kind.__name__}: "
                                 f"{sec[key]!r}") from None

    length = get("seqLength", int)
    if length < 0:
        raise MotFormatError(f"{path}: 'seqLength' must be >= 0, got {length}")
    given = get("name", str, path.parent.name) or path.parent.name
    name = safe_name(given)         # results are written as <name>.txt: never a path out of --out
    if name != given:
        warnings.warn(f"{path}: name={given!r} is not a plain file name; its results are written as "
                      f"{name}.txt", stacklevel=2)
    return SeqInfo(name=name, frame_rate=get("frameRate", float),
                   length=length, width=get("imWidth", int, 0) or None,
                   height=get("imHeight", int, 0) or None, im_dir=get("imDir", str, "img1"),
                   im_ext=get("imExt", str, ".jpg"))
