"""Per-sequence data for the metrics, prepared exactly as TrackEval's MotChallenge2DBox does.

``prepare`` takes a ground-truth table and a tracker table (rows as in the files) and
returns per-frame gt/tracker id arrays (relabelled 0..n-1) and IoU matrices [G_t, K_t].
"""

from dataclasses import dataclass

import numpy as np

from mptjax.errors import UserError

EPS = np.finfo(float).eps


def linear_sum_assignment(cost, maximize: bool = False):
    """``scipy.optimize.linear_sum_assignment``, imported on first use (importing
    ``scipy.optimize`` takes 0.5-0.7 s, and the command line imports the metrics at start). The
    host matching has its own (``assign.hungarian``): taking this one from there would make the
    metrics import JAX, and ``core``, below both, is JAX only."""
    from scipy.optimize import linear_sum_assignment as solve

    return solve(cost, maximize=maximize)


PEDESTRIAN = 1
# MOT16/17 distractors (TrackEval): person_on_vehicle, static_person, distractor, reflection;
# MOT20 adds non_mot_vehicle.
DISTRACTORS = {"MOT16": (2, 7, 8, 12), "MOT17": (2, 7, 8, 12), "MOT20": (2, 6, 7, 8, 12)}
VALID_CLASSES = set(range(1, 14))
BENCHMARKS = ("MOT15", "MOT16", "MOT17", "MOT20")


class EvalInputError(UserError, ValueError):
    """Ground truth or results that cannot be scored; the message says which and why."""


@dataclass
class SequenceData:
    gt_ids: list            # per frame [G_t] int, 0..num_gt_ids-1
    tracker_ids: list       # per frame [K_t] int, 0..num_tracker_ids-1
    similarity: list        # per frame [G_t, K_t] IoU
    num_gt_ids: int
    num_tracker_ids: int
    num_gt_dets: int
    num_tracker_dets: int
    num_frames: int
    # What the ids and similarities stand for, per frame, for showing errors (``clear.sequence``'s):
    gt_boxes: list = None          # [G_t, 4] tlwh of the gt boxes scored
    tracker_rows: list = None      # [K_t, 5] (track id as given, tlwh) of the result boxes scored


def box_iou(gt_tlwh, tr_tlwh):
    """IoU [G, K] with TrackEval's conventions (float64; empty boxes and unions give 0).

    The scorer's own copy on purpose, apart from ``core.boxes``: TrackEval zeroes areas and
    unions below EPS, and scores must match it number for number."""
    a = np.concatenate([gt_tlwh[:, :2], gt_tlwh[:, :2] + gt_tlwh[:, 2:4]], axis=1)
    b = np.concatenate([tr_tlwh[:, :2], tr_tlwh[:, :2] + tr_tlwh[:, 2:4]], axis=1)
    lo = np.maximum(a[:, None, :2], b[None, :, :2])
    hi = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.maximum(hi[..., 0] - lo[..., 0], 0) * np.maximum(hi[..., 1] - lo[..., 1], 0)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    inter[area_a <= EPS, :] = 0
    inter[:, area_b <= EPS] = 0
    inter[union <= EPS] = 0
    union[union <= EPS] = 1
    return inter / union


def detect_benchmark(gt):
    """Guess the gt format: 'MOT17' for MOT16+ files (9 columns: ..., conf, class,
    visibility with integer classes 1..13), else 'MOT15' (10 columns, world coordinates)."""
    if gt.shape[1] == 9 and len(gt):
        classes = gt[:, 7]
        if np.all(classes == np.round(classes)) and np.isin(classes, list(VALID_CLASSES)).all():
            return "MOT17"
    return "MOT15"


def _split_by_frame(table, num_frames, what):
    frames = table[:, 0].astype(np.int64)
    if len(frames) and (frames.max() > num_frames):
        raise EvalInputError(f"{what} has rows for frame {frames.max()}, past the sequence's "
                             f"{num_frames} frames")
    order = np.argsort(frames, kind="stable")
    table, frames = table[order], frames[order]
    offsets = np.searchsorted(frames, np.arange(1, num_frames + 2))
    return [table[offsets[t]:offsets[t + 1]] for t in range(num_frames)]


