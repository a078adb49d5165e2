"""Shared helpers for the experiment scripts: the dev splits of the shared MOT15 data."""

import tempfile
from pathlib import Path

from mptjax.eval import score_tables
from mptjax.io import mot
from mptjax.io.sequence import load_sequence
from mptjax.runs.batch import track_sequences

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mot15"

# name -> (sequence folder, first frame, last frame). PETS09-S2L1 has gt for 1-397 only:
# frames 1-300 are for tuning, 301-397 for checking.
SPLITS = {
    "tud": [("TUD-Campus", 1, 71), ("TUD-Stadtmitte", 1, 179)],
    "pets-tune": [("PETS09-S2L1", 1, 300)],
    "pets-test": [("PETS09-S2L1", 301, 397)],
    "pets-dev": [("PETS09-S2L1", 1, 397)],
}


def run_split(cfg, split, data=DATA):
    """Track and score one split. Returns (metrics by sequence + COMBINED, Timing).

    Results go through a written MOTChallenge file, so the numbers equal those of
    ``mptjax track ... --eval`` and ``mptjax eval``.
    """
    seqs = [load_sequence(data / name, (first, last)) for name, first, last in SPLITS[split]]
    results, timing = track_sequences(seqs, cfg, progress=None)
    tables = []
    with tempfile.TemporaryDirectory() as tmp:
        for seq in seqs:
            mot.write_results(Path(tmp) / f"{seq.name}.txt", results[seq.name])
            tables.append((seq.name, mot.read_ground_truth(seq.gt_path),
                           mot.read_results(Path(tmp) / f"{seq.name}.txt"), seq.first_frame,
                           seq.last_frame))
    return score_tables(tables, benchmark="MOT15"), timing
