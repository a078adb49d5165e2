"""From frames to trajectories: `mptjax track VIDEO` with our detector, --detect-every,
the run record, and bad frame sources."""

import json

import cv2
import numpy as np
import pytest

from mptjax.cli import main
from mptjax.io import mot
from mptjax.io.frames import open_source
from mptjax.outputs import video as viz
from mptjax.rows import fill_between_steps


def test_fill_between_steps_interpolates_a_track_between_detected_frames():
    rows = np.array([[1, 7, 0, 0, 10, 20, 0.9], [4, 7, 30, 3, 10, 20, 0.8], [4, 8, 50, 50, 5, 5, 1.0]])
    out = fill_between_steps(rows, 3)
    track = out[out[:, 1] == 7]
    assert track[:, 0].tolist() == [1, 2, 3, 4]
    np.testing.assert_allclose(track[1, 2:4], [10, 1])
    assert len(out[out[:, 1] == 8]) == 1           # a lone row stays alone
    assert fill_between_steps(rows, 1) is rows


def test_frames_passed_over_come_without_pixels_and_the_rest_unchanged(pets_video, tmp_path):
    import cv2

    from mptjax.io.frames import open_source
    from mptjax.runs.detection import ReadAhead

    video = open_source(pets_video)
    every = list(video.frames(2, 9))
    sparse = list(video.frames(2, 9, every=3))
    assert [n for n, _ in sparse] == list(range(2, 10))
    assert [n for n, image in sparse if image is not None] == [2, 5, 8]
    for (n, image), (_, want) in zip(sparse, every):
        assert image is None or np.array_equal(image, want)
    for k in range(1, 5):
        cv2.imwrite(str(tmp_path / f"{k:06d}.png"), np.full((4, 6, 3), k, np.uint8))
    images = list(open_source(tmp_path).frames(1, None, every=2))
    assert [(n, None if im is None else int(im[0, 0, 0])) for n, im in images] == [(1, 1), (2, None), (3, 3), (4, None)]

    def failing():
        yield 1
        raise RuntimeError("decoder gone")

    with ReadAhead(failing(), 2) as items:        # made on a thread, raised here, in order
        assert next(items) == 1
        with pytest.raises(RuntimeError, match="decoder gone"):
            next(items)


def test_track_a_video_with_the_detector_every_third_frame(tmp_path, pets_video, yolox_cache, capsys):
    out = tmp_path / "run"
    assert main(["track", str(pets_video), "--frames", "1-12", "--detect-every", "3",
                 "--out", str(out), "--quiet"]) == 0
    rows = mot.read_results(out / "PETS09-S2L1.txt")
    dets = mot.read_detections(out / "PETS09-S2L1.det.txt")
    assert set(dets.frames.tolist()) == {1, 4, 7, 10}            # detected frames only
    assert {2, 3, 5, 6} <= set(rows[:, 0].astype(int).tolist())   # boxes in between, interpolated
    assert rows[:, 0].max() == 12                  # after the last detected frame: predicted
    record = json.loads((out / "run.json").read_text())
    assert record["spec"]["detector"] == {"name": "yolox", "tiles": None, "every": 3, "batch": 8, "weights": None,
                                  "input_scale": "auto"}
    assert record["timing"]["detection"]["PETS09-S2L1"]["input_scale"] == 1.0      # what auto chose here
    assert record["config"]["detections"]["birth_confidence"] == 0.8   # the video defaults, no --config,
    assert record["config"]["association"]["iou_buffer"] == 0.2        # configs/video_sparse.yaml at N > 1
    assert record["tracks"]["PETS09-S2L1"]["tracks"] == len(np.unique(rows[:, 1]))
    assert record["timing"]["detection"]["PETS09-S2L1"]["frames"] == 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tracks"] == record["tracks"]
    assert all(summary["frames_per_s"][k] > 0 for k in ("decode", "detect", "associate", "pipeline"))
    # decoding's rate is of the read-ahead thread's own time, not of the detector's wait for it
    detection = record["timing"]["detection"]["PETS09-S2L1"]
    assert detection["decoding"] > 0 and summary["frames_per_s"]["decode"] == pytest.approx(12 / detection["decoding"])
    assert (summary["frames"], summary["frames_detected"]) == (12, 4)          # written, detected
    seconds = summary["seconds"]
    assert list(seconds) == ["decode", "detect", "camera_motion", "appearance", "track", "link", "write", "video"]
    assert min(seconds[k] for k in ("decode", "detect", "camera_motion", "track")) > 0 == seconds["appearance"]
    assert summary["camera_motion"]["PETS09-S2L1"]["frames"] == 12             # a map for every frame


