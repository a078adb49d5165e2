"""Bad input and faults, as a user meets them through the command line: each gives one line
that says what is wrong (exit 2) or a warning, never a traceback, and leaves no file
half-written, stale or mixed with another run's."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from mptjax.cli import main
from mptjax.io import mot


@pytest.fixture
def seq(tmp_path):
    """A small MOTChallenge sequence folder: two people walking, 30 frames."""
    folder = tmp_path / "SEQ"
    (folder / "det").mkdir(parents=True)
    (folder / "gt").mkdir()
    (folder / "seqinfo.ini").write_text("[Sequence]\nname=SEQ\nframeRate=10\nseqLength=30\n")
    lines, gt = [], []
    for f in range(1, 31):
        for k, x in enumerate((10 + 3 * f, 300 - 3 * f)):
            lines.append(f"{f},-1,{x},50,30,80,0.9,-1,-1,-1")
            gt.append(f"{f},{k + 1},{x},50,30,80,1,1,1")
    (folder / "det" / "det.txt").write_text("\n".join(lines) + "\n")
    (folder / "gt" / "gt.txt").write_text("\n".join(gt) + "\n")
    return folder


def _error(capsys):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("where, message", [
    ("file", "a file is in the way"),
    ("under_file", "cannot create the folder"),
])
def test_out_paths_that_cannot_be_a_run_directory(tmp_path, seq, capsys, where, message):
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    out = blocker if where == "file" else blocker / "run"
    assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 2
    assert message in _error(capsys)


def test_unwritable_out_and_json_paths(tmp_path, seq, capsys, monkeypatch):
    # The tests run as root, for whom no folder is read-only: the OS's answer is simulated.
    real_access = os.access
    locked = tmp_path / "locked"
    locked.mkdir()
    monkeypatch.setattr(os, "access", lambda p, mode: False if str(p).startswith(str(locked)) else
                        real_access(p, mode))
    assert main(["track", str(seq), "--out", str(locked), "--quiet"]) == 2
    assert "not writable" in _error(capsys)
    assert main(["detect", str(seq), "--out", str(locked / "det.txt")]) == 2
    assert "is not writable" in _error(capsys)
    monkeypatch.undo()
    assert main(["detect", str(seq), "--out", str(tmp_path)]) == 2        # a folder: before detecting
    assert "is a folder; name a file" in _error(capsys)
    assert main(["track", str(seq), "--out", str(tmp_path / "run"), "--quiet", "--eval"]) == 0
    assert main(["eval", str(tmp_path / "run"), "--gt", str(tmp_path), "--json", str(tmp_path)]) == 2
    assert "--json" in _error(capsys)


def test_an_os_error_on_a_user_path_is_one_line(tmp_path, seq, capsys, monkeypatch):
    import mptjax.io.atomic as atomic

    def refuse(path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(atomic, "temporary", refuse)
    assert main(["track", str(seq), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    last = _error(capsys).splitlines()[-1]
    # config.yaml: a run's first file (with run.json, marking the folder as the run's)
    assert last.startswith("mptjax track: error: ") and last.endswith("config.yaml: Permission denied")


def test_binary_config_and_bad_targets_fail_before_any_work(tmp_path, seq, capsys):
    (tmp_path / "bad.yaml").write_bytes(b"\xff\xfe\x00binary")
    assert main(["track", str(seq), "--config", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "a")]) == 2
    assert "not a text file" in _error(capsys)
    assert main(["track", str(seq), "--target", "foo", "--out", str(tmp_path / "b")]) == 2
    assert "expected X,Y@FRAME" in _error(capsys)
    assert main(["track", str(seq), str(seq), "--video-out", str(tmp_path / "v.avi"),
                 "--out", str(tmp_path / "c")]) == 2
    assert "take one SOURCE" in _error(capsys)
    assert not any((tmp_path / name).exists() for name in ("a", "b", "c"))   # nothing was started


def test_a_reused_out_is_refused_unless_overwrite_which_removes_exactly_that_run(tmp_path, seq, capsys):
    other = shutil.copytree(seq, tmp_path / "OTHER")
    (other / "seqinfo.ini").write_text("[Sequence]\nname=OTHER\nframeRate=10\nseqLength=30\n")
    out = tmp_path / "run"
    assert main(["track", str(seq), str(other), "--out", str(out), "--quiet"]) == 0
    (out / "notes.txt.keep").write_text("mine")
    assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 2
    assert "holds the results of another run" in _error(capsys)
    assert main(["track", str(seq), "--out", str(out), "--quiet", "--overwrite"]) == 0
    names = {p.name for p in out.iterdir()}
    assert "OTHER.txt" not in names and "SEQ.txt" in names and "notes.txt.keep" in names
    assert main(["eval", str(out), "--gt", str(tmp_path)]) == 0      # scores this run only


def test_a_live_lock_refuses_a_second_writer_and_a_stale_one_is_taken_over(tmp_path, seq, capsys):
    out = tmp_path / "run"
    out.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".mptjax.lock").write_text(f"{sleeper.pid}\n")
        assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 2
        assert f"another mptjax run (PID {sleeper.pid})" in _error(capsys)
    finally:
        sleeper.kill()
        sleeper.wait()
    stale = out / ".SEQ.txt.abcd1234.tmp"            # what a killed writer leaves
    stale.write_text("half")
    with pytest.warns(UserWarning, match="taking over the lock of a run that is gone"):
        assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 0
    assert not stale.exists() and not (out / ".mptjax.lock").exists()


def test_files_get_the_umasks_mode(tmp_path, seq):
    previous = os.umask(0o022)
    try:
        assert main(["track", str(seq), "--out", str(tmp_path / "run"), "--quiet", "--eval"]) == 0
    finally:
        os.umask(previous)
    modes = {p.name: p.stat().st_mode & 0o777 for p in (tmp_path / "run").iterdir()}
    assert set(modes.values()) == {0o644}, modes


def test_metrics_live_in_metrics_json_and_rerun_always_checks_something(tmp_path, seq, capsys):
    run = tmp_path / "run"
    assert main(["track", str(seq), "--out", str(run), "--quiet"]) == 0       # no --eval: no metrics
    assert main(["rerun", str(run), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert "has no metrics: compared the result files, identical" in capsys.readouterr().out
    (run / "SEQ.txt").write_text("1,1,0,0,1,1,1,-1,-1,-1\n")                  # tamper with the result
    assert main(["rerun", str(run), "--out", str(tmp_path / "again2"), "--quiet"]) == 1
    assert "DIFFER for SEQ" in capsys.readouterr().out
    assert main(["eval", str(run), "--gt", str(tmp_path), "--json", str(run / "metrics.json")]) == 0
    capsys.readouterr()
    assert main(["report", str(run)]) == 0                                     # eval's metrics count
    assert "no metrics" not in capsys.readouterr().err


def test_rerun_of_a_run_scored_afterwards_against_gt_elsewhere_compares_files(tmp_path, seq, capsys):
    """Its metrics came from `mptjax eval RUN --gt ROOT --json RUN/metrics.json`; the rerun has
    no gt beside its sequence to score: it compares the result files and says why."""
    bare = tmp_path / "bare" / "SEQ"
    shutil.copytree(seq, bare, ignore=shutil.ignore_patterns("gt"))
    run = tmp_path / "run"
    assert main(["track", str(bare), "--out", str(run), "--quiet"]) == 0
    assert main(["eval", str(run), "--gt", str(tmp_path), "--json", str(run / "metrics.json")]) == 0
    capsys.readouterr()
    assert main(["rerun", str(run), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "no ground truth lies beside its sequences" in out and "identical" in out


def test_honest_partial_input(tmp_path, seq, capsys, pets_video):
    det = seq / "det" / "det.txt"
    det.write_bytes(b"\xef\xbb\xbf" + det.read_bytes())                       # a byte-order mark
    assert len(mot.read_detections(det)) == 60
    det.write_text(det.read_text(encoding="utf-8-sig") + "5,-1,25,50,30,80,0.9,-1,-1,-1\n" * 2)
    with pytest.warns(UserWarning, match="2 detection row"):
        mot.read_detections(det)
    no_ini = shutil.copytree(seq, tmp_path / "NOINI")
    (no_ini / "seqinfo.ini").unlink()
    assert main(["track", str(no_ini), "--out", str(tmp_path / "x")]) == 2
    assert "no seqinfo.ini" in _error(capsys)
    images = tmp_path / "images"
    images.mkdir()
    assert main(["detect", str(images), "--video", str(pets_video), "--out", str(tmp_path / "d.txt")]) == 2
    assert "names the frames of a sequence folder" in _error(capsys)
    with pytest.warns(UserWarning, match="scoring frames 1-20: the ground truth ends at frame 20, frames 21-30"):
        (seq / "gt" / "gt.txt").write_text("".join(line + "\n" for line in
                                                   (seq / "gt" / "gt.txt").read_text().splitlines()[:40]))
        assert main(["track", str(seq), "--out", str(tmp_path / "r"), "--quiet", "--eval"]) == 0
    with pytest.warns(UserWarning, match=r"none of its 62 detections scores >= 0.95 \(the highest: 0.9\)"):
        assert main(["track", str(seq), "--out", str(tmp_path / "r2"), "--quiet",
                     "--set", "detections.min_confidence=0.95"]) == 0
    with pytest.warns(UserWarning, match=r"scores >= 0.95 .*see detections.birth_confidence"):
        assert main(["track", str(seq), "--out", str(tmp_path / "r3"), "--quiet",
                     "--set", "detections.birth_confidence=0.95"]) == 0


def test_detections_all_of_zero_size_are_said(tmp_path, seq):
    det = seq / "det" / "det.txt"
    rows = [line.split(",") for line in det.read_text().splitlines()]
    det.write_text("".join(",".join(r[:4] + ["0", "0"] + r[6:]) + "\n" for r in rows))
    with pytest.warns(UserWarning, match=r"all its \d+ detections have zero width or height: they overlap nothing"):
        assert main(["track", str(seq), "--out", str(tmp_path / "r"), "--quiet"]) == 0


def test_a_truncated_video_says_how_many_frames_it_lost(tmp_path, pets_video):
    cut = tmp_path / "cut.avi"
    cut.write_bytes(pets_video.read_bytes()[:100_000])
    from mptjax.io.frames import open_source

    with pytest.warns(UserWarning, match=r"decoding stopped after frame \d+, but the container says 795"):
        frames = list(open_source(cut).frames())
    assert 0 < len(frames) < 795


def test_exports_write_ids_and_frames_as_integers_and_embed_is_null_without_appearance(tmp_path, seq):
    out = tmp_path / "run"
    assert main(["track", str(seq), "--out", str(out), "--quiet", "--target", "20,60@3"]) == 0
    rows = json.loads((out / "SEQ.target.json").read_text())["rows"]
    assert all(isinstance(r["frame"], int) and isinstance(r["id"], int) for r in rows)
    assert json.loads((out / "summary.json").read_text())["frames_per_s"]["embed"] is None


SLOW_DETECTOR = textwrap.dedent("""
    import sys, time
    import numpy as np
    import mptjax.detect
    from mptjax.detect.detector import FrameDetections

    class Slow:
        name, classes = "slow", ("person",)
        def __call__(self, images, bgr=True):
            time.sleep(0.2)
            b = len(images)
            return FrameDetections(np.tile([[[10.0, 10.0, 90.0, 40.0]]], (b, 1, 1)), np.full((b, 1), 0.9),
                                   np.zeros((b, 1), int), np.ones((b, 1), bool))

    mptjax.detect.load_detector = lambda *a, **k: Slow()
    from mptjax.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def test_a_second_ctrl_c_while_detecting_exits_130_at_once(tmp_path, pets_video):
    proc = subprocess.Popen([sys.executable, "-c", SLOW_DETECTOR, "track", str(pets_video), "--detector", "yolox",
                             "--out", str(tmp_path / "run")], stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and "detecting" not in line:             # it is detecting
        line = proc.stderr.readline()
    proc.send_signal(signal.SIGINT)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Ctrl-C again: stopped at once" in err and "Traceback" not in err
    leftovers = [p.name for p in (tmp_path / "run").iterdir()] if (tmp_path / "run").exists() else []
    assert not [n for n in leftovers if n.endswith(".tmp")]


def test_sigterm_while_detecting_stops_cleanly_and_keeps_what_was_detected(tmp_path, pets_video):
    """What a service manager sends: taken as Ctrl-C is -- the frames detected so far tracked
    and written, the run marked interrupted, the lock released -- and exit 143."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_DETECTOR, "track", str(pets_video), "--detector", "yolox",
                             "--out", str(out)], stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and "detecting" not in line:
        line = proc.stderr.readline()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "SIGTERM: stopping after the current step" in err and "Traceback" not in err
    record = json.loads((out / "run.json").read_text())
    assert record["interrupted"]["detection_stopped"] == ["PETS09-S2L1"]
    assert len(mot.read_detections(out / "PETS09-S2L1.det.txt")) > 0
    assert (out / "PETS09-S2L1.txt").is_file()
    assert not [p.name for p in out.iterdir() if p.name.endswith((".tmp", ".lock"))]


@pytest.mark.slow
def test_a_closed_stderr_does_not_take_the_run_down(tmp_path, seq):
    """`mptjax track ... 2>&1 | head -2`: the reader goes away; the run still writes everything."""
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "mptjax.cli", "track", str(seq), "--out", str(out), "--eval"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    proc.stderr.close()
    assert proc.wait(timeout=120) == 0
    assert {"SEQ.txt", "run.json", "metrics.json"} <= {p.name for p in out.iterdir()}


@pytest.mark.slow
def test_a_closed_stdout_ends_quietly(tmp_path, seq):
    """`mptjax eval ... | head -1` once the reader has gone: no traceback, the SIGPIPE status."""
    out = tmp_path / "run"
    assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "mptjax.cli", "eval", str(out), "--gt", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 141 and "Traceback" not in err


@pytest.mark.parametrize("argv, message", [
    (["demo", "--people", "0"], "argument --people: must be at least 1, got 0"),
    (["demo", "--people", "-3"], "argument --people: must be at least 1, got -3"),
    (["demo", "--frames", "0"], "argument --frames: must be at least 4, got 0"),
    (["demo", "--frames", "1"], "argument --frames: must be at least 4, got 1"),
    (["track"], "the following arguments are required"),
    (["eval", "run", "--gt", "gt", "--frames", "0"], "--frames '0': frames are numbered from 1 (e.g. 1-397)"),
    (["eval", "run", "--gt", "gt", "--frames", "0-5"], "--frames '0-5': frames are numbered from 1"),
    (["eval", "run", "--gt", "gt", "--frames", "5"], "e.g. 5-5 for one frame or 5- for all from it"),
    (["eval", "run", "--gt", "gt", "--frames", "9-5"], "expected FIRST-LAST with 1 <= FIRST <= LAST"),
])
def test_argument_errors_are_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mptjax {argv[0]}: error: ") and message in err[0], err


def test_version(capsys):
    from mptjax import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"mptjax {__version__}"


def test_seqinfo_that_is_not_utf8_is_one_line(tmp_path, seq, capsys):
    for name, data in (("latin1", "[Sequence]\nname=Caf\xe9\nframeRate=10\nseqLength=30\n".encode("latin-1")),
                       ("binary", bytes(range(256)))):
        folder = shutil.copytree(seq, tmp_path / name)
        (folder / "seqinfo.ini").write_bytes(data)
        assert main(["track", str(folder), "--out", str(tmp_path / f"out-{name}"), "--quiet"]) == 2
        assert "seqinfo.ini: not UTF-8 text" in _error(capsys)


@pytest.mark.slow
def test_a_platform_the_machine_lacks_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "mptjax.cli", "demo"], capture_output=True, text=True,
                          env={**os.environ, "JAX_PLATFORMS": "tpu"}, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith("mptjax demo: error: JAX_PLATFORMS=tpu: JAX cannot start it")


def test_weights_names_are_plain_names(tmp_path, capsys):
    assert main(["weights", "import-yolox", str(tmp_path / "model.onnx"), "--name", "../../evil"]) == 2
    assert "use a plain name" in _error(capsys)


@pytest.mark.parametrize("scale", ["0", "-1", "nan", "20", "x", "Auto"])
def test_input_scale_out_of_range_is_refused_before_any_work(tmp_path, pets_video, scale, capsys):
    assert main(["track", str(pets_video), "--input-scale", scale, "--out", str(tmp_path / "run")]) == 2
    err = _error(capsys).strip().splitlines()
    assert len(err) == 1 and "argument --input-scale" in err[0]
    assert not (tmp_path / "run").exists()


def test_eval_scores_the_frames_the_run_tracked(tmp_path, mot15, capsys):
    run = tmp_path / "run"
    assert main(["track", str(mot15 / "PETS09-S2L1"), "--frames", "1-150", "--out", str(run), "--quiet"]) == 0
    with pytest.warns(UserWarning, match=r"scoring the frames the run tracked .*PETS09-S2L1 1-150"):
        assert main(["eval", str(run), "--gt", str(mot15)]) == 0
    tracked = capsys.readouterr().out
    assert main(["eval", str(run), "--gt", str(mot15), "--frames", "1-150"]) == 0
    assert capsys.readouterr().out == tracked
    assert main(["eval", str(run), "--gt", str(mot15), "--frames", "500-600"]) == 2
    assert "nothing to score in frames 500-600" in _error(capsys)


def test_report_leaves_out_runs_without_metrics_and_says_so(tmp_path, seq, capsys):
    scored, bare = tmp_path / "scored", tmp_path / "bare"
    assert main(["track", str(seq), "--out", str(scored), "--quiet", "--eval"]) == 0
    assert main(["track", str(seq), "--out", str(bare), "--quiet"]) == 0
    capsys.readouterr()
    with pytest.warns(UserWarning, match="bare: no metrics, left out"):
        assert main(["report", str(scored), str(bare)]) == 0
    out = capsys.readouterr().out
    assert str(scored) in out and str(bare) not in out
    assert main(["report", str(bare)]) == 2


class _OnePerson:
    name, classes = "one", ("person",)

    def __call__(self, images, bgr=True):
        from mptjax.detect.detector import FrameDetections

        b = len(images)
        return FrameDetections(np.tile([[[100.0, 100.0, 140.0, 200.0]]], (b, 1, 1)), np.full((b, 1), 0.9),
                               np.zeros((b, 1), int), np.ones((b, 1), bool))


def test_detecting_every_nth_frame_past_the_confirmation_says_so(tmp_path, pets_video, monkeypatch, capsys):
    import mptjax.detect

    monkeypatch.setattr(mptjax.detect, "load_detector", lambda *a, **k: _OnePerson())
    with pytest.warns(UserWarning, match=r"detecting every 10th frame of 20 detects only 2, fewer than "
                                         r"tracker.n_init \(3\)"):
        assert main(["track", str(pets_video), "--frames", "1-20", "--detect-every", "10", "--out",
                     str(tmp_path / "run"), "--quiet"]) == 0
    assert "(20 frames, 2 of them detected" in capsys.readouterr().err


def _file_size_limit(limit):
    def apply():
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


@pytest.mark.slow
@pytest.mark.parametrize("limit, broken", [(1000, "config.yaml"), (2000, "run.json")])   # 1.4 and 3.2 kB
def test_running_out_of_room_is_one_line_exit_1_and_leaves_no_run_that_looks_complete(tmp_path, seq, limit, broken):
    """A file size limit (as a full disk) while writing the run's first files (its config and
    the record that marks the folder as the run's, before any result): one line naming the
    file, exit 1, nothing left that looks like a run."""
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "mptjax.cli", "track", str(seq), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=120, preexec_fn=_file_size_limit(limit),
                          env={**os.environ, "MPTJAX_CACHE": str(tmp_path / "cache")})
    errors = [line for line in proc.stderr.splitlines() if line.startswith("mptjax track: error:")]
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert len(errors) == 1 and f"{broken}: not written: File too large" in errors[0]
    left = {p.name for p in out.iterdir()} if out.exists() else set()
    assert not left & {"SEQ.txt", "summary.json", "run.json", "config.yaml"}, left


def test_an_annotated_video_that_cannot_be_written_whole_is_an_error(tmp_path, pets_video):
    """OpenCV's writer says nothing when the disk fills: the finished file is read back."""
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-c", SLOW_DETECTOR, "track", str(pets_video), "--frames", "1-24",
                           "--out", str(out), "--quiet", "--video-out", str(out / "annotated.avi")],
                          capture_output=True, text=True, timeout=180, preexec_fn=_file_size_limit(300_000),
                          env={**os.environ, "MPTJAX_CACHE": str(tmp_path / "cache")})
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "annotated.avi: not written: the video holds" in proc.stderr
    assert "annotated video:" not in proc.stderr and not (out / "annotated.avi").exists()
    assert (out / "PETS09-S2L1.txt").is_file()      # the run itself is whole


