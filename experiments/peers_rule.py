"""The rule the defaults are chosen by, over ``peers.py score --json`` reports (any environment).

A report holds every tracker's metrics on some cases, scored on one set of detections: as the
harness prepared them (seed 0) or jittered by ``score --seed S``. A case's margin is the smaller
of mptjax's HOTA and IDF1 leads over the best peer's (points, < 0 where a peer is ahead in
either). Reports of one name (their file's stem) in several folders are one candidate: other
cases, or the same cases under other seeds, where a case's margin is the mean over its seeds (a
crossing decided by a near-tie moves with a sub-pixel jitter; its mean does not flip with it).

    python experiments/peers.py choose A.json B.json ...
"""

import json
from pathlib import Path

import numpy as np


def margins(report: dict) -> dict:
    """A ``score --json`` report -> {case: margin}: the smaller of mptjax's HOTA and IDF1 leads
    over the best peer's (points; < 0 where a peer is ahead in either)."""
    label, out = report["label"], {}
    for case, metrics in report["cases"].items():
        peers = [m for k, m in metrics.items() if k != label]
        ours = metrics[label]
        out[case] = 100 * min(ours[f] - max(m[f] for m in peers) for f in ("HOTA", "IDF1"))
    return out


def candidates_of(reports: dict) -> dict:
    """{path: report} -> {candidate: {case: {seed: margin}}}; a candidate is a file stem."""
    out = {}
    for path, report in reports.items():
        seed = int(report.get("seed", 0))
        for case, margin in margins(report).items():
            seeds = out.setdefault(Path(path).stem, {}).setdefault(case, {})
            if seed in seeds:
                raise SystemExit(f"{path}: {Path(path).stem} has case {case} under seed {seed} twice")
            seeds[seed] = margin
    return out


def _common_cases(candidates: dict) -> list:
    """The cases every candidate has, each under the same seeds for all (else a one-line error)."""
    cases = sorted(set.intersection(*(set(c) for c in candidates.values())))
    for case in cases:
        seeds = {name: sorted(c[case]) for name, c in candidates.items()}
        if len({tuple(s) for s in seeds.values()}) > 1:
            raise SystemExit(f"case {case}: the candidates were scored under different seeds: {seeds}")
    return cases


def _standing(margins: dict, cases) -> tuple:
    """What the rule ranks by: (cases ahead of every peer, the worst margin, the mean margin
    to 0.1 point: means closer than that are a near-tie apart)."""
    values = [margins[k] for k in cases]
    return sum(v >= 0 for v in values), min(values), round(sum(values) / len(values), 1)


def rule(candidates: dict, cases) -> str:
    """The defaults' rule over {candidate: {case: margin}}: the candidate ahead of every peer
    (margin >= 0) on the most of ``cases``, the largest worst margin breaking ties (the one a
    peer beats by the least), then the largest mean margin; of candidates still tied, the
    first given."""
    return max(candidates, key=lambda c: _standing(candidates[c], cases))


def choose(paths):
    """Prints the rule's choice leaving each case out, on all cases, and every candidate's margins."""
    seeded = candidates_of({p: json.loads(Path(p).read_text()) for p in paths})
    cases = _common_cases(seeded)
    candidates = {n: {k: float(np.mean(list(c[k].values()))) for k in cases} for n, c in seeded.items()}
    print("| left out | chosen on the other cases | ahead there | its margin on the left-out case |")
    print("|---|---|---|---|")
    for out in cases:
        rest = [c for c in cases if c != out]
        pick = rule(candidates, rest)
        ahead = sum(candidates[pick][k] >= 0 for k in rest)
        print(f"| {out} | {pick} | {ahead} of {len(rest)} | {candidates[pick][out]:+.2f} |")
    best = _standing(candidates[rule(candidates, cases)], cases)
    tied = [c for c in candidates if _standing(candidates[c], cases) == best]
    print(f"\nOn all {len(cases)} cases: {', '.join(tied)}{' (tied)' if len(tied) > 1 else ''}.\n")
    seeds = {k: len(next(iter(seeded.values()))[k]) for k in cases}
    print("Margins: the smaller of HOTA and IDF1 minus the best peer's, points"
          + (", the mean over a case's seeds (their range after it)" if max(seeds.values()) > 1 else "") + ".\n")
    heads = [f"{k} ({seeds[k]} seeds)" if seeds[k] > 1 else k for k in cases]
    print("| candidate | ahead | worst | mean | " + " | ".join(heads) + " |\n" + "|---" * (len(cases) + 4) + "|")
    for label in sorted(candidates, key=lambda c: tuple(-x for x in _standing(candidates[c], cases))):
        m, (ahead, worst, mean) = candidates[label], _standing(candidates[label], cases)
        cells = [f"{m[k]:+.2f}" + (f" ({min(v):+.1f}..{max(v):+.1f})" if len(v := list(seeded[label][k].values())) > 1
                                    else "") for k in cases]
        print(f"| {label} | {ahead} | {worst:+.2f} | {mean:+.1f} | " + " | ".join(cells) + " |")


def falls(tuned_path, held_out_path):
    """Two ``score --frames`` reports of the same trackers (the frames settings were chosen on,
    then frames held out) -> each case's HOTA and IDF1 fall from one to the other: mptjax's
    beside the best peer's (the peer best on the first) and the peers' median; "no more than":
    mptjax's fall is at most one of the two."""
    tuned, held = (json.loads(Path(p).read_text()) for p in (tuned_path, held_out_path))
    label = tuned["label"]
    print("| case | metric | mptjax | its fall | best peer | its fall | peers' median fall | no more than |")
    print("|---|---|---|---|---|---|---|---|")
    for case in tuned["cases"]:
        a, b = tuned["cases"][case], held["cases"][case]
        for f in ("HOTA", "IDF1"):
            fall = {t: 100 * (a[t][f] - b[t][f]) for t in a}
            peers = [t for t in a if t != label]
            best = max(peers, key=lambda t: a[t][f])
            median = float(np.median([fall[t] for t in peers]))
            print(f"| {case} | {f} | {100 * a[label][f]:.2f} -> {100 * b[label][f]:.2f} | {fall[label]:+.2f} | "
                  f"{best} {100 * a[best][f]:.2f} -> {100 * b[best][f]:.2f} | {fall[best]:+.2f} | {median:+.2f} | "
                  f"{'yes' if fall[label] <= max(fall[best], median) else 'no'} |")

