"""mptjax's defaults beside the peer trackers on exactly the same detections, case by case.

Three steps, in two environments (the peers are measuring tools, never our dependencies;
roboflow's ``trackers`` pulls the GUI OpenCV, which must not sit beside our headless one):

  python experiments/peers.py prepare --out /tmp/peercases          # mptjax: clips + detections
  python -m venv /tmp/peers && /tmp/peers/bin/pip install trackers==2.6.1 visiontrack-cpp==0.1.1 ioutrack-rs==0.4.0
  /tmp/peers/bin/python experiments/peers.py track /tmp/peercases   # the peers (numpy, cv2, trackers)
  python experiments/peers.py score /tmp/peercases [--config F] [--set k=v ...] [--json OUT.json]
  python experiments/peers.py choose A.json B.json ...   # the defaults' rule, leaving each case out
  python experiments/peers.py score ... --frames 1-300 --json T.json   # then --frames 301-397 --json H.json
  python experiments/peers.py falls T.json H.json        # each tracker's fall from tuned to held-out frames

``prepare`` writes each case of ``CASES`` under OUT/<case>/: video cases get their clip
(``make_pan.py``: still windows of several sizes and positions, people crossing their edges,
and a panning window; ``make_crowd.py``: 2x2 tiles at half size), cut from PETS09-S2L1
frames 1-397 (the dev frames), and the detections
``mptjax detect`` finds in it (the default detector, YOLOX-Nano at its default input size);
det.txt cases (TUD, PETS09-S2L1's public detections, MOT17's public FRCNN) use the shared
sequences as they are. ``track`` runs every peer with its defaults (the sequence's frame rate)
on every detection with its score and writes OUT/<case>/peers/<peer>/<SEQ>.txt; BoT-SORT gets
the decoded frames of video cases for its own camera-motion estimate, and MOT17's gmc.txt
(its CMC's estimate replaced by the file's map: there are no images). ``score`` tracks every
case with mptjax (``runs``-equivalent: the video defaults with camera motion estimated from
the frames for video cases, the det.txt defaults for det.txt cases; or --config/--set on top
of those), scores it and the peers with mptjax's scorer (MOTChallenge rules; MOT17's for MOT17)
and prints one table per case and the summary: mptjax against the best peer by HOTA and IDF1.
``choose`` reads ``score --json`` reports, one per candidate setting (named by file), and applies
the rule the defaults were chosen by (``peers_rule``) to all cases and to every case left out.
``track --seeds 1 2 3`` and ``score --seed S`` run every tracker on the detections jittered by a
seed (``jittered``: each corner moved by 1% of the box's height), so that ``choose`` can rank on
a case's mean over seeds instead of one draw of its near-ties.
"""

import argparse
import configparser
import itertools
import json
import os
import subprocess
import sys
import time
import zlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import peers_rule

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
PETS = SHARED / "mot15" / "PETS09-S2L1"
PETS_VIDEO = SHARED / "video" / "PETS09-S2L1.avi"
CROWD_FRAMES = 100
MOT17_SEQUENCES = ("MOT17-02", "MOT17-04", "MOT17-05", "MOT17-09", "MOT17-10", "MOT17-11", "MOT17-13")


@dataclass(frozen=True)
class Case:
    """One row of the table: sequences tracked and scored together.

    window: for a PETS09-S2L1 clip, ``make_pan.py``'s arguments (None: det.txt sequences as
    they are in ``sequences``); the clip is frames 1-397, scored whole.
    """

    name: str
    sequences: tuple[str, ...] = ()       # shared folders, relative to SHARED (det.txt cases)
    window: tuple[str, ...] | None = None  # make_pan.py arguments (video cases)
    full_frame: bool = False              # the PETS video itself, frames 1-397
    crowd: bool = False                   # make_crowd.py's 2x2 tiles of frames 1-397, 100 frames
    benchmark: str = "MOT15"

    @property
    def video(self) -> bool:
        return self.window is not None or self.full_frame or self.crowd


def _still(size, corner):
    """make_pan arguments for a still window of ``size`` (WxH) with its top-left at ``corner``."""
    (x, y), (w, h) = corner, size
    return ("--static", "--size", f"{w}x{h}", "--amplitude", f"{2 * x}x{2 * y}")


