"""Live sources: the online loop equals the offline pipeline on the same detections; an MJPEG
stream served over HTTP on loopback (as IP cameras serve it) is read newest-first, ends as
the stream ends, and a lost connection is one error; `mptjax track URL` end to end."""

import dataclasses
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mptjax import config
from mptjax.cli import main
from mptjax.io import mot
from mptjax.io.live import ConnectionLost, LiveSource, LiveSourceError, is_live, live_name
from mptjax.io.mjpeg_server import MjpegServer, jpeg_frames
from mptjax.io.sequence import load_sequence
from mptjax.rows import StepFiller, fill_between_steps
from mptjax.runs import online as live
from mptjax.runs.batch import track_sequences
from mptjax.runs.detection import DetectorSpec

README = Path(__file__).resolve().parents[1] / "README.md"
CONFIGS = README.parent / "configs"


def _sorted(rows):
    return rows[np.lexsort((rows[:, 1], rows[:, 0]))]


@pytest.mark.parametrize("every", [1, 3])
def test_online_loop_equals_the_offline_pipeline(mot15, every):
    seq = load_sequence(mot15 / "PETS09-S2L1", (1, 120))
    cfg = config.load(overrides=["camera_motion.source=none"])
    d = seq.detections
    keep = (d.frames - 1) % every == 0
    sparse = dataclasses.replace(seq, detections=mot.Detections(d.frames[keep], d.tlwh[keep], d.scores[keep], None),
                                 frame_step=every)
    offline = track_sequences([sparse], cfg, progress=None)[0][seq.name]
    frames = ((n, n) for n in range(1, 121, every))       # the "image" is the frame number here
    online = [rows for _, rows in live.track_frames(frames, lambda n: (d.tlwh[d.frames == n], d.scores[d.frames == n]),
                                                    cfg, last_frame=lambda: 120, frame_rate=seq.info.frame_rate)]
    np.testing.assert_array_equal(_sorted(np.concatenate(online)), _sorted(offline))


def test_step_filler_fills_like_fill_between_steps_at_uneven_steps():
    steps = [1, 2, 5, 9, 10]
    rows = np.array([[f, 1, 10.0 * f, 0, 5, 5, 0.9] for f in steps] + [[f, 2, f, 1, 5, 5, 0.8] for f in (1, 5, 9)])
    filler = StepFiller()
    out = []
    for f in steps:
        filler.add(f)
        out.append(filler.fill(rows[rows[:, 0] == f]))
    out = _sorted(np.concatenate(out))
    track1 = out[out[:, 1] == 1]
    np.testing.assert_array_equal(track1[:, 0], np.arange(1, 11))
    np.testing.assert_allclose(track1[:, 2], 10.0 * np.arange(1, 11))        # linear in the frame
    track2 = out[out[:, 1] == 2]                # missed at steps 2 and 10: only 5 -> 9 is consecutive
    np.testing.assert_array_equal(track2[:, 0], [1, 5, 6, 7, 8, 9])
    even = np.array([[f, 1, f, 0, 5, 5, 0.9] for f in (1, 4, 7)])
    filler = StepFiller()
    for f in (1, 4, 7):
        filler.add(f)
    np.testing.assert_array_equal(_sorted(filler.fill(even)), _sorted(fill_between_steps(even, 3)))


def test_live_sources_are_told_from_files():
    assert is_live("rtsp://cam.local:8554/door/main") and is_live("http://127.0.0.1:8765/stream.mjpg")
    assert is_live("camera:0") and is_live("/dev/video2")
    assert not is_live("clip.mp4") and not is_live("../shared/data/mot15/PETS09-S2L1") and not is_live("camera:x")
    assert live_name("rtsp://cam.local:8554/door/main") == "main"
    assert live_name("http://127.0.0.1:8765/stream.mjpg") == "stream"
    assert live_name("camera:0") == "camera0" and live_name("/dev/video2") == "video2"


@pytest.fixture(scope="module")
def jpegs(pets_video):
    return jpeg_frames(pets_video, 40, quality=70)


