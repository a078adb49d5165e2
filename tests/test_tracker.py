"""The tracker on hand-made scenes: crossing, occlusion gaps, empty frames, life cycle,
batched streams, appearance, bad input."""

import dataclasses

import numpy as np
import pytest

from mptjax import config
from mptjax.core.association import AssociationParams
from mptjax.io import mot
from mptjax.io.sequence import MotSequence
from mptjax.runs.batch import track_sequences
from mptjax.tracker import Tracker, TrackerParams


def box(x, y, w=40.0, h=100.0, score=0.9):
    return [x, y, w, h, score]


def run(tracker, frames):
    """frames: list of [D, 5] lists (one stream). Returns all output rows, by frame."""
    rows = [tracker.step([np.asarray(f, float).reshape(-1, 5)])[0] for f in frames]
    rows = np.concatenate(rows + tracker.finish())
    return rows[np.lexsort((rows[:, 1], rows[:, 0]))]


def run_streams(tracker, streams):
    """Batched run over streams of different lengths ([frames][D, 5] each); per-stream rows
    sorted by frame then id."""
    rows = [[] for _ in streams]
    for k in range(max(map(len, streams))):
        active = np.array([k < len(f) for f in streams])
        dets = [f[k] if k < len(f) else np.zeros((0, 5)) for f in streams]
        for s, out in enumerate(tracker.step(dets, active=active)):
            rows[s].append(out)
    for s, out in enumerate(tracker.finish()):
        rows[s].append(out)
    merged = [np.concatenate(r) for r in rows]
    return [m[np.lexsort((m[:, 1], m[:, 0]))] for m in merged]


def ids_by_truth(rows, paths):
    """For each person (a function frame index -> (x, y)), the set of track IDs whose rows
    lie nearest to that person's true position."""
    labels = {}
    for frame, tid, x, y, *_ in rows:
        k = int(frame) - 1
        person = int(np.argmin([np.hypot(x - px, y - py) for px, py in (p(k) for p in paths)]))
        labels.setdefault(person, set()).add(int(tid))
    return labels


def test_two_people_crossing_keep_their_ids():
    # They pass each other with boxes overlapping by up to 70% (IoU about 0.5).
    paths = [lambda k: (100 + 6 * k, 100.0), lambda k: (460 - 6 * k, 130.0)]
    frames = [[box(*p(k)) for p in paths] for k in range(60)]
    rows = run(Tracker(), frames)
    assert ids_by_truth(rows, paths) == {0: {1}, 1: {2}}


def test_occlusion_gap_keeps_id_within_max_age():
    frames = [[box(100 + 5 * k, 100)] if not 20 <= k < 35 else [] for k in range(50)]
    rows = run(Tracker(TrackerParams(max_age=30, fill_gaps=0)), frames)
    assert set(rows[:, 1]) == {1}
    # Empty frames advanced the filter: the track is found again where the person walked to.
    assert {int(f) for f in rows[:, 0]} == set(range(1, 21)) | set(range(36, 51))


def test_gap_longer_than_max_age_starts_a_new_track():
    frames = [[box(100 + 5 * k, 100)] if not 10 <= k < 25 else [] for k in range(40)]
    rows = run(Tracker(TrackerParams(max_age=5)), frames)
    assert set(rows[:, 1]) == {1, 2}


def test_fill_gaps_interpolates_missed_frames_exactly():
    frames = [[box(100 + 5 * k, 100)] if k not in (10, 11, 12) else [] for k in range(20)]
    rows = run(Tracker(TrackerParams(fill_gaps=3, output_boxes="detection")), frames)
    filled = rows[np.isin(rows[:, 0], [11, 12, 13])]
    assert sorted(filled[:, 0]) == [11, 12, 13]
    # Detection boxes at frames 10 and 14 are x = 145 and 165: linear in between.
    np.testing.assert_allclose(filled[np.argsort(filled[:, 0]), 2], [150, 155, 160])


