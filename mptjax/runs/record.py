"""Run records: what made a result (config, seed, code version, machine) and what it holds
(tracks, timing), typed (`RunRecord`) and written as run.json + config.yaml, atomically."""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from mptjax import __version__, config
from mptjax.io.atomic import write_json, write_text
from mptjax.io.sequence import SequenceError

METRICS = "metrics.json"   # where a run directory's metrics live (``read_metrics``)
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


def environment() -> dict:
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


@dataclasses.dataclass(frozen=True)
class SequenceEntry:
    """One sequence of a run: its folder (a live run: the source), the frames it tracked
    (first, last) and the video its frames came from, if one was named."""

    dir: str
    frames: tuple[int, int]
    video: str | None = None


@dataclasses.dataclass(frozen=True)
class RunRecord:
    """run.json, typed: built once by the run that writes it (``runs.track_run`` offline,
    ``runs.online.live_run`` live, ``mptjax demo``) and read back by ``read_run``. Fields left
    None are not written; ``timing`` None is the mark a run leaves until it completes."""

    command: tuple[str, ...] = ()
    seed: int | None = None
    config: dict | None = None               # the resolved config (also config.yaml)
    environment: dict | None = None          # versions and machine (``environment()``)
    spec: dict | None = None                 # ``RunSpec.to_record()``; live: sources, live, detector
    sweep: tuple[str, ...] | None = None     # the overrides of the sweep setting this run is
    sequences: dict[str, SequenceEntry] = dataclasses.field(default_factory=dict)
    output_boxes: str | None = None
    outputs: dict | None = None              # what each sink wrote
    timing: dict | None = None
    tracks: dict | None = None               # ``track_summary`` by sequence
    faces: dict | None = None                # IDs restored by face
    live: dict | None = None                 # ``online.live_record``
    scene: dict | None = None                # ``mptjax demo``'s simulated scene
    metrics: dict | None = None              # ``score_tables``, when scored
    interrupted: dict | None = None          # after_steps, detection_stopped (, while)
    ended_by: str | None = None              # why a live run ended early

    @property
    def is_live(self) -> bool:
        return bool((self.spec or {}).get("live"))

    def to_json(self) -> dict:
        out = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "sequences":
                value = {name: {"dir": e.dir, "frames": list(e.frames), "video": e.video} for name, e in value.items()}
            elif isinstance(value, tuple):
                value = list(value)
            if value is not None:
                out[field.name] = value
        return out

    @classmethod
    def from_json(cls, data, where: str = "run.json") -> RunRecord:
        """A run.json's object -> RunRecord; keys it does not know are left out (a newer
        version's), a known one of the wrong shape is one line naming it."""
        if not isinstance(data, dict):
            raise SequenceError(f"{where}: not a run record (a JSON object)")
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        try:
            values["sequences"] = {name: SequenceEntry(e["dir"], (int(e["frames"][0]), int(e["frames"][1])),
                                                       e.get("video"))
                                   for name, e in (values.get("sequences") or {}).items()}
        except (KeyError, TypeError, ValueError, IndexError, AttributeError):
            raise SequenceError(f"{where}: sequences: each needs a dir and frames [first, last]") from None
        for name in ("command", "sweep"):
            if values.get(name) is not None:
                values[name] = tuple(values[name])
        return cls(**values)


def new_record(cfg, command, **fields) -> RunRecord:
    """A record of a run with ``cfg``, started by ``command``, on this machine."""
    return RunRecord(command=tuple(command), seed=cfg.seed, config=config.to_dict(cfg),
                     environment=environment(), **fields)


def write_run_record(out_dir, cfg, record: RunRecord) -> None:
    """Write ``config.yaml`` (the resolved config) and ``run.json`` into ``out_dir``."""
    out_dir = Path(out_dir)
    write_text(out_dir / "config.yaml", config.dump(cfg))
    write_json(out_dir / "run.json", record.to_json())


