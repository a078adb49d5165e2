"""Peer trackers on MOT17's public detections, scored on the first halves as mptjax is.

Two steps, in two environments (the peers are measuring tools, never our dependencies;
roboflow's ``trackers`` pulls the GUI OpenCV, which must not sit beside our headless one):

  python -m venv /tmp/peers && /tmp/peers/bin/pip install trackers==2.6.1 visiontrack-cpp==0.1.1 ioutrack-rs==0.4.0
  /tmp/peers/bin/python experiments/mot17_peers.py track --out /tmp/peers_mot17     # numpy + the peers only
  python experiments/mot17_peers.py score /tmp/peers_mot17 [--json OUT.json]        # mptjax's scorer

``track`` runs every peer over the seven whole sequences (each frame's detections, every one
with its score; frame rate from seqinfo.ini; defaults otherwise, as ../shared/PEERS.md) and
writes OUT/<tracker>/<sequence>.txt. BoT-SORT runs twice: with the camera motion of gmc.txt
(its CMC's estimate replaced by the file's map into the frame: there are no images) and
without. ``score`` scores frames 1 .. n//2+1 with the MOT17 protocol and prints the table.
"""

import argparse
import configparser
import json
import sys
import time
from pathlib import Path

import numpy as np

MOT17 = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mot17"
SEQUENCES = ("MOT17-02", "MOT17-04", "MOT17-05", "MOT17-09", "MOT17-10", "MOT17-11", "MOT17-13")


def _sequence(name):
    ini = configparser.ConfigParser()
    ini.read(MOT17 / name / "seqinfo.ini")
    length, rate = int(ini["Sequence"]["seqLength"]), float(ini["Sequence"]["frameRate"])
    det = np.loadtxt(MOT17 / name / "det" / "det.txt", delimiter=",", ndmin=2)
    gmc = np.loadtxt(MOT17 / name / "gmc.txt", ndmin=2)[:, 1:].reshape(-1, 2, 3)
    frames = [det[det[:, 0] == f] for f in range(1, length + 1)]
    return length, rate, [np.c_[d[:, 2:4], d[:, 2:4] + d[:, 4:6]] for d in frames], [d[:, 6] for d in frames], gmc


def _roboflow(kind, cmc):
    """A ``trackers`` tracker whose update takes (xyxy, scores, frame number) -> rows."""
    def make(rate, gmc):
        import supervision as sv
        import trackers

        if kind == "botsort":
            tracker = trackers.BoTSORTTracker(frame_rate=rate, enable_cmc=cmc)
            if cmc:
                state = {"frame": 0}
                tracker.cmc.estimate = lambda frame, dets=None: gmc[state["frame"] - 1].astype(np.float32)
        else:
            tracker = {"bytetrack": trackers.ByteTrackTracker, "sort": trackers.SORTTracker,
                       "ocsort": trackers.OCSORTTracker}[kind](frame_rate=rate)

        def update(xyxy, scores, number):
            if kind == "botsort" and cmc:
                state["frame"] = number
            out = tracker.update(sv.Detections(xyxy=xyxy.astype(np.float32), confidence=scores.astype(np.float32)),
                                 **({"frame": np.zeros((1, 1, 3), np.uint8)} if kind == "botsort" else {}))
            keep = out.tracker_id >= 0
            return out.tracker_id[keep], out.xyxy[keep], out.confidence[keep]
        return update
    return make


def _visiontrack(rate, gmc):
    import visiontrack_cpp

    tracker = visiontrack_cpp.ByteTracker()

    def update(xyxy, scores, number):
        ids, boxes, confidence, _ = tracker.update(xyxy.astype(np.float64), scores.astype(np.float64))
        return ids, boxes, confidence
    return update


def _ioutrack(rate, gmc):
    import ioutrack

    tracker = ioutrack.Sort(max_age=1, min_hits=3, iou_threshold=0.3)

    def update(xyxy, scores, number):
        out = tracker.update(np.c_[xyxy, scores].astype(np.float64), return_all=False).reshape(-1, 5)
        return out[:, 4], out[:, :4], np.ones(len(out))
    return update


PEERS = {
    "botsort-gmc": _roboflow("botsort", True), "botsort": _roboflow("botsort", False),
    "bytetrack": _roboflow("bytetrack", False), "sort": _roboflow("sort", False),
    "ocsort": _roboflow("ocsort", False), "visiontrack-cpp": _visiontrack, "ioutrack-rs": _ioutrack,
}


def track(out, names):
    for peer in names:
        (out / peer).mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        for seq in SEQUENCES:
            length, rate, boxes, scores, gmc = _sequence(seq)
            update, lines = PEERS[peer](rate, gmc), []
            for f in range(length):
                for i, (x1, y1, x2, y2), s in zip(*update(boxes[f], scores[f], f + 1)):
                    lines.append(f"{f + 1},{int(i)},{x1:.2f},{y1:.2f},{x2 - x1:.2f},{y2 - y1:.2f},{s:.4f},-1,-1,-1\n")
            (out / peer / f"{seq}.txt").write_text("".join(lines))
        print(f"{peer}: {time.perf_counter() - start:.1f} s", flush=True)


def score(out, json_path):
    import warnings

    from mptjax.eval import score_tables
    from mptjax.io import mot

    table = {}
    for folder in sorted(p for p in out.iterdir() if p.is_dir()):
        tables = []
        for seq in SEQUENCES:
            length = mot.read_seqinfo(MOT17 / seq / "seqinfo.ini").length
            tables.append((seq, mot.read_ground_truth(MOT17 / seq / "gt" / "gt.txt"),
                           mot.read_results(folder / f"{seq}.txt"), 1, length // 2 + 1))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            metrics = score_tables(tables, benchmark="MOT17")
        table[folder.name] = metrics
        c = metrics["COMBINED"]
        print(f"| {folder.name} | {100 * c['HOTA']:.2f} | {100 * c['MOTA']:.2f} | {100 * c['IDF1']:.2f} | "
              f"{int(c['IDSW'])} | {100 * c['MOTP']:.2f} |")
    if json_path:
        json_path.write_text(json.dumps({"date": time.strftime("%Y-%m-%d"), "command": " ".join(sys.argv),
                                         "runs": table}, indent=1, default=float))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="step", required=True)
    t = sub.add_parser("track")
    t.add_argument("--out", type=Path, required=True)
    t.add_argument("--peers", nargs="+", default=list(PEERS), choices=list(PEERS))
    s = sub.add_parser("score")
    s.add_argument("out", type=Path)
    s.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    if args.step == "track":
        track(args.out, args.peers)
    else:
        print("| tracker | HOTA | MOTA | IDF1 | IDSW | MOTP |\n|---|---|---|---|---|---|")
        score(args.out, args.json)


if __name__ == "__main__":
    main()
