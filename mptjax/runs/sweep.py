"""`mptjax sweep`: one run per combination of a grid of config values, batched where the
settings can share a batch of streams (``config.shared_part``), each with its own run directory."""

from __future__ import annotations

import dataclasses
import itertools
import time
from pathlib import Path
from typing import TextIO

import yaml

from mptjax import config
from mptjax.appearance.prepass import appearance_inputs, from_frames
from mptjax.config import Config, ConfigError
from mptjax.io.atomic import write_json
from mptjax.io.sequence import SequenceError
from mptjax.runs.batch import track_sequences
from mptjax.runs.directory import RunSpec, Tracked, load_sequences, track_run, warn_if_nothing_to_track
from mptjax.schema import override_value


def grid(items: list[str]) -> list[list[str]]:
    """['key=v1,v2', ...] -> list of override lists, one per combination (values as YAML)."""
    keys, values = [], []
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not raw:
            raise ConfigError(f"--grid {item!r}: expected KEY=V1,V2,...")
        if key.strip() in keys:
            raise ConfigError(f"--grid {key.strip()} is given twice: give its values once, "
                              f"e.g. --grid {key.strip()}=V1,V2,V3")
        keys.append(key.strip())
        values.append([override_value(item, v) for v in raw.split(",")])
    return [[f"{k}={yaml_scalar(v)}" for k, v in zip(keys, combo)]
            for combo in itertools.product(*values)]


def yaml_scalar(value):
    """A value as YAML text that ``--set`` parses back to it (e.g. .inf, true, 'a b')."""
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def sweep_run_name(k: int, overrides: list[str]) -> str:
    """The run directory of the k-th grid setting: `003_max_age-15_n_init-2` (safe characters)."""
    name = f"{k:03d}_" + "_".join(key.rsplit(".", 1)[-1] + "-" + value
                                  for key, _, value in (o.partition("=") for o in overrides))
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def sweep(spec: RunSpec, config_path: Path | None, overrides: list[str], grid_items: list[str],
          out_dir: Path | str, progress: TextIO | None = None, overwrite: bool = False) -> list[dict]:
    """Track and score ``spec`` once per combination of ``grid_items`` (on top of the config
    file and overrides), into OUT/<k>_<values>/; writes OUT/sweep.json and returns its rows:
    [{"overrides", "metrics" (combined), "tracker_fps"}]."""
    spec = dataclasses.replace(spec, score=True)
    combos, rows = grid(grid_items), []
    cfgs = [config.load(config_path, overrides + combo) for combo in combos]   # every one valid first
    tracked = [None] * len(cfgs)                                 # None: tracked as a run of its own
    for batch in batches(spec, cfgs):
        for k, done in zip(batch, track_settings(spec, [cfgs[k] for k in batch], progress), strict=True):
            tracked[k] = done
    for k, (combo, cfg) in enumerate(zip(combos, cfgs)):
        record = track_run(spec, cfg, Path(out_dir) / sweep_run_name(k, combo), overwrite=overwrite,
                           tracked=tracked[k], sweep=combo)
        if record.metrics is None:
            raise SequenceError("sweep needs ground truth (SEQ_DIR/gt/gt.txt) to score")
        rows.append({"overrides": combo, "metrics": record.metrics["COMBINED"],
                     "tracker_fps": record.timing["tracker_fps"]})
        if progress is not None:
            print(f"[{k + 1}/{len(combos)}] {' '.join(combo)}", file=progress)
    write_json(Path(out_dir) / "sweep.json", rows)
    return rows


# A sweep's batch holds at most this many streams (settings x sequences); a larger grid runs as
# several batches. Near S = 1024 the 2-core CPU reaches its best throughput, and the process
# needs ~1.3 GB there (docs/performance.md, "Batched streams").
SWEEP_BATCH_STREAMS = 1024


def batches(spec: RunSpec, cfgs: list[Config]) -> list[list[int]]:
    """The sweep's batches, as lists of indices into cfgs: settings that can share one batch
    (``config.shared_part``: they differ only in detections, life-cycle limits, association
    numbers, linking; with appearance from the frames their detections sections agree too, as
    appearance is computed once per batch), at most ``SWEEP_BATCH_STREAMS`` streams each. A
    setting in no batch runs on its own: one alone, or every one where sequences come from a
    detector (each run directory keeps its detections) or the spec runs in several processes."""
    if spec.detector is not None or spec.group_size is not None or spec.ray_address or spec.shard:
        return []
    groups = {}
    for k, c in enumerate(cfgs):
        groups.setdefault((config.shared_part(c), c.detections if from_frames(c) else None), []).append(k)
    size = max(SWEEP_BATCH_STREAMS // max(len(spec.sources), 1), 1)
    parts = [group[i:i + size] for group in groups.values() for i in range(0, len(group), size)]
    return [part for part in parts if len(part) > 1]


def track_settings(spec: RunSpec, cfgs: list[Config], progress: TextIO | None) -> list[Tracked]:
    """Every (setting, sequence) pair as one stream of one batch; each setting's ``Tracked``
    (its results equal a run of that setting alone; the timing is the whole batch's)."""
    seqs, _ = load_sequences(spec, None, progress, cfgs[0].camera_motion)
    warn_if_nothing_to_track(seqs, min(cfgs, key=lambda c: c.detections.min_confidence))
    start = time.perf_counter()
    appearance = appearance_inputs(seqs, cfgs[0], progress)   # once, not per setting
    appearance_s = time.perf_counter() - start
    streams = [dataclasses.replace(s, name=f"{k}/{s.name}") for k in range(len(cfgs)) for s in seqs]
    results, timing = track_sequences(streams, cfgs[0], progress, appearance=appearance.repeated(len(cfgs)),
                                      stream_configs=[c for c in cfgs for _ in seqs])
    timing = dataclasses.replace(timing, appearance_s=appearance_s)
    wall = time.perf_counter() - start
    return [Tracked(seqs, {s.name: results[f"{k}/{s.name}"] for s in seqs}, timing, wall, len(streams))
            for k in range(len(cfgs))]
