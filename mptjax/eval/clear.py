"""CLEAR MOT (MOTA, MOTP, MT/PT/ML, ID switches, fragmentations), as TrackEval computes it."""

import numpy as np
from scipy.optimize import linear_sum_assignment

from mptjax.eval.data import EPS

COUNTS = ("TP", "FN", "FP", "IDSW", "MT", "PT", "ML", "Frag", "MOTP_sum", "Frames")


def sequence(data, threshold=0.5):
    """SequenceData -> additive counts (dict of the fields in COUNTS)."""
    res = dict.fromkeys(COUNTS, 0)
    res["Frames"] = data.num_frames
    if data.num_tracker_dets == 0:
        res.update(FN=data.num_gt_dets, ML=data.num_gt_ids)
        return res
    if data.num_gt_dets == 0:
        res.update(FP=data.num_tracker_dets)
        return res
    n = data.num_gt_ids
    seen, tracked, frags = np.zeros(n), np.zeros(n), np.zeros(n)
    last_id = np.full(n, np.nan)        # last tracker id each gt object was matched to
    prev_frame_id = np.full(n, np.nan)  # tracker id matched in the previous frame
    for gt_ids, tr_ids, sim in zip(data.gt_ids, data.tracker_ids, data.similarity):
        if len(gt_ids) == 0:
            res["FP"] += len(tr_ids)
            continue
        if len(tr_ids) == 0:
            res["FN"] += len(gt_ids)
            seen[gt_ids] += 1
            continue
        # Keep last frame's pairs where still valid (the big bonus), then best IoU.
        score = 1000 * (tr_ids[None, :] == prev_frame_id[gt_ids][:, None]) + sim
        score[sim < threshold - EPS] = 0
        rows, cols = linear_sum_assignment(-score)
        ok = score[rows, cols] > EPS
        rows, cols = rows[ok], cols[ok]
        m_gt, m_tr = gt_ids[rows], tr_ids[cols]
        before = last_id[m_gt]
        res["IDSW"] += int(np.sum(~np.isnan(before) & (m_tr != before)))
        seen[gt_ids] += 1
        tracked[m_gt] += 1
        was_untracked = np.isnan(prev_frame_id)
        last_id[m_gt] = m_tr
        prev_frame_id[:] = np.nan
        prev_frame_id[m_gt] = m_tr
        frags += was_untracked & ~np.isnan(prev_frame_id)
        res["TP"] += len(m_gt)
        res["FN"] += len(gt_ids) - len(m_gt)
        res["FP"] += len(tr_ids) - len(m_gt)
        res["MOTP_sum"] += sum(sim[rows, cols])   # Python sum, as TrackEval: same rounding
    ratio = tracked[seen > 0] / seen[seen > 0]
    res["MT"] = int(np.sum(ratio > 0.8))
    res["PT"] = int(np.sum(ratio >= 0.2)) - res["MT"]
    res["ML"] = n - res["MT"] - res["PT"]
    res["Frag"] = int(np.sum(frags[frags > 0] - 1))
    return res


def combine(results):
    """Sequence counts -> one set of counts (all additive)."""
    return {k: sum(r[k] for r in results) for k in results[0]}


def finalise(c):
    """Counts -> metrics (fractions, not percentages)."""
    gt = max(1.0, c["TP"] + c["FN"])
    return {
        "MOTA": (c["TP"] - c["FP"] - c["IDSW"]) / gt,
        "MOTP": c["MOTP_sum"] / max(1.0, c["TP"]),
        "MODA": (c["TP"] - c["FP"]) / gt,
        "CLR_Re": c["TP"] / gt,
        "CLR_Pr": c["TP"] / max(1.0, c["TP"] + c["FP"]),
        **{k: c[k] for k in ("TP", "FN", "FP", "IDSW", "MT", "PT", "ML", "Frag")},
    }
