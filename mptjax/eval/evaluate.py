"""Score sequences and combine them the way MOTChallenge (TrackEval) does."""

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mptjax.eval import clear, hota, identity
from mptjax.eval.data import EvalInputError, detect_benchmark, prepare
from mptjax.io import mot
from mptjax.io.sequence import frame_span

# Columns of the printed table, in order; fractions are printed as percentages.
SUMMARY_FIELDS = ("HOTA", "DetA", "AssA", "MOTA", "MOTP", "IDF1", "MT", "PT", "ML", "FP", "FN",
                  "IDSW", "Frag")
PERCENT = {"HOTA", "DetA", "AssA", "LocA", "MOTA", "MOTP", "MODA", "IDF1", "IDR", "IDP",
           "DetRe", "DetPr", "AssRe", "AssPr", "OWTA", "HOTA(0)", "LocA(0)", "CLR_Re", "CLR_Pr"}


@dataclass(frozen=True)
class SequenceInput:
    name: str
    gt: np.ndarray         # [N, >=7] gt table (file rows)
    results: np.ndarray    # [M, >=7] results table
    num_frames: int


def crop_frames(table, first, last):
    """Rows with first <= frame <= last, renumbered so that ``first`` becomes frame 1."""
    keep = (table[:, 0] >= first) & (table[:, 0] <= last)
    out = table[keep].copy()
    out[:, 0] -= first - 1
    return out


METRICS = {"hota": hota, "clear": clear, "identity": identity}


def _counts(data, families=tuple(METRICS)):
    return {name: METRICS[name].sequence(data) for name in families}


def _finalise(counts):
    out = {}
    for name, c in counts.items():
        out.update(METRICS[name].finalise(c))
    return out


def _combine(all_counts):
    return {name: METRICS[name].combine([c[name] for c in all_counts]) for name in all_counts[0]}


def evaluate_sequences(sequences, benchmark="auto", do_preproc=True):
    """Score ``SequenceInput``s. Returns {sequence name: metrics, ..., "COMBINED": metrics}.

    ``benchmark``: "MOT15" (no preprocessing), "MOT16"/"MOT17"/"MOT20" (distractor removal),
    or "auto" (MOT17 rules when the gt carries class ids, else MOT15), decided per sequence.
    Metrics are fractions (MOTA 0.627), counts are integers.
    """
    results, all_counts = {}, []
    for seq in sequences:
        bench, counts = _sequence_counts(seq, benchmark, do_preproc)
        all_counts.append(counts)
        results[seq.name] = {"benchmark": bench, **_finalise(counts)}
    if all_counts:
        results["COMBINED"] = combined_metrics(all_counts)
    return results


def _sequence_counts(seq, benchmark, do_preproc=True, families=tuple(METRICS)):
    """(the benchmark its rules came from, the counts the metrics finalise) of a ``SequenceInput``."""
    bench = detect_benchmark(seq.gt) if benchmark == "auto" else benchmark
    data = prepare(seq.gt, seq.results, seq.num_frames, bench, do_preproc,
                   gt_name=f"{seq.name} ground truth", tracker_name=f"{seq.name} results")
    return bench, _counts(data, families)


# The metric family (``METRICS``) that gives each headline metric.
FAMILY = {"HOTA": "hota", "DetA": "hota", "AssA": "hota", "MOTA": "clear", "IDSW": "clear", "IDF1": "identity"}


def sequence_counts(tables, benchmark="auto", to_gt_end=True, families=tuple(METRICS)) -> dict:
    """``score_tables``' tables -> {name: the counts behind its metrics}, so that any subset of
    the sequences can be scored together without matching again (``combined_metrics``).
    families: the metric families counted (``METRICS``'s names; ``FAMILY`` says whose)."""
    return {seq.name: _sequence_counts(seq, benchmark, families=families)[1]
            for seq in _table_inputs(tables, to_gt_end)}


def combined_metrics(counts: list) -> dict:
    """Sequences' counts (``sequence_counts``' values) -> their COMBINED metrics, as MOTChallenge
    combines them (summed counts, not averaged scores)."""
    return _finalise(_combine(counts))


def score_tables(tables, benchmark="auto", to_gt_end=True):
    """tables: [(name, gt, results, first, last)] -> metrics on frames first..last of each
    (both tables cropped and renumbered so that ``first`` is frame 1).

    to_gt_end: frames after the ground truth's last frame are not scored (a gt of part of a
    sequence, as MOT17's first halves or PETS09-S2L1's 1-397: the rest is held out), said in
    one line. Otherwise, frames scored outside the ground truth's range, or an empty ground
    truth, are scored as MOTChallenge would (every box there a false positive), with a warning."""
    return evaluate_sequences(_table_inputs(tables, to_gt_end), benchmark=benchmark)


