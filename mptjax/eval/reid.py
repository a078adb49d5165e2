"""Re-ID retrieval metrics: rank-1 accuracy and mean average precision."""

import numpy as np


def split_by_time(frames: np.ndarray, labels: np.ndarray, boundary: int):
    """Query = crops before `boundary`, gallery = from `boundary` on, identities seen in both."""
    query, gallery = frames < boundary, frames >= boundary
    both = np.intersect1d(labels[query], labels[gallery])
    return query & np.isin(labels, both), gallery & np.isin(labels, both)


def rank1_and_map(query_feats, query_labels, gallery_feats, gallery_labels):
    """Unit features [Q, F], [G, F] and labels -> (rank-1, mAP), cosine similarity ranking."""
    sim = query_feats @ gallery_feats.T
    order = np.argsort(-sim, axis=1, kind="stable")
    hits = gallery_labels[order] == query_labels[:, None]            # [Q, G] in rank order
    rank1 = float(hits[:, 0].mean())
    precision = np.cumsum(hits, axis=1) / np.arange(1, hits.shape[1] + 1)
    ap = (precision * hits).sum(axis=1) / np.maximum(hits.sum(axis=1), 1)
    return rank1, float(ap.mean())
