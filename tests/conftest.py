"""Shared fixtures: the read-only MOT15 data beside the repository."""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _data_root():
    return Path(os.environ.get("MPTJAX_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def mot15():
    """Path to shared/data/mot15. Missing data is an error, never a silent skip."""
    root = _data_root() / "mot15"
    if not (root / "TUD-Campus" / "det" / "det.txt").is_file():
        pytest.fail(f"shared MOT15 data not found at {root} (set MPTJAX_DATA)")
    return root