@pytest.fixture
def warm(yolox_cache, jpegs):
    """The default detector and tracker compiled once in this process first, so that a short
    stream is not over before the first detections (the order of tests must not matter)."""
    import cv2

    live.warm_up(live.frame_detector(DetectorSpec()), config.load(defaults=config.VIDEO_DEFAULTS),
                 cv2.imdecode(np.frombuffer(jpegs[0], np.uint8), cv2.IMREAD_COLOR))


def test_a_slow_reader_gets_the_newest_frame_and_the_end(jpegs):
    with MjpegServer(jpegs, fps=40) as server, LiveSource(server.url, retry_wait=0.1) as source:
        taken = []
        while (got := source.newest(after=taken[-1] if taken else 0, timeout=10)) is not None:
            taken.append(got[0])
            assert got[1].shape == (576, 768, 3)
            time.sleep(0.1)                     # 4 frames arrive meanwhile: skipped, not queued
        assert source.received == len(jpegs)   # every frame arrived and was counted
    assert taken == sorted(set(taken)) and taken[-1] == len(jpegs)
    assert len(taken) < len(jpegs) / 2         # the reader skipped to the newest


def test_a_lost_connection_is_one_error_naming_the_source(jpegs):
    with MjpegServer(jpegs, fps=40, stop_after=10) as server:
        url = server.url
        with LiveSource(url, retries=2, retry_wait=0.1) as source:
            last = 0
            with pytest.raises(ConnectionLost, match=re.escape(url) + r": the connection was lost after frame 10 "
                               r"and 2 reconnects \(0.1 s apart\) failed"):
                while (got := source.newest(after=last, timeout=10)) is not None:
                    last = got[0]


def test_a_source_that_never_opens_is_a_one_line_error():
    with pytest.raises(LiveSourceError, match=r"http://127.0.0.1:9/none.mjpg: cannot open the stream \(2 tries"):
        LiveSource("http://127.0.0.1:9/none.mjpg", retries=1, retry_wait=0.05)


def test_track_a_served_stream_from_the_command_line(warm, jpegs, tmp_path, capsys):
    out = tmp_path / "live"
    with MjpegServer(jpegs[:30], fps=5) as server:
        assert main(["track", server.url, "--out", str(out), "--quiet", "--zone", "0,0,768,0,768,576,0,576"]) == 0
    rows = mot.read_results(out / "stream.txt")
    summary = json.loads((out / "summary.json").read_text())
    record = json.loads((out / "run.json").read_text())
    live_stats = summary["live"]["stream"]                    # by source name
    assert live_stats["frames_received"] == 30 and 3 <= live_stats["frames_detected"] <= 30
    assert record["spec"]["sources"] == [server.url] and "interrupted" not in record
    first, last = record["sequences"]["stream"]["frames"]
    assert last == 30 and len(rows) and set(np.unique(rows[:, 0]).astype(int)) <= set(range(first, last + 1))
    assert summary["tracks"]["stream"]["tracks"] >= 3        # PETS's first frames: several people
    assert "30 frames received" in capsys.readouterr().err
    # the zone is the whole frame: every track enters it once, its events appended as they came
    events = (out / "counts.csv").read_text().splitlines()
    assert events[0] == "sequence,frame,id,counter,event" and len(events) - 1 == summary["counts"]["stream"]["events"]
    entered = sorted(int(e.split(",")[2]) for e in events[1:] if e.endswith(",enter"))
    assert entered == sorted(np.unique(rows[:, 1]).astype(int).tolist())
    zone, = json.loads((out / "counts.json").read_text())["sequences"]["stream"]["zones"]
    assert sum(zone["inside_per_frame"]) == len(rows)


