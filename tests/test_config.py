"""Config files: defaults, validation, overrides."""

from pathlib import Path

import pytest
import yaml

from mptjax import config, schema
from mptjax.config import ConfigError
from mptjax.runs import sweep

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_default_yaml_equals_builtin_defaults():
    text = yaml.safe_load((CONFIGS / "default.yaml").read_text())
    assert text == config.to_dict(config.Config())
    assert config.load(CONFIGS / "default.yaml") == config.Config()


def test_video_yaml_equals_builtin_video_defaults():
    assert yaml.safe_load((CONFIGS / "video.yaml").read_text()) == config.VIDEO_DEFAULTS
    assert config.load(CONFIGS / "video.yaml") == config.load(defaults=config.VIDEO_DEFAULTS)
    assert config.load(defaults=config.VIDEO_DEFAULTS) != config.Config()


def test_video_sparse_yaml_equals_the_defaults_of_sparse_detection():
    assert yaml.safe_load((CONFIGS / "video_sparse.yaml").read_text()) == config.VIDEO_SPARSE_DEFAULTS
    sparse = config.load(defaults=config.video_defaults(3))
    assert sparse == config.load(CONFIGS / "video_sparse.yaml")
    assert sparse.association.gating_threshold == 6.0 and sparse.association.iou_buffer == 0.2
    assert sparse.detections == config.load(defaults=config.VIDEO_DEFAULTS).detections   # the same score bands
    assert config.video_defaults(1) is config.VIDEO_DEFAULTS and not sparse.linking.enabled


def test_video_appearance_yaml_is_appearance_yaml_with_the_video_thresholds_it_was_measured_with():
    # as measured in docs/results.md: the video defaults' detection thresholds before 2026-12-23
    measured_with = {"detections": {"min_confidence": 0.7, "low_confidence": 0.2}}
    assert config.load(CONFIGS / "video_appearance.yaml") == config.load(CONFIGS / "appearance.yaml",
                                                                         defaults=measured_with)


TRAINING = {"reid.yaml", "detector.yaml"}     # the trainers' configs, not tracking ones


@pytest.mark.parametrize("path", sorted(p for p in CONFIGS.rglob("*.yaml") if p.name not in TRAINING),
                         ids=lambda p: str(p.relative_to(CONFIGS)))
def test_shipped_configs_load(path):
    cfg = config.load(path)
    same_as_defaults = "= configs/default.yaml" in path.read_text() or path.name == "default.yaml"
    assert (cfg == config.Config()) == same_as_defaults


@pytest.mark.parametrize("text, value", [
    ("1:00", "1:00"), ("15:30", "15:30"), ("off", "off"), ("yes", "yes"), ("no", "no"), ("010", 10),
    ("0x1f", 31), ("0o17", 15), ("1e3", 1000.0), (".inf", float("inf")), ("-.Inf", float("-inf")),
    ("true", True), ("False", False), ("~", None), ("null", None), ("2026-12-18", "2026-12-18"),
])
def test_values_are_yaml_1_2_core_scalars(text, value):
    assert schema.parse_yaml(text) == value and type(schema.parse_yaml(text)) is type(value)


def test_sexagesimal_and_yaml_1_1_booleans_are_not_numbers_in_overrides(tmp_path):
    with pytest.raises(ConfigError, match=r"tracker.max_age: expected an integer, got '1:00'"):
        config.load(overrides=["tracker.max_age=1:00"])
    with pytest.raises(ConfigError, match=r"tracker.emit_tentative: expected true/false, got 'no'"):
        config.load(overrides=["tracker.emit_tentative=no"])
    path = tmp_path / "c.yaml"
    path.write_text("tracker:\n  max_age: 1:00\n")
    with pytest.raises(ConfigError, match="expected an integer, got '1:00'"):
        config.load(path)


