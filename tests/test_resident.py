"""The device-resident loop (``tracker.resident``) against the host loop, the reference:
identical rows on the dev sequences and on hand-made scenes."""

import dataclasses

import numpy as np
import pytest

from mptjax.config import Config
from mptjax.core.association import AssociationParams
from mptjax.io.sequence import load_sequence
from mptjax.runs.batch import track_sequences
from mptjax.tracker import Tracker, TrackerParams, resident


def _device(cfg: Config) -> Config:
    return dataclasses.replace(cfg, tracker=dataclasses.replace(cfg.tracker, loop="device"))


def _host_rows(tracker, steps):
    rows = [[] for _ in range(tracker.num_streams)]
    for dets, feats, active, frames in steps:
        for s, out in enumerate(tracker.step(dets, feats, active, frames)):
            rows[s].append(out)
    for s, out in enumerate(tracker.finish()):
        rows[s].append(out)
    return [np.concatenate(r) for r in rows]


def _assert_same(make_tracker, steps, chunk=resident.CHUNK):
    """The host loop and the resident one on the same steps: the same rows, in the same
    order. Returns the resident loop's tracker."""
    host = _host_rows(make_tracker(), steps)
    new = make_tracker()
    ran = resident.run(new.program, steps, chunk=chunk, capacity=new.capacity)
    assert ran.steps == len(steps)
    for want, got in zip(host, ran.finished(), strict=True):
        assert len(want), "a scene with rows"
        np.testing.assert_array_equal(got, want)
    return ran.tracker


def _scene(seed, frames=40, people=6, features=0, growth=0.0, partial=0.0):
    """One stream's steps: people walking past each other, missed now and then (their boxes
    growing by ``growth`` of their size a frame; a ``partial`` share of them 60% of its height)."""
    rng = np.random.default_rng(seed)
    start = rng.uniform([0, 0], [500, 300], (people, 2))
    velocity = rng.uniform(-6, 6, (people, 2))
    codes = rng.normal(size=(people, features))
    steps = []
    for k in range(frames):
        seen = rng.random(people) > 0.15
        xy = start + velocity * k + rng.normal(0, 1.5, (people, 2))
        size = np.full((people, 2), [40.0, 100.0]) * (1 + growth * k)
        if partial:                       # (drawn only then: the other scenes stay as they were)
            size[:, 1] *= np.where(rng.random(people) < partial, 0.6, 1.0)
        dets = np.c_[xy, size, rng.uniform(0.3, 1.0, people)][seen]
        steps.append((dets, codes[seen] + rng.normal(0, 0.3, (seen.sum(), features))))
    return steps


def _batched(scenes, with_features=False):
    """Streams' scenes of different lengths -> steps (detections, features, active, None)."""
    steps = []
    for k in range(max(map(len, scenes))):
        active = np.array([k < len(s) for s in scenes])
        dets = [s[k][0] if a else np.zeros((0, 5)) for s, a in zip(scenes, active)]
        feats = [s[k][1] if a else np.zeros((0, s[0][1].shape[1])) for s, a in zip(scenes, active)]
        steps.append((dets, feats if with_features else None, active, None))
    return steps


def test_the_dev_sequences_give_identical_rows(mot15):
    seqs = [load_sequence(mot15 / "TUD-Campus", (1, 71)), load_sequence(mot15 / "TUD-Stadtmitte", (1, 179)),
            load_sequence(mot15 / "PETS09-S2L1", (1, 397))]
    cfg = Config()
    host, _ = track_sequences(seqs, cfg, progress=None)
    device, timing = track_sequences(seqs, _device(cfg), progress=None)
    assert timing.frames == 71 + 179 + 397
    for name, rows in host.items():
        assert len(rows) > 250
        np.testing.assert_array_equal(device[name], rows)


@pytest.mark.parametrize("settings", [
    dict(),
    dict(matching="global", output_boxes="detection", emit_tentative=False),
    dict(n_init=1, fill_gaps=0, max_age=5),
])
@pytest.mark.slow
def test_hand_made_scenes_give_identical_rows(settings):
    scenes = [_scene(seed, frames=30 + 7 * seed) for seed in range(3)]
    params = TrackerParams(**settings)
    _assert_same(lambda: Tracker(params, num_streams=3), _batched(scenes), chunk=16)


@pytest.mark.slow
def test_byte_births_appearance_and_per_stream_settings_give_identical_rows():
    scenes = [_scene(seed, features=8) for seed in range(4)]
    params = [TrackerParams(max_age=a, n_init=n) for a, n in ((30, 3), (3, 2), (10, 1), (30, 3))]
    base = AssociationParams(weight_appearance=0.5, max_appearance_distance=0.6)
    association = [base, dataclasses.replace(base, gating_threshold=5.0, weight_iou=2.0),
                   dataclasses.replace(base, byte_max_iou_distance=0.3, max_appearance_distance=0.4),
                   dataclasses.replace(base, kalman=dataclasses.replace(base.kalman, std_weight_position=0.1))]
    _assert_same(lambda: Tracker(params, association, num_streams=4, feature_dim=8,
                                 high_confidence=[0.6, 0.5, -np.inf, 0.7],
                                 birth_confidence=[0.8, -np.inf, 0.7, 0.9]),
                 _batched(scenes, with_features=True))


@pytest.mark.slow
def test_detecting_every_third_frame_gives_identical_rows():
    scenes = [_scene(seed, frames=20) for seed in range(2)]
    steps = [(d, None, a, None if k == 0 else np.array([3, 2])) for k, (d, _, a, _) in enumerate(_batched(scenes))]
    _assert_same(lambda: Tracker(num_streams=2), steps)


