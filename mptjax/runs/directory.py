"""Run directories: ``RunSpec`` (what to track and how), ``track_run`` (track, write, score),
``rerun`` (the same run again, from its record) and ``sweep`` (a grid of configs)."""

from __future__ import annotations

import dataclasses
import sys
import time
import warnings
from pathlib import Path
from typing import TextIO

from mptjax import config
from mptjax.appearance.faces import restore_sequences
from mptjax.config import Config
from mptjax.eval import score_tables
from mptjax.io import mot
from mptjax.io.atomic import WriteFailed, write_json
from mptjax.io.camera_motion import CameraMotionParams
from mptjax.io.rundir import RUN_FILES, claim
from mptjax.io.sequence import MotSequence, SequenceError, load_sequence
from mptjax.outputs import sinks
from mptjax.runs.batch import Timing, track_sequences
from mptjax.runs.detection import DetectorSpec, detected_sequences
from mptjax.runs.groups import track_groups
from mptjax.runs.record import (
    METRICS,
    RunRecord,
    SequenceEntry,
    differing_results,
    new_record,
    read_metrics,
    read_run,
    run_summary,
    track_summary,
    write_run_record,
)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """Everything but the config that decides what a run tracks and how; run.json's "spec"."""

    sources: tuple[str, ...]                 # sequence folders (or, with a detector, videos and image folders)
    frames: tuple[int, int | None] | None = None   # only frames FIRST-LAST (LAST None: to the end)
    video: str | None = None                 # the frames of the one sequence folder, when it has no img1/
    detector: DetectorSpec | None = None     # detect in the frames instead of reading det.txt
    faces: bool = False                      # restore IDs by face after tracking
    group_size: int | None = None            # streams per group (None: all in one batch)
    ray_address: str | None = None           # run the groups on this Ray cluster
    shard: bool = False                      # shard the streams over all local JAX devices
    score: bool = False                      # score where ground truth exists (metrics.json)
    exports: tuple[str, ...] = ()            # formats beside the MOT files (``sinks.FORMATS``)

    def __post_init__(self):
        if self.video is not None and len(self.sources) != 1:
            raise SequenceError(f"--video names the frames of one sequence; {len(self.sources)} were given")
        unknown = [name for name in self.exports if name not in sinks.FORMATS]
        if unknown:
            raise SequenceError(f"--export {unknown[0]}: no such format; choose from {', '.join(sinks.FORMATS)}")

    def to_record(self) -> dict:
        """JSON-ready, with sources and video as absolute paths (a rerun may start elsewhere)."""
        record = dataclasses.asdict(self)
        record["sources"] = [str(Path(s).resolve()) for s in self.sources]
        record["video"] = str(Path(self.video).resolve()) if self.video else None
        return record

    @classmethod
    def from_record(cls, spec: dict) -> RunSpec:
        """A run record's spec (``to_record``'s) -> RunSpec."""
        frames, detector = spec.get("frames"), spec.get("detector")
        return cls(**dict(spec, sources=tuple(spec["sources"]), frames=tuple(frames) if frames else None,
                          detector=DetectorSpec.from_record(detector) if detector else None,
                          exports=tuple(spec.get("exports", ()))))


def load_sequences(spec: RunSpec, out_dir: Path | None, progress: TextIO | None = None,
                   camera_motion: CameraMotionParams | None = None) -> tuple[list[MotSequence], dict | None]:
    """The spec's sequences, read or detected (a detector's detections are kept in out_dir;
    camera_motion: the config's section, for the detection pass to estimate it as it decodes);
    -> (sequences, each one's ``runs.detection.DetectionTiming`` by name, or None)."""
    if spec.detector is None:
        seqs, detection_timing = [load_sequence(d, spec.frames, video=spec.video) for d in spec.sources], None
    else:
        seqs, detection_timing = detected_sequences(spec.sources, spec.frames, spec.video, spec.detector,
                                                    out_dir, progress, camera_motion)
    names = [s.name for s in seqs]
    if len(set(names)) != len(names):
        raise SequenceError(f"two sequences share a name: {names}")
    return seqs, detection_timing


def every_nth(step: int) -> str:
    """'every frame', 'every 2nd frame', 'every 3rd frame', 'every 11th frame'."""
    if step == 1:
        return "every frame"
    suffix = "th" if 11 <= step % 100 <= 13 else {1: "st", 2: "nd", 3: "rd"}.get(step % 10, "th")
    return f"every {step}{suffix} frame"


