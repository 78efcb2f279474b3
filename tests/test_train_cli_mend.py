"""Bad input to `python -m training.train`: a one-line error naming the key (exit code 2), before
any env worker starts or the run folder is written (the fuzz review's defects)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

import training.train as train_mod
from mahru_gym.config import load_yaml
from mahru_gym.errors import ConfigError
from training.callbacks import Curriculum
from training.config import CurriculumLevel, train_config_from_mapping

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "train" / "smoke.yaml"
# a curriculum whose second level would move the terrain scene's envs onto the flat floor
TERRAIN_THEN_FLAT = [
    {"push_impulse_max_ns": 5.0, "terrain_amplitude_m": 0.005},
    {"push_impulse_max_ns": 10.0, "terrain_amplitude_m": 0.0},
]


def refused(capsys, tmp_path: Path, *args: str, config: Path = SMOKE) -> str:
    """Run the trainer on `config` with `args`; assert exit code 2 and no run folder; the
    error line."""
    run = tmp_path / "run"
    argv = ["--config", str(config), "--run-dir", str(run), "--no-progress", *args]
    assert train_mod.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert not run.exists(), "a refused run left its folder"
    assert err.startswith("error: ") and "\n" not in err, err
    assert "Traceback" not in err
    return err


@pytest.fixture
def no_workers(monkeypatch):
    """Starting an env worker process fails the test: the env config must be checked first."""

    def boom(*args, **kwargs):
        raise AssertionError("an env worker was started before the env config was checked")

    monkeypatch.setattr(train_mod, "SubprocVecEnv", boom)
    monkeypatch.setattr(train_mod, "BatchedSubprocVecEnv", boom)


# -- 1: the env config is checked in the trainer's process, before any worker -------------------
@pytest.mark.parametrize("vec_env", ["subproc", "batched"])
@pytest.mark.parametrize(
    "setting, expected",
    [
        ("env_kwargs.foo=1", "error: env_kwargs.foo: unknown env argument; allowed: "),
        # refused by the env itself (the terrain's reach), not by its config
        ("env_kwargs.episode_s=300", "error: env_kwargs.episode_s = 300.0 s: at the fastest"),
    ],
)
def test_a_bad_env_config_is_refused_before_any_worker_starts(
    capsys, tmp_path, no_workers, vec_env, setting, expected
):
    err = refused(capsys, tmp_path, "--set", f"vec_env={vec_env}", "--set", setting)
    assert err.startswith(expected), err


def test_an_env_refusal_at_the_starting_level_names_the_env_key(capsys, tmp_path, no_workers):
    err = refused(capsys, tmp_path, "--set", "env_kwargs.command_vx_max=0.9")
    assert err.startswith("error: env_kwargs.command_vx_max = 0.9 is out of range"), err


# -- 2: every curriculum level is checked at config load ---------------------------------------
def test_a_curriculum_level_that_changes_the_scene_is_refused_at_load(capsys, tmp_path):
    cfg = tmp_path / "cur.yaml"
    cfg.write_text(yaml.safe_dump({**load_yaml(SMOKE), "curriculum": TERRAIN_THEN_FLAT}))
    err = refused(capsys, tmp_path, config=cfg)
    assert err.startswith("error: curriculum[1].terrain_amplitude_m = 0.0: would change the scene")
    assert "from terrain" in err and "to flat" in err


@pytest.mark.parametrize(
    "data, expected",
    [
        # a flat env id: a level on the terrain can never apply
        (
            {"env_id": "MahruWalk-v1", "curriculum": [{"terrain_amplitude_m": 0.0}, {}]},
            "curriculum[1].terrain_amplitude_m = 0.005: would change the scene from flat",
        ),
        # the start level decides the scene: a level before it on another scene is named
        (
            {"curriculum": TERRAIN_THEN_FLAT[::-1], "curriculum_start": 1},
            "curriculum[0].terrain_amplitude_m = 0.0: would change the scene from terrain",
        ),
    ],
)
def test_every_curriculum_level_is_checked(data, expected):
    with pytest.raises(ConfigError) as exc:
        train_config_from_mapping({**load_yaml(SMOKE), **data})
    assert str(exc.value).startswith(expected), exc.value


def test_a_flat_env_with_flat_levels_or_a_slope_with_any_levels_is_accepted():
    flat = [{"terrain_amplitude_m": 0.0}, {"terrain_amplitude_m": 0.0, "push_impulse_max_ns": 20}]
    train_config_from_mapping({**load_yaml(SMOKE), "env_id": "MahruWalk-v1", "curriculum": flat})
    sloped = {"episode_s": 2.0, "terrain_slope_rad": 0.02}
    data = {**load_yaml(SMOKE), "env_kwargs": sloped, "curriculum": TERRAIN_THEN_FLAT}
    train_config_from_mapping(data)  # the slope keeps every level on the terrain


def test_the_trainer_applies_every_level_to_an_env_before_the_workers(no_workers):
    """The trainer's own check (`check_envs`: the env's `set_config` for every level), even for
    a config that got past the load-time check."""
    cfg = train_config_from_mapping(load_yaml(SMOKE))
    levels = tuple(CurriculumLevel(**level) for level in TERRAIN_THEN_FLAT)
    object.__setattr__(cfg, "curriculum", levels)  # past __post_init__, on purpose
    with pytest.raises(ConfigError, match=r"^curriculum\[1\]\.terrain_amplitude_m = 0\.0: "):
        train_mod.check_envs(cfg, Curriculum(cfg))


# -- 3: messages of the config's keys ------------------------------------------------------------
@pytest.mark.parametrize(
    "setting, expected",
    [
        ("=5", "error: --set =5: the key is empty"),
        ("ppo..n_steps=64", "error: --set ppo..n_steps: an empty key between the dots"),
        ("ppo=5", "error: ppo: expected a mapping of PPO keys (anchor_loss_weight, "),
        ("curriculum=[5]", "error: curriculum[0]: expected a mapping of curriculum level keys"),
        ("env_kwargs.foo=1", "error: env_kwargs.foo: unknown env argument"),
        ("env_kwargs.episode_s=abc", "error: env_kwargs.episode_s: expected a number"),
    ],
)
def test_config_key_errors_name_the_key(capsys, tmp_path, setting, expected):
    err = refused(capsys, tmp_path, "--set", setting)
    assert err.startswith(expected), err
    assert "ppo.:" not in err and ": unknown key" not in err