@pytest.mark.parametrize("option, message", [
    (["--video-out", "x.mkv"], "the annotated video is an MP4 (MPEG-4) or an MJPG AVI; name it NAME.mp4 or NAME.avi"),
    (["--video-out", "x"], "the annotated video is an MP4 (MPEG-4) or an MJPG AVI"),
    (["--video-out", "x.mp4"], "a sequence folder without img1/ images"),
    (["--video-out", "x.avi"], "a sequence folder without img1/ images"),
    (["--target", "20,60@0"], "frames count from 1"),
    (["--target", "20,60@50", "--frames", "1-20"], "frame 50 is outside --frames 1-20"),
    (["--video-legend"], "--video-legend draws on the annotated video: give --video-out FILE.mp4 too"),
])
def test_video_out_and_target_are_checked_before_any_work(tmp_path, seq, option, message, capsys):
    out = tmp_path / "run"
    option = [str(tmp_path / o) if o.startswith("x") else o for o in option]
    assert main(["track", str(seq), "--out", str(out), "--quiet", *option]) == 2
    assert message in _error(capsys)
    assert not out.exists()


def test_a_target_known_bad_only_after_tracking_keeps_the_results(tmp_path, seq, capsys):
    out = tmp_path / "run"
    assert main(["track", str(seq), "--out", str(out), "--quiet", "--target", "600,400@5"]) == 2
    assert "no tracked person there" in _error(capsys) and (out / "SEQ.txt").is_file()
    # past the sequence's end (seqinfo.ini's length): refused before any tracking
    assert main(["track", str(seq), "--out", str(tmp_path / "other"), "--quiet", "--target", "20,60@40"]) == 2
    assert "frame 40 is past the last frame to track, 30" in _error(capsys) and not (tmp_path / "other").exists()
    assert main(["track", str(seq), "--out", str(tmp_path / "other"), "--frames", "5-", "--quiet",
                 "--target", "20,60@35"]) == 2
    assert "frame 35 is past the last frame to track, 30" in _error(capsys)


