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
from mptjax.io.live import LiveSource, LiveSourceError
from mptjax.outputs import counts, sinks
from mptjax.runs import cameras
from mptjax.runs.detection import DetectorSpec
from mptjax.runs.record import RunRecord, SequenceEntry, new_record, run_summary, track_summary, write_run_record
from mptjax.runs.stream import Frame, LiveStats, StreamTracker

Detect = cameras.Detect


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
    streamed = StreamTracker(cfg, [frame_rate], None if stats is None else [stats])
    stats = streamed.stats[0]
    lag = cameras.Lags(arrivals, stats) if arrivals is not None else (lambda rows: rows)

    for number, image in frames:
        began = time.perf_counter()
        tlwh, scores = detect(image)
        stats.add("detect", began)
        yield number, lag(streamed.step([Frame(number, tlwh, scores, image)])[0])
        if should_stop():
            stats.interrupted = True
            break
    if stats.last_frame is None:
        return
    yield stats.last_frame, lag(streamed.finish([None if stats.interrupted or last_frame is None else last_frame()])[0])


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
    """``cameras.warm_up`` for one source."""
    cameras.warm_up([detect], cfg, [image])


def frame_detector(spec: DetectorSpec) -> Detect:
    """A ``Detect`` for one frame at a time: ``spec``'s detector (``detect.load_detector``) at
    batch 1, so that no frame waits for a batch to fill."""
    return frame_detectors(spec, 1)[0]


def frame_detectors(spec: DetectorSpec, count: int) -> list[Detect]:
    """``count`` of them on one loaded detector, each source its own scene (``--input-scale
    auto`` chooses per source)."""
    from mptjax.detect import load_detector
    from mptjax.detect.scene_scale import SceneScale

    detector = load_detector(spec.name, tiles=spec.tiles, batch_size=1, weights=spec.weights,
                             input_scale=spec.input_scale)
    scenes = [detector.for_scene() if isinstance(detector, SceneScale) else detector for _ in range(count)]
    return [lambda image, d=d: d([image]).tlwh(0)[:2] for d in scenes]


def unique_names(names: list[str]) -> list[str]:
    """Names made unique in order: a repeat gets -2, -3, ... (``cam``, ``cam-2``)."""
    out, seen = [], set()
    for name in names:
        candidate, k = name, 1
        while candidate in seen:
            k += 1
            candidate = f"{name}-{k}"
        seen.add(candidate)
        out.append(candidate)
    return out


def live_run(sources: list[str], cfg: Config, out_dir: Path, spec: DetectorSpec,
             progress: TextIO | None = sys.stderr, command: list[str] | None = None,
             lines: tuple = (), zones: tuple = (), names: list[str] | None = None) -> RunRecord:
    """``mptjax track SOURCE...`` for live sources, every one in one batched step
    (``cameras.CameraLoop``), into a claimed ``out_dir``: each source's rows appended to
    OUT/<name>.txt as they become final (complete lines, flushed after every round; ``names``,
    or each source's ``io.live.live_name``, made unique), then OUT/run.json, OUT/summary.json and
    OUT/config.yaml; returns the run record. Ctrl-C or SIGTERM ends it after the current round
    (record: "interrupted"). A source whose connection is lost ends alone, the others go on; the
    first such ``ConnectionLost`` is raised once the record is written. spec: the detector, and
    ``every``: the fewest frames between two detected ones of a source. lines, zones: the
    counts' (``outputs.counts``): their events appended to OUT/counts.csv as they happen, the
    counts in OUT/counts.json and summary.json at the end."""
    if cfg.linking.enabled:
        warnings.warn("linking is offline (it rewrites finished rows): not applied to a live run", stacklevel=2)
    if names is not None and len(names) != len(sources):
        raise LiveSourceError(f"--name: {len(names)} names for {len(sources)} sources; give one per source")
    with contextlib.ExitStack() as opened:
        readers = [opened.enter_context(LiveSource(source)) for source in sources]
        named = unique_names(names or [r.name for r in readers])
        detects = frame_detectors(spec, len(readers))
        loop = cameras.CameraLoop(readers, detects, cfg, spec.every)
        firsts = loop.first_frames()        # they warm the programs up for the same S streams as the rounds
        if any(f is not None for f in firsts):
            stand_in = next(f for f in firsts if f is not None)     # for a source without a frame
            cameras.warm_up(detects, cfg, [stand_in if f is None else f for f in firsts])
        return _live_rounds(loop, spec, sources, named, cfg, Path(out_dir), progress, command, lines, zones)