CASES = {c.name: c for c in (
    Case("pets-full", full_frame=True),
    Case("pets-window-640x480-centre", window=_still((640, 480), (64, 48))),
    Case("pets-window-512x384-top-left", window=_still((512, 384), (0, 0))),
    Case("pets-window-512x384-bottom-right", window=_still((512, 384), (256, 192))),
    Case("pets-window-384x288-centre", window=_still((384, 288), (192, 144))),
    Case("pets-pan-640x480", window=()),
    Case("pets-crowd-2x2", crowd=True),
    Case("pets-public", sequences=("mot15/PETS09-S2L1",)),
    Case("tud-public", sequences=("mot15/TUD-Campus", "mot15/TUD-Stadtmitte")),
    Case("mot17-public", sequences=tuple(f"mot17/{s}" for s in MOT17_SEQUENCES), benchmark="MOT17"),
)}

# The cases that are PETS09-S2L1's frames 1-397 frame for frame (the crowd clip's tiles mix them), so
# that ``score --frames`` can split them into the frames settings were chosen on and the held-out ones.
SPLIT_CASES = tuple(n for n, c in CASES.items() if c.full_frame or c.window is not None
                    or c.sequences == ("mot15/PETS09-S2L1",))


@dataclass(frozen=True)
class Sequence:
    """What every tracker of a case reads: the folder (seqinfo, det, gt), frames, the video."""

    folder: Path
    first: int
    last: int
    video: Path | None
    detections: Path

    @property
    def name(self) -> str:
        return self.folder.name


def sequences(root: Path, case: Case, seed: int = 0) -> list[Sequence]:
    """The case's sequences, as ``prepare`` laid them out under root/<case>; seed > 0: their
    detections jittered by that seed (``jittered``), written under root/<case>/jitter-<seed>/
    the first time they are asked for."""
    if seed:
        return [replace(s, detections=jittered(s.detections, root / case.name / f"jitter-{seed}" / f"{s.name}.det.txt",
                                               seed)) for s in sequences(root, case)]
    if case.full_frame:
        return [Sequence(PETS, 1, 397, PETS_VIDEO, root / case.name / "det.txt")]
    if case.window is not None:
        name = "PETS09-S2L1-" + ("static" if "--static" in case.window else "pan")
        folder = root / case.name / name
        return [Sequence(folder, 1, 397, root / case.name / f"{name}.avi", folder / "det" / "det.txt")]
    if case.crowd:
        folder = root / case.name / "PETS09-S2L1-crowd"
        return [Sequence(folder, 1, CROWD_FRAMES, root / case.name / f"{folder.name}.avi", folder / "det" / "det.txt")]
    out = []
    for rel in case.sequences:
        folder = SHARED / rel
        length = _seqinfo(folder)[0]
        last = length // 2 + 1 if case.benchmark == "MOT17" else (397 if folder.name == "PETS09-S2L1" else length)
        out.append(Sequence(folder, 1, last, None, folder / "det" / "det.txt"))
    return out


# A seed's jitter: each box corner moved by a normal of this standard deviation in box heights (1% of
# a 60 px person is 0.6 px): below what the detectors' boxes move by from frame to frame, so it
# changes no tracker's quality, only which way the near-ties (a crossing's two assignments within a
# hair of each other) fall; scoring under a few seeds tells a lead from a coin flip.
JITTER = 0.01


def jittered(source: Path, out: Path, seed: int) -> Path:
    """det.txt ``source`` with each box's corners moved by N(0, (JITTER x its height)^2) px, drawn
    from ``seed`` and the file's name (so every tracker, in either environment, reads the same
    boxes), every other column as it was -> ``out`` (kept: written once, whole, then renamed)."""
    if out.is_file():
        return out
    rows = np.loadtxt(source, delimiter=",", ndmin=2)
    noise = np.random.default_rng([seed, zlib.crc32(out.name.encode())]).normal(size=(len(rows), 4))
    heights = rows[:, 5:6]
    corners = np.c_[rows[:, 2:4], rows[:, 2:4] + rows[:, 4:6]] + JITTER * heights * noise
    rows[:, 2:4] = corners[:, :2]
    rows[:, 4:6] = np.maximum(corners[:, 2:] - corners[:, :2], 1.0)   # a box stays at least a pixel wide
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(out.name + f".{os.getpid()}.tmp")   # not io.atomic: the peers' venv has no mptjax
    np.savetxt(temporary, rows, fmt=["%d", "%d"] + ["%.3f"] * 4 + ["%.6g"] * (rows.shape[1] - 6), delimiter=",")
    temporary.replace(out)
    return out


def _peers_folder(root: Path, name: str, seed: int) -> Path:
    """Where the peers' rows of a case (under a seed's jitter) are written and read."""
    return root / name / ("peers" if seed == 0 else f"jitter-{seed}/peers")


