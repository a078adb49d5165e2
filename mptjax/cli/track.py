"""`mptjax track` (one batch of streams, here) and `mptjax batch` (in groups, or on Ray)."""

import dataclasses
import sys
from pathlib import Path

from mptjax import config, runs
from mptjax.cli import args as common
from mptjax.detect import DETECTORS, detector_for_weights
from mptjax.eval import format_table
from mptjax.io import interrupt
from mptjax.io.atomic import check_writable, write_json
from mptjax.io.frames import open_source
from mptjax.io.live import ConnectionLost, is_live
from mptjax.io.progress import RunProgress
from mptjax.io.rundir import claim
from mptjax.io.sequence import SequenceError, frame_count, frame_rate
from mptjax.outputs import sinks
from mptjax.outputs.counts import MARGIN, CountLine, Zone
from mptjax.outputs.target import TargetError, parse_target
from mptjax.outputs.video import CODECS
from mptjax.runs.record import phase_seconds, run_summary
from mptjax.runtime import use_one_cpu_core


def _detector_spec(args):
    """The DetectorSpec the arguments ask for, or None to read det/det.txt."""
    for d in args.seq_dirs:
        if (Path(d) / "det").is_dir() and not (Path(d) / "seqinfo.ini").is_file() and not args.detector:
            raise SequenceError(f"{d}: no seqinfo.ini ({Path(d) / 'seqinfo.ini'}), which a MOTChallenge "
                                "sequence folder needs (or pass --detector to detect in its frames)")
    raw_frames = any(Path(d).exists() and not (Path(d) / "seqinfo.ini").is_file() for d in args.seq_dirs)
    if not (args.detector or args.detect_every != 1 or args.tiles or raw_frames or args.weights):
        return None
    return runs.DetectorSpec(args.detector or detector_for_weights(args.weights), args.tiles,
                             args.detect_every, weights=str(args.weights) if args.weights else None,
                             input_scale=args.input_scale)


def _counted(args) -> tuple[tuple, tuple]:
    """--count-line and --zone, parsed (a malformed one fails now, before any work)."""
    return (tuple(CountLine.parse(text, f"line {k}", args.count_margin) for k, text in enumerate(args.count_line, 1)),
            tuple(Zone.parse(text, f"zone {k}") for k, text in enumerate(args.zone, 1)))


def cmd_track(args):
    if args.one_core:
        use_one_cpu_core()   # first: before JAX starts its CPU client
    args.lines, args.zones = _counted(args)
    if any(is_live(s) for s in args.seq_dirs):
        return _track_live(args)
    if args.name:
        raise SequenceError("--name names live sources' results; a file's results are named after it")
    if (args.target or args.video_out) and len(args.seq_dirs) != 1:
        raise SequenceError("--target and --video-out take one SOURCE (a sequence folder, video or image folder)")
    if args.target:
        frame = parse_target(args.target)[2]    # a malformed target fails now, not after tracking
        if args.frames and not args.frames[0] <= frame <= (args.frames[1] or frame):
            raise TargetError(f"--target {args.target}: frame {frame} is outside --frames "
                              f"{args.frames[0]}-{args.frames[1] or ''}")
        first = args.frames[0] if args.frames else 1        # past the source's end: said before tracking
        count = frame_count(args.seq_dirs[0], args.frames, args.video)
        if count is not None and frame > first + count - 1:
            raise TargetError(f"--target {args.target}: frame {frame} is past the last frame to track, "
                              f"{first + count - 1}")
    if args.video_legend and not args.video_out:
        raise SequenceError("--video-legend draws on the annotated video: give --video-out FILE.mp4 too")
    if args.video_out:
        if args.video_out.suffix.lower() not in CODECS:
            raise SequenceError(f"--video-out {args.video_out}: the annotated video is an MP4 (MPEG-4) or an "
                                "MJPG AVI; name it NAME.mp4 or NAME.avi")
        check_writable(args.video_out, "--video-out", inputs=[args.seq_dirs[0], *([args.video] if args.video else [])])
        open_source(args.seq_dirs[0], video=args.video)   # frames to draw on, before any work
    detector = _detector_spec(args)
    video_defaults = config.video_defaults(detector.every) if detector is not None and args.config is None else None
    cfg = config.load(args.config, args.overrides + (["linking.enabled=true"] if args.link else []),
                      defaults=video_defaults)
    spec = runs.RunSpec(tuple(str(d) for d in args.seq_dirs), args.frames,
                        str(args.video) if args.video else None, detector, args.faces,
                        shard=args.shard, score=args.eval, exports=tuple(args.export))
    names = ", ".join(Path(d).name for d in args.seq_dirs)
    print(f"tracking {len(args.seq_dirs)} sequence(s) as one batch: {names}", file=sys.stderr)
    with RunProgress(_passes(args, detector, cfg), None if args.quiet else sys.stderr):
        record = runs.track_run(spec, cfg, args.out, progress=None if args.quiet else sys.stderr,
                                overwrite=args.overwrite)
    t = record.timing
    frames = t["frames_written"]
    detected = f", {t['stream_frames']} of them detected" if t["stream_frames"] != frames else ""
    print(f"wrote {len(args.seq_dirs)} result file(s) to {args.out}/ ({frames} frames{detected}, "
          f"tracker {t['tracker_fps']:.0f} detected frames/s with JIT compilation; boxes: "
          f"{record.output_boxes})", file=sys.stderr)
    print(_where_the_time_went(phase_seconds(t)), file=sys.stderr)
    if args.target or args.video_out or args.lines or args.zones:
        _after_the_run(args, record)
    if record.interrupted is not None:
        print(f"interrupted after {record.interrupted['after_steps']} frames: partial "
              f"results written, not scored", file=sys.stderr)
        return interrupt.exit_status()
    if record.metrics is not None:
        print(format_table(record.metrics))
    elif args.eval:
        print("no ground truth in these sequences: nothing to score", file=sys.stderr)
    return 0


