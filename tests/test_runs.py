"""Run directories: reproduction, sweeps, reports, and no half-written files on a kill."""

import json
import signal
import subprocess
import sys
import time

import pytest

from mptjax import config, runs
from mptjax.cli import main
from mptjax.config import ConfigError


def test_rerun_reproduces_metrics_and_files_bit_for_bit(tmp_path, mot15, capsys):
    first = tmp_path / "first"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-120", "--out", str(first),
                 "--eval", "--quiet", "--set", "tracker.max_age=12"]) == 0
    assert main(["rerun", str(first), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert "metrics identical to" in capsys.readouterr().out
    for name in ("PETS09-S2L1.txt", "metrics.json", "config.yaml"):
        assert (first / name).read_bytes() == (tmp_path / "again" / name).read_bytes()
    record = json.loads((tmp_path / "again" / "run.json").read_text())
    assert record["config"]["tracker"]["max_age"] == 12 and record["frames"] == [1, 120]


def test_sweep_and_report(tmp_path, mot15, capsys):
    out = tmp_path / "sweep"
    assert main(["sweep", str(mot15 / "TUD-Campus"), "--grid", "tracker.max_age=5,30",
                 "--grid", "association.gating_threshold=.inf", "--out", str(out)]) == 0
    dirs = sorted(p for p in out.iterdir() if p.is_dir())
    assert [p.name for p in dirs] == ["000_max_age-5_gating_threshold-.inf",
                                      "001_max_age-30_gating_threshold-.inf"]
    assert config.load(dirs[0] / "config.yaml").association.gating_threshold == float("inf")
    summary = json.loads((out / "sweep.json").read_text())
    assert [s["overrides"] for s in summary] == [
        ["tracker.max_age=5", "association.gating_threshold=.inf"],
        ["tracker.max_age=30", "association.gating_threshold=.inf"]]
    capsys.readouterr()
    assert main(["report", *map(str, dirs)]) == 0
    table = capsys.readouterr().out
    assert all(d.name in table for d in dirs) and "HOTA" in table


def test_report_and_rerun_reject_non_run_dirs(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert main(["rerun", str(tmp_path), "--out", str(tmp_path / "x")]) == 2


def test_grid_expansion_and_errors():
    assert runs.grid(["a.b=1,2", "c=x"]) == [["a.b=1", "c=x"], ["a.b=2", "c=x"]]
    with pytest.raises(ConfigError, match="expected KEY=V1,V2"):
        runs.grid(["a.b"])


def test_killed_run_leaves_no_half_written_files(tmp_path, mot15):
    """Kill `mptjax track` at several moments; every visible file it leaves is complete."""
    seqs = [str(mot15 / name) for name in ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1")]
    command = [sys.executable, "-m", "mptjax.cli", "track", *seqs, "--quiet"]
    reference = tmp_path / "reference"
    subprocess.run(command + ["--out", str(reference)], check=True, timeout=600,
                   capture_output=True)
    expected = {p.name: p.read_bytes() for p in reference.iterdir() if p.suffix == ".txt"}
    for k, delay in enumerate((0.5, 2.0, 3.0, 3.5, 4.0, 5.0)):
        out = tmp_path / f"killed{k}"
        proc = subprocess.Popen(command + ["--out", str(out)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
        for path in (out.iterdir() if out.exists() else []):
            if path.name.startswith("."):
                continue                    # an unfinished temporary file, never a result
            if path.suffix == ".txt":
                assert path.read_bytes() == expected[path.name], path
            elif path.suffix == ".json":
                json.loads(path.read_text())
            else:
                assert path.name == "config.yaml" and config.load(path)


def test_ctrl_c_writes_valid_partial_results(tmp_path, mot15):
    """SIGINT mid-run: exit 130, results up to the stop are written, run.json says so."""
    out = tmp_path / "partial"
    proc = subprocess.Popen([sys.executable, "-m", "mptjax.cli", "track",
                             str(mot15 / "PETS09-S2L1"), "--out", str(out), "--eval"],
                            stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and "frame" not in line:      # the first progress line: it is tracking
        line = proc.stderr.readline()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "partial results written" in err
    record = json.loads((out / "run.json").read_text())
    steps = record["interrupted"]["after_steps"]
    assert 0 < steps < 795 and "metrics" not in record
    assert not (out / "metrics.json").exists()
    from mptjax.io import mot

    rows = mot.read_results(out / "PETS09-S2L1.txt")
    assert len(rows) > 0 and rows[:, 0].max() <= steps


def test_one_core_runs_pinned_and_tracks_the_same(tmp_path, mot15):
    # A subprocess: the pin must come before JAX starts, and must not pin the test process.
    seq = str(mot15 / "TUD-Campus")
    subprocess.run([sys.executable, "-m", "mptjax.cli", "track", seq, "--one-core", "--quiet", "--out",
                    str(tmp_path / "one")], check=True, capture_output=True)
    assert main(["track", seq, "--quiet", "--out", str(tmp_path / "all")]) == 0
    record = json.loads((tmp_path / "one" / "run.json").read_text())
    assert len(record["environment"]["cpu_affinity"]) == 1
    assert (tmp_path / "one" / "TUD-Campus.txt").read_bytes() == (tmp_path / "all" / "TUD-Campus.txt").read_bytes()
