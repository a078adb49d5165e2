"""Run directories: reproduction, sweeps, reports, and no half-written files on a kill."""

import dataclasses
import json
import signal
import subprocess
import sys
import time

import pytest

from mptjax import config, runs
from mptjax.cli import main
from mptjax.config import ConfigError
from mptjax.io.sequence import SequenceError
from mptjax.runs import record as records
from mptjax.runs import sweep
from mptjax.view.report import read_runs


def test_rerun_reproduces_metrics_and_files_bit_for_bit(tmp_path, mot15, capsys):
    first = tmp_path / "first"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-120", "--out", str(first),
                 "--eval", "--quiet", "--set", "tracker.max_age=12"]) == 0
    assert main(["rerun", str(first), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert "metrics identical to" in capsys.readouterr().out
    for name in ("PETS09-S2L1.txt", "metrics.json", "config.yaml"):
        assert (first / name).read_bytes() == (tmp_path / "again" / name).read_bytes()
    record = json.loads((tmp_path / "again" / "run.json").read_text())
    assert record["config"]["tracker"]["max_age"] == 12 and record["spec"]["frames"] == [1, 120]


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
    # each run's record holds its setting: the report needs neither sweep.json nor the folder names
    (out / "sweep.json").unlink()
    moved = [d.rename(tmp_path / f"run{k}") for k, d in enumerate(dirs)]
    assert [r.overrides for r in read_runs(moved)] == [tuple(s["overrides"]) for s in summary]


def test_a_sweep_over_life_cycle_detection_and_association_numbers_is_one_batch_equal_to_separate_runs(
        tmp_path, mot15, monkeypatch):
    spec = runs.RunSpec((str(mot15 / "TUD-Campus"), str(mot15 / "TUD-Stadtmitte")))
    # BYTE on (low_confidence 0.5) and off, a birth threshold and none, in one batch too
    grid_items = ["tracker.max_age=5,30", "detections.birth_confidence=0,0.9", "detections.low_confidence=0,0.5",
                  "association.gating_threshold=4,9.4877"]
    rows = sweep.sweep(spec, None, [], grid_items, tmp_path / "sweep")
    assert len(rows) == 16 and len({r["metrics"]["HOTA"] for r in rows}) > 1
    for k, combo in enumerate(sweep.grid(grid_items)):
        batched = tmp_path / "sweep" / sweep.sweep_run_name(k, combo)
        assert json.loads((batched / "run.json").read_text())["timing"]["batch_streams"] == 32
        alone = tmp_path / f"alone{k}"
        runs.track_run(dataclasses.replace(spec, score=True), config.load(None, combo), alone)
        for name in ("TUD-Campus.txt", "TUD-Stadtmitte.txt", "metrics.json", "config.yaml"):
            assert (batched / name).read_bytes() == (alone / name).read_bytes(), (combo, name)
    # settings that change the batch's computation (here: the IoU gate on or off) go to batches
    # of their own; with appearance from the frames (computed once per batch) so do settings
    # that differ in their detection thresholds; a batch holds at most SWEEP_BATCH_STREAMS
    batches = lambda items, base=(): sweep.batches(spec, [config.load(None, [*base, *c]) for c in sweep.grid(items)])
    assert batches(["association.min_iou=0,0.05"]) == []
    assert batches(["association.min_iou=0,0.05", "tracker.max_age=5,30"]) == [[0, 1], [2, 3]]
    cues = ["association.cues.area.gate=0.5"]
    assert batches(["tracker.max_age=5,30"], cues) == [[0, 1]]
    assert batches(["detections.min_confidence=0.5,0.8"], cues) == []
    monkeypatch.setattr(sweep, "SWEEP_BATCH_STREAMS", 4)     # 2 settings x 2 sequences
    assert batches(["tracker.max_age=5,10,15,20,30"]) == [[0, 1], [2, 3]]


def test_report_and_rerun_reject_non_run_dirs(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert main(["rerun", str(tmp_path), "--out", str(tmp_path / "x")]) == 2


def test_grid_expansion_and_errors():
    assert sweep.grid(["a.b=1,2", "c=x"]) == [["a.b=1", "c=x"], ["a.b=2", "c=x"]]
    with pytest.raises(ConfigError, match="expected KEY=V1,V2"):
        sweep.grid(["a.b"])


def _killed_when(command, out, happened, timeout=300):
    """Start ``command``, SIGKILL it once ``happened(out)``; -> whether it was still running then."""
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    while proc.poll() is None and not happened(out) and time.monotonic() < deadline:
        time.sleep(0.0005)
    running = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    return running


def _results(out):
    return [p for p in out.iterdir() if p.suffix == ".txt"] if out.exists() else []


@pytest.mark.slow
def test_killed_run_leaves_no_half_written_files(tmp_path, mot15):
    """Kill `mptjax track` while it tracks and the moment its first result file appears;
    every visible file it leaves is complete, and the kills did land mid-run."""
    seqs = [str(mot15 / name) for name in ("TUD-Campus", "TUD-Stadtmitte", "PETS09-S2L1")]
    command = [sys.executable, "-m", "mptjax.cli", "track", *seqs, "--quiet"]
    reference = tmp_path / "reference"
    subprocess.run(command + ["--out", str(reference)], check=True, timeout=600,
                   capture_output=True)
    expected = {p.name: p.read_bytes() for p in reference.iterdir() if p.suffix == ".txt"}
    moments = [("tracking", lambda out: (out / ".mptjax.lock").exists())] + \
        [("writing", lambda out: bool(_results(out)))] * 3
    unfinished = {"tracking": 0, "writing": 0}
    for k, (moment, happened) in enumerate(moments):
        out = tmp_path / f"killed{k}"
        assert _killed_when(command + ["--out", str(out)], out, happened), f"{moment}: the run had ended"
        record = out / "run.json"     # none yet, or the mark a run leaves until it completes
        unfinished[moment] += not record.exists() or "interrupted" in json.loads(record.read_text())
        if moment == "writing":
            assert _results(out)
        for path in (out.iterdir() if out.exists() else []):
            if path.name.startswith("."):
                continue                    # the lock, or an unfinished temporary file: never a result
            if path.suffix == ".txt":
                assert path.read_bytes() == expected[path.name], path
            elif path.suffix == ".json":
                json.loads(path.read_text())
            else:
                assert path.name == "config.yaml" and config.load(path)
    # killed while tracking (seconds of it), and at least once between the first result and the record
    assert unfinished["tracking"] == 1 and unfinished["writing"] >= 1, unfinished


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
    with pytest.raises(SequenceError, match=f"interrupted \\(after {steps} frames\\); its results are partial"):
        runs.rerun(out, tmp_path / "again")        # partial results: nothing a rerun could reproduce


def test_one_core_runs_pinned_and_tracks_the_same(tmp_path, mot15):
    # A subprocess: the pin must come before JAX starts, and must not pin the test process.
    seq = str(mot15 / "TUD-Campus")
    subprocess.run([sys.executable, "-m", "mptjax.cli", "track", seq, "--one-core", "--quiet", "--out",
                    str(tmp_path / "one")], check=True, capture_output=True)
    assert main(["track", seq, "--quiet", "--out", str(tmp_path / "all")]) == 0
    record = json.loads((tmp_path / "one" / "run.json").read_text())
    assert len(record["environment"]["cpu_affinity"]) == 1
    assert (tmp_path / "one" / "TUD-Campus.txt").read_bytes() == (tmp_path / "all" / "TUD-Campus.txt").read_bytes()


def _rerun_matches(run_dir, again, capsys):
    """`mptjax rerun RUN --out AGAIN`: exit 0 (metrics identical), the same results files and
    the same spec; returns the new record."""
    assert main(["rerun", str(run_dir), "--out", str(again), "--quiet"]) == 0
    assert "metrics identical to" in capsys.readouterr().out
    old = json.loads((run_dir / "run.json").read_text())
    new = json.loads((again / "run.json").read_text())
    assert new["spec"] == old["spec"]
    for name in old["sequences"]:
        assert (again / f"{name}.txt").read_bytes() == (run_dir / f"{name}.txt").read_bytes()
    return new


def test_rerun_reruns_faces_and_grouped_runs_as_they_ran(tmp_path, mot15, pets_video, capsys):
    faces = tmp_path / "faces"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-20", "--faces", "--video",
                 str(pets_video), "--eval", "--out", str(faces), "--quiet"]) == 0
    new = _rerun_matches(faces, tmp_path / "faces-again", capsys)
    assert new["spec"]["faces"] and new["spec"]["video"] == str(pets_video.resolve())
    assert "PETS09-S2L1" in new["faces"]              # the faces pass ran again
    grouped = tmp_path / "grouped"
    assert main(["batch", str(mot15 / "TUD-Campus"), str(mot15 / "TUD-Stadtmitte"), "--frames", "1-40",
                 "--group-size", "1", "--eval", "--out", str(grouped)]) == 0
    capsys.readouterr()
    assert _rerun_matches(grouped, tmp_path / "grouped-again", capsys)["spec"]["group_size"] == 1


def test_rerun_reruns_a_sharded_run_sharded(tmp_path, mot15):
    # Two simulated CPU devices: JAX fixes the device count at start, so both in subprocesses.
    import os

    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    cli = [sys.executable, "-m", "mptjax.cli"]
    seqs = [str(mot15 / "TUD-Campus"), str(mot15 / "TUD-Stadtmitte")]
    first, again = tmp_path / "sharded", tmp_path / "again"
    subprocess.run(cli + ["track", *seqs, "--shard", "--frames", "1-40", "--eval", "--quiet", "--out",
                          str(first)], env=env, check=True, capture_output=True, timeout=600)
    out = subprocess.run(cli + ["rerun", str(first), "--out", str(again), "--quiet"], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and "metrics identical to" in out.stdout, out.stderr
    record = json.loads((again / "run.json").read_text())
    assert record["spec"]["shard"] and len(record["environment"]["devices"]) == 2


def test_run_spec_round_trips_through_its_record():
    spec = runs.RunSpec(("/data/A",), (1, 9), "/v/a.avi", runs.DetectorSpec("yolox", (2, 2), 3),
                        faces=True, group_size=2, score=True, exports=("csv",))
    assert runs.RunSpec.from_record(json.loads(json.dumps(spec.to_record()))) == spec


def test_the_run_record_round_trips_through_run_json_and_names_a_malformed_field(tmp_path):
    record = records.RunRecord(command=("mptjax", "track"), seed=3, config={"seed": 3}, spec={"sources": ["/a"]},
                               sweep=("tracker.max_age=5",), sequences={"A": records.SequenceEntry("/a", (1, 9))},
                               output_boxes="filtered", timing={"tracker_fps": 1.0}, metrics={"COMBINED": {}})
    (tmp_path / "run.json").write_text(json.dumps(record.to_json()))
    assert records.read_run(tmp_path) == record
    assert "faces" not in record.to_json() and "interrupted" not in record.to_json()   # None: not written
    (tmp_path / "run.json").write_text(json.dumps({**record.to_json(), "sequences": {"A": {"dir": "/a"}}}))
    with pytest.raises(SequenceError, match=r"run.json: sequences: each needs a dir and frames"):
        records.read_run(tmp_path)


def test_a_rerun_compares_the_metrics_the_old_run_has():
    old = {"COMBINED": {"HOTA": 0.5, "IDSW": 3}}
    assert runs.Rerun(old, {"COMBINED": {"HOTA": 0.5, "IDSW": 3, "HOTA_alpha": [0.6] * 19}}, []).same
    assert not runs.Rerun(old, {"COMBINED": {"HOTA": 0.5, "IDSW": 4}}, []).same
    assert not runs.Rerun(old, {"SEQ": {"HOTA": 0.5, "IDSW": 3}}, []).same
