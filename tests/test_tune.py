"""`mptjax tune`: ranges, draws, the batched search and its leave-one-sequence-out folds."""

import json

import numpy as np
import pytest

from mptjax import config
from mptjax.cli import main
from mptjax.config import ConfigError
from mptjax.eval import score_tables
from mptjax.io import mot
from mptjax.io.sequence import load_sequence
from mptjax.runs.batch import track_sequences
from mptjax.runs.tune import Range, draw


def test_ranges_draw_the_key_s_type_within_bounds():
    base = config.load()
    rng = np.random.default_rng(0)
    ages = [Range.parse("tracker.max_age=10:20", base).sample(rng) for _ in range(200)]
    assert all(isinstance(a, int) and 10 <= a <= 20 for a in ages) and len(set(ages)) == 11
    gates = [Range.parse("association.gating_threshold=1:100:log", base).sample(rng) for _ in range(400)]
    assert all(1 <= g <= 100 for g in gates) and 0.3 < np.mean(np.array(gates) < 10) < 0.7   # log: half below 10
    matching = Range.parse("tracker.matching=global,cascade", base)
    assert {matching.sample(rng) for _ in range(50)} == {"global", "cascade"}


@pytest.mark.parametrize("text, message", [
    ("tracker.max_age", "expected KEY=LOW:HIGH"), ("tracker.no_such=1:2", "has no key tracker.no_such"),
    ("tracker.max_age=20:10", "need finite LOW < HIGH"), ("tracker.max_age=a:b", "LOW:HIGH numbers"),
    ("tracker.matching=1:2", "tracker.matching is not a number"),
    ("association.gating_threshold=0:9:log", "LOW > 0 for :log")])
def test_malformed_ranges_name_what_is_wrong(text, message):
    with pytest.raises(ConfigError, match=message):
        Range.parse(text, config.load())


def test_draws_are_the_seed_s_and_every_one_is_a_valid_config():
    ranges = [Range.parse(t, config.load()) for t in ("detections.min_confidence=0.1:0.9",
                                                      "detections.low_confidence=0.05:0.8")]
    first, again, other = draw(ranges, 40, 3), draw(ranges, 40, 3), draw(ranges, 40, 4)
    assert first == again != other and first[0] == [] and len(first) == 40
    for trial in first[1:]:             # BYTE's threshold must stay below the keep threshold: redrawn
        cfg = config.load(overrides=trial)
        assert cfg.detections.low_confidence < cfg.detections.min_confidence


def test_tune_finds_the_best_and_scores_each_choice_on_the_sequence_left_out(tmp_path, mot15, capsys):
    seqs = [mot15 / "TUD-Campus", mot15 / "TUD-Stadtmitte"]
    out = tmp_path / "tune"
    assert main(["tune", *map(str, seqs), "--space", "tracker.max_age=5:120", "--space",
                 "association.gating_threshold=3:20", "--trials", "6", "--out", str(out), "--quiet"]) == 0
    found = json.loads((out / "tune.json").read_text())
    rows = found["trials"]
    assert [r["overrides"] for r in rows][0] == [] and len(rows) == 6
    # trial 0, the starting config, scores what `mptjax track --eval` of the defaults scores
    loaded = [load_sequence(s) for s in seqs]
    results, _ = track_sequences(loaded, config.load(), progress=None)
    tables = [(s.name, mot.read_ground_truth(s.gt_path), results[s.name], s.first_frame, s.last_frame)
              for s in loaded]
    assert rows[0]["all"] == pytest.approx(score_tables(tables)["COMBINED"]["HOTA"], abs=1e-12)
    assert found["best"] == max(range(6), key=lambda k: rows[k]["all"])
    for fold in found["folds"]:          # chosen on the other sequence alone, scored on the left-out one
        other = next(n for n in found["sequences"] if n != fold["left_out"])
        assert fold["chosen"] == max(range(6), key=lambda k: (rows[k]["sequences"][other], -k))
        assert fold["on_the_left_out"] == rows[fold["chosen"]]["sequences"][fold["left_out"]]
        assert fold["best_on_the_left_out"] >= fold["on_the_left_out"]
    best = config.load(out / "best.yaml")                # the best trial's whole config, for --config
    assert best == config.load(overrides=rows[found["best"]]["overrides"])
    page = (out / "report.html").read_text()
    assert "Leaving each sequence out" in page and page.count("<circle") == 2 * 5   # 5 drawn trials a key
    assert f"best config: {out / 'best.yaml'}" in capsys.readouterr().err
    assert main(["tune", *map(str, seqs), "--space", "tracker.max_age=5:120", "--out", str(out)]) == 2
    assert "holds another search (tune.json); pass --overwrite" in capsys.readouterr().err