@pytest.mark.slow
def test_too_few_slots_are_doubled_and_change_nothing():
    tracker = _assert_same(lambda: Tracker(capacity=8), _batched([_scene(7, frames=12, people=12)]), chunk=5)
    assert tracker.capacity == 16


@pytest.mark.slow
def test_a_stop_request_ends_the_run_at_a_chunk_with_the_rows_so_far():
    steps = _batched([_scene(3, frames=30)])
    asked = []
    rows, done, _ = resident.run(Tracker().program, steps, chunk=8, should_stop=lambda: len(asked) >= 2,
                                 progress=asked.append)
    assert done == 16 and asked == [8, 16]
    full, _, _ = resident.run(Tracker().program, steps[:16], chunk=8)
    np.testing.assert_array_equal(rows[0], full[0])      # what 16 steps alone give
    assert rows[0][:, 0].max() <= 16


def test_the_program_is_shared_by_both_loops_and_left_unchanged_by_them():
    """One program: a host loop that steps on it and two device runs give the same rows, in
    any order; the device loop's host tracker finishes as the host loop would."""
    steps = _batched([_scene(5, frames=20)])
    program = Tracker().program
    first = resident.run(program, steps, chunk=8).finished()
    host = _host_rows(Tracker.of(program), steps)
    again = resident.run(program, steps, chunk=8).finished()
    for a, b, c in zip(first, host, again, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(b, c)
    with pytest.raises(ValueError, match="between_detections"):
        resident.run(Tracker(TrackerParams(between_detections="predict")).program, [])


@pytest.mark.slow
def test_score_fusion_and_the_direction_term_give_identical_rows():
    """Scores on the device (``fuse_score``) and a term with per-track state (direction)."""
    scenes = [_scene(seed, frames=30 + 5 * seed) for seed in range(3)]
    association = AssociationParams(fuse_score=True, weight_direction=0.5)
    tracker = _assert_same(lambda: Tracker(TrackerParams(), association, num_streams=3, capacity=4),
                           _batched(scenes), chunk=16)
    assert tracker.capacity > 4 and "direction" in tracker.state.terms       # grown, state and all


def test_a_price_for_pairs_left_unmatched_gives_identical_rows_and_changes_matches():
    """``association.unmatched_cost`` per stream (the middle one without): both loops' solvers
    stop at the same pairs."""
    steps = _batched([_scene(seed, frames=30, people=8) for seed in range(3)])
    association = [AssociationParams(unmatched_cost=c) for c in (0.3, 0.0, 0.2)]   # these scenes cost little
    _assert_same(lambda: Tracker(TrackerParams(), association, num_streams=3), steps, chunk=16)
    priced = _host_rows(Tracker(TrackerParams(), association, num_streams=3), steps)
    plain = _host_rows(Tracker(TrackerParams(), AssociationParams(unmatched_cost=0.0), num_streams=3), steps)
    np.testing.assert_array_equal(priced[1], plain[1])
    assert not np.array_equal(priced[0], plain[0])          # the price changed matches


def test_a_stale_cost_gives_identical_rows_and_changes_matches():
    """``association.stale_cost`` per stream (the middle one without): both loops add the same
    extra cost to the tracks missed for a while."""
    steps = _batched([_scene(seed, frames=40, people=8) for seed in (1, 0, 2)])
    association = [AssociationParams(stale_cost=c) for c in (4.0, 0.0, 2.0)]
    params = TrackerParams(max_age=10)
    _assert_same(lambda: Tracker(params, association, num_streams=3), steps, chunk=16)
    stale = _host_rows(Tracker(params, association, num_streams=3), steps)
    plain = _host_rows(Tracker(params, AssociationParams(), num_streams=3), steps)
    np.testing.assert_array_equal(stale[1], plain[1])
    assert not np.array_equal(stale[0], plain[0])          # the cost changed matches (seed 1's scene)


@pytest.mark.parametrize("field, values, partial, base", [
    ("coast_size_change", (1e-6, 0.0, 0.01), 0.0, {}),
    ("max_size_change", (0.2, 0.0, 0.3), 0.1, {}),
    ("jump_noise", (16.0, 1.0, 4.0), 0.1, {"max_size_change": 0.2})])
def test_a_limit_on_size_changes_gives_identical_rows_and_changes_boxes(field, values, partial, base):
    """``association.kalman.coast_size_change`` (a missed track's size velocity),
    ``max_size_change`` (a matched box's height jump: here a tenth of the boxes are partial) and
    ``jump_noise`` (how such a jump counts once taken) per stream, the middle one without: both
    loops limit the same tracks' sizes."""
    steps = _batched([_scene(seed, frames=40, people=8, growth=0.02, partial=partial) for seed in (1, 0, 2)])
    kalman = dataclasses.replace(AssociationParams().kalman, **base)
    association = [AssociationParams(kalman=dataclasses.replace(kalman, **{field: c})) for c in values]
    _assert_same(lambda: Tracker(TrackerParams(), association, num_streams=3), steps, chunk=16)
    limited = _host_rows(Tracker(TrackerParams(), association, num_streams=3), steps)
    plain = _host_rows(Tracker(TrackerParams(), AssociationParams(kalman=kalman), num_streams=3), steps)
    np.testing.assert_array_equal(limited[1], plain[1])
    assert not np.array_equal(limited[0], plain[0])          # the limit moved the tracks' boxes
