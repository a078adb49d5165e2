"""Identity metrics (IDF1, IDP, IDR): the best one-to-one gt/tracker identity assignment."""

import numpy as np

from mptjax.eval.data import linear_sum_assignment

COUNTS = ("IDTP", "IDFN", "IDFP")


def sequence(data, threshold=0.5):
    """SequenceData -> counts (IDTP, IDFN, IDFP)."""
    if data.num_tracker_dets == 0:
        return {"IDTP": 0, "IDFN": data.num_gt_dets, "IDFP": 0}
    if data.num_gt_dets == 0:
        return {"IDTP": 0, "IDFN": 0, "IDFP": data.num_tracker_dets}
    g, k = data.num_gt_ids, data.num_tracker_ids
    overlap = np.zeros((g, k))
    gt_count, tr_count = np.zeros(g), np.zeros(k)
    for gt_ids, tr_ids, sim in zip(data.gt_ids, data.tracker_ids, data.similarity):
        rows, cols = np.nonzero(sim >= threshold)
        np.add.at(overlap, (gt_ids[rows], tr_ids[cols]), 1)
        gt_count[gt_ids] += 1
        tr_count[tr_ids] += 1
    # Square problem over gt ids + tracker ids, each side padded with "unmatched" dummies.
    fp = np.zeros((g + k, g + k))
    fn = np.zeros((g + k, g + k))
    fp[g:, :k] = 1e10
    fn[:g, k:] = 1e10
    fn[:g, :k] = gt_count[:, None]
    fn[np.arange(g), k + np.arange(g)] = gt_count
    fp[:g, :k] = tr_count[None, :]
    fp[g + np.arange(k), np.arange(k)] = tr_count
    fn[:g, :k] -= overlap
    fp[:g, :k] -= overlap
    rows, cols = linear_sum_assignment(fn + fp)
    idfn = int(fn[rows, cols].sum())
    idfp = int(fp[rows, cols].sum())
    return {"IDTP": int(gt_count.sum()) - idfn, "IDFN": idfn, "IDFP": idfp}


def combine(results):
    """Sequence counts -> one set of counts (all additive)."""
    return {k: sum(r[k] for r in results) for k in results[0]}


def finalise(c):
    tp, fn, fp = c["IDTP"], c["IDFN"], c["IDFP"]
    return {"IDF1": tp / max(1.0, tp + 0.5 * fp + 0.5 * fn), "IDR": tp / max(1.0, tp + fn),
            "IDP": tp / max(1.0, tp + fp), "IDTP": tp, "IDFN": fn, "IDFP": fp}
