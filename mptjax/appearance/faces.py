"""Face-assisted re-identification: faces inside person boxes, LBP face descriptors, and ID
restoration when a face seen before comes back after an occlusion.

  FaceFinder          OpenCV's Haar frontal-face cascade, searched in the head region of a
                      person box (upscaled when small); only confident hits count
  lbp_descriptors     jitted: grey face crops [N, 64, 64] -> LBP histograms over a 4 x 4 grid,
                      as unit vectors (square roots of the histograms: cosine = Bhattacharyya)
  restore_ids         offline: a track that starts within `max_gap` frames after another ended,
                      with a matching face, continues that track's ID

opencv-python-headless is pinned below 5 for this: 5.x ships neither the cascades nor
`CascadeClassifier`.
"""

from __future__ import annotations

from collections.abc import Iterable

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from mptjax.io.sequence import SequenceError

FACE_SIZE = 64
GRID = 4
CASCADE = "haarcascade_frontalface_default.xml"


class FaceFinder:
    """Finds the face in the head region (top `head_fraction` of the box) of person boxes."""

    def __init__(self, min_face: int = 24, min_neighbors: int = 5, head_fraction: float = 0.4):
        self.cascade = cv2.CascadeClassifier(cv2.data.haarcascades + CASCADE)
        if self.cascade.empty():
            raise RuntimeError(f"OpenCV's {CASCADE} could not be loaded from {cv2.data.haarcascades}")
        self.min_face, self.min_neighbors, self.head_fraction = min_face, min_neighbors, head_fraction

    def find(self, image: np.ndarray, person_tlwh) -> np.ndarray | None:
        """BGR image, person box (x, y, w, h) px -> the largest face (x, y, w, h) px, or None."""
        x, y, w, h = (float(v) for v in person_tlwh)
        x0, y0 = max(int(x), 0), max(int(y), 0)
        x1, y1 = min(int(x + w), image.shape[1]), min(int(y + h * self.head_fraction), image.shape[0])
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        # A face is about a third of a person's width. Upscaling by more than 2x only invents
        # faces in blurs (measured on PETS09-S2L1, where heads are a few pixels): skip those.
        expected = (x1 - x0) / 3.0
        if 2.0 * expected < self.min_face:
            return None
        grey = cv2.cvtColor(image[y0:y1, x0:x1], cv2.COLOR_BGR2GRAY)
        scale = min(2.0, max(1.0, 2.0 * self.min_face / expected))
        if scale > 1.0:
            grey = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_LINEAR)
        faces = self.cascade.detectMultiScale(grey, 1.1, self.min_neighbors, minSize=(self.min_face, self.min_face))
        if len(faces) == 0:
            return None
        fx, fy, fw, fh = max(faces, key=lambda f: f[2] * f[3]) / scale
        return np.array([x0 + fx, y0 + fy, fw, fh], float)


def face_crop(image: np.ndarray, face_tlwh) -> np.ndarray:
    """BGR image, face box -> grey [64, 64] float32 in [0, 1] (histogram-equalised)."""
    x, y, w, h = (int(round(v)) for v in face_tlwh)
    patch = image[max(y, 0) : y + h, max(x, 0) : x + w]
    grey = cv2.equalizeHist(cv2.cvtColor(patch, cv2.COLOR_BGR2GRAY))
    return cv2.resize(grey, (FACE_SIZE, FACE_SIZE), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0


@jax.jit
def lbp_descriptors(faces):
    """Grey faces [N, 64, 64] -> [N, GRID * GRID * 256] unit vectors of LBP histograms.

    Each pixel's code has bit k set when its k-th of 8 neighbours is at least as bright;
    codes are histogrammed per cell of a 4 x 4 grid (Ahonen et al.'s face descriptor).
    """
    centre = faces[:, 1:-1, 1:-1]
    shifts = ((-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1))
    h, w = centre.shape[1:]
    codes = sum((faces[:, 1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] >= centre).astype(jnp.int32) << k
                for k, (dy, dx) in enumerate(shifts))
    cell = h // GRID
    codes = codes[:, : cell * GRID, : cell * GRID].reshape(len(faces), GRID, cell, GRID, cell)
    codes = codes.transpose(0, 1, 3, 2, 4).reshape(len(faces), GRID * GRID, cell * cell)
    hist = jax.nn.one_hot(codes, 256).sum(axis=2) / (cell * cell)          # [N, 16, 256]
    flat = jnp.sqrt(hist).reshape(len(faces), -1)
    return flat / jnp.maximum(jnp.linalg.norm(flat, axis=1, keepdims=True), 1e-12)


def track_faces(frames: Iterable[tuple[int, np.ndarray]], rows: np.ndarray, finder: FaceFinder,
                every: int = 1) -> dict[int, np.ndarray]:
    """Face descriptors of each track: {track id: [K, D]} from its boxes in every `every`-th frame."""
    crops: dict[int, list[np.ndarray]] = {}
    for number, image in frames:
        if (number - 1) % every:
            continue
        for _, track_id, x, y, w, h, *_ in rows[rows[:, 0] == number]:
            face = finder.find(image, (x, y, w, h))
            if face is not None:
                crops.setdefault(int(track_id), []).append(face_crop(image, face))
    return {tid: np.asarray(lbp_descriptors(jnp.asarray(np.stack(c)))) for tid, c in crops.items()}


def restore_ids(rows: np.ndarray, faces: dict[int, np.ndarray], max_gap: int = 60,
                min_similarity: float = 0.85) -> tuple[np.ndarray, dict[int, int]]:
    """Rows [N, 7+] -> (rows with restored IDs, {new id: restored id}).

    In order of start: a track whose first frame comes 1..max_gap frames after the last frame
    of an earlier identity, with a face similarity of at least `min_similarity` (best pair of
    their face descriptors), continues that identity (the most similar one); the identity's
    span and face gallery then grow by the track's.
    """
    ids = np.unique(rows[:, 1]).astype(int)
    span = {i: [rows[rows[:, 1] == i, 0].min(), rows[rows[:, 1] == i, 0].max()] for i in ids}
    gallery = dict(faces)
    restored: dict[int, int] = {}
    for new in sorted(ids, key=lambda i: span[i][0]):
        if new not in gallery:
            continue
        best, best_sim = None, min_similarity
        for old in ids:
            gap = span[new][0] - span[old][1]
            if old == new or old in restored or old not in gallery or not 1 <= gap <= max_gap:
                continue
            sim = float(np.max(gallery[new] @ gallery[old].T))
            if sim >= best_sim:
                best, best_sim = old, sim
        if best is not None:
            restored[new] = best
            span[best][1] = max(span[best][1], span[new][1])
            gallery[best] = np.concatenate([gallery[best], gallery[new]])
    out = rows.copy()
    for new, old in restored.items():
        out[out[:, 1] == new, 1] = old
    return out, restored


def restore_sequences(seqs, results: dict) -> dict:
    """Face-assisted ID restoration on every sequence's rows in ``results`` (in place);
    returns, per sequence, what was found and done. Every sequence needs its frames."""
    finder, report = FaceFinder(), {}
    for seq in seqs:
        if seq.images is None:
            raise SequenceError(f"--faces needs the frames of {seq.name}: it has no img1/; pass --video PATH")
        rows = results[seq.name]
        faces = track_faces(seq.images.frames(seq.first_frame, seq.last_frame), rows, finder)
        results[seq.name], restored = restore_ids(rows, faces)
        report[seq.name] = {"tracks_with_faces": len(faces), "faces": int(sum(len(f) for f in faces.values())),
                            "restored": {str(k): v for k, v in restored.items()}}
    return report