def test_a_checkpoint_that_is_not_one_says_so(tmp_path, capsys):
    fake = tmp_path / "random.pth"
    fake.write_bytes(np.random.default_rng(0).bytes(3000))
    assert main(["weights", "import-yolox", str(fake), "--name", "tst"]) == 2
    assert "random.pth: not a PyTorch checkpoint in torch.save's zip format" in _error(capsys)


def test_eval_det_of_a_runs_detections_scores_the_frames_it_detected(tmp_path, pets_video, mot15, monkeypatch,
                                                                      capsys):
    import mptjax.detect

    monkeypatch.setattr(mptjax.detect, "load_detector", lambda *a, **k: _OnePerson())
    out = tmp_path / "run"
    assert main(["track", str(pets_video), "--frames", "1-20", "--out", str(out), "--quiet"]) == 0
    gt = mot15 / "PETS09-S2L1" / "gt" / "gt.txt"
    capsys.readouterr()
    with pytest.warns(UserWarning, match="scoring frames 1-20, the frames the run detected"):
        assert main(["eval-det", str(out / "PETS09-S2L1.det.txt"), "--gt", str(gt)]) == 0
    in_range = int(((mot.read_ground_truth(gt)[:, 0] <= 20) & (mot.read_ground_truth(gt)[:, 6] != 0)).sum())
    assert f"{in_range} gt boxes" in capsys.readouterr().out


