"""What every training run here shares: the `TrainState` and the resumable loop with its
metrics log and checkpoints (weights are saved with `io.half_weights`).

A run directory holds `config.yaml`, `metrics.jsonl` (one JSON object per logged step) and
`checkpoint.msgpack` (step, params, batch statistics, optimiser state). The loop resumes from
the checkpoint; with batches and random keys derived from (seed, step), a resumed run ends
bit for bit where an uninterrupted one does.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

import optax
from flax import serialization
from flax.training import train_state

from mptjax.io.atomic import write_bytes


class TrainState(train_state.TrainState):
    """Flax's train state plus batch-norm statistics."""

    batch_stats: dict


def warmup_cosine(learning_rate: float, warmup_steps: int, steps: int) -> optax.Schedule:
    """Linear warm-up from 0, then cosine decay to 0 at `steps`."""
    return optax.warmup_cosine_decay_schedule(0.0, learning_rate, warmup_steps, max(steps, warmup_steps + 1))


def save_checkpoint(path: Path, state: TrainState, step: int):
    payload = {"step": step, "params": state.params, "batch_stats": state.batch_stats, "opt_state": state.opt_state}
    write_bytes(path, serialization.to_bytes(payload))


def restore_checkpoint(path: Path, state: TrainState) -> tuple[TrainState, int]:
    template = {"step": 0, "params": state.params, "batch_stats": state.batch_stats, "opt_state": state.opt_state}
    payload = serialization.from_bytes(template, path.read_bytes())
    state = state.replace(params=payload["params"], batch_stats=payload["batch_stats"],
                          opt_state=payload["opt_state"], step=int(payload["step"]))
    return state, int(payload["step"])


StepFn = Callable[[TrainState, int], tuple[TrainState, dict]]


def run_steps(state: TrainState, step_fn: StepFn, steps: int, out: Path, log_every: int, checkpoint_every: int,
              progress: TextIO | None = None) -> TrainState:
    """Runs `step_fn(state, step)` for step = (checkpointed step) .. steps - 1 in `out`.

    Logs the step's metrics (floats) every `log_every` steps and checkpoints every
    `checkpoint_every` steps and at the end; a run killed in between resumes from the last
    checkpoint and rewrites the log from there.
    """
    out.mkdir(parents=True, exist_ok=True)
    checkpoint, start = out / "checkpoint.msgpack", 0
    if checkpoint.is_file():
        state, start = restore_checkpoint(checkpoint, state)
    log_path = out / "metrics.jsonl"
    kept = []
    if start and log_path.is_file():  # drop lines logged after the checkpoint (they are redone)
        kept = [line for line in log_path.read_text().splitlines() if json.loads(line)["step"] <= start]
    began = time.perf_counter()
    with open(log_path, "w") as log:
        log.writelines(line + "\n" for line in kept)
        try:
            for step in range(start, steps):
                state, metrics = step_fn(state, step)
                if (step + 1) % log_every == 0 or step + 1 == steps:
                    record = {"step": step + 1, **{k: float(v) for k, v in metrics.items()},
                              "seconds": round(time.perf_counter() - began, 2)}
                    log.write(json.dumps(record) + "\n")
                    log.flush()
                    if progress is not None:
                        shown = "  ".join(f"{k} {v:.3f}" for k, v in record.items() if k not in ("step", "seconds"))
                        print(f"\rstep {step + 1}/{steps}  {shown}", end="", file=progress, flush=True)
                if (step + 1) % checkpoint_every == 0 or step + 1 == steps:
                    save_checkpoint(checkpoint, state, step + 1)
        finally:
            if progress is not None:
                print(file=progress)
    return state
