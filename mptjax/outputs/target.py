"""Target mode without a browser: follow the one person at a clicked point.

`--target X,Y@FRAME` picks the trajectory whose box at FRAME contains pixel (X, Y) (the one
whose centre is nearest when several do) and keeps only its rows.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mptjax.errors import UserError
from mptjax.io.atomic import write_text
from mptjax.rows import COLUMNS as FIELDS

TARGET = re.compile(r"^\s*(-?\d+(?:\.\d*)?)\s*,\s*(-?\d+(?:\.\d*)?)\s*@\s*(\d+)\s*$")


class TargetError(UserError, ValueError):
    """A target that is malformed or points at nobody."""


def parse_target(text: str) -> tuple[float, float, int]:
    """'x,y@frame' -> (x, y, frame)."""
    match = TARGET.match(text)
    if not match:
        raise TargetError(f"--target {text!r}: expected X,Y@FRAME (pixels, 1-based frame), e.g. 320,240@15")
    if int(match.group(3)) < 1:
        raise TargetError(f"--target {text!r}: frames count from 1")
    return float(match.group(1)), float(match.group(2)), int(match.group(3))


def select_target(rows: np.ndarray, x: float, y: float, frame: int) -> int:
    """Result rows [N, 7] -> the ID of the track at (x, y) in `frame`."""
    here = rows[rows[:, 0] == frame]
    inside = here[(here[:, 2] <= x) & (x <= here[:, 2] + here[:, 4])
                  & (here[:, 3] <= y) & (y <= here[:, 3] + here[:, 5])]
    if len(inside) == 0:
        raise TargetError(f"--target {x:g},{y:g}@{frame}: no tracked person there "
                          f"({len(here)} tracked in frame {frame})")
    centres = inside[:, 2:4] + inside[:, 4:6] / 2
    return int(inside[np.argmin(np.linalg.norm(centres - (x, y), axis=1)), 1])


def trajectory(rows: np.ndarray, track_id: int) -> np.ndarray:
    return rows[rows[:, 1] == track_id]


def trajectory_csv(rows: np.ndarray) -> str:
    """Rows [N, 7] as CSV with a header line (the export of `--target` and of `mptjax view`)."""
    return ",".join(FIELDS) + "\n" + "".join(",".join(f"{v:g}" for v in r) + "\n" for r in rows)


def trajectory_json(track_id: int, rows: np.ndarray, **extra) -> str:
    """Rows [N, 7] of one track as JSON: {"id", **extra, "rows": [{frame, id, x, ...}]}."""
    body = {"id": int(track_id), **extra,
            "rows": [{k: int(v) if k in ("frame", "id") else float(v) for k, v in zip(FIELDS, r, strict=True)}
                     for r in rows]}
    return json.dumps(body, indent=1) + "\n"


class TargetExport(NamedTuple):
    track_id: int
    rows: np.ndarray      # [N, 7] the target's rows
    csv_path: Path


def export_target(out_dir, name: str, target: str, rows: np.ndarray) -> TargetExport:
    """`--target X,Y@FRAME` on the result rows [N, 7] of sequence `name`: writes the trajectory
    as OUT/<name>.target.csv and OUT/<name>.target.json."""
    x, y, frame = parse_target(target)
    track_id = select_target(rows, x, y, frame)
    rows = trajectory(rows, track_id)
    csv_path = Path(out_dir) / f"{name}.target.csv"
    write_text(csv_path, trajectory_csv(rows))
    write_text(Path(out_dir) / f"{name}.target.json", trajectory_json(
        track_id, rows, clicked={"x": x, "y": y, "frame": frame}))
    return TargetExport(track_id, rows, csv_path)
