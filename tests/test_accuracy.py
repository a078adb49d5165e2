"""Accuracy on the shared MOT15 data with the public detections, motion only.

The bar is SORT on the same detections scored the same way (../shared/PEERS.md, reproduced
by experiments/peers.py): on TUD-Campus + TUD-Stadtmitte HOTA 51.28, MOTA 69.57,
IDF1 70.48, 16 ID switches. The default config must not fall below it.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

from common import run_split  # noqa: E402

from mptjax import config  # noqa: E402


def test_default_config_beats_sort_on_tud(mot15):
    m = run_split(config.Config(), "tud", data=mot15)[0]["COMBINED"]
    assert m["HOTA"] >= 0.5128 and m["MOTA"] >= 0.6957 and m["IDF1"] >= 0.7048
    assert m["IDSW"] <= 16


def test_default_config_beats_sort_on_pets_tuning_frames(mot15):
    # SORT on PETS09-S2L1 frames 1-300: HOTA 31.12, MOTA 53.18, IDF1 39.50, 44 ID switches.
    m = run_split(config.Config(), "pets-tune", data=mot15)[0]["COMBINED"]
    assert m["HOTA"] >= 0.3112 and m["MOTA"] >= 0.5318 and m["IDF1"] >= 0.3950
    assert m["IDSW"] <= 44
