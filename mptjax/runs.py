"""Run records: what made a result (config, seed, code version, machine), written atomically."""

import dataclasses
import itertools
import json
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np
import yaml

from mptjax import __version__, config
from mptjax.config import ConfigError
from mptjax.distributed import track_groups
from mptjax.eval import evaluate_sequences
from mptjax.eval.evaluate import SequenceInput, crop_frames
from mptjax.io import mot
from mptjax.io.atomic import write_text
from mptjax.io.frames import open_source
from mptjax.pipeline import (
    DetectionFailed,
    SequenceError,
    detected_sequence,
    load_sequence,
    track_sequences,
)

PACKAGES = ("jax", "jaxlib", "flax", "optax", "numpy", "scipy", "opencv-python-headless", "pyyaml")


def _git_commit():
    root = Path(__file__).resolve().parent.parent
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "mptjax"],
                               capture_output=True, text=True, timeout=5, check=False).stdout.strip()
        return out + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def environment():
    """Versions and machine, for the run record."""
    import jax

    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "mptjax": __version__, "git_commit": _git_commit(), "python": sys.version.split()[0],
        "packages": versions, "platform": platform.platform(), "machine": platform.machine(),
        "processor": platform.processor() or None,
        "devices": [str(d) for d in jax.devices()],
        "cpu_affinity": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
    }


def write_json(path, data):
    write_text(path, json.dumps(data, indent=2, sort_keys=False, default=float) + "\n")


def write_run_record(out_dir, cfg, command, **extra):
    """Write ``config.yaml`` (the resolved config) and ``run.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    write_text(out_dir / "config.yaml", config.dump(cfg))
    write_json(out_dir / "run.json", {"command": command, "seed": cfg.seed,
                                      "config": config.to_dict(cfg), "environment": environment(),
                                      **extra})


def frame_span(frames, length):
    """An optional (first, last or None) range -> (first, last) within 1..length."""
    first, last = frames or (1, length)
    return first, length if last is None else min(last, length)


def score_tables(tables, benchmark="auto"):
    """tables: [(name, gt, results, first, last)] -> metrics on frames first..last of each
    (both tables cropped and renumbered so that ``first`` is frame 1)."""
    inputs = [SequenceInput(name, crop_frames(gt, first, last), crop_frames(res, first, last),
                            last - first + 1) for name, gt, res, first, last in tables]
    return evaluate_sequences(inputs, benchmark=benchmark)


@dataclasses.dataclass(frozen=True)
class DetectorSpec:
    """Detect people in the frames instead of reading det.txt (``mptjax track --detector``)."""

    name: str = "yolox"
    tiles: tuple[int, int] | None = None   # (rows, cols) of extra tiles, or None
    every: int = 1                         # detect every n-th frame; boxes in between interpolated
    batch: int = 8
    weights: str | None = None             # yolox: an imported model; faster_rcnn: a trained file
    input_scale: float = 1.0               # yolox: frames scaled by this before detecting


def _detected_sequences(sources, frames, video, spec, out_dir, progress=None):
    """Sequences from a detector run over each source's frames; det files cached in out_dir."""
    from mptjax.detect import load_detector
    from mptjax.detect.run import det_lines

    if spec.every < 1:
        raise SequenceError(f"--detect-every {spec.every}: must be >= 1")
    opened = [open_source(src, video=video) for src in sources]   # bad sources first, then weights
    detector = load_detector(spec.name, tiles=spec.tiles, batch_size=spec.batch, weights=spec.weights,
                             input_scale=spec.input_scale)
    first, last = frames or (1, None)
    seqs, timings = [], {}
    def write_dets(path, d):
        lines = [line for f in np.unique(d.frames) for line in
                 det_lines(int(f), d.tlwh[d.frames == f], d.scores[d.frames == f])]
        write_text(path, "".join(lines))

    for src, source in zip(sources, opened, strict=True):
        timing = {}
        try:
            seq = detected_sequence(source, detector, first, last, spec.every, spec.batch, timing, progress)
        except DetectionFailed as failure:
            if not len(failure.done.frames):
                raise
            kept = Path(out_dir) / f"{source.name}.partial.det.txt"
            write_dets(kept, failure.done)
            raise SequenceError(f"{failure}; the detections made so far are kept in {kept}") from failure
        gt = Path(src) / "gt" / "gt.txt"
        seqs.append(dataclasses.replace(seq, gt_path=gt if gt.is_file() else None))
        write_dets(Path(out_dir) / f"{seq.name}.det.txt", seq.detections)
        timings[seq.name] = {k: timing.get(k, 0.0) for k in ("decode", "detect", "frames")}
        if timing.get("interrupted"):
            timings[seq.name]["interrupted_at_frame"] = timing["last_frame"]
    return seqs, timings


