"""mptjax.supervision: roboflow trackers' interface over sv.Detections, against supervision itself."""

import re
from pathlib import Path

import numpy as np
import pytest

from mptjax import config
from mptjax.io import mot

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(scope="module")
def sv():
    """supervision, the optional extra (`make install-test` installs it; a fixture, so that the
    fast tier on the lowest versions, without it, never imports it: conftest.EXTERNAL_FIXTURES)."""
    import supervision

    return supervision


@pytest.fixture(scope="module")
def adapter(sv):
    import mptjax.supervision

    return mptjax.supervision


def _walkers(sv, frame: int, extra: np.ndarray | None = None):
    """Two people walking apart, frame k: xyxy px, scores 0.9 and 0.95, class 0."""
    xyxy = np.array([[10.0 + 3 * frame, 20, 40 + 3 * frame, 100], [300.0 - 2 * frame, 20, 330 - 2 * frame, 100]])
    scores = np.array([0.9, 0.95])
    if extra is not None:
        xyxy, scores = np.r_[xyxy, extra[:, :4]], np.r_[scores, extra[:, 4]]
    return sv.Detections(xyxy=xyxy, confidence=scores, class_id=np.zeros(len(xyxy), int),
                         data={"name": np.array([f"d{i}" for i in range(len(xyxy))])})


def test_update_labels_each_detection_in_its_order_once_its_track_is_confirmed(sv, adapter):
    # the det.txt defaults (n_init 3, keep from 0.75), writing the detections' boxes
    tracker = adapter.Tracker(config.load(overrides=["tracker.output_boxes=detection"]), frame_rate=30)
    low = np.array([[500.0, 20, 530, 100, 0.3]])          # below every threshold: never tracked
    for k in range(6):
        out = tracker.update(_walkers(sv, k, low))
        assert len(out) == 3 and out.data["name"].tolist() == ["d0", "d1", "d2"]   # all, in order, data kept
        np.testing.assert_array_equal(out.class_id, 0)
        expected = [-1, -1, -1] if k < 2 else [1, 2, -1]     # tentative for n_init - 1 frames, then confirmed
        assert out.tracker_id.tolist() == expected, k
    rows = tracker.finish()
    # the final rows hold the tentative frames too: 6 frames of both tracks
    assert sorted(np.unique(rows[:, 1]).astype(int).tolist()) == [1, 2] and len(rows) == 12
    np.testing.assert_allclose(rows[rows[:, 1] == 1][:, 2:6], [[10 + 3 * k, 20, 30, 80] for k in range(6)])


def test_reset_restarts_ids_and_frames_and_empty_frames_pass_through(sv, adapter):
    tracker = adapter.Tracker(config.load(), frame_rate=30)
    for k in range(4):
        tracker.update(_walkers(sv, k))
    assert tracker.update(sv.Detections.empty()).tracker_id.tolist() == []
    tracker.reset()
    assert len(tracker.rows) == 0
    for k in range(3):
        out = tracker.update(_walkers(sv, k))
    assert out.tracker_id.tolist() == [1, 2]
    assert tracker.finish()[:, 0].min() == 1


def test_confidence_none_counts_as_one_and_bad_boxes_name_their_index(sv, adapter):
    no_scores = sv.Detections(xyxy=np.array([[0.0, 0, 10, 20]]))
    np.testing.assert_array_equal(adapter.from_detections(no_scores), [[0, 0, 10, 20, 1]])
    backwards = sv.Detections(xyxy=np.array([[0.0, 0, 10, 20], [50.0, 0, 40, 20]]), confidence=np.array([0.9, 0.9]))
    with pytest.raises(ValueError, match=r"detections\[1\] has x_max < x_min"):
        adapter.Tracker().update(backwards)
    nan = sv.Detections(xyxy=np.array([[0.0, 0, 10, 20]]), confidence=np.array([np.nan]))
    with pytest.raises(ValueError, match=r"detections\[0\] is not finite"):
        adapter.from_detections(nan)
    with pytest.raises(TypeError, match="expected sv.Detections, got ndarray"):
        adapter.Tracker().update(np.zeros((1, 5)))
    with pytest.raises(ValueError, match="frame_rate must be > 0"):
        adapter.Tracker(frame_rate=0)


def test_appearance_from_the_frames_needs_the_frame(sv, adapter):
    cfg = config.load(overrides=["association.cues.area.weight=1.0"])
    with pytest.raises(ValueError, match="needs each frame's image"):
        adapter.Tracker(cfg).update(_walkers(sv, 0))


def test_to_detections_round_trips_rows(adapter):
    rows = np.array([[3, 7, 10.0, 20, 30, 80, 0.9], [3, 8, 100.0, 20, 30, 80, 0.8]])
    out = adapter.to_detections(rows)
    np.testing.assert_allclose(out.xyxy, [[10, 20, 40, 100], [100, 20, 130, 100]])
    assert out.tracker_id.tolist() == [7, 8]
    np.testing.assert_allclose(adapter.from_detections(out), rows[:, 2:])


def test_the_same_rows_as_mptjax_track_on_a_sequence(sv, adapter, mot15):
    """Fed TUD-Campus's public detections frame by frame, the rows are those of ``mptjax
    track`` on the sequence folder with the same config: the same tracker, not a variant."""
    from mptjax.io.sequence import load_sequence
    from mptjax.runs.batch import track_sequences

    folder, cfg = mot15 / "TUD-Campus", config.load()
    results, _ = track_sequences([load_sequence(folder)], cfg, progress=None)
    expected = results["TUD-Campus"]
    dets = mot.read_detections(folder / "det" / "det.txt")
    tracker, labelled = adapter.Tracker(cfg, frame_rate=25), 0
    for frame in range(1, int(dets.frames.max()) + 1):
        here = dets.frames == frame
        tlwh = dets.tlwh[here]
        out = tracker.update(sv.Detections(xyxy=np.c_[tlwh[:, :2], tlwh[:, :2] + tlwh[:, 2:]],
                                           confidence=dets.scores[here]))
        labelled += int((out.tracker_id > 0).sum())
    rows = tracker.finish()
    expected = expected[np.lexsort((expected[:, 1], expected[:, 0]))]
    np.testing.assert_array_equal(rows, expected)
    assert 0 < labelled <= len(rows)       # rows add tentative frames and filled gaps to what update labelled


def test_readme_supervision_example_runs(sv, mot15, pets_video):
    """The README's swap, as written, on PETS09-S2L1 with its public detections as the detector
    (the example's ``detect``: any function from a frame to sv.Detections)."""
    text = README.read_text()
    section = text[text.index("### With supervision"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    dets = mot.read_detections(mot15 / "PETS09-S2L1" / "det" / "det.txt")
    frames = iter(range(1, 10_000))

    def detect(image):
        here = dets.frames == next(frames)
        tlwh = dets.tlwh[here]
        return sv.Detections(xyxy=np.c_[tlwh[:, :2], tlwh[:, :2] + tlwh[:, 2:]], confidence=dets.scores[here])

    scope = {"detect": detect}
    exec(compile(code.replace("../shared/data/video/PETS09-S2L1.avi", str(pets_video)), str(README), "exec"), scope)
    rows, labelled = scope["rows"], scope["detections"]
    assert len(rows) and rows[:, 0].max() <= 50 and (labelled.tracker_id > 0).any()