def _seqinfo(folder):
    ini = configparser.ConfigParser()
    ini.read(folder / "seqinfo.ini")
    return int(ini["Sequence"]["seqLength"]), float(ini["Sequence"]["frameRate"])


# ---------------------------------------------------------------------------------------------
# prepare (mptjax's environment)

def prepare(root: Path, names):
    for name in names:
        case = CASES[name]
        if not case.video:
            continue
        here = Path(__file__).resolve().parent
        if case.window is not None:
            subprocess.run([sys.executable, str(here / "make_pan.py"), "--out", str(root / name), *case.window],
                           check=True)
        if case.crowd:
            subprocess.run([sys.executable, str(here / "make_crowd.py"), "--out", str(root / name),
                            "--frames", str(CROWD_FRAMES), "--source-frames", "397"], check=True)
        (seq,) = sequences(root, case)
        if case.window is not None:
            (seq.folder / "gmc.txt").unlink()             # every tracker estimates it from the frames
        seq.detections.parent.mkdir(parents=True, exist_ok=True)
        seq.detections.unlink(missing_ok=True)   # make_pan's cut public boxes: YOLOX's replace them
        source = [str(seq.folder), "--video", str(seq.video)]
        subprocess.run(["mptjax", "detect", *source, "--frames", f"{seq.first}-{seq.last}",
                        "--out", str(seq.detections), "--quiet"], check=True)
        print(f"{name}: {seq.detections}", flush=True)


# ---------------------------------------------------------------------------------------------
# track (the peers' environment: numpy, cv2 and the peers only)

def _detections(seq):
    det = np.loadtxt(seq.detections, delimiter=",", ndmin=2)
    det = det[(det[:, 0] >= seq.first) & (det[:, 0] <= seq.last)]
    frames = [det[det[:, 0] == f] for f in range(seq.first, seq.last + 1)]
    return [np.c_[d[:, 2:4], d[:, 2:4] + d[:, 4:6]] for d in frames], [d[:, 6] for d in frames]


def _frames(seq):
    """The sequence's decoded BGR frames in order (then None for ever; only None without a video)."""
    import cv2

    if seq.video is None:
        yield from itertools.repeat(None)
    capture = cv2.VideoCapture(str(seq.video))
    for _ in range(seq.first - 1):
        capture.read()
    while True:
        ok, image = capture.read()
        yield image if ok else None


def _roboflow(kind, cmc=False):
    """A ``trackers`` tracker: make(rate, gmc) -> update(xyxy, scores, frame number, image) -> rows."""
    def make(rate, gmc):
        import supervision as sv
        import trackers

        if kind == "botsort":
            tracker = trackers.BoTSORTTracker(frame_rate=rate, enable_cmc=cmc)
            if cmc and gmc is not None:
                state = {"frame": 0}
                tracker.cmc.estimate = lambda frame, dets=None: gmc[state["frame"] - 1].astype(np.float32)
        else:
            tracker = {"bytetrack": trackers.ByteTrackTracker, "sort": trackers.SORTTracker,
                       "ocsort": trackers.OCSORTTracker, "cbiou": trackers.CBIoUTracker}[kind](frame_rate=rate)

        def update(xyxy, scores, number, image):
            extra = {}
            if kind == "botsort" and cmc:
                if gmc is not None:
                    state["frame"] = number
                    image = np.zeros((1, 1, 3), np.uint8)
                extra["frame"] = image
            out = tracker.update(sv.Detections(xyxy=xyxy.astype(np.float32), confidence=scores.astype(np.float32)),
                                 **extra)
            keep = out.tracker_id >= 0
            return out.tracker_id[keep], out.xyxy[keep], out.confidence[keep]
        return update
    return make


def _visiontrack(rate, gmc):
    import visiontrack_cpp

    tracker = visiontrack_cpp.ByteTracker()

    def update(xyxy, scores, number, image):
        ids, boxes, confidence, _ = tracker.update(xyxy.astype(np.float64), scores.astype(np.float64))
        return ids, boxes, confidence
    return update


def _ioutrack(rate, gmc):
    import ioutrack

    tracker = ioutrack.Sort(max_age=1, min_hits=3, iou_threshold=0.3)      # ../shared/PEERS.md's settings

    def update(xyxy, scores, number, image):
        out = tracker.update(np.c_[xyxy, scores].astype(np.float64), return_all=False).reshape(-1, 5)
        return out[:, 4], out[:, :4], np.ones(len(out))
    return update


