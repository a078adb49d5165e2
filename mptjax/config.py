"""Configuration: YAML files <-> frozen dataclasses, with validation and ``key=value`` overrides.

``Config`` assembles the parameter classes, each defined beside the code that reads it and
named like its section: ``detections`` (``prefilter.DetectionsParams``), ``tracker``
(``tracker.TrackerParams``), ``association`` (``core.association.AssociationParams``), ``linking``
(``linking.LinkingParams``), ``appearance`` (``appearance.prepass.AppearanceParams``),
``camera_motion`` (``io.camera_motion.CameraMotionParams``). The
dataclasses are the single source of the defaults; ``configs/default.yaml`` spells them out
(a test keeps the two equal).
"""

import dataclasses
from dataclasses import dataclass, field

from mptjax import schema
from mptjax.appearance.prepass import AppearanceParams
from mptjax.core.association import AssociationParams, Switches
from mptjax.core.cues import COST_NAMES
from mptjax.core.motion import MODELS
from mptjax.io.camera_motion import CameraMotionParams
from mptjax.schema import ConfigError, dump, to_dict
from mptjax.tracker.linking import LinkingParams
from mptjax.tracker.params import TrackerParams, without_limits
from mptjax.tracker.prefilter import DetectionsParams

__all__ = ["Config", "ConfigError", "VIDEO_DEFAULTS", "VIDEO_SPARSE_DEFAULTS", "at_frame_rate", "dump", "load",
           "to_dict", "shared_part", "video_defaults"]


@dataclass(frozen=True)
class Config:
    """Everything that determines a tracking run."""

    seed: int = 0
    detections: DetectionsParams = field(default_factory=DetectionsParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)
    association: AssociationParams = field(default_factory=AssociationParams)
    linking: LinkingParams = field(default_factory=LinkingParams)
    appearance: AppearanceParams = field(default_factory=AppearanceParams)
    camera_motion: CameraMotionParams = field(default_factory=CameraMotionParams)


def _validate(cfg):
    t, a = cfg.tracker, cfg.association
    checks = [
        (t.max_age >= 1, "tracker.max_age must be >= 1"),
        (t.n_init >= 1, "tracker.n_init must be >= 1"),
        (t.budget >= 0, "tracker.budget must be >= 0"),
        (t.fill_gaps >= 0, "tracker.fill_gaps must be >= 0"),
        (t.reference_fps >= 0, "tracker.reference_fps must be >= 0 (0: counts are frames)"),
        (a.gating_threshold > 0, "association.gating_threshold must be > 0"),
        (a.motion in MODELS, f"association.motion: {a.motion!r} is not one of {', '.join(MODELS)}"),
        (0.0 <= a.max_iou_distance <= 1.0, "association.max_iou_distance must be in [0, 1]"),
        (0.0 <= a.min_iou < 1.0, "association.min_iou must be in [0, 1)"),
        (min(a.weight_motion, a.weight_iou, a.weight_appearance, a.weight_direction) >= 0,
         "association.weight_* must be >= 0"),
        (a.kalman.min_height > 0, "association.kalman.min_height must be > 0"),
        (min(a.kalman.std_weight_position, a.kalman.std_weight_velocity, a.kalman.std_aspect,
             a.kalman.std_aspect_velocity, a.kalman.std_aspect_measurement) > 0,
         "association.kalman.std_*: noise deviations must be > 0"),
        (a.kalman.jitter >= 0, "association.kalman.jitter must be >= 0"),
        (a.kalman.coast_size_change >= 0, "association.kalman.coast_size_change must be >= 0 (0: off)"),
        (a.kalman.max_size_change >= 0, "association.kalman.max_size_change must be >= 0 (0: off)"),
        (a.kalman.jump_noise >= 1, "association.kalman.jump_noise must be >= 1 (1: as any other box)"),
        (a.iou_buffer >= 0, "association.iou_buffer must be >= 0"),
        (a.unmatched_cost >= 0, "association.unmatched_cost must be >= 0 (0: none)"),
        (a.stale_cost >= 0, "association.stale_cost must be >= 0 (0: none)"),
        (0.0 <= a.cues.momentum < 1.0, "association.cues.momentum must be in [0, 1)"),
        (all(min(getattr(a.cues, n).weight, getattr(a.cues, n).gate) >= 0 for n in COST_NAMES),
         "association.cues.*.weight and .gate must be >= 0"),
        (0.0 < cfg.detections.nms_iou <= 1.0, "detections.nms_iou must be in (0, 1]"),
        (0.0 <= cfg.detections.low_confidence < max(cfg.detections.min_confidence, 1e-12),
         "detections.low_confidence must be in [0, detections.min_confidence)"),
        (0.0 <= cfg.detections.birth_confidence <= 1.0, "detections.birth_confidence must be in [0, 1]"),
        (0.0 < a.byte_max_iou_distance <= a.max_iou_distance,
         "association.byte_max_iou_distance must be in (0, association.max_iou_distance]"),
        (cfg.linking.max_gap >= 1, "linking.max_gap must be >= 1"),
        (cfg.camera_motion.width >= 16, "camera_motion.width must be >= 16 (px)"),
        (cfg.camera_motion.max_corners >= cfg.camera_motion.min_inliers >= 3,
         "camera_motion: need max_corners >= min_inliers >= 3"),
        (cfg.camera_motion.ransac_threshold > 0, "camera_motion.ransac_threshold must be > 0"),
        (cfg.camera_motion.still_frames >= 0, "camera_motion.still_frames must be >= 0 (0: never still)"),
        (cfg.camera_motion.still_px > 0, "camera_motion.still_px must be > 0 (px)"),
        (cfg.camera_motion.still_check >= 1, "camera_motion.still_check must be >= 1 (frames)"),
    ]
    for ok, message in checks:
        if not ok:
            raise ConfigError(message)
    return cfg