def test_online_loop_with_appearance_from_the_frames(mot15, pets_video):
    from mptjax.io.frames import open_source

    d = load_sequence(mot15 / "PETS09-S2L1", (1, 9)).detections
    cfg = config.load(CONFIGS / "video_appearance.yaml", ["tracker.n_init=2"])
    frames = [(n, image) for n, image in open_source(pets_video).frames(1, 9, every=2) if image is not None]
    number = {id(image): n for n, image in frames}
    stats = live.LiveStats()
    found = live.track_frames(frames, lambda image: (d.tlwh[d.frames == number[id(image)]],
                                                     d.scores[d.frames == number[id(image)]]),
                              cfg, stats, last_frame=lambda: 9)
    rows = np.concatenate([r for _, r in found])
    assert stats.detected == 5 and stats.seconds["appearance"] > 0      # re-ID and cues ran
    assert len(rows) and set(rows[:, 0].astype(int)) <= set(range(1, 10))


def test_a_live_run_cannot_be_rerun(tmp_path, capsys):
    run = tmp_path / "live"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"spec": {"sources": ["camera:0"], "live": True}}))
    (run / "config.yaml").write_text("{}\n")
    assert main(["rerun", str(run), "--out", str(tmp_path / "again")]) == 2
    assert "a live run (camera:0) cannot be rerun" in capsys.readouterr().err


def test_live_source_rejects_offline_options(tmp_path, capsys):
    assert main(["track", "http://127.0.0.1:9/x.mjpg", "--out", str(tmp_path / "o"), "--eval", "--frames", "1-5"]) == 2
    assert "--eval, --frames: not for a live source" in capsys.readouterr().err


