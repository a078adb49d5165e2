"""MOTChallenge file I/O: real files, malformed input, atomic writes."""

import os

import numpy as np
import pytest

from mptjax.io import mot
from mptjax.io.atomic import write_text
from mptjax.io.mot import MotFormatError


def test_reads_shared_sequence(mot15):
    info = mot.read_seqinfo(mot15 / "PETS09-S2L1" / "seqinfo.ini")
    assert (info.name, info.frame_rate, info.length, info.width) == ("PETS09-S2L1", 7.0, 795, 768)
    dets = mot.read_detections(mot15 / "PETS09-S2L1" / "det" / "det.txt")
    assert len(dets) == 4359 and dets.features is None
    assert (np.diff(dets.frames) >= 0).all()
    off = dets.frame_slices(info.length)
    assert off[-1] == len(dets) and (dets.frames[off[0]:off[1]] == 1).all()
    gt = mot.read_ground_truth(mot15 / "PETS09-S2L1" / "gt" / "gt.txt")
    assert gt.shape[1] == 10 and gt[:, 0].max() == 397


def write(tmp_path, text, name="det.txt"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("1,-1,10,20,30,40,0.9,-1,-1,-1\n2,-1,10,abc,30,40,0.9,-1,-1,-1\n",
     r"det.txt:2: field 'y' is not a number: 'abc'"),
    ("1,-1,10,20,30\n", r"det.txt:1: expected at least 7 comma-separated fields, found 5"),
    ("1,-1,10,20,30,40,0.9,-1,-1,-1\n1,-1,10,20,30,40,0.9\n", r"det.txt:2: 7 fields, but earlier"),
    ("1,-1,10,20,nan,40,0.9,-1,-1,-1\n", r"det.txt:1: field 'w' is not finite"),
    ("0,-1,10,20,30,40,0.9,-1,-1,-1\n", r"det.txt:1: field 'frame' must be an integer >= 1"),
    ("1.5,-1,10,20,30,40,0.9,-1,-1,-1\n", r"field 'frame' must be an integer"),
    ("1,-1,10,20,30,-4,0.9,-1,-1,-1\n", r"det.txt:1: field 'h' must be >= 0"),
])
def test_malformed_detections_name_file_line_and_field(tmp_path, text, message):
    with pytest.raises(MotFormatError, match=message):
        mot.read_detections(write(tmp_path, text))


def test_empty_and_missing_files(tmp_path):
    assert len(mot.read_detections(write(tmp_path, ""))) == 0
    with pytest.raises(MotFormatError, match="cannot read .*nope.txt"):
        mot.read_detections(tmp_path / "nope.txt")
    (tmp_path / "bin.txt").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(MotFormatError, match="not a text file"):
        mot.read_detections(tmp_path / "bin.txt")


def test_appended_feature_columns_and_deep_sort_npy(tmp_path):
    rows = np.array([[2, -1, 1, 2, 3, 4, 0.9, -1, -1, -1, 0.6, 0.8],
                     [1, -1, 5, 6, 7, 8, 0.8, -1, -1, -1, 1.0, 0.0]])
    np.savetxt(tmp_path / "det.txt", rows, delimiter=",")
    np.save(tmp_path / "det.npy", rows)
    for name in ("det.txt", "det.npy"):
        dets = mot.read_detections(tmp_path / name)
        np.testing.assert_array_equal(dets.frames, [1, 2])        # sorted by frame
        np.testing.assert_allclose(dets.features, [[1.0, 0.0], [0.6, 0.8]])


def test_results_round_trip(tmp_path):
    rows = np.array([[2, 1, 10.5, 20.25, 30, 40, 0.9], [1, 2, 1, 2, 3, 4, 1.0]])
    mot.write_results(tmp_path / "out" / "seq.txt", rows)
    text = (tmp_path / "out" / "seq.txt").read_text().splitlines()
    assert text[0] == "1,2,1.00,2.00,3.00,4.00,1,-1,-1,-1"
    back = mot.read_results(tmp_path / "out" / "seq.txt")
    np.testing.assert_allclose(back[:, :7], rows[::-1])


def test_atomic_write_leaves_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "result.txt"
    write_text(target, "old\n")

    def broken_replace(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        write_text(target, "new\n")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.txt"]   # no temp file left


@pytest.mark.parametrize("text, message", [
    ("[Sequence]\nname=x\nframeRate=25\n", "has no 'seqLength'"),
    ("[Sequence]\nname=x\nframeRate=fast\nseqLength=10\n", "'frameRate' is not a valid float"),
    ("[Other]\n", "no \\[Sequence\\] section"),
    ("not an ini", "not a valid ini file"),
])
def test_bad_seqinfo(tmp_path, text, message):
    with pytest.raises(MotFormatError, match=message):
        mot.read_seqinfo(write(tmp_path, text, "seqinfo.ini"))


class _Clock:
    """A fake ``time.perf_counter`` that moves only when told."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


def test_one_progress_line_for_the_whole_run(monkeypatch):
    import io

    from mptjax.io import progress
    from mptjax.io.progress import TRACKING_S_PER_FRAME, Progress, RunProgress

    clock = _Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    stream = io.StringIO()
    with RunProgress([("detecting", 20), ("tracking", 10)], stream, interval=0) as run:
        detecting = Progress("detecting clip", 20, stream)
        clock.now += 5.0                     # the first frame pays for compiling
        detecting.update(1)                  # under a tenth: no line in a log
        clock.now += 4 * 0.1                 # then 0.1 s a frame
        detecting.update(5)
        left = run.seconds_left()            # 15 frames at detecting's pace after its first, then 10 tracked
        assert left == pytest.approx(15 * 0.1 + 10 * TRACKING_S_PER_FRAME)
        detecting.update(20)
        detecting.close()
        tracking = Progress("tracking", 10, stream, unit="frame")
        tracking.update(3)
        tracking.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("  run: detecting 5/20 frames, ") and lines[0].endswith(" s left")
    assert lines[-1].startswith("  run: tracking 3/10 frames")
    assert all(line.startswith("  run: ") for line in lines)     # the loops print no lines of their own
    alone = io.StringIO()
    Progress("detecting clip", 10, alone).update(10)
    assert alone.getvalue().startswith("  detecting clip: frames 10/10")
    assert RunProgress([("detecting", None)], io.StringIO()).seconds_left() is None   # length unknown


def test_the_time_left_is_not_taken_from_the_compile(monkeypatch):
    """A loop's first item compiles (seconds); the time left is told by the frames after it:
    the tracking pass of a run began at 3 s for its first frame and 2 ms a frame after."""
    import io

    from mptjax.io import progress
    from mptjax.io.progress import Progress, RunProgress

    clock = _Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    with RunProgress([("tracking", 800)], io.StringIO(), interval=0) as run:
        tracking = Progress("tracking", 800, io.StringIO(), unit="frame")
        clock.now += 3.0
        tracking.update(1)
        assert run.seconds_left() == pytest.approx(799 * 3.0)     # nothing better known yet
        for done in range(2, 81):
            clock.now += 0.002
            tracking.update(done)
        assert run.seconds_left() == pytest.approx(720 * 0.002)   # was 720 x (3.16 / 80): 20x too long
    alone = io.StringIO()
    line = Progress("tracking", 800, alone, unit="frame")
    clock.now += 3.0
    line.update(1)
    for done in range(2, 81):
        clock.now += 0.002
        line.update(done)
    assert alone.getvalue().splitlines()[-1].endswith(", 1 s left")          # 720 x 2 ms
