"""Output rows: which tracks are written each frame, rows held back while a track is
tentative, and the rows of frames a track missed (gap filling).

``RowWriter`` turns each frame's ``SlotRecord`` into rows, the same for both loops: the host's
``Tracker.step`` hands it one record a frame, the device-resident loop a chunk's records after
the chunk has run.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mptjax.rows import BOX, FRAME, ID, ROW_WIDTH, SCORE, empty, interpolate
from mptjax.tracker.inputs import StackedDetections
from mptjax.tracker.lifecycle import CONFIRMED, Slots
from mptjax.tracker.params import TrackerParams


class SlotRecord(NamedTuple):
    """What a frame leaves per slot [S, T] for writing its rows (``tracker.frame.track_frame``)."""

    det_index: np.ndarray      # the detection matched or started with, -1
    gaps: np.ndarray           # frames missed before this match
    track_id: np.ndarray       # after the frame
    status: np.ndarray         # after the frame
    confirmed_now: np.ndarray  # bool
    dead: np.ndarray           # bool: the track died in this frame
    boxes: np.ndarray          # [S, T, 4] tlwh: the previous frame's boxes, Kalman-corrected


class OutputPlan(NamedTuple):
    """The tracks matched or started in one frame, K of them over all streams."""

    stream: np.ndarray          # [K]
    slot: np.ndarray            # [K]
    rows: np.ndarray            # [K, 7] with the detection boxes (replaced by filtered ones)
    confirmed: np.ndarray       # [K] bool: the track is confirmed
    just_confirmed: np.ndarray  # [K] bool: confirmed in this frame
    gap: np.ndarray             # [K] frames missed before this match


@dataclass
class History:
    """What writing rows remembers per slot, [S, T, ...] NumPy arrays."""

    last_row: np.ndarray   # [S, T, 7] the track's last output row (for gap filling)
    held: np.ndarray       # [S, T, n_init - 1, 7] rows held back while tentative
    num_held: np.ndarray   # [S, T] rows in ``held``

    @classmethod
    def empty(cls, num_streams: int, capacity: int, most_held: int) -> "History":
        return cls(np.zeros((num_streams, capacity, ROW_WIDTH)),
                   np.zeros((num_streams, capacity, most_held, ROW_WIDTH)),
                   np.zeros((num_streams, capacity), np.int64))

    def grow(self, capacity: int) -> None:
        """Pad the slot axis to ``capacity`` (new slots hold nothing)."""
        for name, value in vars(self).items():
            widths = [(0, 0), (0, capacity - value.shape[1])] + [(0, 0)] * (value.ndim - 2)
            setattr(self, name, np.pad(value, widths))


class Coasting(NamedTuple):
    """Rows for frames without a detection: the next ``counts`` [S] frames after each stream's
    last step, of the confirmed tracks matched there (``slots``, as after that step), with
    boxes [S, T, J, 4] (J >= counts; the j-th is that step's frame + 1 + j's)."""

    slots: Slots
    boxes: np.ndarray
    counts: np.ndarray


class RowWriter:
    """Each stream's rows from the frames' records, as they become final.

    params: the streams' shared output settings; per_stream: one ``TrackerParams`` per stream
    (their ``fill_gaps`` and ``n_init``). ``frame`` [S] counts each stream's frames.
    """

    def __init__(self, params: TrackerParams, per_stream: Sequence[TrackerParams], capacity: int):
        self.params, self.num_streams = params, len(per_stream)
        self.fill_gaps = np.array([p.fill_gaps for p in per_stream], np.int64)
        most_held = max(max(p.n_init for p in per_stream) - 1, 0)
        self.history = History.empty(self.num_streams, capacity, most_held)
        self.frame = np.zeros(self.num_streams, np.int64)
        self._pending = None     # filtered boxes: the last frame's plan, awaiting its corrected boxes

    def add(self, record: SlotRecord, detections: StackedDetections, active: np.ndarray | None,
            elapsed: np.ndarray | None, coasting: Coasting | None = None) -> list:
        """One frame's record (host arrays but ``boxes``, read only when needed); active [S]
        (None: all), elapsed [S] frames since each stream's previous step (None: 1); coasting:
        rows for the frames before this one. Returns S arrays [K_s, 7]: the rows that became
        final (with filtered boxes, this frame's wait for the next record's boxes)."""
        if record.status.shape[1] > self.history.last_row.shape[1]:
            self.history.grow(record.status.shape[1])
        # None when nothing was pending: S empty lists built and joined every frame add up at S = 1024
        written = self._write_pending(record.boxes)
        if coasting is not None:
            written = joined(written or self._nothing(), self.coast(coasting))
        on = slice(None) if active is None else active
        self.frame[on] += 1 if elapsed is None else elapsed[on]
        self.history.num_held[record.dead] = 0
        planned = plan(record, self.frame, detections)
        if self.params.output_boxes == "filtered":
            self._pending = planned
            return written or self._nothing()
        now = write(planned, self.history, self.fill_gaps, self.params.emit_tentative, self.num_streams)
        return now if written is None else joined(written, now)

    def release(self, boxes) -> list:
        """The pending frame's rows, with their corrected boxes [S, T, 4] (filtered boxes);
        nothing pending: S empty arrays."""
        return self._write_pending(boxes) or self._nothing()

    def _write_pending(self, boxes) -> list | None:
        if self._pending is None:
            return None
        planned, self._pending = self._pending, None
        planned.rows[:, BOX] = np.asarray(boxes)[planned.stream, planned.slot]
        return write(planned, self.history, self.fill_gaps, self.params.emit_tentative, self.num_streams)

    def _nothing(self) -> list:
        return [empty() for _ in range(self.num_streams)]

    def coast(self, c: Coasting) -> list:
        """``Coasting``'s rows, after each stream's current frame."""
        return coasting(c.slots, self.history, self.frame, c.boxes, c.counts, self.num_streams)


def plan(record: SlotRecord, frame: np.ndarray, detections: StackedDetections) -> OutputPlan:
    """The ``OutputPlan`` of a frame. frame [S]: each stream's frame number; the record's
    det_index [S, T] indexes each stream's rows of ``detections``."""
    s, t = (record.det_index >= 0).nonzero()
    rows = np.empty((len(s), ROW_WIDTH))
    rows[:, FRAME] = frame[s]
    rows[:, ID] = record.track_id[s, t]
    rows[:, BOX.start:] = detections.rows[detections.first_row[s] + record.det_index[s, t]]
    return OutputPlan(s, t, rows, record.status[s, t] == CONFIRMED, record.confirmed_now[s, t], record.gaps[s, t])


