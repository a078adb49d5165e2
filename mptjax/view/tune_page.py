"""`mptjax tune`'s page: the best trials, the leave-one-sequence-out folds, and the objective
over each searched key (one self-contained HTML file, inline SVG)."""

import html

from mptjax.io.atomic import write_text
from mptjax.view.report import html_page

SHOWN = 20                     # trials in the table, best first
WIDTH, HEIGHT, LEFT = 320, 180, 40


def write_page(path, found: dict) -> None:
    write_text(path, page(found))


def page(found: dict) -> str:
    objective, rows, best = found["objective"], found["trials"], found["best"]
    start, top = rows[0], rows[best]
    intro = (f"{len(rows)} trials over {', '.join(map(html.escape, found['sequences']))}; the best {objective}: "
             f"trial {best} ({100 * top['all']:.2f}, the starting config {100 * start['all']:.2f}): "
             f"<code>{html.escape(' '.join(top['overrides']) or 'the starting config')}</code>.")
    parts = [_trials(found), _folds(found)] + [_scatter(found, key) for key in _keys(found)]
    return html_page(f"mptjax tune: {len(rows)} trials", "mptjax tune", intro, "\n".join(p for p in parts if p))


def _keys(found) -> list[str]:
    return [text.partition("=")[0].strip() for text in found["search"]["space"]]


def _value(trial, key):
    for item in trial["overrides"]:
        k, _, v = item.partition("=")
        if k == key:
            return v
    return None


def _trials(found) -> str:
    names, keys = found["sequences"], _keys(found)
    head = "".join(f"<th>{html.escape(n)}</th>" for n in ("trial", *keys, "all", *names))
    shown = sorted(found["trials"], key=lambda r: -r["all"])[:SHOWN]
    body = []
    for r in shown:
        values = "".join(f"<td>{html.escape(str(_value(r, k) or 'start'))}</td>" for k in keys)
        scores = "".join(f"<td>{100 * r['sequences'][n]:.2f}</td>" for n in names)
        mark = ' class="best"' if r["trial"] == found["best"] else ""
        body.append(f"<tr{mark}><td>{r['trial']}</td>{values}<td>{100 * r['all']:.2f}</td>{scores}</tr>")
    return (f'<figure id="trials"><table><tr>{head}</tr>{"".join(body)}</table><figcaption>The {len(shown)} best '
            f"of {len(found['trials'])} trials by {found['objective']} over all sequences (COMBINED), and per "
            "sequence; trial 0 is the starting config.</figcaption></figure>")


def _folds(found) -> str:
    if not found["folds"]:
        return "<p>One sequence: no sequence to leave out.</p>"
    head = "".join(f"<th>{n}</th>" for n in ("left out", "chosen on the others", "there", "on the left-out one",
                                              "the starting config on it", "the best trial on it"))
    body = "".join(f"<tr><td>{html.escape(f['left_out'])}</td><td>trial {f['chosen']}</td>"
                   f"<td>{100 * f['on_the_others']:.2f}</td><td>{100 * f['on_the_left_out']:.2f}</td>"
                   f"<td>{100 * f['start_on_the_left_out']:.2f}</td><td>{100 * f['best_on_the_left_out']:.2f}</td>"
                   "</tr>" for f in found["folds"])
    return (f'<figure id="folds"><table><tr>{head}</tr>{body}</table><figcaption>Leaving each sequence out: the '
            f"trial the search picks on the others, its {found['objective']} there and on the sequence left out, "
            "beside the starting config's and the best trial's on it (what a choice made elsewhere is worth)."
            "</figcaption></figure>")


def _scatter(found, key) -> str:
    points = [(float(v), r["all"]) for r in found["trials"] if (v := _value(r, key)) is not None and _number(v)]
    if len(points) < 2:
        return ""
    low, high = min(p[0] for p in points), max(p[0] for p in points)
    ys = [p[1] for p in points]
    y_low, y_high = min(ys), max(ys) if max(ys) > min(ys) else min(ys) + 1e-3
    place = lambda x, y: (LEFT + (x - low) / ((high - low) or 1) * (WIDTH - LEFT - 10),   # noqa: E731
                          10 + (1 - (y - y_low) / (y_high - y_low)) * HEIGHT)
    dots = "".join('<circle cx="{:.1f}" cy="{:.1f}" r="3" fill="#2171b5" fill-opacity="0.7"/>'.format(*place(x, y))
                   for x, y in points)
    axes = (f'<text x="{LEFT - 4}" y="14" text-anchor="end">{100 * y_high:.1f}</text>'
            f'<text x="{LEFT - 4}" y="{10 + HEIGHT}" text-anchor="end">{100 * y_low:.1f}</text>'
            f'<text x="{LEFT}" y="{HEIGHT + 26}">{low:g}</text>'
            f'<text x="{WIDTH - 10}" y="{HEIGHT + 26}" text-anchor="end">{high:g}</text>')
    return (f'<figure><svg width="{WIDTH}" height="{HEIGHT + 32}">{axes}{dots}</svg><figcaption>'
            f"{found['objective']} over all sequences against <code>{html.escape(key)}</code>, a dot a trial."
            "</figcaption></figure>")


def _number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False
