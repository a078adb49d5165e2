"""`mptjax report RUN... --html PAGE`: the runs' metrics as one self-contained page.

The page is HTML with inline SVG (no script, no network, no file beside it): the metrics table
with the best run marked; per-sequence bars of HOTA, IDF1 and MOTA across the runs; HOTA, DetA
and AssA over the localisation threshold alpha, a line per run; and, for the runs of a sweep,
HOTA over the grid's axes (a line for one axis, a heat map for two, small multiples beyond),
the best setting marked and its command given. Every figure says which runs and frames it
scores. Plots are drawn here, not by a plotting library: a few hundred lines of SVG need no
extra dependency, and the page stays one file that opens anywhere.
"""

import html
import itertools
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from mptjax.eval.evaluate import cell
from mptjax.eval.hota import ALPHAS, CURVES
from mptjax.io import mot
from mptjax.io.atomic import write_text
from mptjax.io.sequence import SequenceError
from mptjax.runs import record as records

TABLE = ("HOTA", "DetA", "AssA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")
BARS = ("HOTA", "IDF1", "MOTA")
# The bars and curves show at most this many runs, the best by HOTA (a 64-setting sweep would be
# 64 bars a group); the table and the grid show every run.
MOST_SHOWN = 10
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22")


@dataclass(frozen=True)
class ReportRun:
    """One run directory, as the page shows it."""

    path: Path
    metrics: dict          # {sequence or COMBINED: metrics}
    frames: dict           # {sequence: (first, last)}
    tracker_fps: float
    overrides: tuple = ()  # the sweep setting's grid values, KEY=VALUE ([] outside a sweep)

    @property
    def label(self) -> str:
        return " ".join(self.overrides) or str(self.path)


def read_runs(run_dirs: list) -> list[ReportRun]:
    """The run directories with metrics (the others left out, with a warning), each with its
    sweep setting when it is one of a sweep's (its record's ``sweep``)."""
    found = []
    for run_dir in map(Path, run_dirs):
        record = records.read_run(run_dir)
        metrics = records.read_metrics(run_dir, record)
        if not metrics:
            warnings.warn(f"{run_dir}: no metrics, left out (track with --eval, or `mptjax eval {run_dir} "
                          f"--gt ROOT --json {run_dir}/metrics.json`)", stacklevel=2)
            continue
        found.append(ReportRun(run_dir, metrics, {n: _scored_frames(s) for n, s in record.sequences.items()},
                               record.timing["tracker_fps"], record.sweep or ()))
    if not found:
        raise SequenceError("no run has metrics to report (track with --eval)")
    if unlike_runs(found):
        warnings.warn("the runs were scored on different sequences or frames: ranking them compares unlike "
                      "things", stacklevel=2)
    return found


def _scored_frames(sequence: records.SequenceEntry) -> tuple[int, int]:
    """The frames a run's sequence was scored on: those it tracked, up to its ground truth's
    last frame, as scoring stops there (MOT17's first halves: 1-301 of 600)."""
    first, last = sequence.frames
    gt_last = _gt_last_frame(str(Path(sequence.dir) / "gt" / "gt.txt"))
    return first, last if gt_last is None or gt_last < first else min(last, gt_last)


@cache
def _gt_last_frame(path: str) -> int | None:
    """The last frame of a gt.txt (read once for all the runs of a sweep); None without one."""
    if not Path(path).is_file():
        return None
    gt = mot.read_ground_truth(path)
    return int(gt[:, 0].max()) if len(gt) else None


def best(runs: list[ReportRun]) -> ReportRun:
    """The run with the highest combined HOTA (the first of equals)."""
    return max(runs, key=lambda r: r.metrics["COMBINED"]["HOTA"])


def write_page(path: Path | str, runs: list[ReportRun]) -> None:
    """The report page of ``runs`` as one HTML file, atomically."""
    write_text(path, page(runs))


def page(runs: list[ReportRun]) -> str:
    """The report page (HTML with inline SVG) of ``runs``."""
    top = best(runs)
    shown = sorted(runs, key=lambda r: -r.metrics["COMBINED"]["HOTA"])[:MOST_SHOWN] if len(runs) > MOST_SHOWN else runs
    parts = [_table(runs, top), _sequence_bars(shown, len(runs)), _alpha_curves(shown, len(runs))]
    grid = grid_axes(runs)
    if grid:
        parts.append(_sweep_figure(runs, grid, top))
    intro = (f'{len(runs)} runs; best by combined HOTA: <b>{html.escape(top.label)}</b> '
             f'({100 * top.metrics["COMBINED"]["HOTA"]:.2f}).{_unlike(runs)}')
    return html_page(f"mptjax report: {len(runs)} runs", "mptjax report", intro, "\n".join(parts))


