"""Strict configs: the YAML files equal the defaults; bad values are named errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from mahru_gym.config import load_yaml
from mahru_gym.errors import ConfigError
from mahru_gym.walking.config import (
    FootstepLimits,
    GaitConfig,
    WalkingConfig,
    load_walking_config,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_walking_yaml_spells_out_the_defaults():
    assert load_walking_config(load_yaml(CONFIGS / "walking.yaml")) == WalkingConfig()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"gait": {"com_height": 2.0}},
            "gait.com_height = 2.0 is out of range; allowed [0.3, 1.2] m",
        ),
        (
            {"gait": {"ssp_weight": 0}},
            "gait.ssp_weight = 0.0 is out of range; allowed (0.0, 1000000.0]",
        ),
        ({"gait": {"ssp_duration": "fast"}}, "gait.ssp_duration: expected a number"),
        ({"limits": {"max_turn": -1}}, "limits.max_turn = -1.0 is out of range"),
        ({"gaits": {}}, "gaits: unknown key"),
        ({"gait": []}, "gait: expected a mapping"),
    ],
)
def test_bad_config_values_raise_config_error_naming_the_key(data, message):
    with pytest.raises(ConfigError) as err:
        load_walking_config(data)
    assert message in str(err.value)


def test_replace_validates():
    assert GaitConfig().replace(zmp_slope=0.1).zmp_slope == 0.1
    with pytest.raises(ConfigError, match="zmp_slope"):
        GaitConfig().replace(zmp_slope=3.0)


def test_sim_yaml_spells_out_the_defaults_and_rates_must_divide():
    from mahru_gym.sim.config import SimConfig, load_sim_config

    assert load_sim_config(load_yaml(CONFIGS / "sim.yaml")) == SimConfig()
    with pytest.raises(ConfigError, match="must be an integer >= 1"):
        SimConfig(control_hz=300.0)
    with pytest.raises(ConfigError, match="must be an integer >= 1"):
        load_sim_config({"control_hz": 400.0, "physics_hz": 200.0})
    with pytest.raises(ConfigError, match="ik_iterations: expected an integer"):
        load_sim_config({"ik_iterations": 1.5})
    assert SimConfig(control_hz=100.0, physics_hz=500.0).substeps == 5


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"gait": {"ssp_duration": 10**400}}, "gait.ssp_duration = 1000000000"),
        ({"limits": {"max_turn": -(10**400)}}, "limits.max_turn = -100000000"),
        ({1: 2, "foo": 3}, "1: unknown key (not a string); allowed keys are gait, limits"),
        ({"gait": {1: 2, "foo": 3}}, "gait.1: unknown key (not a string)"),
        ({"limits": {"max_step_height": 0.6}}, "limits.max_step_height = 0.6 is out of range"),
    ],
)
def test_huge_integers_and_non_string_keys_are_config_errors(data, message):
    with pytest.raises(ConfigError) as err:
        load_walking_config(data)
    assert message in str(err.value)
    if "100000" in message:
        assert len(str(err.value)) < 120  # the 401-digit value is shortened


def test_huge_integer_in_an_integer_field_is_out_of_range():
    from mahru_gym.sim.config import load_sim_config

    with pytest.raises(ConfigError, match=r"ik_iterations = 1000.* is out of range"):
        load_sim_config({"ik_iterations": 10**400})


@pytest.mark.parametrize(
    ("limits", "gait", "message"),
    [
        (
            {"min_step_width": 0.4},
            {},
            "limits.min_step_width = 0.4 m is larger than gait.step_width = 0.18 m",
        ),
        (
            {"min_step_width": 0.2},
            {},
            "limits.min_step_width = 0.2 m is larger than gait.step_width = 0.18 m",
        ),
        (
            {"foot_length": 0.5},
            {},
            "limits.foot_length = 0.5 m with limits.max_turn = 0.4 rad: soles side by side at "
            "gait.step_width = 0.18 m overlap",
        ),
        (
            {"foot_width": 0.2},
            {},
            "limits.foot_width = 0.2 m leaves a gap of -0.020 m between soles side by side at "
            "gait.step_width = 0.18 m",
        ),
        ({}, {"step_width": 0.12}, "limits.min_step_width = 0.14 m is larger than gait.step_width"),
    ],
)
def test_contradicting_gait_and_limits_are_rejected_on_construction(limits, gait, message):
    with pytest.raises(ConfigError) as err:
        load_walking_config({"limits": limits, "gait": gait})
    assert message in str(err.value)
    with pytest.raises(ConfigError):
        WalkingConfig(GaitConfig(**gait), FootstepLimits(**limits))


def test_limits_that_fit_together_still_plan_every_named_path():
    from mahru_gym.walking.build import reference_for_path
    from mahru_gym.walking.paths import PATHS

    cfg = load_walking_config({"limits": {"foot_length": 0.24, "min_step_width": 0.16}})
    for name in PATHS:
        reference_for_path(name, cfg.gait, cfg.limits).generator.run_to_end()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "is a directory, expected a YAML file"),
        (b"gait:\n  com_height: 0.7\n# \xff\xfe\n", "not UTF-8 text (byte 26)"),
        (b"1: 2\nfoo: 3\n", "1: unknown key (not a string)"),
        (b"gait:\n  ssp_duration: 1" + b"0" * 5000 + b"\n", "not valid YAML (Exceeds the limit"),
        (b"gait: [1, 2\nlimits: {\n", "not valid YAML (while parsing"),
    ],
)
def test_unreadable_yaml_files_are_one_line_config_errors(tmp_path, content, message):
    path = tmp_path / "walking.yaml"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    with pytest.raises(ConfigError) as err:
        load_walking_config(load_yaml(path))
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_yaml_values_are_read_as_yaml_1_2():
    """YAML 1.1 (PyYAML's safe loader) read `1:30` as 90 and `yes`/`on`/`n` as booleans, so
    `--set env_kwargs.episode_s=1:30` walked 90 s and `--set stabilized=yes` trained on the
    stabilizer; `017` was octal 15. Here they are strings (refused by the typed configs) and 17."""
    from mahru_gym.config import yaml_value

    for text in ("1:30", "1:30.5", "yes", "no", "on", "off", "y", "n", "Yes"):
        assert yaml_value(text) == text
    assert yaml_value("true") is True and yaml_value("False") is False
    assert [yaml_value(t) for t in ("017", "-3", "0x1F", "0o17", "1_000")] == [17, -3, 31, 15, 1000]
    assert [yaml_value(t) for t in ("1e-5", "1.5", ".5", "2.0e3")] == [1e-5, 1.5, 0.5, 2000.0]
    assert yaml_value("-.inf") == float("-inf") and yaml_value("null") is None
    from training.config import train_config_from_mapping

    with pytest.raises(ConfigError, match="stabilized: expected true or false, got 'yes'"):
        train_config_from_mapping({"stabilized": yaml_value("yes")})
