"""`mptjax tune`: a random search over ranges of config values, checked leaving each sequence out.

The trials (the starting config first, then ``trials - 1`` settings drawn from the ranges with
the seed) run through the sweep's engine: settings that differ only in numbers track as one
batch of streams (``sweep.batches``), each with the results it would get alone. Every (trial,
sequence) is scored once (``eval.sequence_counts``); the objective of a trial over any set of
sequences is then their COMBINED metric, as MOTChallenge combines them (``eval.combined_metrics``).
The best trial is the best over all sequences; leaving each sequence out, the search picks the
best over the others and is scored on the one left out: what the choice is worth on data it was
not made on, beside what it scores where it was made.

Why random search, not successive halving: a batch of trials costs little more than one (the
sweep's 16 settings 2.7x one), so stopping trials early saves little, and survivors kept for
their score on every sequence would leak the left-out sequence into the folds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import numpy as np

from mptjax import config
from mptjax.config import ConfigError
from mptjax.eval import combined_metrics, sequence_counts
from mptjax.eval.evaluate import FAMILY
from mptjax.io import mot
from mptjax.io.sequence import SequenceError
from mptjax.runs.directory import RunSpec
from mptjax.runs.sweep import batches, track_settings, yaml_scalar
from mptjax.schema import override_value

OBJECTIVES = ("HOTA", "IDF1", "MOTA")


@dataclasses.dataclass(frozen=True)
class Range:
    """``--space KEY=LOW:HIGH`` (uniform; integers where the key is one; ``:log`` for a log
    scale) or ``KEY=A,B,C`` (one of the values)."""

    key: str
    low: float | None = None
    high: float | None = None
    integer: bool = False
    log: bool = False
    choices: tuple = ()

    @classmethod
    def parse(cls, text: str, base: config.Config) -> Range:
        key, sep, raw = (part.strip() for part in text.partition("="))
        if not sep or not raw:
            raise ConfigError(f"--space {text!r}: expected KEY=LOW:HIGH, KEY=LOW:HIGH:log or KEY=A,B,C")
        current = _value_of(base, key, text)
        if ":" not in raw:
            choices = tuple(override_value(text, v) for v in raw.split(","))
            for value in choices:                           # each must be a value the key takes
                config.load(overrides=[f"{key}={yaml_scalar(value)}"])
            return cls(key, choices=choices)
        parts = raw.split(":")
        log = parts[-1] == "log"
        if log:
            parts = parts[:-1]
        try:
            low, high = (float(p) for p in parts)
        except ValueError:
            raise ConfigError(f"--space {text!r}: expected LOW:HIGH numbers") from None
        integer = isinstance(current, int) and not isinstance(current, bool)
        if not (math.isfinite(low) and math.isfinite(high) and low < high) or (log and low <= 0):
            raise ConfigError(f"--space {text!r}: need finite LOW < HIGH" + (" and LOW > 0 for :log" if log else ""))
        if not isinstance(current, int | float) or isinstance(current, bool):
            raise ConfigError(f"--space {text!r}: {key} is not a number; give its values, {key}=A,B,C")
        return cls(key, low, high, integer, log)

    def sample(self, rng: np.random.Generator):
        if self.choices:
            return self.choices[rng.integers(len(self.choices))]
        u = rng.uniform(np.log(self.low), np.log(self.high)) if self.log else rng.uniform(self.low, self.high)
        value = float(np.exp(u)) if self.log else float(u)
        return int(round(value)) if self.integer else round(value, 6)


def _value_of(cfg, key: str, text: str):
    value = cfg
    for part in key.split("."):
        if not dataclasses.is_dataclass(value) or part not in {f.name for f in dataclasses.fields(value)}:
            raise ConfigError(f"--space {text!r}: the config has no key {key}")
        value = getattr(value, part)
    return value


# Draws in a row that may break the config's rules (e.g. BYTE's threshold above the keep
# threshold) before the ranges are called unusable.
MAX_REDRAWS = 100


def draw(ranges: Sequence[Range], trials: int, seed: int,
         load=lambda trial: config.load(overrides=trial)) -> list[list[str]]:
    """The trials' overrides: the starting config ([]) first, then ``trials - 1`` draws; a draw
    the config refuses (``load(overrides)`` raises ConfigError: a rule between keys) is drawn
    again, so that every trial is a valid config."""
    rng, drawn = np.random.default_rng(seed), [[]]
    while len(drawn) < trials:
        for _ in range(MAX_REDRAWS):
            trial = [f"{r.key}={yaml_scalar(r.sample(rng))}" for r in ranges]
            try:
                load(trial)
            except ConfigError as err:
                refused = err
                continue
            drawn.append(trial)
            break
        else:
            raise ConfigError(f"--space: {MAX_REDRAWS} draws in a row broke the config's rules ({refused}): "
                              "narrow the ranges")
    return drawn


def tune(spec: RunSpec, config_path: Path | None, overrides: list[str], space: list[str], trials: int,
         objective: str = "HOTA", seed: int = 0, progress: TextIO | None = None) -> dict:
    """Search ``space`` (``Range`` texts) with ``trials`` trials on ``spec``'s sequences (det.txt
    folders with gt). Returns the report: the trials (overrides, objective per sequence and over
    all), the best, and the leave-one-sequence-out folds."""
    if objective not in OBJECTIVES:
        raise ConfigError(f"--objective {objective}: one of {', '.join(OBJECTIVES)}")
    if spec.detector is not None:
        raise SequenceError("tune reads sequence folders' det.txt: detect first (`mptjax detect VIDEO --out DIR`)")
    base = config.load(config_path, overrides)
    ranges = [Range.parse(text, base) for text in space]
    if len({r.key for r in ranges}) != len(ranges):
        raise ConfigError("--space: each key once")
    drawn = draw(ranges, trials, seed, lambda trial: config.load(config_path, overrides + trial))
    cfgs = [config.load(config_path, overrides + d) for d in drawn]
    counts = [None] * len(cfgs)
    groups = batches(spec, cfgs)
    groups += [[k] for k in range(len(cfgs)) if not any(k in g for g in groups)]
    for n, group in enumerate(groups, 1):
        if progress is not None:
            print(f"  tune: batch {n}/{len(groups)}, {len(group)} trial(s)", file=progress, flush=True)
        for k, done in zip(group, track_settings(spec, [cfgs[k] for k in group], None), strict=True):
            tables = [(s.name, mot.read_ground_truth(s.gt_path), done.results[s.name], s.first_frame, s.last_frame)
                      for s in done.sequences if s.gt_path is not None]
            if len(tables) != len(done.sequences):
                raise SequenceError("tune scores every sequence: each needs its gt/gt.txt")
            counts[k] = sequence_counts(tables, families=(FAMILY[objective],))   # only what it needs
    return report(drawn, counts, objective, {"space": space, "trials": trials, "seed": seed,
                                             "config": str(config_path) if config_path else None,
                                             "overrides": overrides})


def report(drawn: list[list[str]], counts: list[dict], objective: str, search: dict) -> dict:
    """The search's report from each trial's per-sequence counts (``tune``'s return)."""
    names = list(counts[0])

    def score(k, among):
        return float(combined_metrics([counts[k][n] for n in among])[objective])

    rows = [{"trial": k, "overrides": d, "all": score(k, names), "sequences": {n: score(k, [n]) for n in names}}
            for k, d in enumerate(drawn)]
    best = max(range(len(rows)), key=lambda k: (rows[k]["all"], -k))
    folds = []
    for left in names if len(names) > 1 else ():
        others = [n for n in names if n != left]
        chosen = max(range(len(rows)), key=lambda k: (score(k, others), -k))
        folds.append({"left_out": left, "chosen": chosen, "overrides": drawn[chosen],
                      "on_the_others": score(chosen, others),
                      "on_the_left_out": rows[chosen]["sequences"][left],
                      "start_on_the_left_out": rows[0]["sequences"][left],
                      "best_on_the_left_out": max(r["sequences"][left] for r in rows)})
    return {"objective": objective, "search": search, "sequences": names, "best": best, "trials": rows,
            "folds": folds}


FILES = ("tune.json", "best.yaml")


def write(out_dir: Path, found: dict) -> Path:
    """OUT/tune.json (the report) and OUT/best.yaml (the best trial's whole config, loadable by
    ``--config``); returns best.yaml's path."""
    from mptjax.io.atomic import write_json, write_text

    search = found["search"]
    best = config.load(search["config"], search["overrides"] + found["trials"][found["best"]]["overrides"])
    out_dir = Path(out_dir)
    write_json(out_dir / FILES[0], found)
    header = (f"# mptjax tune: trial {found['best']} of {len(found['trials'])}, best {found['objective']} "
              f"over {', '.join(found['sequences'])}\n")
    write_text(out_dir / FILES[1], header + config.dump(best))
    return out_dir / FILES[1]
