"""Output rows: which tracks are written each frame, rows held back while a track is
tentative, and the rows of frames a track missed (gap filling)."""

from typing import NamedTuple

import numpy as np

from mptjax.core.state import CONFIRMED
from mptjax.rows import ROW_WIDTH, interpolate
from mptjax.tracker.lifecycle import Lifecycle
from mptjax.tracker.params import TrackerParams


class OutputPlan(NamedTuple):
    """The tracks matched or started in one frame, K of them over all streams."""

    stream: np.ndarray          # [K]
    slot: np.ndarray            # [K]
    rows: np.ndarray            # [K, 7] with the detection boxes (replaced by filtered ones)
    confirmed: np.ndarray       # [K] bool: the track is confirmed
    just_confirmed: np.ndarray  # [K] bool: confirmed in this frame
    gap: np.ndarray             # [K] frames missed before this match


def plan(life: Lifecycle, frame: np.ndarray, det_index: np.ndarray, gaps: np.ndarray,
         confirmed_now: np.ndarray, dets: np.ndarray, first_row: np.ndarray) -> OutputPlan:
    """The ``OutputPlan`` of a frame. frame [S]: each stream's frame number; det_index [S, T]:
    the detection each slot was matched to or started with (-1: none); gaps, confirmed_now
    [S, T]; dets [N, 5]: the frame's stacked detections, each stream's from first_row [S]."""
    s, t = (det_index >= 0).nonzero()
    rows = np.empty((len(s), ROW_WIDTH))
    rows[:, 0] = frame[s]
    rows[:, 1] = life.track_id[s, t]
    rows[:, 2:] = dets[first_row[s] + det_index[s, t]]
    return OutputPlan(s, t, rows, life.status[s, t] == CONFIRMED, confirmed_now[s, t], gaps[s, t])


def write(out: OutputPlan, life: Lifecycle, params: TrackerParams, num_streams: int) -> list:
    """S arrays [K_s, 7]: confirmed tracks' rows of ``out``, plus held-back history.

    With ``emit_tentative`` a tentative track's rows are held back and written when it
    is confirmed (dropped if it dies first), so tracks are reported from their first frame.
    With ``fill_gaps`` a track re-detected after a short gap also gets rows for the
    missed frames, interpolated linearly from its last row.
    """
    s, t, rows, confirmed, just_confirmed, gap = out
    # Each part is skipped when empty: at S = 1 a NumPy call's fixed cost is what counts.
    all_confirmed = confirmed.all()
    parts, owners = ([rows], [s]) if all_confirmed else ([rows[confirmed]], [s[confirmed]])
    if gap.any() and life.fill_gaps.any():
        i = ((gap > 0) & (gap <= life.fill_gaps[s])).nonzero()[0]   # only confirmed tracks miss
        if i.size:
            # from the track's last row: its last match's, or a predicted one after it
            before = life.last_row[s[i], t[i]]
            parts.append(interpolate(before, rows[i]))
            owners.append(s[i].repeat((rows[i, 0] - before[:, 0]).astype(np.int64) - 1))
    life.last_row[s, t] = rows
    held = life.held.shape[2]                    # the largest n_init - 1 of the streams
    if params.emit_tentative and held:
        if not all_confirmed:                    # hold: at most n_init - 1 rows each
            i = (~confirmed).nonzero()[0]
            si, ti = s[i], t[i]
            count = life.num_held[si, ti]
            life.held[si, ti, count] = rows[i]
            life.num_held[si, ti] = count + 1
        if just_confirmed.any():                 # release, oldest first
            i = just_confirmed.nonzero()[0]
            si, ti = s[i], t[i]
            count = life.num_held[si, ti]
            parts.append(life.held[si, ti][np.arange(held) < count[:, None]])
            owners.append(si.repeat(count))
            life.num_held[si, ti] = 0
    if len(parts) == 1:
        return per_stream(parts[0], owners[0], num_streams)
    return per_stream(np.concatenate(parts), np.concatenate(owners), num_streams)


def coasting(life: Lifecycle, frame: np.ndarray, boxes: np.ndarray, counts: np.ndarray,
             num_streams: int) -> list:
    """S arrays [K_s, 7]: rows for the next ``counts`` [S] frames after each stream's
    ``frame`` [S] of the confirmed tracks matched there, boxes [S, T, J, 4] (J >= counts:
    the j-th is frame + 1 + j's), each with its last row's score; they become the tracks'
    last rows (so that a later gap is filled from them)."""
    s, t = ((life.status == CONFIRMED) & (life.time_since_update == 0) & (counts[:, None] > 0)).nonzero()
    count = counts[s]
    k = np.arange(count.sum()) - (count.cumsum() - count).repeat(count)     # 0..count-1 per track
    rows = np.empty((len(k), ROW_WIDTH))
    rows[:, 0] = frame[s].repeat(count) + 1 + k
    rows[:, 1] = life.track_id[s, t].repeat(count)
    rows[:, 2:6] = boxes[s.repeat(count), t.repeat(count), k]
    rows[:, 6] = life.last_row[s, t, 6].repeat(count)
    if len(s):
        life.last_row[s, t] = rows[count.cumsum() - 1]
    return per_stream(rows, s.repeat(count), num_streams)


def per_stream(out: np.ndarray, owner: np.ndarray, num_streams: int) -> list:
    """Rows [K, 7] with their streams owner [K] -> S arrays, rows in order within each."""
    if num_streams == 1:
        return [out]
    out = out[owner.argsort(kind="stable")]
    bounds = np.cumsum(np.bincount(owner, minlength=num_streams)).tolist()
    return [out[a:b] for a, b in zip([0, *bounds[:-1]], bounds)]
