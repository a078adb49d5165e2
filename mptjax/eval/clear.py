"""CLEAR MOT (MOTA, MOTP, MT/PT/ML, ID switches, fragmentations), as TrackEval computes it;
and, on request, the errors behind the counts, frame by frame (the viewer shows them)."""

from typing import NamedTuple

import numpy as np

from mptjax.eval.data import EPS, linear_sum_assignment

COUNTS = ("TP", "FN", "FP", "IDSW", "MT", "PT", "ML", "Frag", "MOTP_sum", "Frames")


class FrameErrors(NamedTuple):
    """One frame's CLEAR errors, as positions in that frame's scored gt and result boxes."""

    frame: int               # 0-based, within the scored frames
    missed: np.ndarray       # gt positions unmatched (FN)
    false: np.ndarray        # result positions unmatched (FP)
    switched: np.ndarray     # result positions matched to a gt object last matched to another id (IDSW)


def _record(errors, t, missed, false, switched=()):
    if errors is not None and (len(missed) or len(false) or len(switched)):
        errors.append(FrameErrors(t, np.asarray(missed, int), np.asarray(false, int), np.asarray(switched, int)))


def sequence(data, threshold=0.5, errors: list | None = None):
    """SequenceData -> additive counts (dict of the fields in COUNTS). errors: a list that gets
    each frame's ``FrameErrors`` (frames without any left out): the FN, FP and IDSW counted."""
    res = dict.fromkeys(COUNTS, 0)
    res["Frames"] = data.num_frames
    if data.num_tracker_dets == 0 or data.num_gt_dets == 0:
        for t, (g, k) in enumerate(zip(data.gt_ids, data.tracker_ids)):
            _record(errors, t, np.arange(len(g)), np.arange(len(k)))
        if data.num_tracker_dets == 0:
            res.update(FN=data.num_gt_dets, ML=data.num_gt_ids)
        else:
            res.update(FP=data.num_tracker_dets)
        return res
    n = data.num_gt_ids
    seen, tracked, frags = np.zeros(n), np.zeros(n), np.zeros(n)
    last_id = np.full(n, np.nan)        # last tracker id each gt object was matched to
    prev_frame_id = np.full(n, np.nan)  # tracker id matched in the previous frame
    for t, (gt_ids, tr_ids, sim) in enumerate(zip(data.gt_ids, data.tracker_ids, data.similarity)):
        if len(gt_ids) == 0:
            res["FP"] += len(tr_ids)
            _record(errors, t, (), np.arange(len(tr_ids)))
            continue
        if len(tr_ids) == 0:
            res["FN"] += len(gt_ids)
            seen[gt_ids] += 1
            _record(errors, t, np.arange(len(gt_ids)), ())
            continue
        # Keep last frame's pairs where still valid (the big bonus), then best IoU.
        score = 1000 * (tr_ids[None, :] == prev_frame_id[gt_ids][:, None]) + sim
        score[sim < threshold - EPS] = 0
        rows, cols = linear_sum_assignment(-score)
        ok = score[rows, cols] > EPS
        rows, cols = rows[ok], cols[ok]
        m_gt, m_tr = gt_ids[rows], tr_ids[cols]
        before = last_id[m_gt]
        switched = ~np.isnan(before) & (m_tr != before)
        res["IDSW"] += int(np.sum(switched))
        _record(errors, t, np.setdiff1d(np.arange(len(gt_ids)), rows), np.setdiff1d(np.arange(len(tr_ids)), cols),
                cols[switched])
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
