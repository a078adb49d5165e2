"""Grid search over config keys on the dev splits; prints one row per setting.

(`mptjax sweep` does the same for any sequence folders and keeps a run directory per
setting; this script scores the fixed dev splits side by side, for tuning.)

  python experiments/sweep.py --splits tud pets-tune \
      --grid tracker.max_age=15,30,60 --grid detections.min_confidence=0,0.5 [--config FILE]

Tune on ``tud`` and ``pets-tune`` (PETS09-S2L1 frames 1-300) only; ``pets-test`` is for
reporting. Values are parsed as YAML. Writes JSON lines with --jsonl FILE.
"""

import argparse
import json
from pathlib import Path

from common import SPLITS, run_split

from mptjax import config
from mptjax.runs import sweep

FIELDS = ("HOTA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", type=Path)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...")
    parser.add_argument("--splits", nargs="+", default=["tud", "pets-tune"], choices=SPLITS)
    parser.add_argument("--jsonl", type=Path)
    args = parser.parse_args()
    combos = sweep.grid(args.grid)
    keys = [item.partition("=")[0] for item in args.grid]
    head = " ".join(f"{k.split('.')[-1]:>14}" for k in keys)
    cols = " | ".join(" ".join(f"{f:>6}" for f in FIELDS) for _ in args.splits)
    print(f"{head} | {cols}    ({' | '.join(args.splits)})")
    out = args.jsonl.open("w") if args.jsonl else None
    for combo in combos:
        overrides = args.overrides + combo
        cfg = config.load(args.config, overrides)
        cells, record = [], {"overrides": overrides}
        for split in args.splits:
            m = run_split(cfg, split)[0]["COMBINED"]
            record[split] = m
            cells.append(" ".join(f"{100 * m[f]:6.2f}" if f in ("HOTA", "MOTA", "IDF1")
                                  else f"{int(m[f]):6d}" for f in FIELDS))
        values = [c.partition("=")[2] for c in combo]
        print(" ".join(f"{v:>14}" for v in values) + " | " + " | ".join(cells), flush=True)
        if out:
            out.write(json.dumps(record) + "\n")


if __name__ == "__main__":
    main()