def track_run(seq_dirs, cfg, out_dir, frames=None, score=False, progress=None, devices=None,
              command=None, group_size=None, ray_address=None, video=None, detector=None, faces=False):
    """Track sequence folders and write a run directory.

    All sequences run as one batch of streams, or with ``group_size`` in groups of that
    many, here or on a Ray cluster (``ray_address``, see ``distributed.track_groups``).

    Writes OUT/<sequence>.txt, OUT/config.yaml, OUT/run.json and, with ``score`` and ground
    truth present, OUT/metrics.json (scored from the written files). Returns the run record.
    A run stopped by Ctrl-C writes its partial results and says so in run.json, unscored.
    ``video``: the frames of the one sequence folder given, when it has no ``img1/``.
    ``detector``: a ``DetectorSpec`` to detect people in the frames (sources may then be video
    files and image folders too); OUT/<sequence>.det.txt keeps the detections.
    ``faces``: restore IDs by face after tracking (``appearance.faces``); needs frames.
    """
    out_dir = Path(out_dir)
    if video is not None and len(seq_dirs) != 1:
        raise SequenceError(f"--video names the frames of one sequence; {len(seq_dirs)} were given")
    detection_timing = None
    if detector is None:
        seqs = [load_sequence(d, frames, video=video) for d in seq_dirs]
    else:
        seqs, detection_timing = _detected_sequences(seq_dirs, frames, video, detector, out_dir, progress)
    names = [s.name for s in seqs]
    if len(set(names)) != len(names):
        raise SequenceError(f"two sequences share a name: {names}")
    start = time.perf_counter()
    if group_size is not None or ray_address:
        results, timing = track_groups(seqs, cfg, group_size, ray_address)
    else:
        results, timing = track_sequences(seqs, cfg, progress=progress, devices=devices)
    face_record = _restore_by_faces(seqs, results) if faces else None
    wall = time.perf_counter() - start
    for seq in seqs:
        mot.write_results(out_dir / f"{seq.name}.txt", results[seq.name])
    record = {"sequences": {s.name: {"dir": str(Path(d).resolve()),
                                     "frames": [s.first_frame, s.last_frame],
                                     "video": str(Path(video).resolve()) if video else None}
                            for s, d in zip(seqs, seq_dirs)},
              "frames": list(frames) if frames else None,
              "group_size": group_size, "ray_address": ray_address,
              "output_boxes": cfg.tracker.output_boxes,
              "timing": {"stream_frames": timing.frames, "tracker_s": timing.tracker_s,
                         "tracker_fps": timing.fps, "appearance_s": timing.appearance_s,
                         "wall_s": wall}}
    if detector is not None:
        record["detector"] = dataclasses.asdict(detector)
        record["timing"]["detection"] = detection_timing
        record["timing"]["pipeline_fps"] = sum(s.num_frames for s in seqs) / (
            wall + sum(t["decode"] + t["detect"] for t in detection_timing.values()))
    record["tracks"] = {s.name: track_summary(results[s.name]) for s in seqs}
    write_json(out_dir / "summary.json", run_summary(record))
    if face_record is not None:
        record["faces"] = face_record
    stopped_detecting = [n for n, t in (detection_timing or {}).items() if "interrupted_at_frame" in t]
    if timing.interrupted or stopped_detecting:
        # Partial results: valid files up to the last full step, never scored as complete.
        record["interrupted"] = {"after_steps": timing.steps, "detection_stopped": stopped_detecting}
        score = False
    scored = [(s.name, mot.read_ground_truth(s.gt_path),
               mot.read_results(out_dir / f"{s.name}.txt"), s.first_frame, s.last_frame)
              for s in seqs if score and s.gt_path is not None]
    if scored:
        record["metrics"] = score_tables(scored)
        write_json(out_dir / "metrics.json", record["metrics"])
    write_run_record(out_dir, cfg, command or sys.argv, **record)
    return record