def test_life_cycle_tentative_confirmed_and_emitted_history():
    frames = [[box(100 + 5 * k, 100)] for k in range(5)]
    t = Tracker(TrackerParams(n_init=3, emit_tentative=True, output_boxes="detection"))
    outs = [t.step([np.asarray(f, float)])[0] for f in frames]
    assert len(outs[0]) == 0 and len(outs[1]) == 0     # tentative: held back
    assert sorted(outs[2][:, 0]) == [1, 2, 3]           # confirmed: history written at once
    assert [len(o) for o in outs[3:]] == [1, 1]
    t2 = Tracker(TrackerParams(n_init=3, emit_tentative=False, output_boxes="detection"))
    assert [len(t2.step([np.asarray(f, float)])[0]) for f in frames] == [0, 0, 1, 1, 1]


def test_tentative_track_dies_on_first_miss():
    frames = [[box(100, 100)], [box(105, 100)], [], [box(110, 100)], [box(115, 100)],
              [box(120, 100)]]
    rows = run(Tracker(), frames)
    assert set(rows[:, 1]) == {2}   # the first track never confirmed; IDs are not reused


def test_ids_start_at_one_per_stream_and_new_tracker():
    frames = [[box(100 + 5 * k, 100)] for k in range(5)]
    for _ in range(2):
        assert set(run(Tracker(), frames)[:, 1]) == {1}


def scene(seed, n=40):
    rng = np.random.default_rng(seed)
    people = [(rng.uniform(0, 500), rng.uniform(0, 300), rng.uniform(-6, 6)) for _ in range(5)]
    frames = []
    for k in range(n):
        dets = [box(x + v * k + rng.normal(0, 1), y + rng.normal(0, 1))
                for x, y, v in people if rng.random() > 0.1]
        frames.append(np.asarray(dets, float).reshape(-1, 5))
    return frames


def test_batched_streams_equal_single_stream_runs():
    streams = [scene(s, n=30 + 5 * s) for s in range(3)]       # different lengths
    single = [run(Tracker(), frames) for frames in streams]
    for got, want in zip(run_streams(Tracker(num_streams=3), streams), single):
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-3)


@pytest.mark.slow
def test_capacity_grows_beyond_initial_slots():
    frames = [[box(20 * i, 10 * (i % 3) + 3 * k, 10, 30) for i in range(40)] for k in range(5)]
    t = Tracker(capacity=8)
    rows = run(t, frames)
    assert t.capacity >= 40
    assert len(set(rows[:, 1])) == 40


def test_appearance_features_resolve_an_ambiguous_crossing():
    # Two people meet and stand at the same spot for a while, then leave in the direction
    # they came from. Motion alone cannot tell who is who afterwards; features can.
    f_a, f_b = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    frames, feats = [], []
    for k in range(60):
        xa = 100 + 5 * min(k, 20) - 5 * max(k - 40, 0)
        xb = 300 - 5 * min(k, 20) + 5 * max(k - 40, 0)
        frames.append(np.array([box(xa, 100), box(xb, 102)]))
        feats.append(np.stack([f_a, f_b]))
    params = AssociationParams(weight_motion=0.0, weight_iou=0.0, weight_appearance=1.0, min_iou=0.0)
    t = Tracker(TrackerParams(output_boxes="detection"), params, feature_dim=3)
    rows = np.concatenate([t.step([d], [f])[0] for d, f in zip(frames, feats)] + t.finish())
    late = rows[rows[:, 0] == 60]
    by_x = {round(r[2]): int(r[1]) for r in late}
    first = rows[rows[:, 0] == 3]
    first_by_x = {round(r[2]): int(r[1]) for r in first}
    assert by_x[min(by_x)] == first_by_x[min(first_by_x)]   # A is still A


