"""Where a run's results go: one seam for every output a run writes.

A sink takes a run's results (``RunResults``), writes its files atomically and returns what it
wrote, for the run record. ``runs.track_run`` writes the MOT files (``MotFiles``: always, as
scoring and ``rerun`` read them) and the formats ``RunSpec.exports`` names (``FORMATS``);
``mptjax track`` runs the target export (``TargetFiles``) and the annotated video
(``AnnotatedVideo``) on the written run, so that their errors leave its results in place.
A new output format is a sink class and one entry in ``FORMATS``.
"""

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol, TextIO

import numpy as np

from mptjax.io import mot
from mptjax.io.atomic import write_text
from mptjax.rows import BOX, COLUMNS, FRAME, ID, ROW_WIDTH, SCORE


class RunResults(NamedTuple):
    """A run's results, each sequence's rows [N, 7] with its own frame numbers."""

    out_dir: Path
    results: dict          # {name: rows [N, 7]}
    frames: dict           # {name: (first, last)}: the frames tracked

    @classmethod
    def read(cls, out_dir: Path | str, sequences: dict) -> "RunResults":
        """The results a run directory's MOT files hold (``sequences``: its run record's
        ``runs.record.SequenceEntry`` by name)."""
        out_dir = Path(out_dir)
        return cls(out_dir, {name: mot.read_results(out_dir / f"{name}.txt")[:, :ROW_WIDTH] for name in sequences},
                   {name: tuple(entry.frames) for name, entry in sequences.items()})


class Sink(Protocol):
    name: str

    def write(self, run: RunResults) -> dict:
        """Write the sink's files for ``run``; -> what it wrote (JSON-ready, for the record)."""


@dataclass(frozen=True)
class MotFiles:
    """OUT/<name>.txt: MOTChallenge results, a file per sequence."""

    name = "mot"

    def write(self, run: RunResults) -> dict:
        for seq, rows in run.results.items():
            mot.write_results(run.out_dir / f"{seq}.txt", rows)
        return {"files": [f"{seq}.txt" for seq in run.results]}


@dataclass(frozen=True)
class CsvTable:
    """OUT/results.csv: the whole run as one table, a header line then
    sequence,frame,id,x,y,w,h,score, by sequence, frame and id."""

    name = "csv"
    file = "results.csv"

    def write(self, run: RunResults) -> dict:
        lines = [",".join(("sequence", *COLUMNS)) + "\n"]
        for seq, rows in run.results.items():
            lines += [",".join((seq, str(int(r[FRAME])), str(int(r[ID])), *(f"{v:.2f}" for v in r[BOX]),
                                f"{r[SCORE]:.6g}")) + "\n" for r in mot.file_order(rows)]
        write_text(run.out_dir / self.file, "".join(lines))
        return {"files": [self.file], "rows": len(lines) - 1}


@dataclass(frozen=True)
class JsonTracks:
    """OUT/results.json: per sequence its frames and its tracks, each with its id, first and last
    frame and rows [[frame, x, y, w, h, score], ...]."""

    name = "json"
    file = "results.json"

    def write(self, run: RunResults) -> dict:
        body = {}
        for seq, rows in run.results.items():
            rows = mot.file_order(rows)
            tracks = []
            for track_id in np.unique(rows[:, ID]):
                own = rows[rows[:, ID] == track_id]
                tracks.append({"id": int(track_id), "first": int(own[0, FRAME]), "last": int(own[-1, FRAME]),
                               "rows": [[int(r[FRAME]), *(round(float(v), 2) for v in r[BOX]), float(r[SCORE])]
                                        for r in own]})
            body[seq] = {"frames": list(run.frames[seq]), "tracks": tracks}
        write_text(run.out_dir / self.file, json.dumps({"sequences": body}, indent=1) + "\n")
        return {"files": [self.file], "tracks": sum(len(s["tracks"]) for s in body.values())}


# `--export NAME`: the formats beside the MOT files.
FORMATS = {sink.name: sink for sink in (CsvTable, JsonTracks)}
EXPORT_FILES = tuple(sink.file for sink in FORMATS.values())


@dataclass(frozen=True)
class TargetFiles:
    """`--target X,Y@FRAME`: the trajectory of the person under the point, as
    OUT/<name>.target.csv and .json (``target.export_target``); one sequence."""

    target: str
    name = "target"

    def write(self, run: RunResults) -> dict:
        from mptjax.outputs import target as target_mode

        (seq, (first, last)), = run.frames.items()
        frame = target_mode.parse_target(self.target)[2]
        if not first <= frame <= last:
            raise target_mode.TargetError(f"--target {self.target}: frame {frame} is outside the frames tracked, "
                                          f"{first}-{last}")
        found = target_mode.export_target(run.out_dir, seq, self.target, run.results[seq])
        return {"track_id": found.track_id, "frames": len(found.rows), "files": [found.csv_path.name,
                                                                               f"{seq}.target.json"]}


@dataclass(frozen=True)
class AnnotatedVideo:
    """`--video-out PATH.mp4` (or .avi): the frames with the results drawn on them (``video``); one
    sequence. only: draw this track alone (the target's); legend: list the IDs on each frame;
    lines, zones: the counts' lines and zones, drawn with their counts so far (``counts``)."""

    path: Path
    source: object            # an ``io.frames.FrameSource``
    only: int | None = None
    progress: TextIO | None = None
    legend: bool = False
    lines: tuple = ()
    zones: tuple = ()
    name = "video"

    def write(self, run: RunResults) -> dict:
        from mptjax.outputs import video as viz

        (seq, (first, last)), = run.frames.items()
        rows = run.results[seq]
        if self.only is not None:
            rows = rows[rows[:, ID] == self.only]
        start = time.perf_counter()
        counted = viz.CountsOverlay.of(run.results[seq], self.lines, self.zones) if self.lines or self.zones else None
        count = viz.write_annotated_video(self.path, self.source, rows, first, last, progress=self.progress,
                                          legend=self.legend, counts=counted)
        return {"path": str(self.path), "frames": count, "seconds": time.perf_counter() - start}


@dataclass(frozen=True)
class Counts:
    """`--count-line` / `--zone`: OUT/counts.json (per sequence: each line's in and out, each
    zone's people per frame and each track's time inside, the events; ``counts.summary``) and
    OUT/counts.csv (the events, one a line: what a live run appends as they happen).
    frame_rates: {sequence: frames a second}, for the times inside; events_written: counts.csv
    is there already (a live run appended it), only counts.json is written."""

    lines: tuple
    zones: tuple
    frame_rates: dict
    events_written: bool = False
    name = "counts"
    files = ("counts.json", "counts.csv")

    def write(self, run: RunResults) -> dict:
        from mptjax.outputs import counts

        body = {seq: counts.summary(rows, self.lines, self.zones, run.frames[seq], self.frame_rates[seq])
                for seq, rows in run.results.items()}
        write_text(run.out_dir / self.files[0], json.dumps({"sequences": body}, indent=1) + "\n")
        if not self.events_written:
            write_text(run.out_dir / self.files[1], counts.EVENT_HEADER + "".join(
                counts.event_lines(seq, [counts.Event(*e) for e in c["events"]]) for seq, c in body.items()))
        return {"files": list(self.files), "sequences": {seq: counts.short(c) for seq, c in body.items()}}


def write_all(sinks: list, run: RunResults) -> dict:
    """Each sink's files, in order; -> {sink name: what it wrote}."""
    return {sink.name: sink.write(run) for sink in sinks}