def _restore_by_faces(seqs, results):
    """Face-assisted ID restoration on every sequence (in place); what was found and done."""
    from mptjax.appearance.faces import FaceFinder, restore_ids, track_faces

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


def run_summary(record):
    """The short JSON summary of a run: tracks and their lengths, and frames per second of each
    stage (decode, detect, embed = appearance, associate = tracker) and of the whole run."""
    t = record["timing"]
    frames = t["stream_frames"]
    detection = t.get("detection") or {}

    def fps(seconds):
        return frames / seconds if seconds > 0 else None

    return {"tracks": record["tracks"], "frames": frames, "frames_per_s": {
        "decode": fps(sum(d["decode"] for d in detection.values())) if detection else None,
        "detect": fps(sum(d["detect"] for d in detection.values())) if detection else None,
        "embed": fps(t["appearance_s"]),
        "associate": fps(t["tracker_s"]),
        "pipeline": t.get("pipeline_fps", fps(t["wall_s"])),
    }}


def track_summary(rows):
    """Tracks of one sequence's result rows: how many, and their lengths in frames."""
    ids, lengths = np.unique(rows[:, 1], return_counts=True) if len(rows) else (np.zeros(0), np.zeros(0, int))
    if len(ids) == 0:
        return {"tracks": 0, "frames_per_track": None}
    return {"tracks": len(ids), "frames_per_track": {"min": int(lengths.min()), "median": float(np.median(lengths)),
                                                     "max": int(lengths.max())}}


def read_run(run_dir):
    """A run directory's record (run.json), with a clear error when it is not one."""
    path = Path(run_dir) / "run.json"
    try:
        return json.loads(path.read_text())
    except OSError:
        raise SequenceError(f"{run_dir}: not a run directory (no run.json)") from None
    except json.JSONDecodeError as err:
        raise SequenceError(f"{path}: not valid JSON: {err}") from None


def rerun(run_dir, out_dir, progress=None):
    """Track a run directory's sequences again with its resolved config, into ``out_dir``.

    Returns (old record, new record).
    """
    old = read_run(run_dir)
    cfg = config.load(Path(run_dir) / "config.yaml")
    seq_dirs = [v["dir"] for v in old["sequences"].values()]
    videos = [v.get("video") for v in old["sequences"].values()]
    frames = tuple(old["frames"]) if old.get("frames") else None
    detector = None
    if old.get("detector"):
        spec = dict(old["detector"], tiles=tuple(old["detector"]["tiles"]) if old["detector"]["tiles"] else None)
        detector = DetectorSpec(**spec)
    new = track_run(seq_dirs, cfg, out_dir, frames, score="metrics" in old, progress=progress,
                    command=sys.argv, video=videos[0] if len(videos) == 1 else None, detector=detector)
    return old, new


def grid(items):
    """['key=v1,v2', ...] -> list of override lists, one per combination (values as YAML)."""
    keys, values = [], []
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not raw:
            raise ConfigError(f"--grid {item!r}: expected KEY=V1,V2,...")
        keys.append(key.strip())
        values.append([yaml.safe_load(v) for v in raw.split(",")])
    return [[f"{k}={_yaml_scalar(v)}" for k, v in zip(keys, combo)]
            for combo in itertools.product(*values)]


def _yaml_scalar(value):
    """A value as YAML text that ``--set`` parses back to it (e.g. .inf, true, 'a b')."""
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