def test_eval_det_scores_no_frame_past_the_ground_truth(tmp_path, capsys):
    """Detections on frames the gt does not reach are not false positives: left out, said so."""
    gt = tmp_path / "gt.txt"
    gt.write_text("".join(f"{f},1,10,10,20,40,1,-1,-1,-1\n" for f in range(1, 6)))
    dets = tmp_path / "det.txt"
    dets.write_text("".join(f"{f},-1,10,10,20,40,0.9,-1,-1,-1\n" for f in range(1, 11)))
    with pytest.warns(UserWarning, match="5 detections on frames after 5, the ground truth's last, are not scored"):
        assert main(["eval-det", str(dets), "--gt", str(gt)]) == 0
    out = capsys.readouterr().out
    assert "AP50 1.000" in out and "(5 detections, 5 gt boxes)" in out
    with pytest.warns(UserWarning, match="3 detections on frames after 5"):
        assert main(["eval-det", str(dets), "--gt", str(gt), "--frames", "4-8"]) == 0
    assert "(2 detections, 2 gt boxes)" in capsys.readouterr().out


def test_eval_det_of_detections_that_end_early_says_the_rest_is_scored_as_missed(tmp_path, capsys):
    """A det file does not say which frames were run: detections ending before the gt (a part
    run) would be scored as a detector that missed everyone after them; said, with the fix."""
    gt = tmp_path / "gt.txt"
    gt.write_text("".join(f"{f},1,10,10,20,40,1,-1,-1,-1\n" for f in range(1, 21)))
    dets = tmp_path / "det.txt"
    dets.write_text("".join(f"{f},-1,10,10,20,40,0.9,-1,-1,-1\n" for f in range(1, 6)))
    with pytest.warns(UserWarning, match="the detections end at frame 5, the ground truth at 20: frames 6-20 are "
                                         "scored with no detection .*--frames 1-5 scores the detected part"):
        assert main(["eval-det", str(dets), "--gt", str(gt)]) == 0
    assert "(5 detections, 20 gt boxes)" in capsys.readouterr().out
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")            # told the frames: no warning
        assert main(["eval-det", str(dets), "--gt", str(gt), "--frames", "1-5"]) == 0
    assert "AP50 1.000" in capsys.readouterr().out


