"""A live stream tracked as it comes: PETS09-S2L1 served as an IP camera serves it (MJPEG over
HTTP on loopback, ``mptjax.io.mjpeg_server``) at --fps, tracked by `mptjax track URL` with its
defaults in its own process. Prints JSON: frames received, detected and covered by rows, the
lag of rows behind their frames, and HOTA on --score (frames arrive in order, so arrival
number k is video frame k).

    python experiments/bench_live.py --fps 10 --frames 397 > experiments/results_bench_live_DATE.json

The offline run to compare with: `mptjax track ../shared/data/video/PETS09-S2L1.avi --frames
1-397` scored on the same frames (`experiments/bench_phases.py --gt` prints it).
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mptjax.io.mjpeg_server import MjpegServer, jpeg_frames

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--video", type=Path, default=DATA / "video" / "PETS09-S2L1.avi")
    parser.add_argument("--gt", type=Path, default=DATA / "mot15" / "PETS09-S2L1")
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--frames", type=int, default=397)
    parser.add_argument("--score", default="301-397")
    args = parser.parse_args()
    frames = jpeg_frames(args.video, args.frames)
    with tempfile.TemporaryDirectory() as tmp:
        out, gt_root = Path(tmp) / "live", Path(tmp) / "gt"
        gt_root.mkdir()
        (gt_root / "stream").symlink_to(args.gt.resolve())     # the live run's sequence is "stream"
        with MjpegServer(frames, args.fps) as server:
            began = time.perf_counter()
            subprocess.run(["mptjax", "track", server.url, "--out", str(out), "--quiet"], check=True)
            wall = time.perf_counter() - began
        summary = json.loads((out / "summary.json").read_text())
        subprocess.run(["mptjax", "eval", str(out), "--gt", str(gt_root), "--frames", args.score, "--json",
                        str(out / "scored.json")], check=True, capture_output=True)
        scored = json.loads((out / "scored.json").read_text())["COMBINED"]
        live = summary["live"]["stream"]                        # by source name
        report = {"served": {"frames": len(frames), "fps": args.fps}, "wall_s": round(wall, 2), "live": live,
                  "frames_covered": summary["frames"], "covered_share": round(summary["frames"] / len(frames), 3),
                  "seconds": summary["seconds"], "score_frames": args.score,
                  "HOTA": round(100 * scored["HOTA"], 2), "IDF1": round(100 * scored["IDF1"], 2),
                  "MOTA": round(100 * scored["MOTA"], 2)}
    json.dump(report, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
