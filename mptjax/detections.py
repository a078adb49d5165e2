"""Host-side detection filtering before tracking: confidence, size, non-maximum suppression."""

import numpy as np

from mptjax.eval.data import box_iou


def nms(tlwh, scores, iou_threshold):
    """Greedy NMS. tlwh [D, 4], scores [D] -> kept indices, best score first."""
    order = np.argsort(-scores, kind="stable")
    iou = box_iou(tlwh[order], tlwh[order])
    keep = np.ones(len(order), bool)
    for i in range(len(order)):
        if keep[i]:
            keep[i + 1:] &= iou[i, i + 1:] <= iou_threshold
    return order[keep]


def filter_detections(dets, cfg):
    """dets [D, 5] (x, y, w, h, score) -> the rows the tracker should see (``DetectionFilter``).

    Returns (kept rows [K, 5], their indices into ``dets``).
    """
    idx = np.flatnonzero((dets[:, 4] >= cfg.lowest_kept) & (dets[:, 3] >= cfg.min_height))
    if cfg.nms_iou < 1.0 and len(idx) > 1:
        idx = idx[np.sort(nms(dets[idx, :4], dets[idx, 4], cfg.nms_iou))]
    return dets[idx], idx