def _track_live(args):
    """``mptjax track SOURCE...`` on live sources, all in one batched step (``runs.online.live_run``)."""
    from mptjax.runs.online import live_run

    offline = [s for s in args.seq_dirs if not is_live(s)]
    if offline:
        raise SequenceError(f"{offline[0]}: not a live source; live sources (rtsp://, http(s)://, /dev/videoN, "
                            "camera:N) are tracked together, files apart")
    unsupported = [flag for flag, given in (
        ("--target", args.target), ("--video-out", args.video_out), ("--video-legend", args.video_legend),
        ("--faces", args.faces), ("--eval", args.eval), ("--frames", args.frames), ("--video", args.video),
        ("--shard", args.shard)) if given]
    if unsupported:
        raise SequenceError(f"{', '.join(unsupported)}: not for a live source ({args.seq_dirs[0]}); "
                            "record it to a file and track that")
    cfg = config.load(args.config, args.overrides, defaults=None if args.config else
                      config.video_defaults(args.detect_every))
    spec = runs.DetectorSpec(args.detector or detector_for_weights(args.weights), args.tiles, args.detect_every,
                             batch=1, weights=str(args.weights) if args.weights else None,
                             input_scale=args.input_scale)
    what = args.seq_dirs[0] if len(args.seq_dirs) == 1 else f"{len(args.seq_dirs)} live sources"
    print(f"tracking {what} (Ctrl-C to stop)", file=sys.stderr)
    with claim(args.out, args.overwrite):
        try:
            record = live_run(args.seq_dirs, cfg, args.out, spec, progress=None if args.quiet else sys.stderr,
                              lines=args.lines, zones=args.zones, names=args.name or None)
        except ConnectionLost as err:
            print(f"mptjax track: error: {err}; the rows so far are in {args.out}/", file=sys.stderr)
            return 1
    for name, live in record.live.items():
        print(f"wrote {args.out}/{name}.txt: {live['frames_received']} frames received, "
              f"{live['frames_detected']} detected, lag {live['lag_s']['median']:.2f} s (median)", file=sys.stderr)
    if record.ended_by:
        print(f"mptjax track: warning: {record.ended_by}", file=sys.stderr)
    print(_where_the_time_went(phase_seconds(record.timing)), file=sys.stderr)
    if record.interrupted is not None:
        print("interrupted: the rows so far are written", file=sys.stderr)
        return interrupt.exit_status()
    return 0