@pytest.mark.parametrize("dets, message", [
    (np.array([[1.0, 2.0, 3.0]]), "must be \\[D, 5\\]"),
    (np.array([[1.0, np.nan, 3.0, 4.0, 0.9]]), "not finite"),
    (np.array([[1.0, 2.0, -3.0, 4.0, 0.9]]), "negative width or height"),
])
def test_bad_detections_raise_clear_errors(dets, message):
    with pytest.raises(ValueError, match=message):
        Tracker().step([dets])


def test_features_for_a_motion_only_tracker_are_an_error():
    with pytest.raises(ValueError, match="feature_dim=0"):
        Tracker().step([np.array([box(1, 1)])], [np.ones((1, 3))])


def test_wrong_number_of_streams_is_an_error():
    with pytest.raises(ValueError, match="expected detections for 2 streams"):
        Tracker(num_streams=2).step([np.zeros((0, 5))])


def test_filtered_rows_come_one_step_later_with_corrected_boxes():
    frames = [[box(100 + 5 * k, 100 + (3 if k % 2 else -3))] for k in range(6)]
    det = Tracker(TrackerParams(output_boxes="detection"))
    filt = Tracker(TrackerParams(output_boxes="filtered"))
    d_out = [det.step([np.asarray(f, float)])[0] for f in frames]
    f_out = [filt.step([np.asarray(f, float)])[0] for f in frames] + filt.finish()
    assert [len(o) for o in d_out] == [0, 0, 3, 1, 1, 1]
    assert [len(o) for o in f_out] == [0, 0, 0, 3, 1, 1, 1]
    d_rows, f_rows = np.concatenate(d_out), np.concatenate(f_out)
    np.testing.assert_array_equal(np.sort(d_rows[:, 0]), np.sort(f_rows[:, 0]))
    # The filter smooths the zig-zag in y: corrected boxes lie between the detections.
    assert np.abs(np.diff(f_rows[3:, 3])).max() < np.abs(np.diff(d_rows[3:, 3])).max()


def test_streams_joining_mid_run_equal_their_single_runs():
    late = scene(7, n=25)
    early = scene(8, n=40)
    single = [run(Tracker(), early), run(Tracker(), late)]
    # The late stream joins at step 10: inactive before, its frames count from its start.
    padded_late = [np.zeros((0, 5))] * 10 + late
    tracker = Tracker(num_streams=2)
    rows = [[], []]
    for k in range(40):
        active = np.array([True, 10 <= k < 35])
        dets = [early[k], padded_late[k] if k < 35 else np.zeros((0, 5))]
        for s, out in enumerate(tracker.step(dets, active=active)):
            rows[s].append(out)
    for s, out in enumerate(tracker.finish()):
        rows[s].append(out)
    for got, want in zip(rows, single):
        got = np.concatenate(got)
        np.testing.assert_allclose(got[np.lexsort((got[:, 1], got[:, 0]))], want, atol=1e-3)


def test_bad_features_raise_clear_errors():
    t = Tracker(feature_dim=3)
    dets = np.array([box(10, 10), box(100, 10)])
    with pytest.raises(ValueError, match=r"features must be \[2, 3\]"):
        t.step([dets], [np.ones((1, 3))])
    with pytest.raises(ValueError, match="features of detection 1 are not finite"):
        t.step([dets], [np.array([[1.0, 0, 0], [np.nan, 0, 0]])])
    with pytest.raises(ValueError, match="expected features for 1 streams, got 2"):
        t.step([dets], [np.ones((2, 3)), np.ones((2, 3))])


def test_zero_size_boxes_track_without_nan():
    # Zero-area boxes overlap nothing, so track them on the Mahalanobis distance alone.
    frames = [[box(100 + k, 100, 0.0, 0.0), box(300, 100, 40, 0.0)] for k in range(10)]
    motion_only = AssociationParams(weight_iou=0.0, min_iou=0.0, max_iou_distance=1.0)
    rows = run(Tracker(TrackerParams(output_boxes="filtered"), motion_only), frames)
    assert np.isfinite(rows).all()
    assert set(rows[:, 1]) == {1, 2} and len(rows) == 20


