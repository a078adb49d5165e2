"""Counts on a run's rows: people crossing a line, in or out by direction, and people inside a
zone, per frame and each track's time inside.

A person is where their box's bottom centre is (their feet, ``anchors``). A line ``(x1, y1) ->
(x2, y2)`` (px) counts a track **in** when its anchor crosses from the line's left to its right
as seen walking from the first point to the second on the image (a line drawn left to right:
in = downwards), **out** the other way, where it passes between the two ends. A side counts only
more than the line's ``margin`` box heights (default ``MARGIN``) beyond it, so that a box jittering by a
few pixels as its person walks along the line counts nothing (measured: docs/results.md,
"Counts"). A zone is a polygon of three or more points; a track is inside while its anchor is
(the boundary counts as inside).

``Counter`` turns rows into events (frame, track ID, counter, what: in / out / enter / leave)
as they come: rows of any order between calls, each track's in frame order over calls, which
is how the tracker makes rows final (a live run appends each call's events as they happen).
``summary`` counts a finished run's rows at once, with the same ``Counter``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mptjax.errors import UserError
from mptjax.rows import BOX, FRAME, ID

# How far beyond a line (in the box's heights) an anchor must be to be on a side: chosen on
# PETS09-S2L1 frames 1-300's ground truth over five lines, both detectors (docs/results.md,
# "Counts", which also gives what 0.2 would have scored on the held-out frames 301-397).
MARGIN = 0.1


class CountError(UserError, ValueError):
    """A line or zone that is not one: wrong numbers, a line of one point, a zone of no area."""


def _numbers(text: str, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CountError(f"{what} {text!r}: expected numbers separated by commas (px)") from None
    if not np.isfinite(values).all():
        raise CountError(f"{what} {text!r}: every coordinate must be finite")
    return values


@dataclass(frozen=True)
class CountLine:
    """A directed line segment (px): ``a`` -> ``b``; a side counts beyond ``margin`` box heights."""

    a: tuple[float, float]
    b: tuple[float, float]
    name: str = "line 1"
    margin: float = MARGIN

    @classmethod
    def parse(cls, text: str, name: str = "line 1", margin: float = MARGIN) -> CountLine:
        """``x1,y1,x2,y2`` -> CountLine; CountError for anything else."""
        values = _numbers(text, "--count-line")
        if len(values) != 4:
            raise CountError(f"--count-line {text!r}: expected x1,y1,x2,y2 (4 numbers), got {len(values)}")
        if values[:2] == values[2:]:
            raise CountError(f"--count-line {text!r}: its two ends are the same point")
        if not margin >= 0:
            raise CountError(f"--count-margin {margin}: must be >= 0 (box heights)")
        return cls((values[0], values[1]), (values[2], values[3]), name, margin)

    def side(self, points: np.ndarray) -> np.ndarray:
        """points [N, 2] -> [N]: > 0 on the line's right (as seen from a towards b), < 0 left."""
        (ax, ay), (bx, by) = self.a, self.b
        return (bx - ax) * (points[:, 1] - ay) - (by - ay) * (points[:, 0] - ax)

    def length(self) -> float:
        return float(np.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1]))

    def along(self, points: np.ndarray) -> np.ndarray:
        """points [N, 2] -> [N]: where each falls along the line, 0 at a, 1 at b."""
        a, d = np.asarray(self.a), np.subtract(self.b, self.a)
        return (points - a) @ d / (d @ d)

    def record(self) -> dict:
        return {"name": self.name, "line": [*self.a, *self.b], "margin": self.margin}


@dataclass(frozen=True)
class Zone:
    """A polygon (px), its points in order."""

    points: tuple[tuple[float, float], ...]
    name: str = "zone 1"

    @classmethod
    def parse(cls, text: str, name: str = "zone 1") -> Zone:
        """``x1,y1,x2,y2,x3,y3[,...]`` -> Zone; CountError for anything else."""
        values = _numbers(text, "--zone")
        if len(values) % 2 or len(values) < 6:
            raise CountError(f"--zone {text!r}: expected x,y pairs of 3 or more points, got {len(values)} numbers")
        zone = cls(tuple(zip(values[::2], values[1::2])), name)
        if zone.area() == 0:
            raise CountError(f"--zone {text!r}: its points enclose no area")
        return zone

    def area(self) -> float:
        x, y = np.asarray(self.points).T
        return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """points [N, 2] -> [N] bool: inside or on the boundary (even-odd rule)."""
        poly = np.asarray(self.points)
        x, y = points[:, :1], points[:, 1:]
        (x0, y0), (x1, y1) = poly.T[:, None, :], np.roll(poly, -1, axis=0).T[:, None, :]
        crosses = ((y0 > y) != (y1 > y)) & (x < (x1 - x0) * (y - y0) / np.where(y1 == y0, 1, y1 - y0) + x0)
        cross = (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0)
        on_edge = (np.abs(cross) <= 1e-9) & (np.minimum(x0, x1) <= x) & (x <= np.maximum(x0, x1)) \
            & (np.minimum(y0, y1) <= y) & (y <= np.maximum(y0, y1))
        return (crosses.sum(axis=1) % 2 == 1) | on_edge.any(axis=1)

    def record(self) -> dict:
        return {"name": self.name, "zone": [v for p in self.points for v in p]}