def warn_if_nothing_to_track(seqs, cfg: Config) -> None:
    """One line for a sequence without detections, or whose detections the score thresholds
    keep from starting tracks, or all of zero size, or with fewer detected frames than it takes
    to confirm a track: still a valid run, but one whose results would say nothing."""
    for s in seqs:
        detected = -(-s.num_frames // s.frame_step)
        if detected < cfg.tracker.n_init:
            warnings.warn(f"{s.name}: detecting {every_nth(s.frame_step)} of {s.num_frames} detects only "
                          f"{detected}, fewer than tracker.n_init ({cfg.tracker.n_init}): no track can be "
                          "confirmed, the results will be empty", stacklevel=2)
        d = s.detections
        in_range = (d.frames >= s.first_frame) & (d.frames <= s.last_frame)
        scores = d.scores[in_range]
        # BYTE's low-score ones and those below the birth threshold never start a track
        births_from = cfg.detections.births_from
        starts, key = ((cfg.detections.min_confidence, "min_confidence") if births_from is None else
                       (births_from, "birth_confidence"))
        if not len(scores):
            warnings.warn(f"{s.name}: no detections in frames {s.first_frame}-{s.last_frame}: "
                          "nothing to track", stacklevel=2)
        elif scores.max() < starts:
            warnings.warn(f"{s.name}: none of its {len(scores)} detections scores >= {starts:g} (the highest: "
                          f"{scores.max():g}): no track can start, nothing to track; see detections.{key}",
                          stacklevel=2)
        elif not (d.tlwh[in_range, 2:4] > 0).all(axis=1).any():
            warnings.warn(f"{s.name}: all its {len(scores)} detections have zero width or height: they overlap "
                          "nothing, so no track can be kept by IoU; the results will be (nearly) empty", stacklevel=2)


def _track(seqs, cfg: Config, spec: RunSpec, progress) -> tuple[dict, Timing]:
    """Track as the spec says: one batch here, or in groups here or on a Ray cluster."""
    if spec.group_size is not None or spec.ray_address:
        return track_groups(seqs, cfg, spec.group_size, spec.ray_address)
    import jax

    devices = jax.local_devices() if spec.shard else None
    return track_sequences(seqs, cfg, progress=progress, devices=devices)


def track_run(spec: RunSpec, cfg: Config, out_dir: Path | str, progress: TextIO | None = None,
              command: list[str] | None = None, overwrite: bool = False,
              tracked: Tracked | None = None, sweep: list[str] | None = None) -> RunRecord:
    """Track ``spec``'s sources with ``cfg`` and write a run directory; returns its record.

    Writes OUT/<sequence>.txt, OUT/config.yaml, OUT/run.json, OUT/summary.json and, with
    ``spec.score`` and ground truth present, OUT/metrics.json (scored from the written files).
    With a detector, OUT/<sequence>.det.txt keeps the detections. A run stopped by Ctrl-C
    writes its partial results and says so in run.json, unscored. OUT is held for the run
    (``io.rundir.claim``): a folder with another run's results is refused unless
    ``overwrite``, which removes exactly that run's files first. tracked: this run's results when
    they were tracked already, in a batch with other settings (``sweep``); they are then written.
    sweep: the overrides of the sweep setting this run is (kept in its record).
    """
    with claim(out_dir, overwrite):
        try:
            return _write_run(spec, cfg, Path(out_dir), progress, command, tracked,
                              tuple(sweep) if sweep is not None else None)
        except WriteFailed as err:
            removed = _remove_run_files(Path(out_dir))
            said = f"; the run's {removed} file(s) written before were removed, so that no incomplete " \
                "run looks complete (detections kept)" if removed else ""
            raise WriteFailed(err.errno, f"{err.strerror}{said}") from None


def _remove_run_files(out_dir: Path) -> int:
    """Remove what a run writes after tracking (results, summary, metrics, record) from out_dir,
    which holds this run's files only (``claim``); -> how many. Kept: OUT/<name>.det.txt."""
    names = set(RUN_FILES)
    doomed = [p for p in out_dir.iterdir() if p.is_file() and (p.name in names or (
        p.suffix == ".txt" and not p.name.endswith(".det.txt")))]
    for path in doomed:
        path.unlink(missing_ok=True)
    return len(doomed)


@dataclasses.dataclass(frozen=True)
class Tracked:
    """A run's tracking done ahead: its sequences, their results, and the time it took."""

    sequences: list[MotSequence]
    results: dict            # {name: rows [N, 7]}
    timing: Timing
    wall_s: float
    batch_streams: int       # the streams of the batch it was tracked in (timing is the batch's)


def _write_run(spec, cfg, out_dir, progress, command, tracked=None, sweep=None) -> RunRecord:
    if tracked is None:
        seqs, detection_timing = load_sequences(spec, out_dir, progress, cfg.camera_motion)
        warn_if_nothing_to_track(seqs, cfg)
        start = time.perf_counter()
        results, timing = _track(seqs, cfg, spec, progress)
        wall = time.perf_counter() - start
    else:
        seqs, results, timing, wall = tracked.sequences, tracked.results, tracked.timing, tracked.wall_s
        detection_timing = None
    start = time.perf_counter()
    face_record = restore_sequences(seqs, results) if spec.faces else None
    wall += time.perf_counter() - start
    video = str(Path(spec.video).resolve()) if spec.video else None
    record = new_record(cfg, command or sys.argv, spec=spec.to_record(), sweep=sweep,
                        sequences={s.name: SequenceEntry(str(Path(d).resolve()), (s.first_frame, s.last_frame), video)
                                   for s, d in zip(seqs, spec.sources)},
                        output_boxes=cfg.tracker.output_boxes)
    stopped_detecting = [n for n, t in (detection_timing or {}).items() if t.interrupted]
    # The folder is marked as this run's before its first result is written, and the mark says
    # "incomplete" until the record below replaces it: a run stopped while writing or scoring
    # (Ctrl-C there is not deferred) is never taken for a complete one, nor written over unasked.
    write_run_record(out_dir, cfg, dataclasses.replace(record, interrupted={
        "after_steps": timing.steps, "detection_stopped": stopped_detecting, "while": "writing or scoring"}))
    start = time.perf_counter()
    run = sinks.RunResults(out_dir, {s.name: results[s.name] for s in seqs},
                           {s.name: (s.first_frame, s.last_frame) for s in seqs})
    outputs = sinks.write_all([sinks.MotFiles(), *(sinks.FORMATS[name]() for name in spec.exports)], run)
    timing_record = {**_timing_record(timing, wall, seqs, detection_timing), "write_s": time.perf_counter() - start}
    if tracked is not None:
        timing_record["batch_streams"] = tracked.batch_streams
    record = dataclasses.replace(record, outputs=outputs, timing=timing_record, faces=face_record,
                                 tracks={s.name: track_summary(results[s.name]) for s in seqs})
    write_json(out_dir / "summary.json", run_summary(record))
    if timing.interrupted or stopped_detecting:
        # Partial results: valid files up to the last full step, never scored as complete.
        record = dataclasses.replace(record, interrupted={"after_steps": timing.steps,
                                                          "detection_stopped": stopped_detecting})
    elif spec.score:
        scored = [(s.name, mot.read_ground_truth(s.gt_path), mot.read_results(out_dir / f"{s.name}.txt"),
                   s.first_frame, s.last_frame) for s in seqs if s.gt_path is not None]
        if scored:
            record = dataclasses.replace(record, metrics=score_tables(scored))
            write_json(out_dir / METRICS, record.metrics)
    write_run_record(out_dir, cfg, record)
    return record


def _timing_record(timing: Timing, wall: float, seqs, detection_timing) -> dict:
    written = sum(s.num_frames for s in seqs)
    out = {"stream_frames": timing.frames, "frames_written": written,
           "tracker_s": timing.tracker_s, "tracker_fps": timing.fps, "appearance_s": timing.appearance_s,
           "linking_s": timing.linking_s, "wall_s": wall, "camera_motion": timing.camera_motion}
    if detection_timing is not None:
        out["detection"] = {name: t.record() for name, t in detection_timing.items()}
        out["pipeline_fps"] = written / (
            wall + sum(t.decode + t.detect for t in detection_timing.values()))
    return out


@dataclasses.dataclass(frozen=True)
class Rerun:
    """What a rerun found: the metrics of both runs (None where the old run has none) and the
    sequences whose result files differ."""

    old_metrics: dict | None
    new_metrics: dict | None
    differing_results: list[str]

    @property
    def scored(self) -> bool:
        """Both runs have metrics (the new one has none where no ground truth lies beside its
        sequences, e.g. an old run scored afterwards with `mptjax eval RUN --gt ROOT --json`)."""
        return self.old_metrics is not None and self.new_metrics is not None

    @property
    def same(self) -> bool:
        """Identical metrics where both runs have them (every metric the old run has, as a newer
        scorer may add some), else identical result files."""
        if self.scored:
            return all(name in self.new_metrics and all(self.new_metrics[name].get(k) == v for k, v in m.items())
                       for name, m in self.old_metrics.items())
        return not self.differing_results


def rerun(run_dir: Path | str, out_dir: Path | str, progress: TextIO | None = None,
          overwrite: bool = False) -> Rerun:
    """Track a run directory's sources again as they ran (its spec) with its resolved config,
    into ``out_dir``, and compare: the metrics (RUN/metrics.json) when it has them, the result
    files always."""
    old = read_run(run_dir)
    if Path(out_dir).exists() and Path(out_dir).resolve() == Path(run_dir).resolve():
        raise SequenceError(f"--out {out_dir}: is the run being rerun; a rerun is compared with it, so it "
                            "must not replace it: choose another --out")
    if old.is_live:
        raise SequenceError(f"{run_dir}: a live run ({old.spec['sources'][0]}) cannot be rerun: its frames "
                            "were not kept (record the stream to a file and track that)")
    if old.interrupted is not None:   # its partial results are no run's whole result: nothing to reproduce
        stopped = old.interrupted
        when = f"while {stopped['while']}" if "while" in stopped else f"after {stopped['after_steps']} frames"
        raise SequenceError(f"{run_dir}: this run was interrupted ({when}); its results are partial, so a rerun "
                            "cannot reproduce them: track its sources again with mptjax track")
    cfg = config.load(Path(run_dir) / "config.yaml")
    spec = RunSpec.from_record(old.spec)
    old_metrics = read_metrics(run_dir, old)
    new = track_run(dataclasses.replace(spec, score=spec.score or old_metrics is not None), cfg, out_dir,
                    progress=progress, command=sys.argv, overwrite=overwrite)
    return Rerun(old_metrics, new.metrics, differing_results(run_dir, out_dir, old))