def _write_images(folder, sizes):
    folder.mkdir()
    for i, (w, h) in enumerate(sizes, 1):
        cv2.imwrite(str(folder / f"{i:06d}.jpg"), np.full((h, w, 3), 128, np.uint8))


def test_bad_frame_sources_are_clear_errors(tmp_path, ssdlite_cache, capsys):
    _write_images(tmp_path / "mixed", [(64, 48), (64, 48), (80, 60)])
    with pytest.raises(Exception, match="000003.jpg: size 80x60 differs from the first frame's 64x48"):
        list(open_source(tmp_path / "mixed").frames())
    assert main(["track", str(tmp_path / "mixed"), "--out", str(tmp_path / "o1"), "--quiet"]) == 2
    assert "differs from the first frame" in capsys.readouterr().err
    empty = tmp_path / "empty.avi"
    writer = cv2.VideoWriter(str(empty), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    writer.release()
    assert main(["track", str(empty), "--out", str(tmp_path / "o2"), "--quiet"]) == 2
    assert "empty.avi" in capsys.readouterr().err
    (tmp_path / "noimages").mkdir()
    assert main(["track", str(tmp_path / "noimages"), "--out", str(tmp_path / "o3"), "--quiet"]) == 2
    assert "no images" in capsys.readouterr().err
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"\x00" * 100)
    assert main(["track", str(junk), "--out", str(tmp_path / "o4"), "--quiet"]) == 2
    assert "junk.mp4" in capsys.readouterr().err
    assert main(["track", str(junk), "--detect-every", "0", "--out", str(tmp_path / "o5"), "--quiet"]) == 2


def test_video_out_plays_and_target_follows_one_person(tmp_path, mot15, pets_video, capsys):
    pets = str(mot15 / "PETS09-S2L1")
    out, video = tmp_path / "run", tmp_path / "annotated.avi"
    assert main(["track", pets, "--video", str(pets_video), "--frames", "1-30", "--out", str(out), "--quiet",
                 "--video-out", str(video)]) == 0
    capture = cv2.VideoCapture(str(video))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 30
    for _ in range(20):
        ok, drawn = capture.read()
    assert ok and drawn.shape == (576, 768, 3)
    _, original = next(open_source(pets_video).frames(20, 20))
    assert np.abs(drawn.astype(int) - original).max() > 100      # boxes and IDs were drawn
    rows = mot.read_results(out / "PETS09-S2L1.txt")
    x, y, w, h = rows[rows[:, 0] == 20][0, 2:6]
    click = f"{x + w / 2:.0f},{y + h / 2:.0f}@20"
    assert main(["track", pets, "--frames", "1-30", "--out", str(out), "--quiet", "--overwrite",
                 "--target", click]) == 0
    picked = json.loads((out / "PETS09-S2L1.target.json").read_text())
    assert picked["id"] == int(rows[rows[:, 0] == 20][0, 1])
    assert {r["id"] for r in picked["rows"]} == {picked["id"]} and len(picked["rows"]) > 5
    assert (out / "PETS09-S2L1.target.csv").read_text().startswith("frame,id,x,y,w,h,score\n")
    assert main(["track", pets, "--frames", "1-30", "--out", str(out), "--quiet", "--overwrite",
                 "--target", "2,2@20"]) == 2
    assert "no tracked person there" in capsys.readouterr().err
    assert main(["track", pets, "--frames", "1-30", "--out", str(out), "--quiet", "--target", "oops"]) == 2
    assert "expected X,Y@FRAME" in capsys.readouterr().err


def test_an_mp4_video_out_plays_and_stays_near_its_sources_size(tmp_path, mot15, pets_video):
    """--video-out X.mp4: MPEG-4, every frame, the drawing in it, and a file far smaller than the
    MJPG AVI of the same frames (an MJPG frame is a JPEG; MPEG-4 codes the changes)."""
    pets = str(mot15 / "PETS09-S2L1")
    sizes = {}
    for suffix in (".mp4", ".avi"):
        video = tmp_path / f"annotated{suffix}"
        assert main(["track", pets, "--video", str(pets_video), "--frames", "1-40", "--out",
                     str(tmp_path / f"run{suffix}"), "--quiet", "--video-out", str(video)]) == 0
        capture = cv2.VideoCapture(str(video))
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 40
        for _ in range(20):
            ok, drawn = capture.read()
        _, original = next(open_source(pets_video).frames(20, 20))
        assert ok and np.abs(drawn.astype(int) - original).max() > 100      # boxes and IDs were drawn
        sizes[suffix] = video.stat().st_size
    assert sizes[".mp4"] < sizes[".avi"] / 2, sizes


