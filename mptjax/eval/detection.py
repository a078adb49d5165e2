"""Detection scoring against MOTChallenge ground truth: AP (VOC all-point) and recall.

Matching is PASCAL VOC's: all detections by descending score; each takes the unmatched gt
box of its frame with the highest IoU if that IoU reaches the threshold (true positive),
else it is a false positive. A detection whose best gt box is flagged 0 (ignored) counts as
neither. AP is the area under the interpolated precision-recall curve (all points).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mptjax.eval.data import box_iou

COCO_THRESHOLDS = tuple(np.round(np.arange(0.5, 0.96, 0.05), 2))


@dataclasses.dataclass(frozen=True)
class DetectionScores:
    """AP at IoU 0.5, mean AP over IoU 0.5:0.95, recall at IoU 0.5 of all detections
    (`max_recall`), and recall/precision at IoU 0.5 of those scoring >= `score_threshold`."""

    ap50: float
    ap50_95: float
    max_recall: float
    recall: float
    precision: float
    score_threshold: float
    num_gt: int
    num_detections: int

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _match(det_frames, det_tlwh, det_scores, gt_frames, gt_tlwh, gt_ignore, iou_threshold):
    """-> (order [N] by score, outcome [N]: 1 TP, 0 FP, -1 ignored)."""
    order = np.argsort(-det_scores, kind="stable")
    outcome = np.zeros(len(order), np.int8)
    gt_rows = {f: np.flatnonzero(gt_frames == f) for f in np.unique(gt_frames)}
    taken = np.zeros(len(gt_frames), bool)
    ious = {}
    for f in np.unique(det_frames):
        rows = gt_rows.get(f)
        if rows is not None:
            dets = np.flatnonzero(det_frames == f)
            ious[f] = (dets, rows, box_iou(det_tlwh[dets], gt_tlwh[rows]))
    position = {}
    for f, (dets, _, _) in ious.items():
        position.update({d: i for i, d in enumerate(dets)})
    for rank, d in enumerate(order):
        entry = ious.get(det_frames[d])
        if entry is None:
            continue  # no gt in this frame: a false positive
        _, rows, iou = entry
        overlaps = iou[position[d]]
        best = int(np.argmax(overlaps))
        if overlaps[best] < iou_threshold:
            continue
        if gt_ignore[rows[best]]:
            outcome[rank] = -1
        elif not taken[rows[best]]:
            taken[rows[best]] = True
            outcome[rank] = 1
    return order, outcome


def average_precision(tp, fp, num_gt):
    """VOC all-point AP from cumulative TP and FP counts in score order."""
    if num_gt == 0:
        return float("nan")
    recall = np.concatenate([[0.0], tp / num_gt, [1.0]])
    precision = np.concatenate([[0.0], tp / np.maximum(tp + fp, 1e-12), [0.0]])
    precision = np.maximum.accumulate(precision[::-1])[::-1]
    steps = np.flatnonzero(recall[1:] != recall[:-1])
    return float(np.sum((recall[steps + 1] - recall[steps]) * precision[steps + 1]))


def score_detections(det_frames, det_tlwh, det_scores, gt_frames, gt_tlwh, gt_ignore=None, score_threshold=0.5):
    """Detections [N] frames, [N, 4] tlwh px, [N] scores vs gt [G] frames, [G, 4] tlwh, [G] ignore."""
    gt_ignore = np.zeros(len(gt_frames), bool) if gt_ignore is None else np.asarray(gt_ignore, bool)
    num_gt = int((~gt_ignore).sum())
    aps, max_recall, recall, precision = [], float("nan"), float("nan"), float("nan")
    for threshold in COCO_THRESHOLDS:
        order, outcome = _match(det_frames, det_tlwh, det_scores, gt_frames, gt_tlwh, gt_ignore, threshold)
        counted = outcome >= 0
        tp = np.cumsum(outcome[counted] == 1)
        fp = np.cumsum(outcome[counted] == 0)
        aps.append(average_precision(tp, fp, num_gt) if len(tp) else 0.0)
        if threshold == 0.5:
            above = counted & (det_scores[order] >= score_threshold)
            hits = int((outcome[above] == 1).sum())
            max_recall = int((outcome == 1).sum()) / num_gt if num_gt else float("nan")
            recall = hits / num_gt if num_gt else float("nan")
            precision = hits / int(above.sum()) if above.any() else float("nan")
    return DetectionScores(aps[0], float(np.mean(aps)), max_recall, recall, precision, score_threshold, num_gt,
                           len(det_frames))


def score_frame_range(det_frames, det_tlwh, det_scores, gt, first=1, last=None, score_threshold=0.5):
    """``score_detections`` on frames first..last (last None: to the end) of detections and of
    a gt table [G, C >= 7] (MOTChallenge gt.txt columns; boxes flagged 0 are ignored)."""
    det_frames = np.asarray(det_frames)
    kept = (det_frames >= first) & (det_frames <= (np.inf if last is None else last))
    gt = gt[(gt[:, 0] >= first) & (gt[:, 0] <= (np.inf if last is None else last))]
    return score_detections(det_frames[kept], det_tlwh[kept], det_scores[kept], gt[:, 0], gt[:, 2:6],
                            gt[:, 6] == 0, score_threshold=score_threshold)