@pytest.mark.parametrize("name, written", [("../victim", "_._victim"), ("a/b", "a_b")])
def test_a_sequence_name_from_seqinfo_never_writes_outside_out(tmp_path, seq, name, written):
    """seqinfo.ini's name is a file's word, not a path: results stay inside --out, warned."""
    info = seq / "seqinfo.ini"
    info.write_text(info.read_text().replace(f"name={seq.name}", f"name={name}"))
    out = tmp_path / "run"
    with pytest.warns(UserWarning, match=f"is not a plain file name; its results are written as {written}.txt"):
        assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 0
    assert (out / f"{written}.txt").is_file()
    assert not (tmp_path / "victim.txt").exists() and not (out / "a").exists()


def test_the_annotated_video_never_replaces_the_video_tracked(tmp_path, pets_video, capsys):
    video = tmp_path / "clip.avi"
    video.write_bytes(pets_video.read_bytes())
    before = video.read_bytes()
    assert main(["track", str(video), "--out", str(tmp_path / "run"), "--quiet", "--video-out", str(video)]) == 2
    assert "is an input of this command; it would be overwritten" in _error(capsys)
    assert video.read_bytes() == before and not (tmp_path / "run").exists()


@pytest.mark.parametrize("command", [
    ["eval-det", "{det}", "--gt", "{gt}", "--json", "{gt}"],
    ["eval-det", "{det}", "--gt", "{gt}", "--json", "{det}"],
    ["eval", "{run}", "--gt", "{root}", "--json", "{run}/SEQ.txt"],
    ["eval", "{run}", "--gt", "{root}", "--json", "{root}/SEQ/gt/gt.txt"],
    ["detect", "{video}", "--out", "{video}", "--frames", "1-2"],
    ["detect", "{seq}", "--video", "{video}", "--out", "{det}", "--frames", "1-2"],   # the sequence's own
])
def test_no_output_option_replaces_an_input(command, tmp_path, seq, pets_video, capsys):
    """--json, --out: a path that is one of the command's inputs is refused before any work."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "SEQ.txt").write_text((seq / "gt" / "gt.txt").read_text())
    video = tmp_path / "clip.avi"
    video.write_bytes(pets_video.read_bytes())
    names = {"det": seq / "det" / "det.txt", "gt": seq / "gt" / "gt.txt", "run": run, "root": tmp_path,
             "video": video, "seq": seq}
    before = {p: p.read_bytes() for p in (names["det"], names["gt"], run / "SEQ.txt", video)}
    assert main([part.format(**names) for part in command]) == 2
    assert "it would be overwritten: name another file" in _error(capsys)
    assert {p: p.read_bytes() for p in before} == before


def test_two_videos_of_one_name_are_refused_before_any_frame_is_detected(tmp_path, pets_video, capsys):
    videos = []
    for camera in ("a", "b"):
        (tmp_path / camera).mkdir()
        (tmp_path / camera / "clip.avi").symlink_to(pets_video)
        videos.append(str(tmp_path / camera / "clip.avi"))
    out = tmp_path / "run"
    assert main(["track", *videos, "--frames", "1-3", "--out", str(out), "--quiet"]) == 2
    assert "two sources share a name: ['clip', 'clip']" in _error(capsys)
    assert not out.exists() or not list(out.glob("*.det.txt"))     # nothing detected, nothing kept


def test_a_rerun_into_the_run_it_reruns_is_refused_with_its_files_kept(tmp_path, seq, capsys):
    run = tmp_path / "run"
    assert main(["track", str(seq), "--out", str(run), "--eval", "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    capsys.readouterr()
    for extra in ([], ["--overwrite"]):
        assert main(["rerun", str(run), "--out", str(run), "--quiet", *extra]) == 2
        assert "is the run being rerun" in _error(capsys)
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before


@pytest.mark.parametrize("batch", ["0", "-3"])
def test_a_batch_that_is_not_positive_is_one_line_before_any_work(tmp_path, seq, batch, capsys):
    out = tmp_path / "det.txt"
    assert main(["detect", str(seq), "--out", str(out), "--batch", batch]) == 2
    assert f"--batch: must be at least 1, got {batch}" in _error(capsys)
    assert not out.exists()


def test_a_clip_shorter_than_the_confirmation_says_every_frame_in_english(tmp_path, seq):
    with pytest.warns(UserWarning, match=r"detecting every frame of 2 detects only 2, fewer than tracker.n_init"):
        assert main(["track", str(seq), "--frames", "1-2", "--out", str(tmp_path / "run"), "--quiet"]) == 0
    from mptjax.runs.directory import every_nth

    assert [every_nth(n) for n in (2, 3, 4, 11, 12, 21, 22, 23, 101)] == [
        "every 2nd frame", "every 3rd frame", "every 4th frame", "every 11th frame", "every 12th frame",
        "every 21st frame", "every 22nd frame", "every 23rd frame", "every 101st frame"]


def test_a_run_stopped_while_scoring_is_marked_and_never_taken_over(tmp_path, seq, monkeypatch, capsys):
    """Ctrl-C while --eval scores (after the results are written): run.json says the run is
    incomplete, unscored, and the next run into the folder needs --overwrite."""
    from mptjax.runs import directory

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "run"
    with monkeypatch.context() as m:
        m.setattr(directory, "score_tables", interrupted)
        assert main(["track", str(seq), "--out", str(out), "--quiet", "--eval"]) == 130
    record = json.loads((out / "run.json").read_text())
    assert record["interrupted"]["while"] == "writing or scoring" and "metrics" not in record
    assert (out / "SEQ.txt").is_file() and not (out / "metrics.json").exists()
    capsys.readouterr()
    assert main(["track", str(seq), "--out", str(out), "--quiet"]) == 2
    assert "holds the results of another run" in _error(capsys)
    assert main(["rerun", str(out), "--out", str(tmp_path / "again")]) == 2
    assert "was interrupted (while writing or scoring); its results are partial" in _error(capsys)
    assert main(["track", str(seq), "--out", str(out), "--quiet", "--overwrite", "--eval"]) == 0
    record = json.loads((out / "run.json").read_text())
    assert "interrupted" not in record and "metrics" in record


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stop_signal_while_the_command_line_starts_is_one_line(signum, status):
    """Ctrl-C (or SIGTERM) in the first second, while the command line imports JAX and the
    rest (seconds): one line and 128 + the signal."""
    proc = subprocess.Popen([sys.executable, "-m", "mptjax.cli", "demo"], stderr=subprocess.PIPE, text=True,
                            stdout=subprocess.DEVNULL)
    # Sent as soon as the process catches SIGTERM (Python alone does not): the entry holds stop
    # signals then, before the heavy imports begin, whatever the machine's speed.
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        caught = int(next(line for line in open(f"/proc/{proc.pid}/status") if line.startswith("SigCgt:"))
                     .split()[1], 16)
        if caught >> (signal.SIGTERM - 1) & 1:
            break
        time.sleep(0.005)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    assert err.strip().splitlines()[-1] == "mptjax: interrupted while starting" and "Traceback" not in err


def test_a_video_for_a_sequence_must_be_its_frames(tmp_path, mot15, capsys):
    """--video of another size than seqinfo.ini's is one line (boxes would crop other pixels);
    a shorter one is said."""
    import cv2

    seq = shutil.copytree(mot15 / "PETS09-S2L1", tmp_path / "PETS09-S2L1")

    def clip(name, size, frames):
        path = tmp_path / name
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 7, size)
        for _ in range(frames):
            writer.write(np.full((size[1], size[0], 3), 100, np.uint8))
        writer.release()
        return path

    small = clip("small.avi", (384, 288), 5)
    assert main(["track", str(seq), "--video", str(small), "--out", str(tmp_path / "a"), "--quiet"]) == 2
    err = _error(capsys)
    assert "small.avi: its frames are 384x288, but" in err and "says 768x576: the detections' boxes" in err
    short = clip("short.avi", (768, 576), 5)
    with pytest.warns(UserWarning, match=r"short.avi: 5 frames, but .*seqLength=795: frames after 5 have no pixels"):
        assert main(["track", str(seq), "--video", str(short), "--frames", "1-5", "--out", str(tmp_path / "b"),
                     "--quiet"]) == 0


def test_a_bad_annotations_file_for_train_detector_is_one_line(tmp_path, capsys):
    odgt = tmp_path / "bad.odgt"
    odgt.write_text('{"ID": "a", "gtboxes": [{"tag": "person", "fbox": [1, 2, "wide", 4]}]}\n')
    code = main(["train-detector", "--set", "data.sequence=''", "--set", f"data.crowdhuman={odgt}",
                 "--set", f"data.crowdhuman_images={tmp_path}", "--out", str(tmp_path / "run"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "bug" not in err
    assert f"{odgt}:1 fbox: box [1, 2, 'wide', 4] is not four numbers" in err


def test_every_error_about_what_a_user_gave_is_a_user_error():
    """The command line catches one base (``errors.UserError``): an error class of the package
    that is not one would reach the user as a bug report with a traceback."""
    import importlib
    import inspect
    import pkgutil

    import mptjax
    from mptjax.errors import UserError
    from mptjax.io.atomic import WriteFailed

    found = {}
    for info in pkgutil.walk_packages(mptjax.__path__, "mptjax."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if inspect.isclass(obj) and issubclass(obj, Exception) and obj.__module__ == info.name:
                found[f"{info.name}.{name}"] = obj
    machine = {WriteFailed}                    # the machine's (a full disk): exit 1, not 2
    assert len(found) >= 20
    assert [name for name, cls in found.items() if cls not in machine and not issubclass(cls, UserError)] == []
