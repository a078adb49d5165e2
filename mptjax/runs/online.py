"""Tracking a live source (a camera, an RTSP or HTTP stream): frames as they come, rows as
they become final.

``track_frames`` is the online loop over (frame number, image) pairs with gaps: detect, then
one ``runs.stream.StreamTracker`` step (camera motion, appearance, the tracker, the rows final
now with the frames in between filled). ``track_source`` runs it on a
``io.live.LiveSource`` (the newest frame each time the detector is free: frames that arrive
meanwhile are skipped), and ``live_run`` is ``mptjax track SOURCE``: rows appended to
OUT/<name>.txt as they come, the run's record written at the end.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TextIO

import numpy as np

from mptjax import rows as row_ops
from mptjax.config import Config
from mptjax.io import mot
from mptjax.io.atomic import LineAppender, WriteFailed, write_json
from mptjax.io.interrupt import StopOnInterrupt
from mptjax.io.live import ConnectionLost, LiveSource, LiveSourceError
from mptjax.outputs import counts
from mptjax.runs.detection import DetectorSpec
from mptjax.runs.record import RunRecord, SequenceEntry, new_record, run_summary, track_summary, write_run_record
from mptjax.runs.stream import LiveStats, StreamTracker

Detect = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]   # BGR image -> (tlwh [N, 4], scores [N])


def track_frames(frames: Iterable[tuple[int, np.ndarray]], detect: Detect, cfg: Config,
                 stats: LiveStats | None = None, arrivals: list | None = None,
                 should_stop: Callable[[], bool] = lambda: False, last_frame: Callable[[], int] | None = None,
                 frame_rate: float | None = None) -> Iterator[tuple[int, np.ndarray]]:
    """Track (frame number, BGR image) pairs, numbers increasing with any gaps; yields per
    detected frame (that frame, rows [K, 7] final now: of it and of earlier frames), and at the
    end (last frame, the rows held back: the last frame's and, unless stopped, the Kalman
    predictions up to ``last_frame()``, the last frame received).
    frame_rate: the source's frames a second, which life times are taken at
    (``config.at_frame_rate``; None: not known, the counts are frames).

    stats: filled as it goes (``LiveStats``); arrivals: each frame's arrival time
    (``time.perf_counter``, index frame - 1), for the lag; should_stop: checked after each
    frame (stop there, keeping what is final).
    """
    streamed = StreamTracker(cfg, frame_rate, stats)
    stats, lagged = streamed.stats, set()

    def lag(rows):
        if arrivals is not None and len(rows):
            now = time.perf_counter()
            for f in np.unique(rows[:, 0]).astype(int):
                if f not in lagged and f <= len(arrivals):
                    lagged.add(f)
                    stats.lags.append(now - arrivals[f - 1])
        return rows

    for number, image in frames:
        began = time.perf_counter()
        tlwh, scores = detect(image)
        stats.add("detect", began)
        yield number, lag(streamed.step(number, tlwh, scores, image))
        if should_stop():
            stats.interrupted = True
            break
    if stats.last_frame is None:
        return
    yield stats.last_frame, lag(streamed.finish(None if stats.interrupted or last_frame is None else last_frame()))


def newest_frames(source: LiveSource, every: int = 1, after: int = 0) -> Iterator[tuple[int, np.ndarray]]:
    """The source's newest frame each time one is asked for, at least ``every`` frames after
    the previous one (the first: after frame ``after``); ends with the stream."""
    threshold = after
    while (got := source.newest(after=threshold)) is not None:
        yield got
        threshold = got[0] + every - 1


def track_source(source: str | LiveSource, cfg: Config, detect: Detect | None = None, every: int = 1,
                 stats: LiveStats | None = None, should_stop: Callable[[], bool] = lambda: False,
                 ) -> Iterator[tuple[int, np.ndarray]]:
    """Track a live source (``io.live.is_live``: rtsp://, http(s)://, camera:N, /dev/videoN, or
    an open ``LiveSource``): yields (frame, rows [K, 7] final now) as ``track_frames`` does,
    until the stream ends. The first frame warms the programs up (``warm_up``) and is not
    tracked. detect: default YOLOX-Nano (``mptjax weights import-yolox``; ``frame_detector``)."""
    if detect is None:
        detect = frame_detector(DetectorSpec())
    reader = source if isinstance(source, LiveSource) else LiveSource(source)
    with reader:
        first = reader.newest()
        if first is None:
            return
        warm_up(detect, cfg, first[1])
        yield from track_frames(newest_frames(reader, every, after=first[0]), detect, cfg, stats, reader.arrivals,
                                should_stop, last_frame=lambda: reader.received, frame_rate=reader.frame_rate)


def warm_up(detect: Detect, cfg: Config, image: np.ndarray) -> None:
    """Compile what the loop runs -- the detector on this frame's size, the tracker's steps over
    one and several frames with and without camera motion -- on a frame that is then dropped,
    so that the stream's first seconds are not lost to compilation (rows seconds late)."""
    found = detect(image)
    for _ in track_frames(((n, image) for n in (1, 2, 4)), lambda _: found, cfg, last_frame=lambda: 5):
        pass