def write(out: OutputPlan, history: History, fill_gaps: np.ndarray, emit_tentative: bool, num_streams: int) -> list:
    """S arrays [K_s, 7]: confirmed tracks' rows of ``out``, plus held-back history.

    With ``emit_tentative`` a tentative track's rows are held back and written when it
    is confirmed (dropped if it dies first), so tracks are reported from their first frame.
    With ``fill_gaps`` [S] a track re-detected after a short gap also gets rows for the
    missed frames, interpolated linearly from its last row.
    """
    s, t, rows, confirmed, just_confirmed, gap = out
    # Each part is skipped when empty: at S = 1 a NumPy call's fixed cost is what counts.
    all_confirmed = confirmed.all()
    parts, owners = ([rows], [s]) if all_confirmed else ([rows[confirmed]], [s[confirmed]])
    if gap.any() and fill_gaps.any():
        i = ((gap > 0) & (gap <= fill_gaps[s])).nonzero()[0]   # only confirmed tracks miss
        if i.size:
            # from the track's last row: its last match's, or a predicted one after it
            before = history.last_row[s[i], t[i]]
            parts.append(interpolate(before, rows[i]))
            owners.append(s[i].repeat((rows[i, FRAME] - before[:, FRAME]).astype(np.int64) - 1))
    history.last_row[s, t] = rows
    held = history.held.shape[2]                 # the largest n_init - 1 of the streams
    if emit_tentative and held:
        if not all_confirmed:                    # hold: at most n_init - 1 rows each
            i = (~confirmed).nonzero()[0]
            si, ti = s[i], t[i]
            count = history.num_held[si, ti]
            history.held[si, ti, count] = rows[i]
            history.num_held[si, ti] = count + 1
        if just_confirmed.any():                 # release, oldest first
            i = just_confirmed.nonzero()[0]
            si, ti = s[i], t[i]
            count = history.num_held[si, ti]
            parts.append(history.held[si, ti][np.arange(held) < count[:, None]])
            owners.append(si.repeat(count))
            history.num_held[si, ti] = 0
    if len(parts) == 1:
        return per_stream(parts[0], owners[0], num_streams)
    return per_stream(np.concatenate(parts), np.concatenate(owners), num_streams)


def coasting(slots: Slots, history: History, frame: np.ndarray, boxes: np.ndarray, counts: np.ndarray,
             num_streams: int) -> list:
    """S arrays [K_s, 7]: rows for the next ``counts`` [S] frames after each stream's
    ``frame`` [S] of the confirmed tracks matched there, boxes [S, T, J, 4] (J >= counts:
    the j-th is frame + 1 + j's), each with its last row's score; they become the tracks'
    last rows (so that a later gap is filled from them)."""
    s, t = ((slots.status == CONFIRMED) & (slots.time_since_update == 0) & (counts[:, None] > 0)).nonzero()
    count = counts[s]
    k = np.arange(count.sum()) - (count.cumsum() - count).repeat(count)     # 0..count-1 per track
    rows = np.empty((len(k), ROW_WIDTH))
    rows[:, FRAME] = frame[s].repeat(count) + 1 + k
    rows[:, ID] = slots.track_id[s, t].repeat(count)
    rows[:, BOX] = boxes[s.repeat(count), t.repeat(count), k]
    rows[:, SCORE] = history.last_row[s, t, SCORE].repeat(count)
    if len(s):
        history.last_row[s, t] = rows[count.cumsum() - 1]
    return per_stream(rows, s.repeat(count), num_streams)


def detection_ids(record: SlotRecord, counts: np.ndarray) -> list:
    """A frame's record and its detections per stream counts [S] -> S arrays [D_s] int64: the ID
    of the confirmed track each detection updated or started, -1 where none did (the detection
    unmatched, matched to a tentative track, or starting one)."""
    ids = [np.full(int(n), -1, np.int64) for n in counts]
    s, t = ((record.det_index >= 0) & (record.status == CONFIRMED)).nonzero()
    for stream, slot in zip(s.tolist(), t.tolist()):
        ids[stream][record.det_index[stream, slot]] = record.track_id[stream, slot]
    return ids


def per_stream(out: np.ndarray, owner: np.ndarray, num_streams: int) -> list:
    """Rows [K, 7] with their streams owner [K] -> S arrays, rows in order within each."""
    if num_streams == 1:
        return [out]
    out = out[owner.argsort(kind="stable")]
    bounds = np.cumsum(np.bincount(owner, minlength=num_streams)).tolist()
    return [out[a:b] for a, b in zip([0, *bounds[:-1]], bounds)]


def joined(first: list, second: list) -> list:
    """Two per-stream lists of rows -> one, each stream's rows in order."""
    return [a if not len(b) else b if not len(a) else np.concatenate([a, b]) for a, b in zip(first, second)]