def read_run(run_dir) -> RunRecord:
    """A run directory's record (run.json), with a clear error when it is not one."""
    path = Path(run_dir) / "run.json"
    try:
        data = json.loads(path.read_text())
    except OSError:
        raise SequenceError(f"{run_dir}: not a run directory (no run.json)") from None
    except json.JSONDecodeError as err:
        raise SequenceError(f"{path}: not valid JSON: {err}") from None
    return RunRecord.from_json(data, str(path))


def read_metrics(run_dir, record: RunRecord | None = None) -> dict | None:
    """A run directory's metrics: RUN/metrics.json (what `track --eval` wrote, or what
    `mptjax eval RUN --json RUN/metrics.json` wrote over it), else run.json's; None if neither."""
    path = Path(run_dir) / METRICS
    if path.is_file():
        try:
            return json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            raise SequenceError(f"{path}: not readable metrics: {err}") from None
    return (record if record is not None else read_run(run_dir)).metrics


def differing_results(run_dir, other_dir, record: RunRecord) -> list[str]:
    """The sequences of ``record`` whose result files differ between the two run directories."""
    return [name for name in record.sequences
            if _bytes(Path(run_dir) / f"{name}.txt") != _bytes(Path(other_dir) / f"{name}.txt")]


def _bytes(path: Path) -> bytes | None:
    return path.read_bytes() if path.is_file() else None


PHASES = ("decode", "detect", "camera_motion", "appearance", "track", "link", "write", "video")


def phase_seconds(timing: dict) -> dict:
    """Where a run's time went, by phase, in seconds (a run record's ``timing``): waiting for
    decoded frames (decoding runs ahead on a thread) and detecting (with a detector), camera
    motion from frames (its downscaling is in decoding),
    the appearance pass, tracking, linking, writing the results and the annotated video."""
    detection = (timing.get("detection") or {}).values()
    seconds = {"decode": sum(d["decode"] for d in detection), "detect": sum(d["detect"] for d in detection),
               "camera_motion": sum(m["seconds"] for m in timing.get("camera_motion", {}).values()
                                    if m["source"] == "frames"),
               "appearance": timing["appearance_s"], "track": timing["tracker_s"],
               "link": timing.get("linking_s", 0.0), "write": timing.get("write_s", 0.0),
               "video": timing.get("video_s", 0.0)}
    return {name: round(seconds[name], 4) for name in PHASES}


def run_summary(record: RunRecord) -> dict:
    """The short JSON summary of a run: tracks and their lengths, the frames written (and
    detected: tracker steps), seconds per phase (``phase_seconds``), frames per second of each
    stage (decode: of its thread's own time, not of the waiting; detect, embed = appearance,
    associate = tracker) and of the whole run, and
    the camera motion of each moving sequence (its source, frames, identity fallbacks, seconds)."""
    t = record.timing
    frames = t.get("frames_written", t["stream_frames"])
    seconds = phase_seconds(t)
    detection = t.get("detection") or {}

    def fps(value):
        return frames / value if value > 0 else None

    return {"tracks": record.tracks, "frames": frames, "frames_detected": t["stream_frames"],
            "seconds": seconds, "frames_per_s": {
                "decode": fps(sum(d.get("decoding", d["decode"]) for d in detection.values()))
                if detection else None,
                "detect": fps(seconds["detect"]) if detection else None,
                "embed": fps(t["appearance_s"]),
                "associate": fps(t["tracker_s"]),
                "pipeline": t.get("pipeline_fps", fps(t["wall_s"])),
            }, "camera_motion": t.get("camera_motion", {})}


def track_summary(rows: np.ndarray) -> dict:
    """Tracks of one sequence's result rows: how many, and their lengths in frames."""
    ids, lengths = np.unique(rows[:, 1], return_counts=True) if len(rows) else (np.zeros(0), np.zeros(0, int))
    if len(ids) == 0:
        return {"tracks": 0, "frames_per_track": None}
    return {"tracks": len(ids), "frames_per_track": {"min": int(lengths.min()), "median": float(np.median(lengths)),
                                                     "max": int(lengths.max())}}
