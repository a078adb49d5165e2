"""The command line, end to end on the shared data and on bad input."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from mptjax import config
from mptjax.appearance.prepass import from_frames
from mptjax.cli import main
from mptjax.io import mot


def test_demo_prints_a_table(capsys):
    assert main(["demo", "--people", "5", "--frames", "60"]) == 0
    out = capsys.readouterr().out
    assert "HOTA" in out and "simulated" in out


@pytest.mark.parametrize("argv, status", [(["demo", "--people", "5", "--frames", "60"], 0),
                                          (["track", "nope", "--out", "o"], 2)])
def test_the_script_ends_with_mains_status_and_all_of_its_output(tmp_path, monkeypatch, capsys, argv, status):
    """``python -m mptjax.cli`` (``run``) ends its process without the interpreter's teardown:
    the status and every line ``main`` prints must still come out, through a pipe too."""
    monkeypatch.chdir(tmp_path)
    assert main(argv) == status
    expected = capsys.readouterr()
    proc = subprocess.run([sys.executable, "-m", "mptjax.cli", *argv], capture_output=True, text=True, timeout=300)
    assert proc.returncode == status
    if status == 0:
        assert proc.stdout == expected.out != ""
    else:
        assert proc.stderr == expected.err != ""


def test_the_command_line_starts_without_scipy_optimize(tmp_path):
    """Importing ``scipy.optimize`` takes 0.5-0.7 s; only matching and scoring need it, and they
    import it on first use, so ``mptjax detect`` never does."""
    code = "import sys, mptjax.cli.app; print(sorted(m for m in sys.modules if m.startswith('scipy.optimize')))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_demo_is_deterministic_given_the_seed(tmp_path):
    for name in ("a", "b"):
        assert main(["demo", "--frames", "50", "--out", str(tmp_path / name)]) == 0
    assert ((tmp_path / "a" / "simulated.txt").read_text()
            == (tmp_path / "b" / "simulated.txt").read_text())
    assert main(["demo", "--frames", "50", "--set", "seed=1", "--out", str(tmp_path / "c")]) == 0
    assert ((tmp_path / "a" / "simulated.txt").read_text()
            != (tmp_path / "c" / "simulated.txt").read_text())


def test_track_writes_results_config_and_run_record(tmp_path, mot15, capsys):
    out = tmp_path / "run"
    code = main(["track", str(mot15 / "TUD-Campus"), str(mot15 / "TUD-Stadtmitte"),
                 "--out", str(out), "--eval", "--quiet", "--set", "tracker.max_age=20"])
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "TUD-Campus.txt", "TUD-Stadtmitte.txt", "config.yaml", "metrics.json", "run.json", "summary.json"]
    assert yaml.safe_load((out / "config.yaml").read_text())["tracker"]["max_age"] == 20
    record = json.loads((out / "run.json").read_text())
    assert record["config"]["tracker"]["max_age"] == 20 and "environment" in record
    rows = mot.read_results(out / "TUD-Campus.txt")
    assert rows[:, 0].min() >= 1 and rows[:, 0].max() <= 71
    # `mptjax eval` on the written files gives the numbers `track --eval` printed; the detections
    # a run with a detector keeps beside its results (<name>.det.txt) are not result files.
    tracked = json.loads((out / "metrics.json").read_text())
    (out / "TUD-Campus.det.txt").write_text((mot15 / "TUD-Campus" / "det" / "det.txt").read_text())
    assert main(["eval", str(out), "--gt", str(mot15), "--json", str(tmp_path / "m.json")]) == 0
    scored = json.loads((tmp_path / "m.json").read_text())
    assert scored["COMBINED"]["HOTA"] == tracked["COMBINED"]["HOTA"]
    assert "COMBINED" in capsys.readouterr().out


def test_frames_option_tracks_and_scores_a_part(tmp_path, mot15):
    out = tmp_path / "pets"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "301-397", "--out", str(out),
                 "--eval", "--quiet"]) == 0
    rows = mot.read_results(out / "PETS09-S2L1.txt")
    assert rows[:, 0].min() >= 301 and rows[:, 0].max() <= 397


def test_user_errors_exit_2_with_a_message(tmp_path, capsys):
    assert main(["track", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "no such sequence folder" in capsys.readouterr().err
    seq = tmp_path / "SEQ"
    (seq / "det").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=SEQ\nframeRate=10\nseqLength=3\n")
    (seq / "det" / "det.txt").write_text("1,-1,1,2,3,4,0.9,-1,-1,-1\n2,-1,1,2,x,4,0.9,-1,-1,-1\n")
    assert main(["track", str(seq), "--out", str(tmp_path / "o")]) == 2
    assert "det.txt:2: field 'w' is not a number: 'x'" in capsys.readouterr().err
    (seq / "det" / "det.txt").write_text("9,-1,1,2,3,4,0.9,-1,-1,-1\n")
    assert main(["track", str(seq), "--out", str(tmp_path / "o")]) == 2
    assert "frame 9, but" in capsys.readouterr().err
    assert main(["track", str(seq), "--out", str(tmp_path / "o"), "--frames", "5-2"]) == 2
    assert "--frames" in capsys.readouterr().err
    assert main(["eval", str(tmp_path / "o"), "--gt", str(tmp_path)]) == 2
    assert "no such results folder" in capsys.readouterr().err


def test_empty_detections_still_run(tmp_path):
    seq = tmp_path / "EMPTY"
    (seq / "det").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=EMPTY\nframeRate=10\nseqLength=5\n")
    (seq / "det" / "det.txt").write_text("")
    assert main(["track", str(seq), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert (tmp_path / "o" / "EMPTY.txt").read_text() == ""
    assert np.asarray(mot.read_results(tmp_path / "o" / "EMPTY.txt")).shape[0] == 0


def test_appearance_config_without_features_warns(tmp_path, mot15):
    with pytest.warns(UserWarning, match="carry no features.*tracking without re-ID features"):
        assert main(["track", str(mot15 / "TUD-Campus"), "--config", "configs/deepsort.yaml",
                     "--out", str(tmp_path / "o"), "--quiet"]) == 0


def test_appended_features_are_used_when_configured(tmp_path):
    # Two people swap places while standing still; only the feature columns tell them apart.
    seq = tmp_path / "FEAT"
    (seq / "det").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=FEAT\nframeRate=10\nseqLength=30\n")
    lines = []
    for f in range(1, 31):
        xa, xb = (100, 300) if f <= 15 else (300, 100)
        lines.append(f"{f},-1,{xa},100,40,100,0.9,-1,-1,-1,1,0")
        lines.append(f"{f},-1,{xb},100,40,100,0.9,-1,-1,-1,0,1")
    (seq / "det" / "det.txt").write_text("\n".join(lines) + "\n")
    overrides = ["--set", "association.weight_appearance=1", "--set", "association.weight_motion=0",
                 "--set", "association.weight_iou=0", "--set", "association.min_iou=0",
                 "--set", "association.gating_threshold=.inf", "--set", "tracker.fill_gaps=0",
                 "--set", "tracker.output_boxes=detection"]
    assert main(["track", str(seq), "--out", str(tmp_path / "o"), "--quiet", *overrides]) == 0
    rows = mot.read_results(tmp_path / "o" / "FEAT.txt")
    first = {int(r[2]): int(r[1]) for r in rows if r[0] == 5}
    last = {int(r[2]): int(r[1]) for r in rows if r[0] == 25}
    assert first[100] == last[300] and first[300] == last[100]   # IDs follow the features


CONFIGS = Path(__file__).resolve().parents[1] / "configs"
TRACKING_CONFIGS = sorted(p for p in CONFIGS.rglob("*.yaml") if p.name not in ("reid.yaml", "detector.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("path", TRACKING_CONFIGS, ids=lambda p: str(p.relative_to(CONFIGS)))
def test_every_shipped_config_tracks_and_scores(tmp_path, mot15, pets_video, path):
    """Every tracking config in configs/ runs `mptjax track` and scores sensibly: on PETS09-S2L1's
    first 40 frames, from its video where the config computes appearance from frames."""
    out = tmp_path / "run"
    frames = ["--video", str(pets_video)] if from_frames(config.load(path)) else []
    with warnings.catch_warnings():
        # deepsort.yaml wants appearance features, which these detections lack: it says so
        warnings.simplefilter("ignore")
        assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-40", *frames, "--config", str(path),
                     "--out", str(out), "--eval", "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())["COMBINED"]
    assert 0.3 < metrics["MOTA"] <= 1.0 and 0.3 < metrics["HOTA"] <= 1.0, metrics
