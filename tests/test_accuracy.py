"""The README's quoted metrics, reproduced to the digit it prints.

The README's results tables are the source: each test reads its row there and runs the row's
command (in process), so a regression fails, and so does a README that no longer says what
the code does. Rows of peers (SORT, BoT-SORT, ByteTrack) need the peers installed and are
checked by their experiments, not here.
"""

import re
import sys
import warnings
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "experiments"))

from common import run_split  # noqa: E402

from mptjax import config  # noqa: E402
from mptjax.cli import main  # noqa: E402
from mptjax.eval.evaluate import score_results_folder  # noqa: E402

pytestmark = pytest.mark.slow


def readme_row(label: str) -> dict:
    """The README results row whose first cell starts with ``label``: {column: text}, the
    columns named by its table's header, bold marks dropped."""
    lines = (REPO / "README.md").read_text().splitlines()
    for k, line in enumerate(lines):
        cells = [c.strip().strip("*") for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0].startswith(label):
            header = next(lines[j] for j in range(k, -1, -1) if lines[j + 1].startswith("|---"))
            names = [c.strip() for c in header.strip().strip("|").split("|")]
            return dict(zip(names, cells, strict=True))
    raise AssertionError(f"README.md has no results row starting {label!r}")


def as_printed(metrics: dict, row: dict) -> dict:
    """Our metrics in the README's form: percentages with two decimals, counts as integers."""
    return {k: f"{100 * metrics[k]:.2f}" if k != "IDSW" else str(int(metrics[k]))
            for k in ("HOTA", "MOTA", "IDF1", "IDSW", "MOTP") if k in row}


def test_readme_row_of_the_public_detections(mot15):
    row = readme_row("public detections, default config")
    metrics = run_split(config.Config(), "pets-dev", data=mot15)[0]["COMBINED"]   # experiments/compare.py
    assert as_printed(metrics, row) == {k: row[k] for k in ("HOTA", "MOTA", "IDF1", "IDSW")}


@pytest.mark.parametrize("label, overrides", [
    ("mptjax defaults (camera motion from gmc.txt)", []),
    ("the same, camera motion off", ["camera_motion.source=none"]),
])
def test_readme_rows_of_mot17(mot17, label, overrides):
    from mot17 import first_halves  # experiments/mot17.py, the rows' command

    row = readme_row(label)
    metrics = first_halves(config.load(None, overrides))[0]["COMBINED"]
    assert as_printed(metrics, row) == {k: row[k] for k in ("HOTA", "MOTA", "IDF1", "IDSW", "MOTP")}


def test_readme_row_of_the_bare_video(tmp_path, mot15, pets_video, yolox_cache, capsys):
    row = readme_row("the video, bare")
    command = re.findall(r"`([^`]+)`", row["command"])
    assert command[0] == "mptjax track ../shared/data/video/PETS09-S2L1.avi --frames 1-397 --out /tmp/bare"
    assert main(["track", str(pets_video), "--frames", "1-397", "--out", str(tmp_path / "bare"), "--quiet"]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        metrics = score_results_folder(tmp_path / "bare", mot15, frames=(1, 397))["COMBINED"]
    assert as_printed(metrics, row) == {k: row[k] for k in ("HOTA", "MOTA", "IDF1", "IDSW")}