def anchors(rows: np.ndarray) -> np.ndarray:
    """Rows [K, 7] -> their boxes' bottom centres [K, 2] (px)."""
    box = rows[:, BOX]
    return np.c_[box[:, 0] + box[:, 2] / 2, box[:, 1] + box[:, 3]]


class Event(NamedTuple):
    frame: int
    track_id: int
    counter: str      # the line's or zone's name
    what: str         # "in" / "out" (a line), "enter" / "leave" (a zone)


class Counter:
    """Events from rows as they become final (module docstring)."""

    def __init__(self, lines: Sequence[CountLine] = (), zones: Sequence[Zone] = ()):
        self.lines, self.zones = tuple(lines), tuple(zones)
        self.sides: dict[tuple[int, str], int] = {}     # (track, line): the side it was last beyond the band
        self.inside: dict[tuple[int, str], bool] = {}   # (track, zone): inside now

    def add(self, rows: np.ndarray) -> list[Event]:
        """Rows [K, 7] final now -> the events they make, by frame then track."""
        if not len(rows):
            return []
        rows = rows[np.lexsort((rows[:, FRAME], rows[:, ID]))]
        points, events = anchors(rows), []
        heights = rows[:, BOX][:, 3]
        for line in self.lines:
            beyond = line.side(points) / line.length()        # signed px from the line
            along = line.along(points)
            for row, distance, at, height in zip(rows, beyond, along, heights):
                if abs(distance) <= line.margin * height:    # within the band: no side yet
                    continue
                side, key = (1 if distance > 0 else -1), (int(row[ID]), line.name)
                last = self.sides.get(key)
                if last is not None and last != side and 0 <= at <= 1:
                    events.append(Event(int(row[FRAME]), key[0], line.name, "in" if side > 0 else "out"))
                self.sides[key] = side
        for zone in self.zones:
            for row, now in zip(rows, zone.inside(points)):
                key = (int(row[ID]), zone.name)
                if bool(now) != self.inside.get(key, False):
                    events.append(Event(int(row[FRAME]), key[0], zone.name, "enter" if now else "leave"))
                self.inside[key] = bool(now)
        return sorted(events)


def summary(rows: np.ndarray, lines: Sequence[CountLine], zones: Sequence[Zone], frames: tuple[int, int],
            frame_rate: float) -> dict:
    """A sequence's counts from its rows [K, 7], over ``frames`` (first, last): per line its
    in and out; per zone the people inside each frame, their most (and the first frame with it),
    their mean, and each track's time inside (frames, seconds at ``frame_rate``); the events."""
    events = Counter(lines, zones).add(rows)
    first, last = frames
    points = anchors(rows)
    out = {"lines": [], "zones": [], "events": [list(e) for e in events]}
    for line in lines:
        whats = [e.what for e in events if e.counter == line.name]
        out["lines"].append({**line.record(), "in": whats.count("in"), "out": whats.count("out")})
    for zone in zones:
        inside = rows[zone.inside(points)] if len(rows) else rows
        per_frame = np.bincount(inside[:, FRAME].astype(int) - first, minlength=last - first + 1)[:last - first + 1]
        dwell = []
        for track_id in np.unique(inside[:, ID]).astype(int):
            own = inside[inside[:, ID] == track_id]
            dwell.append({"id": int(track_id), "first": int(own[:, FRAME].min()), "last": int(own[:, FRAME].max()),
                          "frames": len(own), "seconds": round(len(own) / frame_rate, 3)})
        seconds = [d["seconds"] for d in dwell]
        out["zones"].append({**zone.record(), "max_inside": int(per_frame.max(initial=0)),
                             "at_frame": first + int(per_frame.argmax()) if len(per_frame) else first,
                             "mean_inside": round(float(per_frame.mean()) if len(per_frame) else 0.0, 3),
                             "tracks": len(dwell),
                             "dwell_s": {"median": float(np.median(seconds)) if seconds else 0.0,
                                         "max": max(seconds, default=0.0)},
                             "inside_per_frame": per_frame.tolist(), "dwell": dwell})
    return out


def short(counts: dict) -> dict:
    """``summary``'s counts without the per-frame and per-track lists (for summary.json)."""
    keep = lambda d: {k: v for k, v in d.items() if k not in ("inside_per_frame", "dwell")}   # noqa: E731
    return {"lines": counts["lines"], "zones": [keep(z) for z in counts["zones"]], "events": len(counts["events"])}


EVENT_HEADER = "sequence,frame,id,counter,event\n"


def event_lines(sequence: str, events: Sequence[Event]) -> str:
    """Events as counts.csv lines (``EVENT_HEADER``'s columns)."""
    return "".join(f"{sequence},{e.frame},{e.track_id},{e.counter},{e.what}\n" for e in events)
