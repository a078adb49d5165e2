"""Config files: defaults, validation, overrides."""

from pathlib import Path

import pytest
import yaml

from mptjax import config
from mptjax.config import ConfigError

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_default_yaml_equals_builtin_defaults():
    text = yaml.safe_load((CONFIGS / "default.yaml").read_text())
    assert text == config.to_dict(config.Config())
    assert config.load(CONFIGS / "default.yaml") == config.Config()


def test_video_yaml_equals_builtin_video_defaults():
    assert yaml.safe_load((CONFIGS / "video.yaml").read_text()) == config.VIDEO_DEFAULTS
    assert config.load(CONFIGS / "video.yaml") == config.load(defaults=config.VIDEO_DEFAULTS)
    assert config.load(defaults=config.VIDEO_DEFAULTS) != config.Config()


def test_video_appearance_yaml_equals_the_defaults_of_sparse_detection():
    assert yaml.safe_load((CONFIGS / "video_appearance.yaml").read_text()) == config.VIDEO_APPEARANCE_DEFAULTS
    sparse = config.load(defaults=config.video_defaults(3))
    # the video defaults under configs/appearance.yaml, as measured in docs/results.md
    assert sparse == config.load(CONFIGS / "appearance.yaml", defaults=config.VIDEO_DEFAULTS)
    assert config.video_defaults(1) is config.VIDEO_DEFAULTS and sparse.linking.enabled


@pytest.mark.parametrize("name", ["default", "sort", "deepsort"])
def test_shipped_configs_load(name):
    cfg = config.load(CONFIGS / f"{name}.yaml")
    assert config.load(overrides=[]) != cfg or name == "default"


def test_sort_config_has_no_gate():
    cfg = config.load(CONFIGS / "sort.yaml")
    assert cfg.association.gating_threshold == float("inf") and cfg.tracker.max_age == 1


def test_unknown_key_is_named(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("tracker:\n  max_agee: 3\n")
    with pytest.raises(ConfigError, match=r"c.yaml.tracker: unknown key\(s\) 'max_agee'"):
        config.load(path)


@pytest.mark.parametrize("override, message", [
    ("tracker.max_age=abc", "tracker.max_age: expected an integer"),
    ("tracker.matching=fancy", "tracker.matching: 'fancy' is not one of"),
    ("tracker.max_age=0", "tracker.max_age must be >= 1"),
    ("nothing.here=1", "'nothing' is not a config section"),
    ("tracker", "expected key=value"),
    ("association.kalman.min_height=.nan", "expected a number"),
    ("linking.max_gap=0", "linking.max_gap must be >= 1"),
    ("linking.enabled=yes please", "linking.enabled: expected true/false"),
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