def frame_detector(spec: DetectorSpec) -> Detect:
    """A ``Detect`` for one frame at a time: ``spec``'s detector (``detect.load_detector``) at
    batch 1, so that no frame waits for a batch to fill."""
    from mptjax.detect import load_detector

    detector = load_detector(spec.name, tiles=spec.tiles, batch_size=1, weights=spec.weights,
                             input_scale=spec.input_scale)
    return lambda image: detector([image]).tlwh(0)[:2]


def live_run(source: str, cfg: Config, out_dir: Path, spec: DetectorSpec,
             progress: TextIO | None = sys.stderr, command: list[str] | None = None,
             lines: tuple = (), zones: tuple = ()) -> RunRecord:
    """``mptjax track SOURCE`` for a live source, into a claimed ``out_dir``: rows appended to
    OUT/<name>.txt as they become final (complete lines, flushed after every detected frame),
    then OUT/run.json, OUT/summary.json and OUT/config.yaml; returns the run record. Ctrl-C or
    SIGTERM ends it after the current frame (record: "interrupted"); a lost connection
    (``io.live.ConnectionLost``) too, and is raised once the record is written. spec: the
    detector, and ``every``: the fewest frames between two detected ones. lines, zones: the
    counts' (``outputs.counts``): their events appended to OUT/counts.csv as they happen, the
    counts in OUT/counts.json and summary.json at the end."""
    if cfg.linking.enabled:
        warnings.warn("linking is offline (it rewrites finished rows): not applied to a live run", stacklevel=2)
    detect = frame_detector(spec)
    reader, stats = LiveSource(source), LiveStats()
    written, shown, began, ended = [], _LiveProgress(reader, stats, progress), time.perf_counter(), None
    counter = counts.Counter(lines, zones) if lines or zones else None
    with StopOnInterrupt() as stop, LineAppender(Path(out_dir) / f"{reader.name}.txt") as results, \
            _events_file(Path(out_dir), counter) as events:
        try:
            for _, rows in track_source(reader, cfg, detect, spec.every, stats,
                                        should_stop=lambda: stop.requested):
                if len(rows):
                    results.append("".join(mot.result_lines(rows)))
                    written.append(rows)
                    if counter is not None:
                        events.append(counts.event_lines(reader.name, counter.add(rows)))
                shown.update()
        except (ConnectionLost, WriteFailed) as err:    # the rows so far stay; the record says why it ended
            ended = err
    shown.close()
    if ended is None and reader.received == 0 and not stats.interrupted:
        ended = LiveSourceError(f"{source}: the stream ended before a frame could be decoded "
                                f"({reader.unreadable} reads failed)")
    record = _run_record(source, cfg, command or sys.argv, reader, stats, written, time.perf_counter() - began,
                         {"sources": [source], "live": True, "detector": dataclasses.asdict(spec)},
                         None if ended is None else str(ended.strerror if isinstance(ended, WriteFailed) else ended))
    summary = {**run_summary(record), "live": record.live}
    if counter is not None:
        rows = np.concatenate(written) if written else row_ops.empty()
        (name, entry), = record.sequences.items()
        body = {name: counts.summary(rows, lines, zones, entry.frames, reader.frame_rate or 25.0)}
        write_json(Path(out_dir) / "counts.json", {"sequences": body})
        summary["counts"] = {seq: counts.short(c) for seq, c in body.items()}
    write_json(Path(out_dir) / "summary.json", summary)
    write_run_record(out_dir, cfg, record)
    if ended is not None:
        raise ended
    return record