def test_readme_live_example_runs(warm, jpegs):
    text = README.read_text()
    section = text[text.index("### From a live source"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    with MjpegServer(jpegs[:20], fps=10) as server:
        scope = {"URL": server.url}
        exec(compile(code.replace('"rtsp://camera.local:8554/main"', "URL"), str(README), "exec"), scope)
    assert scope["frames_with_rows"] >= 1


def test_the_mjpeg_servers_help_is_whole():
    """--help states the whole first paragraph and what each option means (it was cut mid-sentence)."""
    out = subprocess.run([sys.executable, "-m", "mptjax.io.mjpeg_server", "--help"], capture_output=True,
                         text=True, check=True).stdout
    assert "at a fixed frame rate" in out and "frames a second (default 10)" in out



GARBAGE = b"\xff\xd8\xff\xe0 not a JPEG " * 8      # a part that starts like a JPEG and is not one


def test_a_stream_that_starts_with_corrupt_parts_is_read_from_its_first_good_frame(jpegs):
    with MjpegServer([GARBAGE] * 3 + jpegs[:10], fps=40) as server, LiveSource(server.url, retry_wait=0.1) as source:
        last = 0
        while (got := source.newest(after=last, timeout=10)) is not None:
            last = got[0]
            assert got[1].shape == (576, 768, 3)
    assert source.received == 10 and source.unreadable >= 3


def test_a_stream_with_no_decodable_frame_is_one_line_and_exit_2(yolox_cache, tmp_path, capsys):
    out = tmp_path / "live"
    with MjpegServer([GARBAGE] * 40, fps=200) as server:
        assert main(["track", server.url, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{server.url}: the stream ended before a frame could be decoded" in err and "Traceback" not in err
    record = json.loads((out / "run.json").read_text())
    assert "before a frame could be decoded" in record["ended_by"]


def test_a_results_file_that_fills_up_keeps_whole_rows(tmp_path):
    """A file size limit (as a full disk would) cuts a write part-way: the file is cut back to
    the rows before it and the error names it (in a child: the limit is the process's)."""
    path = tmp_path / "stream.txt"
    script = f"""
import resource, signal
from mptjax.io.atomic import LineAppender, WriteFailed
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (100, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
with LineAppender({str(path)!r}) as rows:
    try:
        for k in range(1, 50):
            rows.append(f"{{k}},1,10.00,20.00,30.00,60.00,1,-1,-1,-1\\n")
    except WriteFailed as err:
        print(err.strerror)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    kept = path.read_text()
    assert kept.endswith("\n") and len(kept) <= 100 and kept.count("\n") == 2
    assert done.stdout.strip() == (f"{path}: writing failed after 2 lines (File too large); it holds those lines, "
                                   "each complete")


def test_a_write_failure_in_a_live_run_is_one_line_with_the_run_recorded(warm, jpegs, tmp_path, capsys, monkeypatch):
    from mptjax.io.atomic import LineAppender, WriteFailed

    def full_disk(self, text):
        raise WriteFailed(28, f"{self.path}: writing failed after {self.lines} lines (No space left on device)")

    monkeypatch.setattr(LineAppender, "append", full_disk)
    out = tmp_path / "live"
    with MjpegServer(jpegs[:30], fps=10) as server:
        assert main(["track", server.url, "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "stream.txt: writing failed after 0 lines (No space left on device)" in err and "Traceback" not in err
    assert "No space left on device" in json.loads((out / "run.json").read_text())["ended_by"]


def test_streams_stepped_together_get_the_rows_each_gets_alone(mot15):
    """The batched step of many sources: two streams with their own frame numbers, one detected
    every frame and the other every third (it sits the other rounds out), give the rows that each
    gives tracked alone."""
    from mptjax.runs.stream import Frame, StreamTracker

    cfg = config.load(defaults=config.VIDEO_DEFAULTS)
    dets = {n: mot.read_detections(mot15 / n / "det" / "det.txt") for n in ("PETS09-S2L1", "TUD-Stadtmitte")}
    seen = {"PETS09-S2L1": list(range(1, 61)), "TUD-Stadtmitte": list(range(1, 61, 3))}

    def frame(name, number):
        d = dets[name]
        return Frame(number, d.tlwh[d.frames == number], d.scores[d.frames == number])

    together = StreamTracker(cfg, [7.0, 25.0])
    rows = [[], []]
    for number in range(1, 61):
        out = together.step([frame(n, number) if number in seen[n] else None for n in seen])
        for s in range(2):
            rows[s].append(out[s])
    for s, last in enumerate(together.finish([60, 60])):
        rows[s].append(last)
    for s, (name, rate) in enumerate(zip(seen, (7.0, 25.0))):
        alone = StreamTracker(cfg, [rate])
        expected = [alone.step([frame(name, n)])[0] for n in seen[name]] + alone.finish([60])
        np.testing.assert_array_equal(np.concatenate(rows[s]), np.concatenate(expected))


def test_many_live_sources_in_one_process_and_one_that_drops_ends_alone(warm, jpegs, tmp_path, capsys):
    out = tmp_path / "cams"
    # 2 frames a second: the streams outlast compiling the batched step for three (several seconds
    # here), and three cameras a frame each is about what the 2-core CPU detects in half a second
    with MjpegServer(jpegs[:30], fps=2) as a, MjpegServer(jpegs[5:35], fps=2) as b, \
            MjpegServer(jpegs[:30], fps=2, stop_after=20) as c:
        code = main(["track", a.url, b.url, c.url, "--out", str(out), "--quiet", "--name", "door", "--name", "hall",
                     "--name", "door"])
    err = capsys.readouterr().err
    assert code == 1 and f"{c.url}: the connection was lost after frame 20" in err   # the dropped one says so
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["live"]) == ["door", "hall", "door-2"]                         # unique names, in order
    assert summary["live"]["door"]["frames_received"] == 30 == summary["live"]["hall"]["frames_received"]
    assert summary["live"]["door-2"]["frames_received"] == 20
    for name, last in (("door", 30), ("hall", 30), ("door-2", 20)):
        rows = mot.read_results(out / f"{name}.txt")
        assert len(rows) and rows[:, 0].max() <= last and summary["tracks"][name]["tracks"] >= 2, name
    record = json.loads((out / "run.json").read_text())
    assert record["spec"]["sources"] == [a.url, b.url, c.url]
    assert record["ended_by"].startswith("door-2: ") and "door:" not in record["ended_by"]


def test_names_must_match_the_live_sources(tmp_path, capsys):
    assert main(["track", "http://127.0.0.1:9/a.mjpg", "http://127.0.0.1:9/b.mjpg", "--out", str(tmp_path / "o"),
                 "--name", "a"]) == 2
    assert "--name: 1 names for 2 sources" in capsys.readouterr().err
    assert main(["track", "http://127.0.0.1:9/a.mjpg", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not a live source" in capsys.readouterr().err