def _passes(args, detector, cfg) -> list[tuple[str, int | None]]:
    """The passes over the frames a `track` run makes, with their frames (None: not known
    before), for its one progress line (``io.progress.RunProgress``)."""
    from mptjax.appearance.prepass import from_frames

    frames = [frame_count(d, args.frames, args.video) for d in args.seq_dirs]
    total = None if None in frames else sum(frames)
    every = detector.every if detector is not None else 1
    passes = [("detecting", total)] if detector is not None else []
    if from_frames(cfg):
        passes.append(("appearance", total))
    passes.append(("tracking", None if total is None else sum(-(-f // every) for f in frames)))
    return passes


def _after_the_run(args, record):
    """--target: keep the clicked person's trajectory; --count-line / --zone: the counts;
    --video-out: draw the results (the target's alone with --target; the counts' lines and
    zones). Each a sink on the written run (``sinks``); summary.json then says what they did."""
    run = sinks.RunResults.read(args.out, record.sequences)
    only, timing, counts = None, record.timing, None
    if args.target:
        try:
            found = sinks.TargetFiles(args.target).write(run)
        except TargetError as err:     # known only now: the run's results stay
            raise TargetError(f"{err}; the run's results are written to {args.out}/") from None
        only = found["track_id"]
        print(f"target: track {only}, {found['frames']} frames -> {args.out / found['files'][0]}", file=sys.stderr)
    if args.lines or args.zones:
        rates = {name: frame_rate(entry.dir, entry.video) for name, entry in record.sequences.items()}
        counts = sinks.Counts(args.lines, args.zones, rates).write(run)["sequences"]
        for name, c in counts.items():
            print(f"counts, {name}: " + "; ".join(
                [f"{line['name']} in {line['in']}, out {line['out']}" for line in c["lines"]]
                + [f"{z['name']} at most {z['max_inside']} inside (frame {z['at_frame']}), {z['tracks']} tracks"
                   for z in c["zones"]]) + f" -> {args.out}/counts.json", file=sys.stderr)
    if args.video_out:
        video = sinks.AnnotatedVideo(args.video_out, open_source(args.seq_dirs[0], video=args.video), only,
                                     None if args.quiet else sys.stderr, args.video_legend, args.lines,
                                     args.zones).write(run)
        timing = {**timing, "video_s": video["seconds"]}
        print(f"annotated video: {video['frames']} frames -> {args.video_out} ({video['seconds']:.1f} s)",
              file=sys.stderr)
    summary = run_summary(dataclasses.replace(record, timing=timing))
    write_json(args.out / "summary.json", summary if counts is None else {**summary, "counts": counts})


def _where_the_time_went(seconds: dict) -> str:
    """One line: the phases that took a tenth of a second or more, longest first."""
    shown = sorted(((v, k) for k, v in seconds.items() if v >= 0.1), reverse=True)
    return "time: " + (", ".join(f"{k.replace('_', ' ')} {v:.1f} s" for v, k in shown) or "under 0.1 s a phase")


def cmd_batch(args):
    cfg = config.load(args.config, args.overrides)
    where = f"on the Ray cluster at {args.ray}" if args.ray else "here"
    print(f"tracking {len(args.seq_dirs)} sequence(s) in groups of {args.group_size or 'all'} "
          f"{where}", file=sys.stderr)
    spec = runs.RunSpec(tuple(str(d) for d in args.seq_dirs), args.frames, group_size=args.group_size,
                        ray_address=args.ray, score=args.eval, exports=tuple(args.export))
    record = runs.track_run(spec, cfg, args.out, overwrite=args.overwrite)
    print(f"wrote {len(args.seq_dirs)} result file(s) to {args.out}/", file=sys.stderr)
    if record.metrics is not None:
        print(format_table(record.metrics))
    return 0


def register(sub):
    p = sub.add_parser("track", help="track sequence folders (det.txt), videos or image folders",
                       description="Track one or more MOTChallenge sequence folders (each with "
                       "seqinfo.ini and det/det.txt), videos or image folders (with a detector) as one "
                       "batch of streams. Writes OUT/<sequence>.txt, OUT/config.yaml (the resolved "
                       "config), OUT/run.json (timing, versions) and OUT/summary.json.")
    common.add_run(p, videos=True)
    p.add_argument("--eval", action="store_true",
                   help="score against SEQ_DIR/gt/gt.txt where it exists; writes metrics.json")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--video", type=Path, help="the frames of a SEQ_DIR without img1/ (needed by "
                   "appearance configs and --detector), e.g. ../shared/data/video/PETS09-S2L1.avi")
    p.add_argument("--detector", choices=DETECTORS, help="detect people in the frames instead of "
                   "reading det/det.txt (default for video files and image folders: yolox, imported "
                   "by `mptjax weights import-yolox`); without --config, a run with a detector "
                   "starts from configs/video.yaml's settings")
    p.add_argument("--tiles", type=common.tiles, metavar="RxC", help="with --detector: also detect on tiles")
    p.add_argument("--weights", type=Path, help="yolox: an imported model (CACHE/NAME.msgpack, default "
                   "CACHE/yolox.msgpack); faster_rcnn: trained weights (default: the shipped PETS09 "
                   "model); without --detector, the file says which")
    p.add_argument("--input-scale", type=common.input_scale, default="auto", metavar="S",
                   help="yolox: scale frames by S before detecting (0 < S <= 4), or 'auto' (the default): "
                   "chosen per video from its first frames' people, 1x unless they are under ~40 px tall")
    p.add_argument("--detect-every", type=common.at_least(1), default=1, metavar="N",
                   help="with --detector: detect every N-th frame and track in between (without --config, "
                   "N > 1 uses configs/video_sparse.yaml: a tighter gate, buffered IoU)")
    p.add_argument("--link", action="store_true", help="link fragments offline after tracking "
                   "(= --set linking.enabled=true; see the linking section of the config)")
    p.add_argument("--faces", action="store_true", help="after tracking, restore the ID of a person "
                   "whose face (OpenCV Haar cascade, LBP descriptor) matches a track that ended shortly before")
    p.add_argument("--video-out", type=Path, metavar="FILE.mp4",
                   help="also write the frames with boxes, IDs and 2-second trails (.mp4: MPEG-4, near the "
                   "source's size; .avi: MJPG; labels scale with the frame's height)")
    p.add_argument("--video-legend", action="store_true",
                   help="with --video-out: list the IDs on each frame with their colours, top right")
    p.add_argument("--target", metavar="X,Y@FRAME",
                   help="follow the person at pixel (X, Y) in FRAME: writes OUT/<name>.target.csv/.json "
                   "(and draws only them with --video-out)")
    p.add_argument("--name", action="append", default=[], metavar="NAME",
                   help="live sources: the results file of each, in order (OUT/NAME.txt; default: the "
                   "URL's last part, made unique); repeatable")
    p.add_argument("--count-line", action="append", default=[], metavar="X1,Y1,X2,Y2",
                   help="count people (their boxes' bottom centres) crossing the line from (X1, Y1) to "
                   "(X2, Y2), px: in = from its left to its right seen from the first point; writes "
                   "OUT/counts.json and counts.csv (a live run appends the events as they happen); repeatable")
    p.add_argument("--count-margin", type=float, default=MARGIN, metavar="F",
                   help=f"a person is on a side of a count line once their feet are more than F box heights "
                   f"beyond it (default {MARGIN}: a jittering box counts nothing; 0: any crossing)")
    p.add_argument("--zone", action="append", default=[], metavar="X,Y,X,Y,X,Y...",
                   help="count the people inside the polygon each frame and each one's time inside "
                   "(OUT/counts.json, counts.csv); repeatable")
    p.add_argument("--shard", action="store_true",
                   help="shard the streams over all local JAX devices (their number must "
                   "divide the number of sequences)")
    p.add_argument("--one-core", action="store_true",
                   help="run on one CPU core: faster for tracking from det files (tiny jitted "
                   "programs), slower with a detector or re-ID net (they want every core)")
    p.set_defaults(func=cmd_track)

    p = sub.add_parser("batch", help="track many sequences in groups, here or on a Ray cluster",
                       description="Like `track`, but sequences run in groups of "
                       "--group-size streams; with --ray the groups are Ray tasks on a cluster "
                       "(workers need mptjax installed; the driver sends them the detections "
                       "and writes every result). Results equal a local run.")
    common.add_run(p)
    p.add_argument("--group-size", type=common.at_least(1), default=None,
                   help="streams per group (default: all in one group)")
    p.add_argument("--ray", metavar="ADDRESS",
                   help="'local' (start Ray here), 'auto', HOST:PORT or ray://HOST:PORT")
    p.add_argument("--eval", action="store_true", help="score where ground truth exists")
    p.set_defaults(func=cmd_batch)