@contextlib.contextmanager
def _events_file(out_dir: Path, counter):
    """OUT/counts.csv, its header written, for the counts' events (nothing without a counter)."""
    if counter is None:
        yield None
        return
    with LineAppender(out_dir / "counts.csv") as events:
        events.append(counts.EVENT_HEADER)
        yield events


def _run_record(source: str, cfg: Config, command, reader: LiveSource, stats: LiveStats, written: list,
                wall: float, spec: dict, ended_by: str | None) -> RunRecord:
    """A live run's record, shaped as an offline run's (``runs.track_run``) plus ``live``."""
    rows = np.concatenate(written) if written else row_ops.empty()
    end = stats.last_frame if stats.interrupted else reader.received
    covered = 0 if stats.first_frame is None else end - stats.first_frame + 1
    name = reader.name
    timing = {"stream_frames": stats.detected, "frames_written": covered, "tracker_s": stats.seconds["track"],
              "tracker_fps": stats.detected / max(stats.seconds["track"], 1e-9),
              "appearance_s": stats.seconds["appearance"], "linking_s": 0.0, "wall_s": wall,
              "camera_motion": {name: stats.motion.result().record()} if stats.motion else {},
              "detection": {name: {"decode": 0.0, "detect": stats.seconds["detect"], "frames": stats.detected}},
              "pipeline_fps": covered / wall}
    return new_record(cfg, command, spec=spec, sequences={name: SequenceEntry(source, (stats.first_frame or 0, end))},
                      output_boxes=cfg.tracker.output_boxes, timing=timing, tracks={name: track_summary(rows)},
                      live=live_record(reader, stats, wall), ended_by=ended_by,
                      interrupted={"after_steps": stats.detected, "detection_stopped": [name]}
                      if stats.interrupted else None)


def live_record(reader: LiveSource, stats: LiveStats, wall: float) -> dict:
    """What summary.json says of a live run: frames received, detected and covered by the
    tracking (from the first detected frame on), rates, the lag of rows (median, 95th
    percentile, max), reconnects, reads that failed (corrupt parts skipped)."""
    lags = np.asarray(stats.lags) if stats.lags else np.zeros(1)
    return {"frames_received": reader.received, "frames_detected": stats.detected,
            "frames_skipped": reader.received - stats.detected,
            "in_fps": round(reader.received / wall, 3), "detected_fps": round(stats.detected / wall, 3),
            "lag_s": {"median": round(float(np.median(lags)), 3), "p95": round(float(np.percentile(lags, 95)), 3),
                      "max": round(float(lags.max()), 3)},
            "reconnects": reader.reconnects, "unreadable": reader.unreadable}


class _LiveProgress:
    """One line, about once a second: frames in and tracked per second, and the lag."""

    def __init__(self, reader: LiveSource, stats: LiveStats, stream: TextIO | None):
        self.reader, self.stats, self.stream = reader, stats, stream
        self.began = self.shown = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    def update(self) -> None:
        now = time.perf_counter()
        if self.stream is None or now - self.shown < 1.0:
            return
        self.shown, spent = now, now - self.began
        lag = f", lag {self.stats.lags[-1]:.2f} s" if self.stats.lags else ""
        line = (f"  live {self.reader.name}: {self.reader.received} frames in ({self.reader.received / spent:.1f}/s), "
                f"{self.stats.detected} detected ({self.stats.detected / spent:.1f}/s){lag}")
        print(f"\r{line}\x1b[K" if self.tty else line, end="" if self.tty else "\n", file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream, flush=True)
