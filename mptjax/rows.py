"""Output rows, the tracker's result format, and the row arithmetic shared by its users.

A row is (frame, id, x, y, w, h, score): MOTChallenge's first seven result columns, boxes
tlwh in pixels, float64. ``interpolate`` fills a track's missing frames between two rows
(gap filling, tracklet linking, frames between detections).
"""

import bisect

import numpy as np

COLUMNS = ("frame", "id", "x", "y", "w", "h", "score")
ROW_WIDTH = len(COLUMNS)
# The columns by name: rows[:, FRAME], rows[:, BOX] (tlwh), ...
FRAME, ID, BOX, SCORE = 0, 1, slice(2, 6), 6


def empty(*leading):
    """No rows: a float64 array [*leading, 0, 7]."""
    return np.zeros((*leading, 0, ROW_WIDTH))


def interpolate(before, after):
    """Rows for the frames strictly between pairs of rows of one track, linear in the frame.

    before, after: [G, 7] rows, or one row each. Returns the rows of every pair's gap, pair
    after pair, each carrying ``after``'s id and the lower of the two scores.
    """
    before, after = np.atleast_2d(before, after)
    gaps = (after[:, FRAME] - before[:, FRAME]).astype(np.int64) - 1
    pair = np.arange(len(gaps)).repeat(gaps)
    steps = np.arange(1, len(pair) + 1) - (gaps.cumsum() - gaps).repeat(gaps)   # 1..gap
    w = (steps / (gaps[pair] + 1))[:, None]
    rows = (1 - w) * before[pair] + w * after[pair]
    rows[:, FRAME] = before[pair, FRAME] + steps      # exact frame numbers, not interpolated floats
    rows[:, ID] = after[pair, ID]
    rows[:, SCORE] = np.minimum(before[pair, SCORE], after[pair, SCORE])
    return rows


def fill_between_steps(rows, step):
    """Rows [N, 7] -> with rows added for the frames between a track's consecutive rows
    `step` frames apart, linear in the frame: what a run detecting every `step`-th frame needs."""
    if step == 1 or len(rows) == 0:
        return rows
    rows = rows[np.lexsort((rows[:, FRAME], rows[:, ID]))]
    same = (rows[1:, ID] == rows[:-1, ID]) & (rows[1:, FRAME] - rows[:-1, FRAME] == step)
    pairs = np.flatnonzero(same)
    out = np.concatenate([rows, interpolate(rows[pairs], rows[pairs + 1])])
    return out[np.lexsort((out[:, ID], out[:, FRAME]))]


class StepFiller:
    """``fill_between_steps`` for rows that arrive step by step, the steps any number of frames
    apart (a live source): ``add(frame)`` before each step's rows, with the step's frame; then
    ``fill(rows)`` returns them with rows added for the frames between a track's rows at two
    consecutive steps where the track has no row yet (the tracker's gap filling may have
    written them). A gap's rows must come no later than its later end's, as the tracker's do.
    What is older than ``horizon`` steps is forgotten (rows that late are never filled)."""

    def __init__(self, horizon: int = 256):
        self.steps: list[int] = []               # the frames of the steps so far, ascending
        self.at_steps: dict[int, dict] = {}      # track id -> {step frame: its row there}
        self.frames: dict[int, set] = {}         # track id -> the frames it has rows for
        self.horizon = horizon

    def add(self, frame: int) -> None:
        self.steps.append(int(frame))
        if len(self.steps) > 2 * self.horizon:   # forget the oldest half
            self.steps = self.steps[-self.horizon:]
            oldest = self.steps[0]
            self.at_steps = {t: {f: r for f, r in rows.items() if f >= oldest} for t, rows in self.at_steps.items()}
            self.frames = {t: {f for f in fs if f >= oldest} for t, fs in self.frames.items()}

    def fill(self, rows):
        if not len(rows):
            return rows
        rows = rows[np.lexsort((rows[:, FRAME], rows[:, ID]))]
        before, after = [], []
        for row in rows:
            tid, frame = int(row[ID]), int(row[FRAME])
            at_steps, frames = self.at_steps.setdefault(tid, {}), self.frames.setdefault(tid, set())
            k = bisect.bisect_left(self.steps, frame)
            if k < len(self.steps) and self.steps[k] == frame:
                previous = at_steps.get(self.steps[k - 1]) if k else None
                if previous is not None and not frames.intersection(range(int(previous[FRAME]) + 1, frame)):
                    before.append(previous)
                    after.append(row)
                    frames.update(range(int(previous[FRAME]) + 1, frame))
                at_steps[frame] = row
            frames.add(frame)
        out = np.concatenate([rows, interpolate(np.array(before), np.array(after))]) if before else rows
        return out[np.lexsort((out[:, ID], out[:, FRAME]))]


def to_frames(rows, first_frame):
    """Rows numbered by the tracker's frames (from 1) -> by the sequence's frames, in place."""
    rows[:, FRAME] += first_frame - 1
    return rows
