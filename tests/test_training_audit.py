"""Mends after an audit of the trainer: `best/` is a loadable policy folder compared within
one curriculum level, the action names of a run whose env config is a YAML file, booleans and
huge integers in float fields, and `env_kwargs` values every curriculum level overrides."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecNormalize

from mahru_gym.config import load_yaml
from mahru_gym.envs.config import env_action_names
from mahru_gym.policies import load_policy
from tests.conftest import saved_evaluations
from training.callbacks import BEST_FILE, Curriculum, eval_levels, record_eval_level
from training.config import shadowed_env_keys, train_config_from_mapping
from training.interrupt import DeferredInterrupt
from training.train import InterruptibleEvalCallback, make_vec_env, restore_eval_history
from training.train import main as train_main

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "train" / "smoke.yaml"


def test_best_is_a_loadable_policy_with_the_normalizer_of_its_evaluation(smoke_run):
    best = smoke_run / "best"
    saved = json.loads((best / BEST_FILE).read_text())
    evals = np.load(smoke_run / "eval" / "evaluations.npz")
    means = dict(zip(evals["timesteps"].tolist(), evals["results"].mean(axis=1), strict=True))
    assert saved["mean_reward"] == pytest.approx(means[saved["num_timesteps"]])
    policy = load_policy(best)
    meta = json.loads((best / "policy.json").read_text())
    assert meta["curriculum_level"] == saved["curriculum_level"]
    # its normalizer is that of its evaluation's step: the run's final one only if it is last
    final = load_policy(smoke_run)
    same = np.array_equal(policy._mean, final._mean) and np.array_equal(policy._std, final._std)
    assert same == (saved["num_timesteps"] == evals["timesteps"][-1])
    env = policy.make_env()
    try:
        obs, _ = env.reset(seed=0)
        net = PPO.load(best / "best_model.zip", device="cpu")
        want, _ = net.predict(policy.normalize(obs), deterministic=True)
        np.testing.assert_allclose(policy.predict(obs)[0], np.clip(want, -1, 1), atol=1e-6)
    finally:
        env.close()


def test_a_raised_level_starts_the_best_bar_afresh(smoke_run, tmp_path):
    """An evaluation after a level raise saves `best/` even below an easier level's best."""
    cfg = train_config_from_mapping(load_yaml(SMOKE))
    curriculum = Curriculum(cfg, level=0)
    venv = VecNormalize(make_vec_env(cfg, cfg.env_kwargs, 1, 0))
    model = PPO.load(smoke_run / "model.zip", env=venv, device="cpu")
    model.set_logger(configure(None, []))  # what `learn` sets up
    eval_env = VecNormalize(
        make_vec_env(cfg, cfg.env_kwargs, 1, 1), training=False, norm_reward=False
    )
    cb = InterruptibleEvalCallback(
        DeferredInterrupt(),
        curriculum,
        eval_env,
        n_eval_episodes=1,
        eval_freq=1,
        best_model_save_path=str(tmp_path / "best"),
        verbose=0,
    )
    cb.init_callback(model)
    try:
        cb.best_mean_reward = 1e9  # an easier level's bar no model reaches
        cb.on_step()  # the same level: nothing saved
        assert not (tmp_path / "best" / BEST_FILE).exists()
        curriculum.level = 1
        cb.on_step()  # the first evaluation at the new level: the bar starts afresh
        saved = json.loads((tmp_path / "best" / BEST_FILE).read_text())
        assert saved["curriculum_level"] == 1 and saved["mean_reward"] < 1e9
    finally:
        venv.close()
        eval_env.close()
    assert sorted(p.name for p in (tmp_path / "best").iterdir()) == [
        "best.json", "best_model.zip", "model.zip", "policy.json", "vecnormalize.pkl"
    ]  # fmt: skip
    assert not (tmp_path / "best.new").exists() and not (tmp_path / "best.old").exists()