def test_byte_low_score_detections_keep_tracks_but_start_none():
    # A walker scored 0.9 for 10 frames, then 0.3 (occluded) for 10, then 0.9 again; a 0.3
    # clutter box far away the whole time. Below 0.5 is BYTE's low score.
    def frames(low_score):
        return [[box(100 + 5 * k, 100, score=0.9 if not 10 <= k < 20 else low_score), box(500, 300, score=0.3)]
                for k in range(30)]

    params = TrackerParams(fill_gaps=0)
    byte = run(Tracker(params, high_confidence=0.5), frames(0.3))
    assert set(byte[:, 1]) == {1}                              # the clutter never became a track
    assert sorted(byte[:, 0].astype(int)) == list(range(1, 31))  # and the walker was kept throughout
    assert np.isclose(byte[(byte[:, 0] >= 11) & (byte[:, 0] <= 20), 6], 0.3).all()
    # Without the stage (the low boxes filtered out before tracking, as the config does) the
    # walker coasts unseen for those frames and no rows are written for them.
    plain = run(Tracker(params), [[d for d in f if d[4] >= 0.5] for f in frames(0.3)])
    assert set(plain[:, 0].astype(int)) == set(range(1, 11)) | set(range(21, 31))


def test_byte_low_score_detections_never_confirm_a_tentative_track():
    # Seen once at 0.9, then only at 0.3: a tentative track is not kept alive by low scores.
    frames = [[box(100 + 5 * k, 100, score=0.9 if k == 0 else 0.3)] for k in range(6)]
    rows = run(Tracker(high_confidence=0.5), frames)
    assert len(rows) == 0


def test_byte_ordinary_detections_come_first():
    # Both a 0.9 box and a 0.3 box overlap the track, the low one better: the cascade takes
    # the ordinary one, and the low one starts nothing.
    frames = [[box(100 + 5 * k, 100)] for k in range(5)]
    frames.append([box(128, 100, score=0.9), box(125, 100, score=0.3)])
    rows = run(Tracker(TrackerParams(fill_gaps=0), high_confidence=0.5), frames)
    last = rows[rows[:, 0] == 6]
    assert len(last) == 1 and last[0, 1] == 1 and np.isclose(last[0, 6], 0.9)


def test_detections_below_the_birth_threshold_keep_tracks_but_start_none():
    # A walker scored 0.9, then 0.6 for 10 frames; a 0.6 box far away the whole time. From
    # 0.5 every detection matches; only those from 0.8 start a track.
    frames = [[box(100 + 5 * k, 100, score=0.9 if k < 5 else 0.6), box(500, 300, score=0.6)] for k in range(15)]
    rows = run(Tracker(TrackerParams(fill_gaps=0), birth_confidence=0.8), frames)
    assert set(rows[:, 1]) == {1} and sorted(rows[:, 0].astype(int)) == list(range(1, 16))
    assert np.isclose(rows[rows[:, 0] > 5, 6], 0.6).all()     # matched in the ordinary stages
    both = run(Tracker(TrackerParams(fill_gaps=0)), frames)   # no threshold: the far box is a track too
    assert set(both[:, 1]) == {1, 2}


def test_birth_thresholds_per_stream():
    frames = [[box(100 + 5 * k, 100, score=0.6)] for k in range(6)]
    rows = run_streams(Tracker(num_streams=2, birth_confidence=[0.8, -np.inf]), [frames, frames])
    assert len(rows[0]) == 0 and len(rows[1]) == 6
    with pytest.raises(ValueError, match="birth_confidence: one value or 2"):
        Tracker(num_streams=2, birth_confidence=[0.5, 0.6, 0.7])


