"""The detection prefilter: score and size row by row, NMS within each frame only; one frame
(online) or a whole sequence at once."""

import numpy as np

from mptjax.tracker.prefilter import DetectionsParams, prefilter, prefilter_frames

# Frame 1: two overlapping boxes and a small one; frame 2: an overlapping pair again; then a
# row of frame 3, past the sequence's two frames (offsets: frame f is rows offsets[f-1]:offsets[f]).
DETS = np.array([[0, 0, 10, 20, 0.9], [1, 0, 10, 20, 0.8], [50, 0, 2, 3, 0.95],
                 [0, 0, 10, 20, 0.6], [1, 0, 10, 20, 0.9], [0, 0, 10, 20, 0.99]])
OFFSETS = np.array([0, 3, 5])


def test_scores_sizes_and_nms_within_each_frame():
    strict = DetectionsParams(min_confidence=0.7, min_height=5, nms_iou=0.5, low_confidence=0.0)
    assert prefilter_frames(DETS, OFFSETS, strict).tolist() == [0, 4]
    # without NMS both overlapping rows stay; a row outside the frames never does
    plain = DetectionsParams(min_confidence=0.7, low_confidence=0.0)     # no BYTE stage
    assert prefilter_frames(DETS, OFFSETS, plain).tolist() == [0, 1, 2, 4]
    # BYTE keeps the low-score rows too; NMS never suppresses across frames
    byte = DetectionsParams(min_confidence=0.7, low_confidence=0.5, nms_iou=0.5)
    assert prefilter_frames(DETS, OFFSETS, byte).tolist() == [0, 2, 4]
    assert prefilter_frames(DETS[:0], np.zeros(3, np.int64), byte).tolist() == []


def test_one_frame_as_the_tracker_takes_it_online():
    rows, idx = prefilter(DETS[:3], DetectionsParams(min_confidence=0.7, nms_iou=0.5))
    assert idx.tolist() == [0, 2] and np.array_equal(rows, DETS[[0, 2]])