def _check_unique(ids, frame, what):
    if len(np.unique(ids)) != len(ids):
        values, counts = np.unique(ids, return_counts=True)
        raise EvalInputError(f"{what}: id {int(values[counts > 1][0])} occurs twice in frame "
                             f"{frame}")


def _relabel(per_frame_ids):
    all_ids = np.unique(np.concatenate(per_frame_ids)) if per_frame_ids else np.zeros(0, int)
    lookup = {int(v): i for i, v in enumerate(all_ids)}
    relabelled = [np.array([lookup[int(v)] for v in ids], dtype=np.int64) for ids in per_frame_ids]
    return relabelled, len(all_ids)


def prepare(gt, tracker, num_frames, benchmark="MOT15", do_preproc=True,
            gt_name="ground truth", tracker_name="results"):
    """gt [N, >=7], tracker [M, >=7] tables -> ``SequenceData``.

    MOT15: every gt row with a non-zero column 7 counts, no preprocessing (as MOTChallenge
    scores MOT15). MOT16/17/20 with ``do_preproc``: tracker boxes matched (IoU >= 0.5) to a
    distractor gt box are removed, and only non-zero-marked pedestrian gt boxes count.
    """
    if benchmark not in BENCHMARKS:
        raise EvalInputError(f"unknown benchmark {benchmark!r}; one of {BENCHMARKS}")
    preproc = do_preproc and benchmark != "MOT15"
    if preproc and gt.shape[1] < 8:
        raise EvalInputError(f"{gt_name}: {benchmark} scoring needs a class column (8th)")
    gt_frames = _split_by_frame(gt, num_frames, gt_name)
    tr_frames = _split_by_frame(tracker, num_frames, tracker_name)
    gt_ids, tr_ids, sims, gt_boxes, tr_rows = [], [], [], [], []
    for t, (g, k) in enumerate(zip(gt_frames, tr_frames)):
        _check_unique(g[:, 1], t + 1, gt_name)
        _check_unique(k[:, 1], t + 1, tracker_name)
        if k.shape[1] >= 8 and len(k) and k[:, 7].max() > 1:
            raise EvalInputError(f"{tracker_name}: frame {t + 1} has class {int(k[:, 7].max())}"
                                 "; only pedestrians (1, or -1 for none) can be scored")
        sim = box_iou(g[:, 2:6], k[:, 2:6])
        zero_marked = g[:, 6].astype(np.int64)
        if preproc:
            classes = g[:, 7].astype(np.int64)
            invalid = set(np.unique(classes).tolist()) - VALID_CLASSES
            if invalid:
                raise EvalInputError(f"{gt_name}: frame {t + 1} has invalid class(es) "
                                     f"{sorted(invalid)}")
            if len(g) and len(k):
                scores = sim.copy()
                scores[scores < 0.5 - EPS] = 0
                rows, cols = linear_sum_assignment(-scores)
                hit = scores[rows, cols] > EPS
                rows, cols = rows[hit], cols[hit]
                remove = cols[np.isin(classes[rows], DISTRACTORS[benchmark])]
                k = np.delete(k, remove, axis=0)
                sim = np.delete(sim, remove, axis=1)
            keep = (zero_marked != 0) & (classes == PEDESTRIAN)
        else:
            keep = zero_marked != 0
        gt_ids.append(g[keep, 1].astype(np.int64))
        tr_ids.append(k[:, 1].astype(np.int64))
        sims.append(sim[keep])
        gt_boxes.append(g[keep, 2:6])
        tr_rows.append(k[:, 1:6])
    gt_ids, num_gt_ids = _relabel(gt_ids)
    tr_ids, num_tr_ids = _relabel(tr_ids)
    return SequenceData(gt_ids, tr_ids, sims, num_gt_ids, num_tr_ids,
                        sum(map(len, gt_ids)), sum(map(len, tr_ids)), num_frames, gt_boxes, tr_rows)