def _table_inputs(tables, to_gt_end):
    """``score_tables``' tables -> ``SequenceInput``s cropped to their frames (its warnings said)."""
    inputs = []
    for name, gt, res, first, last in tables:
        in_range = (gt[:, 0] >= first) & (gt[:, 0] <= last) if len(gt) else np.zeros(0, bool)
        if not in_range.any() and not ((res[:, 0] >= first) & (res[:, 0] <= last)).any():
            raise EvalInputError(f"{name}: nothing to score in frames {first}-{last}: neither the ground truth "
                                 "nor the results have a box there")
        if not len(gt):
            warnings.warn(f"{name}: the ground truth is empty: every tracked box counts as a false "
                          "positive", stacklevel=3)
        elif to_gt_end and first <= gt[:, 0].max() < last:
            end = int(gt[:, 0].max())
            warnings.warn(f"{name}: scoring frames {first}-{end}: the ground truth ends at frame {end}, "
                          f"frames {end + 1}-{last} are not scored (--frames {first}-{last} scores them "
                          "as false positives)", stacklevel=3)
            last = end
        elif first < gt[:, 0].min() or last > gt[:, 0].max():
            low, high = int(gt[:, 0].min()), int(gt[:, 0].max())
            warnings.warn(f"{name}: scoring frames {first}-{last}, but the ground truth covers frames "
                          f"{low}-{high}: every box outside counts as a false positive (--frames {low}-{high} "
                          "scores only those)", stacklevel=3)
        inputs.append(SequenceInput(name, crop_frames(gt, first, last), crop_frames(res, first, last),
                                    last - first + 1))
    return inputs


def frame_errors(gt, results, first, last, benchmark="auto"):
    """CLEAR's errors on frames first..last, as scoring counts them (``clear.sequence``):
    ({frame: {"miss": [[x, y, w, h], ...] (gt boxes), "fp": [[id, x, y, w, h], ...],
    "idsw": [[id, x, y, w, h], ...] (the result box that took over)}}, {"FN", "FP", "IDSW": totals}).
    Frames without an error are left out."""
    bench = detect_benchmark(gt) if benchmark == "auto" else benchmark
    data = prepare(crop_frames(gt, first, last), crop_frames(results, first, last), last - first + 1, bench)
    found = []
    counts = clear.sequence(data, errors=found)
    as_lists = lambda a: np.round(a, 1).tolist()
    out = {}
    for e in found:
        boxes, rows = data.gt_boxes[e.frame], data.tracker_rows[e.frame]
        out[first + e.frame] = {"miss": as_lists(boxes[e.missed]), "fp": as_lists(rows[e.false]),
                                "idsw": as_lists(rows[e.switched])}
    return out, {k: counts[k] for k in ("FN", "FP", "IDSW")}


def score_results_folder(results_dir, gt_root, names=None, frames=None, benchmark="auto", tracked=None):
    """Score RESULTS_DIR/<seq>.txt (every *.txt but the detections a run keeps beside its
    results, <seq>.det.txt; or those of ``names``) against GT_ROOT/<seq>/gt/gt.txt, on
    ``frames`` (first, last or None) as given, or else on the frames each sequence was tracked
    on (``tracked``: {name: (first, last)}, a run's record) or all of them, up to the ground
    truth's last (``score_tables``' to_gt_end)."""
    results_dir, gt_root = Path(results_dir), Path(gt_root)
    if not results_dir.is_dir():
        raise EvalInputError(f"{results_dir}: no such results folder")
    files = [results_dir / f"{name}.txt" for name in names] if names else \
        sorted(p for p in results_dir.glob("*.txt") if not p.name.endswith(".det.txt"))
    if not files:
        raise EvalInputError(f"{results_dir}: no result files (*.txt)")
    tables = []
    for path in files:
        seq_dir = gt_root / path.stem
        gt_path = seq_dir / "gt" / "gt.txt"
        if not gt_path.is_file():
            raise EvalInputError(f"no ground truth for {path.stem}: {gt_path} does not exist")
        info = mot.read_seqinfo(seq_dir / "seqinfo.ini")
        span = frames or (tracked or {}).get(path.stem)
        tables.append((path.stem, mot.read_ground_truth(gt_path), mot.read_results(path),
                       *frame_span(span, info.length)))
    return score_tables(tables, benchmark, to_gt_end=frames is None)


def cell(name, value) -> str:
    """A metric as printed: fractions as percentages with two decimals, counts as integers."""
    if name in PERCENT:
        return f"{100 * value:.2f}"
    return f"{int(value)}"


def _table(header, rows, fields, fps=False):
    """rows: [(label, metrics[, fps])] -> aligned plain-text table."""
    width = max([len(r[0]) for r in rows] + [len(header), 8])
    head = f"{header:<{width}} " + " ".join(f"{f:>7}" for f in fields) + (
        f" {'fps':>8}" if fps else "")
    lines = [head, "-" * len(head)]
    for label, m, *rest in rows:
        lines.append(f"{label:<{width}} " + " ".join(f"{cell(f, m[f]):>7}" for f in fields)
                     + (f" {rest[0]:8.0f}" if fps else ""))
    return "\n".join(lines)


def format_table(results, fields=SUMMARY_FIELDS):
    """Plain-text table, one row per sequence (COMBINED last); percentages for rates."""
    names = [n for n in results if n != "COMBINED"]
    names += ["COMBINED"] if "COMBINED" in results else []
    return _table("sequence", [(n, results[n]) for n in names], fields)


REPORT_FIELDS = ("HOTA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")


def format_report(rows, fields=REPORT_FIELDS):
    """rows: [(label, combined metrics, tracker fps)] -> one table, a row per run."""
    return _table("run", rows, fields, fps=True)
