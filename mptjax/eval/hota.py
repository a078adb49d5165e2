"""HOTA (Luiten et al., 2021) over localisation thresholds 0.05..0.95, as TrackEval computes it.

Per-sequence results are kept in additive form (TP/FN/FP per alpha, and AssA, AssRe, AssPr,
LocA multiplied by TP) so that sequences combine exactly as TrackEval combines them.
"""

import numpy as np
from scipy.optimize import linear_sum_assignment

from mptjax.eval.data import EPS

ALPHAS = np.arange(0.05, 0.99, 0.05)   # the same 19 floats as TrackEval's array_labels
COUNTS = ("TP", "FN", "FP", "AssA_w", "AssRe_w", "AssPr_w", "LocA_w")


def _zeros():
    return {k: np.zeros(len(ALPHAS)) for k in COUNTS}


def sequence(data):
    """SequenceData -> additive HOTA counts, each an array over ALPHAS."""
    res = _zeros()
    if data.num_tracker_dets == 0 or data.num_gt_dets == 0:
        res["FN"][:] = data.num_gt_dets if data.num_tracker_dets == 0 else 0
        res["FP"][:] = data.num_tracker_dets if data.num_gt_dets == 0 else 0
        return res
    g, k = data.num_gt_ids, data.num_tracker_ids
    potential = np.zeros((g, k))
    gt_count, tr_count = np.zeros((g, 1)), np.zeros((1, k))
    for gt_ids, tr_ids, sim in zip(data.gt_ids, data.tracker_ids, data.similarity):
        denom = sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim
        ratio = np.zeros_like(sim)
        ok = denom > EPS
        ratio[ok] = sim[ok] / denom[ok]
        potential[gt_ids[:, None], tr_ids[None, :]] += ratio
        gt_count[gt_ids] += 1
        tr_count[0, tr_ids] += 1
    alignment = potential / (gt_count + tr_count - potential)

    matches = np.zeros((len(ALPHAS), g, k))
    loc = np.zeros(len(ALPHAS))
    for gt_ids, tr_ids, sim in zip(data.gt_ids, data.tracker_ids, data.similarity):
        if len(gt_ids) == 0 or len(tr_ids) == 0:
            res["FP"] += len(tr_ids)
            res["FN"] += len(gt_ids)
            continue
        rows, cols = linear_sum_assignment(-(alignment[gt_ids[:, None], tr_ids[None, :]] * sim))
        matched_sim = sim[rows, cols]
        for a, alpha in enumerate(ALPHAS):
            ok = matched_sim >= alpha - EPS
            n = int(ok.sum())
            res["TP"][a] += n
            res["FN"][a] += len(gt_ids) - n
            res["FP"][a] += len(tr_ids) - n
            if n:
                loc[a] += matched_sim[ok].sum()
                matches[a, gt_ids[rows[ok]], tr_ids[cols[ok]]] += 1
    for a in range(len(ALPHAS)):
        m = matches[a]
        tp = max(1.0, res["TP"][a])
        ass_a = np.sum(m * (m / np.maximum(1, gt_count + tr_count - m))) / tp
        ass_re = np.sum(m * (m / np.maximum(1, gt_count))) / tp
        ass_pr = np.sum(m * (m / np.maximum(1, tr_count))) / tp
        # Stored times TP, so that combining sequences is a plain sum.
        res["AssA_w"][a] = ass_a * res["TP"][a]
        res["AssRe_w"][a] = ass_re * res["TP"][a]
        res["AssPr_w"][a] = ass_pr * res["TP"][a]
    loc_a = np.maximum(1e-10, loc) / np.maximum(1e-10, res["TP"])
    res["LocA_w"] = loc_a * res["TP"]
    return res


def finalise(c):
    """Additive counts -> HOTA, DetA, AssA, ... (means over alphas) and HOTA(0), LocA(0)."""
    tp, fn, fp = c["TP"], c["FN"], c["FP"]
    ass_a = c["AssA_w"] / np.maximum(1.0, tp)
    det_a = tp / np.maximum(1, tp + fn + fp)
    det_re, det_pr = tp / np.maximum(1, tp + fn), tp / np.maximum(1, tp + fp)
    loc_a = np.maximum(1e-10, c["LocA_w"]) / np.maximum(1e-10, tp)
    hota = np.sqrt(det_a * ass_a)
    per_alpha = {"HOTA": hota, "DetA": det_a, "AssA": ass_a, "DetRe": det_re, "DetPr": det_pr,
                 "AssRe": c["AssRe_w"] / np.maximum(1.0, tp),
                 "AssPr": c["AssPr_w"] / np.maximum(1.0, tp), "LocA": loc_a,
                 "OWTA": np.sqrt(det_re * ass_a)}
    out = {name: float(np.mean(v)) for name, v in per_alpha.items()}
    out["HOTA(0)"], out["LocA(0)"] = float(hota[0]), float(loc_a[0])
    return out