def _live_rounds(loop: cameras.CameraLoop, spec: DetectorSpec, sources, names, cfg, out_dir: Path, progress,
                 command, lines, zones) -> RunRecord:
    """``live_run``'s rounds, files and record (its docstring)."""
    readers, stats = loop.readers, loop.stats
    counters = [counts.Counter(lines, zones) for _ in readers] if lines or zones else None
    written, ended = [[] for _ in readers], None
    shown, began = _LiveProgress(names, readers, stats, progress), time.perf_counter()
    with contextlib.ExitStack() as files, StopOnInterrupt() as stop:
        results = [files.enter_context(LineAppender(out_dir / f"{name}.txt")) for name in names]
        events = files.enter_context(_events_file(out_dir, counters is not None))
        try:
            for per_source in loop.rounds(should_stop=lambda: stop.requested):
                for s, rows in enumerate(per_source):
                    if len(rows):
                        results[s].append("".join(mot.result_lines(rows)))
                        written[s].append(rows)
                        if counters is not None:
                            events.append(counts.event_lines(names[s], counters[s].add(rows)))
                shown.update()
        except WriteFailed as err:          # the rows so far stay; the record says why it ended
            ended = err
    shown.close()
    why = [str(ended.strerror) if ended is not None else _why_ended(r, st, lost)
           for r, st, lost in zip(readers, stats, loop.lost)]
    results = {n: np.concatenate(w) if w else row_ops.empty() for n, w in zip(names, written)}
    record = _run_record(sources, names, cfg, command or sys.argv, readers, stats, results,
                         time.perf_counter() - began, {"sources": list(sources), "live": True,
                                                       "detector": dataclasses.asdict(spec)}, why)
    summary = {**run_summary(record), "live": record.live}
    if counters is not None:            # counts.csv has its events already: counts.json and the summary
        run = sinks.RunResults(out_dir, results, {n: record.sequences[n].frames for n in names})
        rates = {n: r.frame_rate or 25.0 for n, r in zip(names, readers)}
        summary["counts"] = sinks.Counts(lines, zones, rates, events_written=True).write(run)["sequences"]
    write_json(out_dir / "summary.json", summary)
    write_run_record(out_dir, cfg, record)
    if ended is not None:
        raise ended
    if not any(r.received for r in readers) and not stats[0].interrupted:
        raise LiveSourceError(why[0])
    lost = next((err for err in loop.lost if err is not None), None)
    if lost is not None:
        raise lost
    return record


def _why_ended(reader: LiveSource, stats: LiveStats, lost) -> str | None:
    """Why a source ended early (no frame decoded, its connection lost), or None."""
    if reader.received == 0 and not stats.interrupted:
        return f"{reader.source}: the stream ended before a frame could be decoded ({reader.unreadable} reads failed)"
    return None if lost is None else str(lost)


@contextlib.contextmanager
def _events_file(out_dir: Path, wanted: bool):
    """OUT/counts.csv, its header written, for the counts' events (None when not ``wanted``)."""
    if not wanted:
        yield None
        return
    with LineAppender(out_dir / "counts.csv") as events:
        events.append(counts.EVENT_HEADER)
        yield events


def _run_record(sources, names, cfg: Config, command, readers, stats, results: dict, wall: float, spec: dict,
                why: list) -> RunRecord:
    """A live run's record, shaped as an offline run's (``runs.track_run``) plus ``live``: each
    source's frames received, detected and the lag (``live_record``), by name."""
    ends = [st.last_frame if st.interrupted else r.received for r, st in zip(readers, stats)]
    covered = [0 if st.first_frame is None else end - st.first_frame + 1 for st, end in zip(stats, ends)]
    total = lambda phase: sum(st.seconds[phase] for st in stats)   # noqa: E731
    detected = sum(st.detected for st in stats)
    timing = {"stream_frames": detected, "frames_written": sum(covered), "tracker_s": total("track"),
              "tracker_fps": detected / max(total("track"), 1e-9), "appearance_s": total("appearance"),
              "linking_s": 0.0, "wall_s": wall,
              "camera_motion": {n: st.motion.result().record() for n, st in zip(names, stats) if st.motion},
              "detection": {n: {"decode": 0.0, "detect": st.seconds["detect"], "frames": st.detected}
                            for n, st in zip(names, stats)},
              "pipeline_fps": sum(covered) / wall}
    stopped = [n for n, st in zip(names, stats) if st.interrupted]
    reasons = [f"{n}: {w}" if len(names) > 1 else w for n, w in zip(names, why) if w is not None]
    return new_record(cfg, command, spec=spec,
                      sequences={n: SequenceEntry(src, (st.first_frame or 0, end))
                                 for n, src, st, end in zip(names, sources, stats, ends)},
                      output_boxes=cfg.tracker.output_boxes, timing=timing,
                      tracks={n: track_summary(results[n]) for n in names},
                      live={n: live_record(r, st, wall) for n, r, st in zip(names, readers, stats)},
                      ended_by="; ".join(reasons) or None,
                      interrupted={"after_steps": detected, "detection_stopped": stopped} if stopped else None)


def live_record(reader: LiveSource, stats: LiveStats, wall: float) -> dict:
    """What summary.json says of a live source: frames received, detected and covered by the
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
    """One line, about once a second: frames in and tracked per second, and the lag (of all
    the sources together; the largest of their last lags)."""

    def __init__(self, names, readers, stats, stream: TextIO | None):
        self.names, self.readers, self.stats, self.stream = names, readers, stats, stream
        self.began = self.shown = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    def update(self) -> None:
        now = time.perf_counter()
        if self.stream is None or now - self.shown < 1.0:
            return
        self.shown, spent = now, now - self.began
        received, detected = sum(r.received for r in self.readers), sum(st.detected for st in self.stats)
        lags = [st.lags[-1] for st in self.stats if st.lags]
        lag = f", lag {max(lags):.2f} s" if lags else ""
        what = self.names[0] if len(self.names) == 1 else f"{len(self.names)} sources"
        line = (f"  live {what}: {received} frames in ({received / spent:.1f}/s), "
                f"{detected} detected ({detected / spent:.1f}/s){lag}")
        print(f"\r{line}\x1b[K" if self.tty else line, end="" if self.tty else "\n", file=self.stream, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=self.stream, flush=True)