def test_a_key_given_twice_in_a_file_is_an_error_naming_its_lines(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("tracker:\n  max_age: 10\n  n_init: 2\n  max_age: 40\n")
    with pytest.raises(ConfigError, match=r"c.yaml: line 4: key 'max_age' given twice \(first on line 2\)"):
        config.load(path)


def test_a_grid_key_given_twice_is_an_error():
    assert sweep.grid(["tracker.max_age=15,30", "tracker.n_init=2"]) == [
        ["tracker.max_age=15", "tracker.n_init=2"], ["tracker.max_age=30", "tracker.n_init=2"]]
    with pytest.raises(ConfigError, match="--grid tracker.max_age is given twice"):
        sweep.grid(["tracker.max_age=15", "tracker.max_age=30"])


def test_sort_config_has_no_gate():
    cfg = config.load(CONFIGS / "sort.yaml")
    assert cfg.association.gating_threshold == float("inf") and cfg.tracker.max_age == 1


def test_unknown_key_is_named(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("tracker:\n  max_agee: 3\n")
    with pytest.raises(ConfigError, match=r"c.yaml: config.tracker: unknown key\(s\) 'max_agee'"):
        config.load(path)


@pytest.mark.parametrize("override, message", [
    ("tracker.max_age=abc", "tracker.max_age: expected an integer"),
    ("tracker.matching=fancy", "tracker.matching: 'fancy' is not one of"),
    ("association.motion=linear", "association.motion: 'linear' is not one of constant_velocity"),
    ("tracker.max_age=0", "tracker.max_age must be >= 1"),
    ("nothing.here=1", "'nothing' is not a config section"),
    ("tracker", "expected key=value"),
    ("association.kalman.min_height=.nan", "expected a number"),
    ("linking.max_gap=0", "linking.max_gap must be >= 1"),
    ("linking.enabled=yes please", "linking.enabled: expected true/false"),
    ("association.kalman.std_weight_position=-0.05", "noise deviations must be > 0"),
    ("association.kalman.std_aspect_measurement=0", "noise deviations must be > 0"),
    ("association.kalman.jitter=-1", "jitter must be >= 0"),
    ("association.kalman.coast_size_change=-0.01", "coast_size_change must be >= 0"),
    ("association.kalman.max_size_change=-0.1", "max_size_change must be >= 0"),
    ("association.kalman.jump_noise=0.5", "jump_noise must be >= 1"),
    ("association.iou_buffer=-0.1", "iou_buffer must be >= 0"),
    ("association.unmatched_cost=-1", "unmatched_cost must be >= 0"),
    ("association.stale_cost=-0.5", "stale_cost must be >= 0"),
    ("association.stale_cost=.nan", "expected a number"),
    ("detections.birth_confidence=1.5", r"birth_confidence must be in \[0, 1\]"),
])
def test_bad_overrides(override, message):
    with pytest.raises(ConfigError, match=message):
        config.load(overrides=[override])


def test_override_and_dump_round_trip(tmp_path):
    cfg = config.load(overrides=["tracker.max_age=40", "association.gating_threshold=9"])
    assert cfg.tracker.max_age == 40 and cfg.association.gating_threshold == 9.0
    path = tmp_path / "resolved.yaml"
    path.write_text(config.dump(cfg))
    assert config.load(path) == cfg


def test_bad_yaml_and_missing_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("tracker: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        config.load(path)
    with pytest.raises(ConfigError, match="cannot read config"):
        config.load(tmp_path / "missing.yaml")


def test_life_times_at_a_reference_frame_rate_become_each_sequences_frames():
    """reference_fps 30: max_age 90 and fill_gaps 30 are 3 s and 1 s, so 21 and 7 frames at
    PETS09's 7 fps and 75 and 25 at TUD's 25; linking.max_gap alike. 0 (the default), or a rate
    not known (0), leaves the counts as frames."""
    cfg = config.load(None, ["tracker.reference_fps=30", "tracker.max_age=90", "tracker.fill_gaps=30",
                             "linking.max_gap=30"])
    at7, at25 = config.at_frame_rate(cfg, 7.0), config.at_frame_rate(cfg, 25.0)
    assert (at7.tracker.max_age, at7.tracker.fill_gaps, at7.linking.max_gap) == (21, 7, 7)
    assert (at25.tracker.max_age, at25.tracker.fill_gaps, at25.linking.max_gap) == (75, 25, 25)
    assert config.at_frame_rate(cfg, 0.0) == cfg
    tiny = config.load(None, ["tracker.reference_fps=30", "tracker.max_age=1", "tracker.fill_gaps=1"])
    assert config.at_frame_rate(tiny, 1.0).tracker.max_age == 1          # a track lives a frame at least
    assert config.at_frame_rate(tiny, 1.0).tracker.fill_gaps == 0
    plain = config.load(None, ["tracker.max_age=90", "tracker.reference_fps=0"])
    assert config.at_frame_rate(plain, 7.0) == plain
    with pytest.raises(ConfigError, match="reference_fps"):
        config.load(None, ["tracker.reference_fps=-1"])
