"""`mptjax train-reid` and `mptjax train-detector`: train the chapter's networks."""

import sys

from mptjax import schema
from mptjax.cli import args as common


def cmd_train_reid(args):
    from mptjax.training import reid as reid_train

    cfg = schema.load(reid_train.ReIDTrainConfig, args.config, args.overrides)
    meta = reid_train.train_and_save(cfg, args.out, progress=None if args.quiet else sys.stderr, log=sys.stderr)
    if "rank1" in meta:
        print(f"held-out frames {meta['eval_frames']}: rank-1 {meta['rank1']:.3f}  mAP {meta['mAP']:.3f}")
    print(f"weights -> {args.out / 'reid.msgpack'}")
    return 0


def cmd_train_detector(args):
    from mptjax.training import detector as det_train

    cfg = schema.load(det_train.DetectorTrainConfig, args.config, args.overrides)
    done = det_train.train_and_save(cfg, args.out, progress=None if args.quiet else sys.stderr, log=sys.stderr)
    print(f"weights -> {done['weights']}")
    if done["eval"] is not None:
        print(f"body AP50 on frames {cfg.data.eval_frames}: {done['eval']['ap50']:.3f}")
    return 0


def register(sub):
    p = sub.add_parser("train-reid", help="train the re-ID network (Table 1) on identity crops",
                       description="Train on gt identity crops of a MOT sequence (or a Market-1501 "
                       "folder) with optax; resumes from OUT/checkpoint.msgpack; writes metrics.jsonl, "
                       "reid.msgpack and eval.json (rank-1 / mAP on held-out frames).")
    common.add_training(p, "configs/reid.yaml")
    p.set_defaults(func=cmd_train_reid)

    p = sub.add_parser("train-detector", help="train the Faster R-CNN + ResNet-30 detector (the chapter's)",
                       description="Train from scratch on a MOT sequence's gt (heads and shoulders "
                       "derived from the bodies), CrowdHuman or a CSV/JSON folder; resumes from "
                       "OUT/checkpoint.msgpack; writes metrics.jsonl, detector.msgpack and eval.json "
                       "(body AP50 on the held-out frames).")
    common.add_training(p, "configs/detector.yaml")
    p.set_defaults(func=cmd_train_detector)
