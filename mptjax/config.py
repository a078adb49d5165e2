"""Configuration: YAML files <-> frozen dataclasses, with validation and ``key=value`` overrides.

The dataclasses are the single source of the defaults; ``configs/default.yaml`` spells them
out (a test keeps the two equal). Sections are the parameter objects the code uses directly
(e.g. ``association`` is ``core.step.StepParams``), so nothing is copied between layers.
"""

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import yaml

from mptjax.core.step import StepParams


class ConfigError(ValueError):
    """A config file or override that does not fit the schema; the message names the key."""


@dataclass(frozen=True)
class DetectionFilter:
    """Which input detections the tracker sees."""

    min_confidence: float = 0.75  # drop detections scoring below this
    min_height: float = 0.0       # px; drop smaller boxes
    nms_iou: float = 1.0          # greedy NMS at this IoU (1.0: off)
    # ByteTrack's low-score stage (BYTE): detections scoring in [low_confidence, min_confidence)
    # are kept too, matched last by IoU to tracks still unmatched, and never start a track.
    low_confidence: float = 0.0   # 0: off (ByteTrack: 0.1)

    @property
    def lowest_kept(self) -> float:
        """The lowest score a kept detection may have (BYTE's low threshold when it is on)."""
        return self.low_confidence if self.low_confidence > 0 else self.min_confidence


@dataclass(frozen=True)
class TrackerParams:
    """Track life cycle and output."""

    max_age: int = 30             # frames a confirmed track survives without a match
    n_init: int = 3               # consecutive hits to confirm a track
    matching: Literal["cascade", "global"] = "cascade"  # by frames since update, or one Hungarian
    budget: int = 100             # appearance features kept per track
    output_boxes: Literal["detection", "filtered"] = "filtered"  # Kalman-updated or raw box
    emit_tentative: bool = True   # on confirmation, also write the track's tentative frames
    fill_gaps: int = 8            # on re-detection after <= this many missed frames, also
                                  # write linearly interpolated boxes for the missed frames


@dataclass(frozen=True)
class Linking:
    """Offline tracklet linking after tracking (``mptjax.linking``); off by default."""

    enabled: bool = False
    max_gap: int = 30             # frames between a fragment's end and the next one's start
    max_distance: float = 0.5     # extrapolation error, in box heights
    max_scale: float = 0.3        # |log(height ratio)| at most this
    fill: bool = True             # interpolate the frames between linked fragments
    weight_appearance: float = 1.0   # re-ID distance term, when appearance.reid_weights is set
    max_appearance_distance: float = 0.3  # and its gate (cosine distance of the fragment ends)


@dataclass(frozen=True)
class Appearance:
    """Where appearance comes from when the association weighs it.

    Re-ID features: from the detection files' extra columns (``reid_weights: ""``), or computed
    from the frames by the re-ID net (``builtin``: the weights shipped with mptjax, trained
    on PETS09-S2L1 frames 1-300; or a path to a ``reid.msgpack``). Hand-made cues are always
    computed from the frames, for the cues ``association.cues`` weighs or gates.
    """

    reid_weights: str = ""


@dataclass(frozen=True)
class Config:
    """Everything that determines a tracking run."""

    seed: int = 0
    detections: DetectionFilter = field(default_factory=DetectionFilter)
    tracker: TrackerParams = field(default_factory=TrackerParams)
    association: StepParams = field(default_factory=StepParams)
    linking: Linking = field(default_factory=Linking)
    appearance: Appearance = field(default_factory=Appearance)


