"""Offline tracklet linking on hand-made fragments."""

import numpy as np

from mptjax import config
from mptjax.tracker.linking import LinkingParams, link


def walk(track_id, frames, x0, vx, y=100.0, h=100.0):
    return np.array([[f, track_id, x0 + vx * (f - frames[0]), y, 40.0, h, 0.9] for f in frames])


def test_fragment_across_a_gap_is_linked_and_filled():
    a = walk(1, range(1, 11), 100, 5)          # ends at frame 10, x = 145
    b = walk(2, range(16, 26), 175, 5)         # resumes at frame 16 where A would be
    out = link(np.concatenate([a, b]), LinkingParams(max_gap=10))
    assert set(out[:, 1]) == {1}
    assert sorted(out[:, 0]) == list(range(1, 26))
    filled = out[np.isin(out[:, 0], range(11, 16))]
    np.testing.assert_allclose(filled[:, 2], [150, 155, 160, 165, 170])


def test_no_link_for_far_overlapping_or_rescaled_fragments():
    a = walk(1, range(1, 11), 100, 5)
    far = walk(2, range(16, 26), 400, 5)                  # lands far from A's extrapolation
    overlap = walk(3, range(8, 20), 140, 5, y=300)        # starts before A ends
    other_size = walk(4, range(14, 20), 165, 5, h=200)    # twice as tall
    out = link(np.concatenate([a, far, overlap, other_size]), LinkingParams(max_gap=10))
    assert set(out[:, 1]) == {1, 2, 3, 4} and len(out) == 10 + 10 + 12 + 6


def test_chains_take_the_first_id_and_gap_limit_holds():
    a, b = walk(5, range(1, 6), 100, 5), walk(7, range(8, 13), 135, 5)
    c = walk(9, range(15, 20), 170, 5)
    assert set(link(np.concatenate([a, b, c]), LinkingParams(max_gap=5))[:, 1]) == {5}
    assert set(link(np.concatenate([a, b, c]), LinkingParams(max_gap=1))[:, 1]) == {5, 7, 9}


def test_linking_is_off_by_default_and_configurable():
    assert not config.Config().linking.enabled
    cfg = config.load(overrides=["linking.enabled=true", "linking.max_gap=12"])
    assert cfg.linking.enabled and cfg.linking.max_gap == 12
    assert len(link(np.zeros((0, 7)))) == 0


def test_appearance_of_the_fragment_ends_gates_and_prices_links():
    # Track 1 ends at frame 10, tracks 2 and 3 start at frame 14 from nearly the same spot.
    rows = np.array([[f, 1, 10.0 * f, 100, 20, 40, 1] for f in range(1, 11)]
                    + [[f, 2, 10.0 * f, 100, 20, 40, 1] for f in range(14, 20)]
                    + [[f, 3, 10.0 * f + 3, 100, 20, 40, 1] for f in range(14, 20)], float)
    a, b = np.eye(3)[0], np.eye(3)[1]
    near = {1: (a[None], a[None]), 2: (b[None], b[None]), 3: (a[None], a[None])}
    linked = link(rows, appearance=near)
    assert set(linked[linked[:, 1] == 1][:, 0].astype(int)) >= {1, 12, 19}   # 1 continues as 3
    assert 2 in set(linked[:, 1].astype(int))
    # without appearance the closer motion match (track 2) wins
    plain = link(rows)
    assert set(plain[plain[:, 1] == 1][:, 0].astype(int)) >= {1, 12, 19} and 3 in set(plain[:, 1].astype(int))
    # a different face on every candidate: no link at all
    far = {1: (a[None], a[None]), 2: (b[None], b[None]), 3: (b[None], b[None])}
    assert set(link(rows, appearance=far)[:, 1].astype(int)) == {1, 2, 3}


def test_settings_that_differ_in_linking_track_as_one_batch_equal_to_separate_runs(mot15):
    import dataclasses

    from mptjax.io.sequence import load_sequence
    from mptjax.runs.batch import track_sequences

    seqs = [load_sequence(mot15 / "TUD-Stadtmitte"), load_sequence(mot15 / "PETS09-S2L1", (1, 150))]
    cfgs = [config.load(None, o) for o in ([], ["linking.enabled=true", "linking.max_gap=5"],
                                           ["linking.enabled=true", "linking.max_gap=90", "linking.max_distance=2"])]
    streams = [dataclasses.replace(s, name=f"{k}/{s.name}") for k in range(len(cfgs)) for s in seqs]
    batched, _ = track_sequences(streams, cfgs[0], None, stream_configs=[c for c in cfgs for _ in seqs])
    alone = [track_sequences(seqs, c, None)[0] for c in cfgs]
    for k, results in enumerate(alone):
        for s in seqs:
            np.testing.assert_array_equal(batched[f"{k}/{s.name}"], results[s.name])
    assert len({b"".join(results[s.name].tobytes() for s in seqs) for results in alone}) == 3   # linking changed them