# Tracking what our own detectors found (`mptjax track VIDEO`, `--detector`) without --config
# starts from the defaults with these changes, and `configs/video.yaml` holds the same (a test
# keeps them equal): YOLOX's scores are not det.txt's, and BYTE's low-score stage pays with
# them: detections from 0.6 keep tracks in the main stages, from 0.8 start them, from 0.2 keep
# them in BYTE's stage; YOLOX's boxes are tight, so the matched detection's box is written (the
# public det.txt boxes are loose: the defaults write the filtered one). Chosen against the peers
# on the same detections, on the video cases of experiments/peers.py (docs/results.md, "Against
# the peers on the same detections"). A track that YOLOX misses keeps at most 1% of its size a frame
# as size velocity: the box a detector gives of a person going behind another shrinks fast, and
# that velocity, carried over the occlusion, takes the prediction away from the person (the
# eighth round there; the det.txt defaults leave it off, where TUD's crossing pays for it). A
# matched box 20% taller or shorter than its track, while the filter is sure of the track's
# height, updates the position only: mostly a box around two people or a partial one (the ninth
# round; off for det.txt input, whose public boxes jump in size: TUD and PETS09's pay for it),
# and such a jump, once taken, counts as a box of 4x the size sd (the tenth round).
VIDEO_DEFAULTS = {"detections": {"min_confidence": 0.6, "low_confidence": 0.2, "birth_confidence": 0.8},
                  "tracker": {"output_boxes": "detection"},
                  "association": {"kalman": {"coast_size_change": 0.01, "max_size_change": 0.2, "jump_noise": 16.0}}}

# Detecting every n-th frame (n > 1) without --config: the video defaults with a tighter motion
# gate and C-BIoU's buffered IoU (`configs/video_sparse.yaml` holds the same). Over n frames the
# filter's gate grows with its uncertainty and crossers swap: the tighter gate keeps them apart.
# People move n times as far between detections: boxes grown by 0.2 of their size a side still
# overlap their next detection. Chosen at n = 3 on six PETS09-S2L1 views' frames 1-300, checked
# on 301-397 (`experiments/detect_every_views.py`; docs/results.md, "Detecting every n-th frame:
# the default"). The every-frame defaults' two size limits are not part of it: measured at n = 3,
# the height-jump limit never acts there (a track predicted over n frames is never sure enough of
# its height) and the size-velocity limit ties (docs/results.md, the same section).
VIDEO_SPARSE_DEFAULTS = {**VIDEO_DEFAULTS, "association": {"gating_threshold": 6.0, "iou_buffer": 0.2}}


def shared_part(cfg: Config) -> tuple[Config, Switches]:
    """What the streams of one batch share: cfg without what may differ between them -- the
    detections section (the host's prefilter and BYTE's threshold), the tracker's life-cycle
    limits, the association's numbers and the linking section (run per stream afterwards) --
    and what those numbers switch on (``core.association.Switches``: gates, cues, re-ID). Configs
    with equal shared parts can track as one batch (``pipeline.track_sequences``)."""
    return (dataclasses.replace(cfg, detections=DetectionsParams(), tracker=without_limits(cfg.tracker),
                                association=AssociationParams(), linking=LinkingParams()),
            Switches.of(cfg.association))


def at_frame_rate(cfg: Config, frame_rate: float) -> Config:
    """cfg for a sequence at ``frame_rate`` frames a second: with ``tracker.reference_fps`` > 0,
    ``tracker.max_age``, ``tracker.fill_gaps`` and ``linking.max_gap`` become that many frames
    of this sequence (the same durations); cfg itself otherwise, or where the rate is unknown (0)."""
    if cfg.tracker.reference_fps <= 0 or frame_rate <= 0:
        return cfg

    def frames(count, least=0):      # count frames at the reference rate, rounded, at least least
        return max(least, round(count * frame_rate / cfg.tracker.reference_fps))

    t = cfg.tracker
    return dataclasses.replace(
        cfg, tracker=dataclasses.replace(t, max_age=frames(t.max_age, 1), fill_gaps=frames(t.fill_gaps)),
        linking=dataclasses.replace(cfg.linking, max_gap=frames(cfg.linking.max_gap, 1)))


def video_defaults(detect_every: int = 1) -> dict:
    """The changes to the defaults that a run with a detector and no config file starts from."""
    return VIDEO_DEFAULTS if detect_every == 1 else VIDEO_SPARSE_DEFAULTS


def load(path=None, overrides=(), defaults=None) -> Config:
    """The tracking ``Config`` from a YAML file (or the defaults when ``path`` is None) with
    ``key=value`` overrides (``tracker.max_age=40``), validated. ``defaults``: changes to
    the built-in defaults that the file and the overrides start from (``VIDEO_DEFAULTS``)."""
    return _validate(schema.load(Config, path, overrides, defaults))
