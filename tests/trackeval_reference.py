"""Run the official TrackEval on tables, for number-for-number checks of ``mptjax.eval``.

Lays the tables out in TrackEval's folder structure in a temporary folder and evaluates
them with ``MotChallenge2DBox`` (SEQ_INFO given, so no seqmap is needed).
"""

import contextlib
import io
from pathlib import Path

import numpy as np
import trackeval


def _write(path, table):
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, table, delimiter=",", fmt="%.17g")


def run_trackeval(tmp_path, sequences, benchmark="MOT15", do_preproc=False):
    """sequences: list of (name, gt table, results table, num_frames). Returns TrackEval's
    COMBINED_SEQ results merged over HOTA, CLEAR and Identity, plus per-sequence ones."""
    gt_root, tr_root = Path(tmp_path) / "gt", Path(tmp_path) / "trackers"
    for name, gt, res, _ in sequences:
        _write(gt_root / name / "gt" / "gt.txt", gt)
        _write(tr_root / "ours" / "data" / f"{name}.txt", res)
    config = {
        "GT_FOLDER": str(gt_root), "TRACKERS_FOLDER": str(tr_root), "SKIP_SPLIT_FOL": True,
        "BENCHMARK": benchmark, "DO_PREPROC": do_preproc, "TRACKERS_TO_EVAL": ["ours"],
        "SEQ_INFO": {name: n for name, _, _, n in sequences}, "PRINT_CONFIG": False,
    }
    eval_config = {"USE_PARALLEL": False, "PRINT_RESULTS": False, "PRINT_CONFIG": False,
                   "TIME_PROGRESS": False, "OUTPUT_SUMMARY": False, "OUTPUT_DETAILED": False,
                   "PLOT_CURVES": False, "DISPLAY_LESS_PROGRESS": True}
    with contextlib.redirect_stdout(io.StringIO()):
        evaluator = trackeval.Evaluator(eval_config)
        dataset = trackeval.datasets.MotChallenge2DBox(config)
        metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR(),
                   trackeval.metrics.Identity()]
        results, messages = evaluator.evaluate([dataset], metrics)
    if messages["MotChallenge2DBox"]["ours"] != "Success":
        raise RuntimeError(messages["MotChallenge2DBox"]["ours"])
    per_seq = results["MotChallenge2DBox"]["ours"]
    out = {}
    for seq, by_class in per_seq.items():
        merged = {}
        for metric in by_class["pedestrian"].values():
            merged.update(metric)
        out[seq] = merged
    return out
