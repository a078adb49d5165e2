"""Offline tracklet linking on hand-made fragments."""

import numpy as np

from mptjax import config
from mptjax.linking import link


def walk(track_id, frames, x0, vx, y=100.0, h=100.0):
    return np.array([[f, track_id, x0 + vx * (f - frames[0]), y, 40.0, h, 0.9] for f in frames])


def test_fragment_across_a_gap_is_linked_and_filled():
    a = walk(1, range(1, 11), 100, 5)          # ends at frame 10, x = 145
    b = walk(2, range(16, 26), 175, 5)         # resumes at frame 16 where A would be
    out = link(np.concatenate([a, b]), max_gap=10)
    assert set(out[:, 1]) == {1}
    assert sorted(out[:, 0]) == list(range(1, 26))
    filled = out[np.isin(out[:, 0], range(11, 16))]
    np.testing.assert_allclose(filled[:, 2], [150, 155, 160, 165, 170])


def test_no_link_for_far_overlapping_or_rescaled_fragments():
    a = walk(1, range(1, 11), 100, 5)
    far = walk(2, range(16, 26), 400, 5)                  # lands far from A's extrapolation
    overlap = walk(3, range(8, 20), 140, 5, y=300)        # starts before A ends
    other_size = walk(4, range(14, 20), 165, 5, h=200)    # twice as tall
    out = link(np.concatenate([a, far, overlap, other_size]), max_gap=10)
    assert set(out[:, 1]) == {1, 2, 3, 4} and len(out) == 10 + 10 + 12 + 6


def test_chains_take_the_first_id_and_gap_limit_holds():
    a, b = walk(5, range(1, 6), 100, 5), walk(7, range(8, 13), 135, 5)
    c = walk(9, range(15, 20), 170, 5)
    assert set(link(np.concatenate([a, b, c]), max_gap=5)[:, 1]) == {5}
    assert set(link(np.concatenate([a, b, c]), max_gap=1)[:, 1]) == {5, 7, 9}


def test_linking_is_off_by_default_and_configurable():
    assert not config.Config().linking.enabled
    cfg = config.load(overrides=["linking.enabled=true", "linking.max_gap=12"])
    assert cfg.linking.enabled and cfg.linking.max_gap == 12
    assert len(link(np.zeros((0, 7)))) == 0
