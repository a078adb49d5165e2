"""SHA-256 of the rows a set of runs writes: every shipped tracking config, both loops, camera
motion and a detector. A refactoring that must not change behaviour leaves every digest equal.

    python experiments/rows_digest.py > /tmp/before.json    # on the old commit
    python experiments/rows_digest.py > /tmp/after.json     # on the new one
    diff /tmp/before.json /tmp/after.json

Each run is `runs.track_run` (what `mptjax track` does), its config a shipped file (or the
built-in defaults for the detector runs, as a bare `mptjax track VIDEO` takes them).
"""

import hashlib
import json
import sys
import tempfile
from pathlib import Path

from mptjax import config, runs
from mptjax.appearance import prepass
from mptjax.runs.detection import DetectorSpec

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
PETS, TUD = DATA / "mot15" / "PETS09-S2L1", DATA / "mot15" / "TUD-Stadtmitte"
VIDEO = DATA / "video" / "PETS09-S2L1.avi"
MOT17 = DATA / "mot17" / "MOT17-09"
TRACKING = ["default", "deepsort", "sort", "video_sparse", "appearance", "video", "video_appearance",
            *(f"ablation/{p.stem}" for p in sorted((ROOT / "configs" / "ablation").glob("*.yaml")))]


def digest(cfg, sources, frames=None, video=None, detector=None):
    """sha256 of each sequence's written rows."""
    with tempfile.TemporaryDirectory() as tmp:
        spec = runs.RunSpec(tuple(map(str, sources)), frames, str(video) if video else None, detector)
        runs.track_run(spec, cfg, tmp)
        return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()[:16]
                for p in sorted(Path(tmp).glob("*.txt")) if not p.name.endswith(".det.txt")}


def main():
    out = {}
    load = lambda name, *overrides: config.load(ROOT / "configs" / f"{name}.yaml", list(overrides))
    for name in TRACKING:     # configs with appearance from frames: PETS09-S2L1 with its video
        cfg = load(name)
        out[name] = digest(cfg, [PETS], (1, 60), VIDEO) if prepass.from_frames(cfg) else \
            digest(cfg, [PETS, TUD], (1, 150))
        print(name, out[name], file=sys.stderr)
    out["default, tracker.loop=device"] = digest(load("default", "tracker.loop=device"), [PETS, TUD], (1, 150))
    out["deepsort, tracker.loop=device"] = digest(load("deepsort", "tracker.loop=device"), [PETS], (1, 150))
    out["default, MOT17-09"] = digest(load("default"), [MOT17], (1, 150))
    out["default, MOT17-09, tracker.loop=device"] = digest(load("default", "tracker.loop=device"), [MOT17], (1, 150))
    video = config.load(defaults=config.VIDEO_DEFAULTS)
    out["video defaults, yolox"] = digest(video, [VIDEO], (1, 60), detector=DetectorSpec("yolox"))
    sparse = config.load(defaults=config.VIDEO_SPARSE_DEFAULTS)
    out["video sparse defaults, yolox every 3"] = digest(sparse, [VIDEO], (1, 60),
                                                         detector=DetectorSpec("yolox", every=3))
    print(json.dumps(out, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
