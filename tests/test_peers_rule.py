"""The peers harness's seeded jitter and the rule over seeds (experiments/peers.py, peers_rule.py):
what decides the defaults, so it is tested like code that ships."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

import peers  # noqa: E402
import peers_rule  # noqa: E402


def _det_file(path: Path, rows: int = 200) -> np.ndarray:
    rng = np.random.default_rng(7)
    det = np.c_[np.repeat(np.arange(1, rows // 4 + 1), 4), -np.ones(rows), rng.uniform(0, 600, (rows, 2)),
                rng.uniform(20, 60, rows), rng.uniform(50, 150, rows), rng.uniform(0, 1, rows),
                -np.ones((rows, 3))]
    np.savetxt(path, det, fmt="%.4f", delimiter=",")
    return np.loadtxt(path, delimiter=",")


def test_jitter_moves_corners_by_a_hundredth_of_the_height_and_nothing_else(tmp_path):
    det = _det_file(tmp_path / "det.txt")
    out = np.loadtxt(peers.jittered(tmp_path / "det.txt", tmp_path / "j" / "A.det.txt", seed=1), delimiter=",")
    assert out.shape == det.shape
    np.testing.assert_array_equal(out[:, [0, 1, 6, 7, 8, 9]], det[:, [0, 1, 6, 7, 8, 9]])
    corners = lambda d: np.c_[d[:, 2:4], d[:, 2:4] + d[:, 4:6]]  # noqa: E731
    moved = (corners(out) - corners(det)) / det[:, 5:6]
    assert 0.005 < moved.std() < 0.02 and np.abs(moved.mean()) < 0.003
    assert np.all(out[:, 4:6] >= 1.0)


def test_jitter_is_the_same_for_a_seed_and_file_and_kept(tmp_path):
    _det_file(tmp_path / "det.txt")
    a = peers.jittered(tmp_path / "det.txt", tmp_path / "one" / "A.det.txt", seed=3)
    b = peers.jittered(tmp_path / "det.txt", tmp_path / "two" / "A.det.txt", seed=3)
    c = peers.jittered(tmp_path / "det.txt", tmp_path / "two" / "B.det.txt", seed=3)
    d = peers.jittered(tmp_path / "det.txt", tmp_path / "one" / "A4.det.txt", seed=4)
    assert a.read_bytes() == b.read_bytes() != c.read_bytes()
    assert d.read_bytes() != a.read_bytes()
    a.write_text("kept\n")                       # written once: asked again, the file is returned as it is
    assert peers.jittered(tmp_path / "det.txt", a, seed=3).read_text() == "kept\n"
    assert not list(tmp_path.glob("**/*.tmp"))


def _report(path: Path, seed: int, cases: dict) -> Path:
    """cases: {case: (our HOTA, our IDF1, peer HOTA, peer IDF1)} -> a score --json report."""
    metrics = {c: {"mptjax defaults": {"HOTA": a, "IDF1": b}, "botsort": {"HOTA": p, "IDF1": q}}
               for c, (a, b, p, q) in cases.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"label": "mptjax defaults", "seed": seed, "cases": metrics}))
    return path


def test_the_rule_ranks_a_case_by_its_mean_over_seeds(tmp_path, capsys):
    # "lucky" leads case x on seed 0 only, by a coin flip; "steady" leads it by a little on every seed.
    paths = []
    for seed, lucky_x in ((0, 0.60), (1, 0.35), (2, 0.35)):
        paths.append(_report(tmp_path / f"s{seed}" / "lucky.json", seed,
                             {"x": (lucky_x, lucky_x, 0.45, 0.45), "y": (0.6, 0.6, 0.5, 0.5)}))
        paths.append(_report(tmp_path / f"s{seed}" / "steady.json", seed,
                             {"x": (0.46, 0.46, 0.45, 0.45), "y": (0.6, 0.6, 0.5, 0.5)}))
    seeded = peers_rule.candidates_of({p: json.loads(p.read_text()) for p in paths})
    assert seeded["lucky"]["x"] == pytest.approx({0: 15.0, 1: -10.0, 2: -10.0})
    peers_rule.choose(paths)
    out = capsys.readouterr().out
    assert "On all 2 cases: steady." in out
    assert "| steady | 2 | +1.00 | +5.5 | +1.00 (+1.0..+1.0) |" in out
    assert "| lucky | 1 | -1.67 | +4.2 | -1.67 (-10.0..+15.0) |" in out
    # On seed 0 alone the coin flip wins.
    peers_rule.choose([p for p in paths if p.parent.name == "s0"])
    assert "On all 2 cases: lucky." in capsys.readouterr().out


def test_the_rule_refuses_candidates_scored_under_other_seeds(tmp_path):
    paths = [_report(tmp_path / "s0" / "a.json", 0, {"x": (0.5, 0.5, 0.4, 0.4)}),
             _report(tmp_path / "s1" / "a.json", 1, {"x": (0.5, 0.5, 0.4, 0.4)}),
             _report(tmp_path / "s0" / "b.json", 0, {"x": (0.5, 0.5, 0.4, 0.4)})]
    with pytest.raises(SystemExit, match="case x: the candidates were scored under different seeds"):
        peers_rule.choose(paths)
    with pytest.raises(SystemExit, match="under seed 0 twice"):
        peers_rule.choose([paths[0], _report(tmp_path / "again" / "a.json", 0, {"x": (0.5, 0.5, 0.4, 0.4)})])