PEERS = {
    "botsort": _roboflow("botsort", cmc=True), "botsort-no-cmc": _roboflow("botsort"),
    "cbiou": _roboflow("cbiou"), "ocsort": _roboflow("ocsort"), "bytetrack": _roboflow("bytetrack"),
    "sort": _roboflow("sort"), "visiontrack-cpp": _visiontrack, "ioutrack-rs": _ioutrack,
}


def track(root: Path, names, peers, seeds=(0,)):
    for name, seed in itertools.product(names, seeds):
        for seq in sequences(root, CASES[name], seed):
            rate = _seqinfo(seq.folder)[1]
            gmc_path = seq.folder / "gmc.txt"
            gmc = np.loadtxt(gmc_path, ndmin=2)[:, 1:].reshape(-1, 2, 3) if gmc_path.is_file() else None
            boxes, scores = _detections(seq)
            for peer in peers:
                update, lines = PEERS[peer](rate, gmc), []
                images = _frames(seq) if peer == "botsort" else itertools.repeat(None)
                for k, image in zip(range(len(boxes)), images):
                    f = seq.first + k
                    for i, (x1, y1, x2, y2), s in zip(*update(boxes[k], scores[k], f, image)):
                        lines.append(f"{f},{int(i)},{x1:.2f},{y1:.2f},{x2 - x1:.2f},{y2 - y1:.2f},{s:.4f},-1,-1,-1\n")
                out = _peers_folder(root, name, seed) / peer / f"{seq.name}.txt"
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_text("".join(lines))
            print(f"{name} {seq.name}{f' (seed {seed})' if seed else ''}: {len(peers)} peers", flush=True)


# ---------------------------------------------------------------------------------------------
# score (mptjax's environment)

FIELDS = ("HOTA", "IDF1", "MOTA", "DetA", "AssA", "IDSW")


def mptjax_rows(root: Path, case: Case, cfg_file=None, overrides=(), seed=0):
    """Track the case with mptjax (one batch; seed > 0: its jittered detections): {sequence name: rows [N, 7]}."""
    from mptjax import config
    from mptjax.io.sequence import load_sequence
    from mptjax.runs.batch import track_sequences

    # What ``mptjax track VIDEO`` runs: the video defaults, camera motion estimated from the frames.
    defaults = {**config.VIDEO_DEFAULTS, "camera_motion": {"source": "frames"}} if case.video else None
    cfg = config.load(cfg_file, list(overrides), defaults=defaults)
    seqs = [load_sequence(s.folder, (s.first, s.last), detections=s.detections, video=s.video)
            for s in sequences(root, case, seed)]
    results, _ = track_sequences(seqs, cfg, progress=None)
    return results


