"""HOTA (Luiten et al., 2021) over localisation thresholds 0.05..0.95, as TrackEval computes it.

Per-sequence results hold TP/FN/FP and AssA, AssRe, AssPr, LocA per alpha; ``combine``
sums the counts and averages the ratios weighted by TP, exactly as TrackEval does (the
same operations in the same order, so the floats agree to the last bit).
"""

import numpy as np

from mptjax.eval.data import EPS, linear_sum_assignment

ALPHAS = np.arange(0.05, 0.99, 0.05)   # the same 19 floats as TrackEval's array_labels
CURVES = ("HOTA", "DetA", "AssA")       # kept per alpha too, as <name>_alpha
COUNTS = ("TP", "FN", "FP")
RATIOS = ("AssA", "AssRe", "AssPr", "LocA")


def _zeros():
    return {k: np.zeros(len(ALPHAS)) for k in COUNTS + RATIOS}


def sequence(data):
    """SequenceData -> HOTA counts and ratios, each an array over ALPHAS."""
    res = _zeros()
    if data.num_tracker_dets == 0 or data.num_gt_dets == 0:
        res["FN"][:] = data.num_gt_dets if data.num_tracker_dets == 0 else 0
        res["FP"][:] = data.num_tracker_dets if data.num_gt_dets == 0 else 0
        res["LocA"][:] = 1.0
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
        ok = matched_sim[None, :] >= ALPHAS[:, None] - EPS          # [alphas, matches]
        n = ok.sum(axis=1)
        res["TP"] += n
        res["FN"] += len(gt_ids) - n
        res["FP"] += len(tr_ids) - n
        # TrackEval adds each alpha's matched similarities left to right (a Python sum); a
        # running sum over the matches with the others as 0.0 adds the same floats in the same
        # order (x + 0.0 is x), so LocA agrees to the last bit.
        loc += np.cumsum(np.where(ok, matched_sim[None, :], 0.0), axis=1)[:, -1]
        matches[:, gt_ids[rows], tr_ids[cols]] += ok               # each (gt, tracker) pair once a frame
    for a in range(len(ALPHAS)):
        m = matches[a]
        tp = np.maximum(1, res["TP"][a])
        res["AssA"][a] = np.sum(m * (m / np.maximum(1, gt_count + tr_count - m))) / tp
        res["AssRe"][a] = np.sum(m * (m / np.maximum(1, gt_count))) / tp
        res["AssPr"][a] = np.sum(m * (m / np.maximum(1, tr_count))) / tp
    res["LocA"] = np.maximum(1e-10, loc) / np.maximum(1e-10, res["TP"])
    return res


def combine(results):
    """Sequence results -> one: counts summed, ratios averaged with weights TP."""
    out = {k: sum(r[k] for r in results) for k in COUNTS}
    for k in ("AssA", "AssRe", "AssPr"):
        out[k] = sum(r[k] * r["TP"] for r in results) / np.maximum(1.0, out["TP"])
    out["LocA"] = (np.maximum(1e-10, sum(r["LocA"] * r["TP"] for r in results))
                   / np.maximum(1e-10, out["TP"]))
    return out


def finalise(c):
    """Counts and ratios -> HOTA, DetA, AssA, ... (means over alphas), HOTA(0), LocA(0)."""
    tp, fn, fp, ass_a, loc_a = c["TP"], c["FN"], c["FP"], c["AssA"], c["LocA"]
    det_a = tp / np.maximum(1, tp + fn + fp)
    det_re, det_pr = tp / np.maximum(1, tp + fn), tp / np.maximum(1, tp + fp)
    hota = np.sqrt(det_a * ass_a)
    per_alpha = {"HOTA": hota, "DetA": det_a, "AssA": ass_a, "DetRe": det_re, "DetPr": det_pr,
                 "AssRe": c["AssRe"], "AssPr": c["AssPr"], "LocA": loc_a,
                 "OWTA": np.sqrt(det_re * ass_a)}
    out = {name: float(np.mean(v)) for name, v in per_alpha.items()}
    out["HOTA(0)"], out["LocA(0)"] = float(hota[0]), float(loc_a[0])
    for name in CURVES:                   # over the localisation threshold (``ALPHAS``): the report's plot
        out[f"{name}_alpha"] = [float(v) for v in per_alpha[name]]
    return out
