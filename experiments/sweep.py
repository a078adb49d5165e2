"""Grid search over config keys on the dev splits; prints one row per setting.

  python experiments/sweep.py --splits tud pets-tune \
      --grid tracker.max_age=15,30,60 --grid detections.min_confidence=0,0.5 [--config FILE]

Tune on ``tud`` and ``pets-tune`` (PETS09-S2L1 frames 1-300) only; ``pets-test`` is for
reporting. Values are parsed as YAML. Writes JSON lines with --jsonl FILE.
"""

import argparse
import itertools
import json
from pathlib import Path

import yaml

from common import SPLITS, run_split
from mptjax import config

FIELDS = ("HOTA", "MOTA", "IDF1", "IDSW", "Frag", "FP", "FN")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path)
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...")
    parser.add_argument("--splits", nargs="+", default=["tud", "pets-tune"], choices=SPLITS)
    parser.add_argument("--jsonl", type=Path)
    args = parser.parse_args()
    keys, values = [], []
    for item in args.grid:
        key, _, raw = item.partition("=")
        keys.append(key)
        values.append([yaml.safe_load(v) for v in raw.split(",")])
    head = " ".join(f"{k.split('.')[-1]:>14}" for k in keys)
    cols = " | ".join(" ".join(f"{f:>6}" for f in FIELDS) for _ in args.splits)
    print(f"{head} | {cols}    ({' | '.join(args.splits)})")
    out = args.jsonl.open("w") if args.jsonl else None
    for combo in itertools.product(*values):
        overrides = args.overrides + [f"{k}={yaml.safe_dump(v).strip().removesuffix('...').strip()}"
                                      for k, v in zip(keys, combo)]
        cfg = config.load(args.config, overrides)
        cells, record = [], {"overrides": overrides}
        for split in args.splits:
            m = run_split(cfg, split)[0]["COMBINED"]
            record[split] = m
            cells.append(" ".join(f"{100 * m[f]:6.2f}" if f in ("HOTA", "MOTA", "IDF1")
                                  else f"{int(m[f]):6d}" for f in FIELDS))
        print(" ".join(f"{str(v):>14}" for v in combo) + " | " + " | ".join(cells), flush=True)
        if out:
            out.write(json.dumps(record) + "\n")


if __name__ == "__main__":
    main()