def html_page(title: str, heading: str, intro: str, body: str) -> str:
    """A self-contained page (inline SVG, no scripts) in the report's style."""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font: 14px system-ui, sans-serif; margin: 24px; color: #222; max-width: 1100px; }}
table {{ border-collapse: collapse; }} td, th {{ padding: 3px 8px; border-bottom: 1px solid #ddd; text-align: right; }}
td:first-child, th:first-child {{ text-align: left; }} tr.best {{ background: #fff4c2; font-weight: 600; }}
figure {{ margin: 28px 0; }} figcaption {{ color: #555; margin-top: 4px; }}
code {{ background: #f3f3f3; padding: 1px 4px; }}
svg text {{ font: 11px system-ui, sans-serif; }}
</style></head><body>
<h1>{html.escape(heading)}</h1>
<p>{intro}</p>
{body}
</body></html>
"""


def unlike_runs(runs: list[ReportRun]) -> bool:
    """Whether the runs were scored on different sequences or frames (a ranking of them then
    compares unlike things)."""
    return len({tuple(sorted(r.frames.items())) for r in runs}) > 1


def _unlike(runs) -> str:
    return (" <b>The runs were scored on different sequences or frames</b> (the captions list them): "
            "their order compares unlike things." if unlike_runs(runs) else "")


def _scored(runs, of: int | None = None) -> str:
    """Which runs and frames a figure scores, as its caption's last sentence (of: the runs there
    are, when the figure shows the best of them only)."""
    frames = sorted({f"{name} {a}-{b}" for r in runs for name, (a, b) in r.frames.items()})
    which = f"the {len(runs)} best of {of} runs by HOTA" if of and of > len(runs) else f"{len(runs)} runs"
    return f"{which}; frames scored: {', '.join(frames)}."


def _table(runs, top) -> str:
    head = "".join(f"<th>{n}</th>" for n in ("run", *TABLE, "tracker frames/s"))
    rows = []
    for r in runs:
        m = r.metrics["COMBINED"]
        cells = "".join(f"<td>{cell(n, m[n])}</td>" for n in TABLE)
        mark = ' class="best"' if r is top else ""
        rows.append(f"<tr{mark}><td>{'&#9733; ' if r is top else ''}{html.escape(r.label)}</td>{cells}"
                    f"<td>{r.tracker_fps:.0f}</td></tr>")
    return (f'<figure id="table"><table><tr>{head}</tr>{"".join(rows)}</table>'
            f"<figcaption>Combined metrics (MOTChallenge rules), the best HOTA marked. {_scored(runs)}"
            "</figcaption></figure>")


def _colour(k: int) -> str:
    return PALETTE[k % len(PALETTE)]


def _legend(runs, x, y) -> str:
    return "".join(f'<rect x="{x}" y="{y + 16 * k}" width="10" height="10" fill="{_colour(k)}"/>'
                   f'<text x="{x + 14}" y="{y + 9 + 16 * k}">{html.escape(r.label)}</text>'
                   for k, r in enumerate(runs))


def _sequence_bars(runs, of: int) -> str:
    """Grouped bars: per metric of BARS and sequence (and COMBINED), a bar per run."""
    sequences = sorted({s for r in runs for s in r.metrics if s != "COMBINED"}) + ["COMBINED"]
    groups = [(metric, seq) for metric in BARS for seq in sequences]
    bar, gap, height, left = 12, 14, 160, 40
    width = left + len(groups) * (len(runs) * bar + gap) + 10
    out = [f'<svg class="bars" width="{width}" height="{height + 130 + 16 * len(runs)}" '
           f'xmlns="http://www.w3.org/2000/svg">', _axis(left, height, width)]
    for g, (metric, seq) in enumerate(groups):
        x0 = left + g * (len(runs) * bar + gap) + gap / 2
        for k, r in enumerate(runs):
            value = r.metrics.get(seq, {}).get(metric)
            if value is None:
                continue
            h = max(0.0, value) * height
            out.append(f'<rect class="bar" x="{x0 + k * bar:.1f}" y="{10 + height - h:.1f}" width="{bar - 1}" '
                       f'height="{h:.1f}" fill="{_colour(k)}"><title>{html.escape(r.label)}: {seq} {metric} '
                       f'{100 * value:.2f}</title></rect>')
        label_x = x0 + len(runs) * bar / 2
        out.append(f'<text x="{label_x:.1f}" y="{height + 24}" text-anchor="end" '
                   f'transform="rotate(-35 {label_x:.1f} {height + 24})">{html.escape(seq)} {metric}</text>')
    out.append(_legend(runs, left, height + 110))     # below the slanted labels
    out.append("</svg>")
    return (f'<figure id="sequences">{"".join(out)}<figcaption>HOTA, IDF1 and MOTA per sequence and '
            f"combined, a bar per run (0-100). {_scored(runs, of)}</figcaption></figure>")


def _axis(left, height, width) -> str:
    """The y axis 0-100 with grid lines every 20, plotted over [10, 10 + height]."""
    lines = []
    for v in range(0, 101, 20):
        y = 10 + height - v / 100 * height
        lines.append(f'<line x1="{left}" x2="{width}" y1="{y:.1f}" y2="{y:.1f}" stroke="#e5e5e5"/>'
                     f'<text x="{left - 4}" y="{y + 4:.1f}" text-anchor="end">{v}</text>')
    return "".join(lines)


def _alpha_curves(runs, of: int) -> str:
    """HOTA, DetA and AssA over alpha, one panel each, a line per run."""
    panel, height, left = 260, 160, 36
    width = left + len(CURVES) * (panel + 20)
    out = [f'<svg class="alpha" width="{width}" height="{height + 60 + 16 * len(runs)}" '
           'xmlns="http://www.w3.org/2000/svg">']
    for c, curve in enumerate(CURVES):
        x0 = left + c * (panel + 20)
        out.append(_axis(x0, height, x0 + panel))
        out.append(f'<text x="{x0 + panel / 2}" y="{height + 30}" text-anchor="middle">{curve} over alpha '
                   f"({ALPHAS[0]:.2f}-{ALPHAS[-1]:.2f})</text>")
        for k, r in enumerate(runs):
            values = r.metrics["COMBINED"].get(f"{curve}_alpha")
            if values is None:        # scored before the curves were kept
                continue
            points = " ".join(f"{x0 + (a - ALPHAS[0]) / (ALPHAS[-1] - ALPHAS[0]) * panel:.1f},"
                              f"{10 + height - v * height:.1f}" for a, v in zip(ALPHAS, values))
            out.append(f'<polyline class="curve" fill="none" stroke="{_colour(k)}" stroke-width="2" '
                       f'points="{points}"><title>{html.escape(r.label)}: {curve}</title></polyline>')
    out.append(_legend(runs, left, height + 44))
    out.append("</svg>")
    return (f'<figure id="alpha">{"".join(out)}<figcaption>HOTA, DetA and AssA of the combined sequences over '
            f"the localisation threshold alpha; HOTA is their mean. {_scored(runs, of)}</figcaption></figure>")


def grid_axes(runs) -> dict:
    """For the runs of one sweep: {key: its values, in first-seen order} of the keys whose
    value differs between them; {} when the runs are no sweep's (or one setting)."""
    if len(runs) < 2 or not all(r.overrides for r in runs):
        return {}
    axes = {}
    for r in runs:
        for item in r.overrides:
            key, _, value = item.partition("=")
            axes.setdefault(key, [])
            if value not in axes[key]:
                axes[key].append(value)
    return {k: v for k, v in axes.items() if len(v) > 1}


def _value(run, key) -> str:
    return next(o.partition("=")[2] for o in run.overrides if o.partition("=")[0] == key)


def _sweep_figure(runs, axes, top) -> str:
    """HOTA over the grid: a line for one axis, a heat map for two, small multiples beyond."""
    keys = list(axes)
    lookup = {tuple(_value(r, k) for k in keys): r for r in runs}
    if len(keys) == 1:
        svg = _sweep_line(keys[0], axes[keys[0]], lookup, top)
    else:
        rest = keys[2:]
        panels = [(combo, _heatmap(keys[:2], axes, lookup, top, combo, rest))
                  for combo in itertools.product(*(axes[k] for k in rest))]
        svg = "".join(f'<div class="panel"><p>{html.escape(" ".join(f"{k}={v}" for k, v in zip(rest, combo)))}'
                      f"</p>{body}</div>" for combo, body in panels)
    command = f"mptjax rerun {top.path} --out OUT"
    return (f'<figure id="sweep">{svg}<figcaption>Combined HOTA over the sweep\'s grid ({", ".join(keys)}); '
            f"the best setting, marked: <b>{html.escape(top.label)}</b> "
            f"({100 * top.metrics['COMBINED']['HOTA']:.2f}); to run it again: <code>{html.escape(command)}</code>"
            f" (its config: <code>{html.escape(str(top.path / 'config.yaml'))}</code>). {_scored(runs)}"
            "</figcaption></figure>")


def _sweep_line(key, values, lookup, top) -> str:
    width, height, left = max(300, 60 * len(values)), 160, 40
    xs = {v: left + 20 + k * (width - left - 40) / max(len(values) - 1, 1) for k, v in enumerate(values)}
    points, marks = [], []
    for v in values:
        r = lookup.get((v,))
        if r is None:
            continue
        y = 10 + height - r.metrics["COMBINED"]["HOTA"] * height
        points.append(f"{xs[v]:.1f},{y:.1f}")
        cls = "best" if r is top else "setting"
        marks.append(f'<circle class="{cls}" cx="{xs[v]:.1f}" cy="{y:.1f}" r="{6 if r is top else 3}" '
                     f'fill="{"#d62728" if r is top else "#1f77b4"}"><title>{key}={v}: HOTA '
                     f'{100 * r.metrics["COMBINED"]["HOTA"]:.2f}</title></circle>'
                     f'<text x="{xs[v]:.1f}" y="{height + 28}" text-anchor="middle">{html.escape(v)}</text>')
    return (f'<svg class="sweep-line" width="{width}" height="{height + 50}" xmlns="http://www.w3.org/2000/svg">'
            f'{_axis(left, height, width)}<polyline fill="none" stroke="#1f77b4" stroke-width="2" '
            f'points="{" ".join(points)}"/>{"".join(marks)}<text x="{width / 2}" y="{height + 44}" '
            f'text-anchor="middle">{html.escape(key)}</text></svg>')


def _heatmap(keys, axes, lookup, top, combo, rest) -> str:
    """HOTA over two axes (rows: the first key's values, columns: the second's), for the
    settings with ``combo`` on the ``rest`` of the keys."""
    (row_key, col_key), size, left, head = keys, 64, 110, 40
    rows, cols = axes[row_key], axes[col_key]
    values = [r.metrics["COMBINED"]["HOTA"] for r in lookup.values()]
    low, high = min(values), max(values)
    out = [f'<svg class="heatmap" width="{left + size * len(cols) + 10}" height="{head + size * len(rows) + 30}" '
           f'xmlns="http://www.w3.org/2000/svg"><text x="{left}" y="14">{html.escape(col_key)} &#8594;</text>'
           f'<text x="4" y="{head - 6}">{html.escape(row_key)} &#8595;</text>']
    for j, c in enumerate(cols):
        out.append(f'<text x="{left + size * j + size / 2}" y="{head - 6}" text-anchor="middle">'
                   f"{html.escape(c)}</text>")
    for i, rv in enumerate(rows):
        out.append(f'<text x="{left - 6}" y="{head + size * i + size / 2 + 4}" text-anchor="end">'
                   f"{html.escape(rv)}</text>")
        for j, c in enumerate(cols):
            r = lookup.get((rv, c, *combo))
            if r is None:
                continue
            hota = r.metrics["COMBINED"]["HOTA"]
            shade = 0.5 if high == low else (hota - low) / (high - low)
            x, y = left + size * j, head + size * i
            edge = ' stroke="#d62728" stroke-width="4"' if r is top else ' stroke="#fff"'
            out.append(f'<rect class="{"best" if r is top else "cell"}" x="{x}" y="{y}" width="{size}" '
                       f'height="{size}" fill="{_shade(shade)}"{edge}><title>{html.escape(r.label)}: HOTA '
                       f'{100 * hota:.2f}</title></rect><text x="{x + size / 2}" y="{y + size / 2 + 4}" '
                       f'text-anchor="middle" fill="{"#fff" if shade > 0.6 else "#222"}">{100 * hota:.1f}</text>')
    out.append("</svg>")
    return "".join(out)


def _shade(t: float) -> str:
    """A light-to-dark blue for t in [0, 1] (the lowest and highest HOTA of the grid)."""
    light, dark = np.array([239, 243, 255]), np.array([33, 113, 181])
    r, g, b = (light + (dark - light) * float(t)).astype(int)
    return f"rgb({r},{g},{b})"
