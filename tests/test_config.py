"""Strict configs: the YAML files equal the defaults; bad values are named errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from mahru_gym.config import load_yaml
from mahru_gym.errors import ConfigError
from mahru_gym.walking.config import GaitConfig, WalkingConfig, load_walking_config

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
