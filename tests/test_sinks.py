"""Output sinks: the whole-run CSV and JSON exports hold the MOT files' rows, a rerun writes
them again, unknown formats are refused; the detector registry."""

import csv
import json

import numpy as np
import pytest

from mptjax import runs
from mptjax.cli import main
from mptjax.detect import REGISTRY, WeightsError, detector_for_weights, load_detector
from mptjax.io import mot
from mptjax.io.rundir import RUN_FILES
from mptjax.io.sequence import SequenceError
from mptjax.outputs import sinks


def test_exports_hold_the_rows_of_the_mot_files(tmp_path, mot15, capsys):
    out = tmp_path / "run"
    sources = [str(mot15 / "TUD-Campus"), str(mot15 / "TUD-Stadtmitte")]
    assert main(["track", *sources, "--frames", "1-60", "--out", str(out), "--quiet",
                 "--export", "csv", "json"]) == 0
    with open(out / "results.csv", newline="") as f:
        table = list(csv.DictReader(f))
    exported = json.loads((out / "results.json").read_text())["sequences"]
    for name in ("TUD-Campus", "TUD-Stadtmitte"):
        rows = mot.read_results(out / f"{name}.txt")[:, :7]
        assert len(rows) > 100
        in_csv = np.array([[float(r[k]) for k in ("frame", "id", "x", "y", "w", "h", "score")]
                           for r in table if r["sequence"] == name])
        np.testing.assert_allclose(in_csv, rows, atol=0.006)
        tracks = exported[name]["tracks"]
        assert exported[name]["frames"] == [1, 60]
        assert sorted(t["id"] for t in tracks) == sorted(set(rows[:, 1].astype(int)))
        for t in tracks:
            own = rows[rows[:, 1] == t["id"]]
            assert (t["first"], t["last"]) == (own[0, 0], own[-1, 0])
            np.testing.assert_allclose(np.array(t["rows"]), own[:, [0, 2, 3, 4, 5, 6]], atol=0.006)
    record = json.loads((out / "run.json").read_text())
    assert record["spec"]["exports"] == ["csv", "json"]
    assert record["outputs"]["csv"] == {"files": ["results.csv"], "rows": len(table)}
    # a rerun writes them again, byte for byte
    assert main(["rerun", str(out), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    for name in ("results.csv", "results.json"):
        assert (out / name).read_bytes() == (tmp_path / "again" / name).read_bytes()


def test_unknown_export_formats_are_refused(tmp_path, mot15, capsys):
    with pytest.raises(SequenceError, match="--export xml: no such format; choose from csv, json"):
        runs.RunSpec((str(mot15 / "TUD-Campus"),), exports=("xml",))
    assert main(["track", str(mot15 / "TUD-Campus"), "--out", str(tmp_path), "--export", "xml"]) == 2
    assert "invalid choice: 'xml'" in capsys.readouterr().err


def test_export_files_are_run_files():
    """--overwrite and a failed write remove a run's exports with its other files."""
    assert set(sinks.EXPORT_FILES) <= set(RUN_FILES)


def test_the_detector_registry_names_and_guesses(tmp_path):
    assert list(REGISTRY) == ["yolox", "ssdlite", "faster_rcnn"]
    imported, trained = tmp_path / "model.msgpack", tmp_path / "trained.msgpack"
    imported.write_bytes(b"x")
    imported.with_suffix(".json").write_text(json.dumps({"model": "yolox"}))
    trained.write_bytes(b"x")
    assert detector_for_weights(imported) == "yolox"
    assert detector_for_weights(trained) == "faster_rcnn"
    assert detector_for_weights(None) == "yolox"
    with pytest.raises(WeightsError, match="unknown detector 'nope': choose from yolox, ssdlite, faster_rcnn"):
        load_detector("nope")
    with pytest.raises(WeightsError, match="--weights is for yolox and faster_rcnn; ssdlite's come from"):
        load_detector("ssdlite", weights=trained)