def test_byte_batched_streams_equal_single_stream_runs():
    rng = np.random.default_rng(3)
    streams = []
    for s in range(3):
        frames = []
        for k in range(40):
            people = [box(80 + 4 * k + 150 * p, 90 + 30 * s, score=float(rng.choice([0.9, 0.3])))
                      for p in range(3) if rng.random() > 0.1]
            frames.append(np.asarray(people, float).reshape(-1, 5))
        streams.append(frames)
    alone = [run(Tracker(high_confidence=0.5), f) for f in streams]
    batched = run_streams(Tracker(num_streams=3, high_confidence=0.5), streams)
    for a, b in zip(alone, batched, strict=True):
        np.testing.assert_array_equal(a, b)
    assert sum(len(a) for a in alone) > 100


def run_every(tracker, frames, n):
    """One stream detected on every n-th frame: frames[k] are frame 1 + k * n's detections."""
    rows = [tracker.step([np.asarray(f, float).reshape(-1, 5)], frames=None if k == 0 else [n])[0]
            for k, f in enumerate(frames)]
    rows = np.concatenate(rows + tracker.finish())
    return rows[np.lexsort((rows[:, 1], rows[:, 0]))]


def test_detecting_every_nth_frame_counts_time_in_frames():
    # One person walking 4 px a frame, detected every 5th frame.
    n, speed = 5, 4.0
    steps = [[box(100 + speed * n * k, 100.0)] for k in range(8)]
    tracker = Tracker(TrackerParams(fill_gaps=0, output_boxes="detection"))
    rows = run_every(tracker, steps, n)
    # rows carry frame numbers; confirmed on its 3rd detected frame, written from its first
    assert rows[:, 0].tolist() == [1 + n * k for k in range(8)] and set(rows[:, 1]) == {1}
    velocity = float(np.asarray(tracker.flush().mean)[0, 0, 4])          # the filter's, px / frame
    assert abs(velocity - speed) < 0.5                                     # not 20 px per step
    # the same walk one step a frame apart: the filter's velocity is per step
    plain = Tracker(TrackerParams(fill_gaps=0, output_boxes="detection"))
    run(plain, steps)
    assert float(np.asarray(plain.flush().mean)[0, 0, 4]) > 3 * speed


def test_max_age_and_fill_gaps_count_frames_not_steps():
    n = 3
    seen = [[box(100.0 + 2 * n * k, 100.0)] for k in range(6)]
    # max_age 10 frames at n = 3: found again after 2 missed detected frames (9 frames since its
    # last match) it keeps its ID; after 4 (15 frames) it was deleted on the way
    for missed, same_id in ((2, True), (4, False)):
        frames = seen + [[]] * missed + [[box(100.0 + 2 * n * (6 + missed), 100.0)]] * 4
        rows = run_every(Tracker(TrackerParams(max_age=10, fill_gaps=0, output_boxes="detection")), frames, n)
        assert (len(set(rows[:, 1])) == 1) == same_id, (missed, set(rows[:, 1]))
    # fill_gaps counts frames: n - 1 = 2 frames between detected frames are filled at fill_gaps 2
    rows = run_every(Tracker(TrackerParams(fill_gaps=2, output_boxes="detection")), seen, n)
    confirmed_from = 1 + 2 * n                      # the third detected frame, after which rows are live
    assert set(range(confirmed_from, 1 + 5 * n + 1)) <= set(rows[:, 0].astype(int).tolist())
    assert run_every(Tracker(TrackerParams(fill_gaps=1)), seen, n)[:, 0].astype(int).tolist() == \
        [1 + n * k for k in range(6)]