def _check_value(value, annotation, where):
    origin = typing.get_origin(annotation)
    if origin is tuple:  # tuple[float, ...] (any length) or tuple[int, int] (that length)
        args = typing.get_args(annotation)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(_check_value(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin is Literal:
        if value not in typing.get_args(annotation):
            raise ConfigError(f"{where}: {value!r} is not one of {typing.get_args(annotation)}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported annotation {annotation} at {where}")  # a bug, not user input


def from_dict(cls, data, where="config"):
    """Build dataclass ``cls`` from a nested dict; unknown keys and bad types are errors."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                          f"valid keys: {', '.join(fields)}")
    kwargs = {}
    for name, value in data.items():
        hint, key = hints[name], f"{where}.{name}"
        if dataclasses.is_dataclass(hint):
            kwargs[name] = from_dict(hint, value, key)
        else:
            kwargs[name] = _check_value(value, hint, key)
    return cls(**kwargs)


def to_dict(cfg):
    """Nested plain dict of a config dataclass (for YAML/JSON); tuples become lists."""
    return dataclasses.asdict(cfg, dict_factory=lambda items: {k: list(v) if isinstance(v, tuple) else v
                                                               for k, v in items})


def _validate(cfg):
    t, a = cfg.tracker, cfg.association
    checks = [
        (t.max_age >= 1, "tracker.max_age must be >= 1"),
        (t.n_init >= 1, "tracker.n_init must be >= 1"),
        (t.budget >= 0, "tracker.budget must be >= 0"),
        (t.fill_gaps >= 0, "tracker.fill_gaps must be >= 0"),
        (a.gating_threshold > 0, "association.gating_threshold must be > 0"),
        (0.0 <= a.max_iou_distance <= 1.0, "association.max_iou_distance must be in [0, 1]"),
        (0.0 <= a.min_iou < 1.0, "association.min_iou must be in [0, 1)"),
        (min(a.weight_motion, a.weight_iou, a.weight_appearance) >= 0,
         "association.weight_* must be >= 0"),
        (a.kalman.min_height > 0, "association.kalman.min_height must be > 0"),
        (0.0 <= a.cues.momentum < 1.0, "association.cues.momentum must be in [0, 1)"),
        (all(min(getattr(a.cues, n).weight, getattr(a.cues, n).gate) >= 0 for n in a.cues.used()),
         "association.cues.*.weight and .gate must be >= 0"),
        (0.0 < cfg.detections.nms_iou <= 1.0, "detections.nms_iou must be in (0, 1]"),
        (0.0 <= cfg.detections.low_confidence < max(cfg.detections.min_confidence, 1e-12),
         "detections.low_confidence must be in [0, detections.min_confidence)"),
        (0.0 < a.byte_max_iou_distance <= a.max_iou_distance,
         "association.byte_max_iou_distance must be in (0, association.max_iou_distance]"),
        (cfg.linking.max_gap >= 1, "linking.max_gap must be >= 1"),
    ]
    for ok, message in checks:
        if not ok:
            raise ConfigError(message)
    return cfg


def _set_path(data, dotted, value):
    node = data
    keys = dotted.split(".")
    for key in keys[:-1]:
        if not isinstance(node.get(key), dict):
            raise ConfigError(f"--set {dotted}: {key!r} is not a config section")
        node = node[key]
    if keys[-1] not in node:
        raise ConfigError(f"--set {dotted}: unknown key {keys[-1]!r}")
    node[keys[-1]] = value


# Tracking what our own detectors found (`mptjax track VIDEO`, `--detector`) without --config
# starts from the defaults with these changes, and `configs/video.yaml` holds the same (a test
# keeps them equal): YOLOX's scores are not det.txt's, and BYTE's low-score stage pays with
# them. Chosen on PETS09-S2L1 frames 1-300 with YOLOX-Nano (README, "From video to trajectories").
VIDEO_DEFAULTS = {"detections": {"min_confidence": 0.7, "low_confidence": 0.2}}


def load(path=None, overrides=(), schema=None, defaults=None):
    """Load a YAML config (or the defaults when ``path`` is None) and apply ``key=value`` overrides.

    Override values are parsed as YAML (``tracker.max_age=40``, ``association.gating_threshold=9``).
    ``schema``: the dataclass to build (default ``Config``, the tracking config; training
    configs pass their own). ``defaults``: changes to the built-in defaults that a config file
    and the overrides start from (e.g. ``VIDEO_DEFAULTS``).
    """
    schema = schema or Config
    data = to_dict(schema())
    if defaults:
        data = _merge(data, defaults, "built-in defaults")
    where = "config"
    if path is not None:
        path = Path(path)
        where = str(path)
        try:
            loaded = yaml.safe_load(path.read_text()) or {}
        except OSError as err:
            raise ConfigError(f"cannot read config {path}: {err.strerror}") from None
        except yaml.YAMLError as err:
            raise ConfigError(f"{path}: not valid YAML: {err}") from None
        data = _merge(data, loaded, where)
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep:
            raise ConfigError(f"--set {item!r}: expected key=value")
        _set_path(data, key.strip(), yaml.safe_load(raw))
    cfg = from_dict(schema, data, where)
    return _validate(cfg) if schema is Config else cfg


def _merge(base, extra, where):
    if not isinstance(extra, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level")
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(base.get(key), dict):
            out[key] = _merge(base[key], value, f"{where}.{key}")
        else:
            out[key] = value
    return out


def dump(cfg):
    """YAML text of a config."""
    return yaml.safe_dump(to_dict(cfg), sort_keys=False)