class _ScriptedDetector:
    """One box per image; on call `on_call` it presses Ctrl-C (`interrupt`) or raises (`fail`)."""

    name, classes = "fake", ("person",)

    def __init__(self, on_call, action):
        self.calls, self.on_call, self.action = 0, on_call, action

    def __call__(self, images, bgr=True):
        import signal

        from mptjax.detect import FrameDetections

        self.calls += 1
        if self.calls == self.on_call and self.action == "interrupt":
            signal.raise_signal(signal.SIGINT)
        if self.calls == self.on_call and self.action == "fail":
            raise RuntimeError("out of memory")
        n = len(images)
        boxes = np.tile(np.array([[[100.0, 100.0, 140.0, 200.0]]], np.float32), (n, 1, 1))
        return FrameDetections(boxes, np.ones((n, 1), np.float32), np.zeros((n, 1), np.int32), np.ones((n, 1), bool))


def test_ctrl_c_while_detecting_still_writes_what_was_detected(tmp_path, pets_video, monkeypatch):
    import mptjax.detect

    monkeypatch.setattr(mptjax.detect, "load_detector", lambda *a, **k: _ScriptedDetector(2, "interrupt"))
    out = tmp_path / "run"
    assert main(["track", str(pets_video), "--frames", "1-40", "--out", str(out), "--quiet",
                 "--set", "detections.min_confidence=0.5"]) == 130
    rows = mot.read_results(out / "PETS09-S2L1.txt")
    record = json.loads((out / "run.json").read_text())
    assert record["interrupted"]["detection_stopped"] == ["PETS09-S2L1"]
    assert record["timing"]["detection"]["PETS09-S2L1"]["interrupted_at_frame"] == 16   # two batches of 8
    assert len(rows) and rows[:, 0].max() <= 16 and len(np.unique(rows[:, 1])) == 1
    assert "metrics" not in record


def test_a_crash_while_detecting_keeps_the_frames_done(tmp_path, pets_video, monkeypatch, capsys):
    import mptjax.detect

    monkeypatch.setattr(mptjax.detect, "load_detector", lambda *a, **k: _ScriptedDetector(3, "fail"))
    out = tmp_path / "run"
    assert main(["track", str(pets_video), "--frames", "1-40", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "detection failed after frame 16: RuntimeError: out of memory" in err
    assert "PETS09-S2L1.partial.det.txt" in err
    kept = mot.read_detections(out / "PETS09-S2L1.partial.det.txt")
    assert sorted(set(kept.frames.tolist())) == list(range(1, 17))
    assert not (out / "PETS09-S2L1.txt").exists()   # no result pretending to be complete


def _text_height(drawn, blank, rows, cols):
    """The height in px of what was drawn in the region [rows, cols] (changed pixels)."""
    changed = np.abs(drawn[rows, cols].astype(int) - blank[rows, cols]).max(axis=2) > 0
    found = np.flatnonzero(changed.any(axis=1))
    return int(found[-1] - found[0] + 1) if len(found) else 0


def test_labels_scale_with_the_frame_and_the_legend_lists_the_ids():
    """'frame N' and the IDs read as large at 1080p as at 480p, relative to the frame; the
    legend shows each ID on the frame in its colour, top right."""
    rows = np.array([[7, 3, 100, 300, 60, 150, 1.0], [7, 12, 400, 320, 60, 150, 1.0]])
    heights = {}
    for height in (480, 1080):
        blank = np.full((height, height * 16 // 9, 3), 90, np.uint8)
        drawn = viz.draw_frame(blank, rows * [1, 1, height / 480, height / 480, height / 480, height / 480, 1],
                               rows[:0], 7)
        heights[height] = _text_height(drawn, blank, slice(0, height // 10), slice(0, height // 3))
    assert heights[480] >= 12 and abs(heights[1080] / heights[480] - 1080 / 480) < 0.35, heights
    blank = np.full((1080, 1920, 3), 90, np.uint8)
    plain = viz.draw_frame(blank, rows, rows[:0], 7)
    legend = viz.draw_frame(blank, rows, rows[:0], 7, legend=True)
    corner = legend[:200, -400:]
    assert (plain[:200, -400:] == 90).all() and not (corner == 90).all()
    for track_id in (3, 12):
        assert (corner == viz.colour_of(track_id)).all(axis=2).sum() > 400    # its swatch