def test_streams_with_their_own_life_cycle_limits_equal_separate_runs():
    # One scene with gaps and people coming and going, tracked under four settings in one batch.
    rng = np.random.default_rng(5)
    frames = []
    for k in range(60):
        people = [box(60 + 5 * k + 140 * p, 80 + 20 * p) for p in range(4)
                  if rng.random() > 0.25 and not (p == 1 and 20 <= k < 32)]
        frames.append(np.asarray(people, float).reshape(-1, 5))
    settings = [TrackerParams(max_age=m, n_init=n, fill_gaps=g)
                for m, n, g in ((30, 3, 8), (5, 1, 0), (10, 4, 2), (2, 2, 30))]
    alone = [run(Tracker(p), frames) for p in settings]
    batched = run_streams(Tracker(settings, num_streams=4), [frames] * 4)
    for a, b in zip(alone, batched, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len({len(a) for a in alone}) == 4         # the settings do change the results
    with pytest.raises(ValueError, match="output_boxes"):
        Tracker([TrackerParams(), TrackerParams(output_boxes="detection")], num_streams=2)
    with pytest.raises(ValueError, match="params for 1 streams"):
        Tracker([TrackerParams()], num_streams=2)
    with pytest.raises(ValueError, match="high_confidence: one value or 2"):
        Tracker(num_streams=2, high_confidence=[0.5])


def test_streams_with_their_own_association_numbers_equal_separate_runs():
    # People crossing and missed now and then, under association settings that differ in
    # gates, weights, noise and BYTE's gate: one batch gives each stream its results alone.
    rng = np.random.default_rng(11)
    frames = []
    for k in range(50):
        people = [box(40 + 7 * k, 100 + 3 * k), box(390 - 7 * k, 100 + 3 * k, score=0.5),
                  box(200, 40 + 6 * k), box(60 + 4 * k, 300 - 2 * k, score=0.4)]
        frames.append(np.asarray([p for p in people if rng.random() > 0.2], float).reshape(-1, 5))
    base = AssociationParams()
    settings = [base, dataclasses.replace(base, gating_threshold=3.0, weight_iou=3.0, min_iou=0.3),
                dataclasses.replace(base, max_iou_distance=0.3, byte_max_iou_distance=0.1, weight_motion=0.2),
                dataclasses.replace(base, kalman=dataclasses.replace(base.kalman, std_weight_position=0.2,
                                                                     std_weight_velocity=0.05))]
    filtered = TrackerParams(output_boxes="filtered", matching="cascade")   # boxes that show the noise
    alone = [run(Tracker(filtered, association=a, high_confidence=0.6), frames) for a in settings]
    batched = run_streams(Tracker(filtered, association=settings, num_streams=4, high_confidence=0.6),
                          [frames] * 4)
    for a, b in zip(alone, batched, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len({a.tobytes() for a in alone}) == 4        # the settings do change the results
    # what switches a computation on or off must agree: here the cascade's IoU gate
    with pytest.raises(ValueError, match=r"differ in: gates \(iou\)"):
        Tracker(association=[base, dataclasses.replace(base, min_iou=0.0)], num_streams=2)
    with pytest.raises(ValueError, match="association for 3 streams"):
        Tracker(association=settings[:3], num_streams=2)


def test_streams_with_different_detection_steps_in_one_batch_equal_separate_runs():
    walks = [[[box(50 + 6 * n * k, 80.0 + 30 * n)] for k in range(10)] for n in (1, 2, 4)]
    batched = Tracker(num_streams=3)
    out = [[] for _ in walks]
    for k in range(10):
        step = None if k == 0 else np.array([1, 2, 4])
        for s, rows in enumerate(batched.step([np.asarray(w[k], float) for w in walks], frames=step)):
            out[s].append(rows)
    for s, rows in enumerate(batched.finish()):
        out[s].append(rows)
    for s, n in enumerate((1, 2, 4)):
        alone = run_every(Tracker(), walks[s], n)
        got = np.concatenate(out[s])
        np.testing.assert_array_equal(got[np.lexsort((got[:, 1], got[:, 0]))], alone)


def test_a_stream_detected_every_frame_is_not_matched_as_one_that_skips_frames_beside_it():
    # A fast walker (25 px a frame, more than its 20 px box is wide: IoU 0 from frame to frame) detected
    # every frame: alone its tentative tracks never match (the IoU stage gates them), so nothing
    # is confirmed. Beside a stream detected every 3rd frame, whose tentative tracks join the
    # Mahalanobis-gated cascade, it must still get what it gets alone (the rule is per stream).
    fast = [[box(100 + 25.0 * k, 100.0, w=20.0, h=80.0)] for k in range(9)]
    slow = [[box(300 + 3.0 * k, 300.0)] for k in range(9)]
    batched, out = Tracker(TrackerParams(fill_gaps=0), num_streams=2), [[], []]
    for k in range(9):
        rows = batched.step([np.asarray(fast[k], float), np.asarray(slow[k], float)],
                            frames=None if k == 0 else np.array([1, 3]))
        for s in range(2):
            out[s].append(rows[s])
    for s, rows in enumerate(batched.finish()):
        out[s].append(rows)
    alone = run_every(Tracker(TrackerParams(fill_gaps=0)), fast, 1)
    assert len(alone) == 0 and len(np.concatenate(out[0])) == 0
    assert len(np.concatenate(out[1])) > 0          # the other stream's walker is tracked


def test_a_new_track_is_found_again_n_frames_later_by_the_gated_motion_cost():
    # A narrow person (20 px) walking 3 px a frame, detected every 5th frame: 15 px on, IoU 0.14
    # with the new track's (velocity-less) box, below the IoU stage's 0.3; the cascade's
    # Mahalanobis gate, wide after 5 predictions, takes it, so the track gets its 3 hits.
    steps = [[box(100 + 15.0 * k, 100.0, w=20.0, h=50.0)] for k in range(8)]
    rows = run_every(Tracker(TrackerParams(fill_gaps=0, output_boxes="detection")), steps, 5)
    assert len(rows) == 8 and set(rows[:, 1]) == {1}
    # Faster: 7 px a frame, 35 px on at the next detected frame, more than the box is wide (IoU 0,
    # outside the cascade's min_iou gate too): a track without a velocity yet is gated by the
    # Mahalanobis distance alone, so it still gets its 3 hits.
    steps = [[box(100 + 35.0 * k, 100.0, w=30.0, h=80.0)] for k in range(8)]
    rows = run_every(Tracker(TrackerParams(fill_gaps=0, output_boxes="detection")), steps, 5)
    assert len(rows) == 8 and set(rows[:, 1]) == {1}


def test_predicted_rows_fill_the_frames_between_detections_from_the_past_only():
    # One person walking 4 px a frame, detected every 4th frame; in "predict" mode every frame
    # gets a row, from the Kalman prediction: near the true position, and the same whatever the
    # next detection says (it uses no later frame).
    n, speed = 4, 4.0
    walk = [[box(100 + speed * n * k, 100.0)] for k in range(8)]
    params = TrackerParams(between_detections="predict", fill_gaps=0)
    rows = run_every(Tracker(params), walk, n)
    detected_last = 1 + 7 * n
    confirmed_at = 1 + 2 * n                   # rows between the tentative frames come from rows.fill_between_steps
    assert set(range(confirmed_at, detected_last + 1)) <= set(rows[:, 0].astype(int).tolist())
    assert len(rows[:, 0]) == len(set(rows[:, 0]))                     # one row a frame
    between = rows[(rows[:, 0] > confirmed_at) & ((rows[:, 0] - 1) % n != 0)]
    true_x = 100 + speed * (between[:, 0] - 1)
    assert np.abs(between[:, 2] - true_x).max() < 3.0 and len(between) == 5 * (n - 1)
    moved = walk[:6] + [[box(100 + speed * n * 6 + 30, 100.0)]] + walk[7:]
    other = run_every(Tracker(params), moved, n)
    before = lambda r: r[(r[:, 0] < 1 + 6 * n)]
    np.testing.assert_array_equal(before(other), before(rows))
    # interpolate mode (the default) writes them once the next detection matches (fill_gaps >= n - 1)
    plain = run_every(Tracker(TrackerParams(fill_gaps=n - 1)), walk, n)
    assert set(range(confirmed_at, detected_last + 1)) <= set(plain[:, 0].astype(int).tolist())


def test_a_predicted_track_missed_once_is_gap_filled_without_duplicate_rows():
    n = 3
    walk = [[box(100.0 + 2 * n * k, 100.0)] for k in range(10)]
    walk[6] = []                                               # missed at frame 19
    rows = run_every(Tracker(TrackerParams(between_detections="predict", fill_gaps=8)), walk, n)
    frames = rows[:, 0].astype(int).tolist()
    assert len(frames) == len(set(frames)) and set(range(1 + 2 * n, 1 + 9 * n + 1)) <= set(frames)
    assert set(rows[:, 1]) == {1}


def test_finish_predicts_the_frames_after_the_last_detected_one():
    n = 5
    walk = [[box(100.0 + 3 * n * k, 100.0)] for k in range(5)]
    tracker = Tracker(num_streams=2)
    out = [[], []]
    for k in range(5):
        for s, r in enumerate(tracker.step([np.asarray(w, float) for w in (walk[k], walk[k])],
                                           frames=None if k == 0 else [n, n])):
            out[s].append(r)
    for s, r in enumerate(tracker.finish(np.array([3, 0]))):
        out[s].append(r)
    last = 1 + 4 * n
    first, second = (np.concatenate(o)[:, 0].astype(int) for o in out)
    assert sorted(set(first) - set(second)) == [last + 1, last + 2, last + 3] and second.max() == last
    for bad in ([3], [-1, 0]):
        with pytest.raises(ValueError, match="frames_after must be"):
            Tracker(num_streams=2).finish(np.array(bad))


def test_a_batch_keeps_each_sequences_life_time_in_seconds():
    """One person unseen for 25 frames: at 30 fps that is under max_age 90 @ 30 fps (3 s) and
    the track lives on; at 7 fps it is 3.6 s, past the 21 frames the same 3 s are there, and
    the person comes back under a new identity -- in one batch, each stream at its own rate."""
    frames = [k for k in range(1, 61) if not 20 <= k < 45]               # 25 frames missed
    tlwh = np.array([[100.0 + k, 100.0, 40.0, 100.0] for k in frames])
    table = mot.Detections(np.array(frames), tlwh, np.full(len(frames), 0.9), None)

    def at(rate, name):
        return MotSequence(name, mot.SeqInfo(name, rate, 60), table, None, 1, 60)

    cfg = config.load(None, ["tracker.reference_fps=30", "tracker.max_age=90"])
    rows, _ = track_sequences([at(30.0, "fast"), at(7.0, "slow")], cfg, progress=None)
    assert len(set(rows["fast"][:, 1])) == 1
    assert len(set(rows["slow"][:, 1])) == 2


def test_buffered_iou_keeps_a_person_whose_box_jumps_about():
    """A box 40 px wide jumping 15 px either side of its walk each frame (a low frame rate, a
    jittery detector): its IoU with the track's box stays under the IoU stage's 0.3, so
    without a buffer no track gets confirmed twice in a row; grown by 0.5 of its size a side
    (C-BIoU's buffered IoU) the boxes overlap and one track follows it."""
    frames = [[box(100 + 5 * k + (15 if k % 2 else -15), 100)] for k in range(30)]
    loose_gate = AssociationParams(gating_threshold=1e6)
    plain = run(Tracker(association=loose_gate), frames)
    grown = run(Tracker(association=dataclasses.replace(loose_gate, iou_buffer=0.5)), frames)
    assert len(set(grown[:, 1])) == 1 and len(grown) == 30
    assert len(plain) == 0