def test_a_resumed_runs_best_bar_is_the_best_at_its_level(tmp_path):
    """The evaluations' levels (`eval/levels.jsonl`) make the bar after a resume the best mean
    reward at the run's level; a run without the file keeps the best of all."""
    log, cb = saved_evaluations(tmp_path, [[10.0, 10.0], [5.0, 5.0], [7.0, 7.0]])
    assert restore_eval_history(cb, log, 2, 250, level=1) == 2
    assert cb.best_mean_reward == 10.0  # no levels recorded: the best of all (a run from before)
    for t, level in ((100, 0), (200, 1), (300, 1)):
        record_eval_level(log, t, level)
    assert eval_levels(log) == {100: 0, 200: 1, 300: 1}
    restore_eval_history(cb, log, 2, 250, level=1)
    assert cb.best_mean_reward == 5.0  # level 1's best among the kept (300: a lost step)
    restore_eval_history(cb, log, 2, 250, level=2)
    assert cb.best_mean_reward == -np.inf


def test_a_smoke_run_records_the_level_of_each_evaluation(smoke_run):
    levels = eval_levels(smoke_run / "eval")
    evals = np.load(smoke_run / "eval" / "evaluations.npz")
    assert sorted(levels) == evals["timesteps"].tolist() == [128, 256]
    saved = json.loads((smoke_run / "best" / BEST_FILE).read_text())
    assert levels[saved["num_timesteps"]] == saved["curriculum_level"]


def test_the_action_names_of_an_env_config_file_are_the_envs(tmp_path):
    f = tmp_path / "env.yaml"
    f.write_text("action: {foothold_residual: true}\n")
    names = env_action_names("MahruWalkRobust-v0", {"config": str(f)})
    assert names[-2:] == ("foothold_x", "foothold_y")
    names = env_action_names("MahruWalkRobust-v0", {"config": str(f), "torso_residual": True})
    assert names[-4:] == ("foothold_x", "foothold_y", "torso_pitch", "torso_roll")


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("ppo.gamma=true", "ppo.gamma: expected a number in"),
        ("curriculum_success=true", "curriculum_success: expected a number in"),
        (f"ppo.learning_rate={10**400}", "ppo.learning_rate = 1000"),
        ("env_kwargs.push_impulse_max_ns=-3.0", "env_kwargs.push_impulse_max_ns = -3.0"),
    ],
)
def test_a_bool_a_huge_integer_or_a_shadowed_bad_value_is_named(tmp_path, capsys, setting, message):
    argv = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "r"), "--set", setting]
    assert train_main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_env_kwargs_that_every_level_overrides_are_named():
    levels = [{"push_impulse_max_ns": 5.0}, {"push_impulse_max_ns": 10.0}]
    cfg = train_config_from_mapping(
        {"env_kwargs": {"push_impulse_max_ns": 20.0}, "curriculum": levels}
    )
    assert shadowed_env_keys(cfg) == ["push_impulse_max_ns"]
    cfg = train_config_from_mapping(
        {"env_kwargs": {"push_impulse_max_ns": 10.0}, "curriculum": levels}
    )
    assert shadowed_env_keys(cfg) == []  # the final level's value, as the shipped configs write
    assert shadowed_env_keys(cfg, changed_only=False) == ["push_impulse_max_ns"]


def test_a_checkpoint_holds_the_update_of_every_step_it_counts(tmp_path, monkeypatch):
    """Checkpoints are written between an update and the next rollout: their weights have learnt
    from every step their count holds (a checkpoint inside a rollout counted steps whose update
    a resume never ran)."""
    import training.callbacks as cb

    seen = []
    real = cb.save_checkpoint

    def spy(model, run_dir, curriculum):
        seen.append((model.num_timesteps, model._n_updates))
        real(model, run_dir, curriculum)

    monkeypatch.setattr(cb, "save_checkpoint", spy)
    argv = ["--config", str(SMOKE), "--run-dir", str(tmp_path / "r"), "--no-progress"]
    argv += ["--set", "total_timesteps=384", "--set", "checkpoint_every=100"]
    assert train_main(argv) == 0
    rollout, epochs = 64 * 2, 2  # smoke.yaml: ppo.n_steps x n_envs, ppo.n_epochs
    assert [t for t, _ in seen] == [128, 256]  # the rollout starts past 100 and 200
    assert all(n == epochs * t // rollout for t, n in seen), seen