def score_case(root: Path, case: Case, runs: dict, frames=None) -> dict:
    """runs: {label: {sequence name: rows}} -> {label: COMBINED metrics}; frames (first, last):
    score those frames only (tracked whole all the same)."""
    import warnings

    from mptjax.eval import score_tables
    from mptjax.io import mot

    out = {}
    for label, rows in runs.items():
        tables = [(s.name, mot.read_ground_truth(s.folder / "gt" / "gt.txt"), rows[s.name],
                   *((s.first, s.last) if frames is None else frames)) for s in sequences(root, case)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # MOT17's gt ends at the half: as meant
            out[label] = score_tables(tables, benchmark=case.benchmark)["COMBINED"]
    return out


def _cells(m):
    return [f"{100 * m[f]:.2f}" if f != "IDSW" else str(int(m[f])) for f in FIELDS]


def score(root: Path, names, cfg_file, overrides, json_path, quiet=False, frames=None, seed=0):
    from mptjax.io import mot

    label = "mptjax " + (cfg_file.name if cfg_file else "defaults") + "".join(f" {o}" for o in overrides)
    if seed:
        print(f"detections jittered by seed {seed} (peers.jittered)")
    if frames is not None:   # a split of PETS09-S2L1's frames: the cases that are its 397 frames
        names = [n for n in names if n in SPLIT_CASES]
    report, summary = {}, []
    for name in names:
        case = CASES[name]
        runs = {label: mptjax_rows(root, case, cfg_file, overrides, seed)}
        peer_folders = sorted(_peers_folder(root, name, seed).glob("*"))
        if seed and not peer_folders:
            raise SystemExit(f"{_peers_folder(root, name, seed)}: no peers' rows (peers.py track ... --seeds {seed})")
        for folder in peer_folders:
            runs[folder.name] = {s.name: mot.read_results(folder / f"{s.name}.txt") for s in sequences(root, case)}
        metrics = score_case(root, case, runs, frames)
        report[name] = metrics
        if not quiet:
            print(f"\n### {name}\n\n| tracker | " + " | ".join(FIELDS) + " |\n" + "|---" * (len(FIELDS) + 1) + "|")
            for run, m in sorted(metrics.items(), key=lambda kv: -kv[1]["HOTA"]):
                print(f"| {run} | " + " | ".join(_cells(m)) + " |")
        peers = {k: v for k, v in metrics.items() if k != label}
        ours = metrics[label]
        best_hota = max(peers, key=lambda k: peers[k]["HOTA"]) if peers else None
        best_idf1 = max(peers, key=lambda k: peers[k]["IDF1"]) if peers else None
        summary.append((name, ours, best_hota and (best_hota, peers[best_hota]),
                        best_idf1 and (best_idf1, peers[best_idf1])))
    print(f"\n### Summary: {label} against the best peer (HOTA / IDF1)\n")
    print("| case | mptjax | best peer by HOTA | best peer by IDF1 | ahead |\n|---|---|---|---|---|")
    for name, ours, hota, idf1 in summary:
        ahead = bool(hota) and ours["HOTA"] >= hota[1]["HOTA"] and ours["IDF1"] >= idf1[1]["IDF1"]
        print(f"| {name} | {100 * ours['HOTA']:.2f} / {100 * ours['IDF1']:.2f} | "
              + (f"{hota[0]} {100 * hota[1]['HOTA']:.2f} | {idf1[0]} {100 * idf1[1]['IDF1']:.2f} | "
                 f"{'yes' if ahead else 'no'} |" if hota else "- | - | - |"))
    if json_path:
        cases = {c: {t: {f: round(float(m[f]), 6) for f in FIELDS} for t, m in runs.items()}
                 for c, runs in report.items()}
        git = lambda *a: subprocess.run(["git", *a], capture_output=True, text=True,   # noqa: E731
                                        cwd=Path(__file__).parent).stdout.strip()
        commit = git("rev-parse", "--short", "HEAD") + ("+uncommitted changes" if git("status", "--porcelain") else "")
        json_path.write_text(json.dumps({"date": time.strftime("%Y-%m-%d"), "command": " ".join(sys.argv),
                                         "label": label, "commit": commit, "seed": seed, "cases": cases},
                                        indent=1) + "\n")
    return report


def _frame_range(text: str) -> tuple[int, int]:
    """--frames A-B -> (A, B), 1 <= A <= B, or argparse's one-line error."""
    first, _, last = text.partition("-")
    if not (first.isdigit() and last.isdigit() and 1 <= int(first) <= int(last)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected A-B, frame numbers with 1 <= A <= B")
    return int(first), int(last)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="step", required=True)
    p = sub.add_parser("prepare")
    p.add_argument("--out", type=Path, required=True)
    t = sub.add_parser("track")
    t.add_argument("root", type=Path)
    t.add_argument("--peers", nargs="+", default=list(PEERS), choices=list(PEERS))
    t.add_argument("--seeds", nargs="+", type=int, default=[0],
                   help="0: the detections as prepared; S > 0: jittered by seed S (score --seed S)")
    s = sub.add_parser("score")
    s.add_argument("root", type=Path)
    s.add_argument("--config", type=Path, default=None)
    s.add_argument("--set", dest="overrides", action="append", default=[])
    s.add_argument("--json", type=Path, default=None)
    s.add_argument("--summary-only", action="store_true")
    s.add_argument("--frames", type=_frame_range, default=None,
                   help="A-B: score these of PETS09-S2L1's frames only (its cases)")
    s.add_argument("--seed", type=int, default=0,
                   help="S > 0: every tracker on the detections jittered by seed S (peers: track --seeds S)")
    for sp in (p, t, s):
        sp.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    f = sub.add_parser("falls")
    f.add_argument("tuned", type=Path, help="score --frames 1-300 --json report")
    f.add_argument("held_out", type=Path, help="score --frames 301-397 --json report")
    c = sub.add_parser("choose")
    c.add_argument("reports", nargs="+", type=Path,
                   help="score --json reports, one a candidate setting, each named by its file name "
                        "(reports of one name in other folders: that candidate's other cases)")
    args = parser.parse_args()
    if args.step == "prepare":
        prepare(args.out, args.cases)
    elif args.step == "track":
        track(args.root, args.cases, args.peers, args.seeds)
    elif args.step == "choose":
        peers_rule.choose(args.reports)
    elif args.step == "falls":
        peers_rule.falls(args.tuned, args.held_out)
    else:
        score(args.root, args.cases, args.config, args.overrides, args.json, args.summary_only, args.frames,
              args.seed)


if __name__ == "__main__":
    main()
