"""The lean distillation (`training.distill`): the privileged teacher's lean, the regression, and
a smoke run whose folder loads as a policy with the torso residual."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from mahru_gym.policies import load_policy
from training.distill import LeanProfile, LeanTeacher, fit
from training.distill import main as distill_main

DT = 0.02


def push_info(t: float, start: float, direction: float, impulse: float) -> dict:
    return {
        "sim_time": t,
        "push": {"start_s": start, "direction_rad": direction, "impulse_ns": impulse},
    }


def test_the_teacher_leans_toward_the_push_along_the_profile():
    """Pitch forward for a forward push, roll to the left (negative) for a push to the left,
    full at the hold, scaled by the impulse below `full_ns`, over once the profile is."""
    prof = LeanProfile(lean_rad=0.2, full_ns=10.0)
    teacher = LeanTeacher(3, prof, scale_rad=0.25)
    teacher.observe([{"sim_time": 1.0, "push": None}] * 3, [False] * 3)
    assert np.array_equal(teacher.lean(DT), np.zeros((3, 2)))  # no push seen yet
    teacher.observe(
        [
            push_info(2.0, 1.99, 0.0, 20.0),  # forward
            push_info(2.0, 1.99, math.pi / 2, 20.0),  # to the left
            push_info(2.0, 1.99, -math.pi / 2, 5.0),  # to the right, half the full impulse
        ],
        [False] * 3,
    )
    first = teacher.lean(DT)  # the profile's value one step after the push was seen
    rise = 0.5 * (1 - math.cos(math.pi * DT / 0.1))
    np.testing.assert_allclose(first[0], [0.8 * rise, 0.0], atol=1e-12)
    np.testing.assert_allclose(first[1], [0.0, -0.8 * rise], atol=1e-12)
    np.testing.assert_allclose(first[2], [0.0, 0.4 * rise], atol=1e-12)
    # the hold, the push over (info["push"] None again): the lean stays
    teacher.observe([{"sim_time": 2.5, "push": None}] * 3, [False] * 3)
    np.testing.assert_allclose(teacher.lean(DT)[:, :], [[0.8, 0], [0, -0.8], [0, 0.4]], atol=1e-12)
    # after rise + hold + return (1.7 s): none
    teacher.observe([{"sim_time": 3.7, "push": None}] * 3, [False] * 3)
    assert np.abs(teacher.lean(DT)).max() == 0.0


def test_a_new_push_restarts_the_profile_and_an_ended_episode_forgets_it():
    teacher = LeanTeacher(2, LeanProfile(), scale_rad=0.2)
    teacher.observe([push_info(2.0, 1.99, 0.0, 20.0)] * 2, [False] * 2)
    teacher.observe([push_info(2.08, 1.99, 0.0, 20.0)] * 2, [False] * 2)  # the same push
    np.testing.assert_allclose(teacher.lean(DT)[:, 0], 1.0)  # 0.1 s after seen: full
    # env 0: a new push, backward; env 1: its episode ended (auto-reset)
    teacher.observe([push_info(5.0, 4.99, math.pi, 20.0), {"sim_time": 0.0}], [False, True])
    lean = teacher.lean(DT)
    rise = 0.5 * (1 - math.cos(math.pi * DT / 0.1))
    np.testing.assert_allclose(lean[0], [-rise, 0.0], atol=1e-12)
    assert np.array_equal(lean[1], [0.0, 0.0])
    # the new episode of env 1 at the old push's time, without a push: no lean
    teacher.observe([{"sim_time": 5.5, "push": None}, {"sim_time": 2.5, "push": None}], [False] * 2)
    assert teacher.lean(DT)[0, 0] == -1.0 and np.array_equal(teacher.lean(DT)[1], [0.0, 0.0])


def test_the_regression_fits_the_weighted_mean_action():
    """`fit` moves the policy's mean action onto the labels (a learnable linear map)."""
    import gymnasium as gym

    obs_space = gym.spaces.Box(-10, 10, (6,), np.float32)
    act_space = gym.spaces.Box(-1, 1, (3,), np.float32)

    class Spaces(gym.Env):
        observation_space, action_space = obs_space, act_space

    model = PPO("MlpPolicy", Spaces(), seed=0, device="cpu", n_steps=64, batch_size=64)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(16384, 6)).astype(np.float32)
    y = np.tanh(x[:, :3] @ rng.normal(size=(3, 3))).astype(np.float32) * 0.5
    w = np.array([1.0, 1.0, 4.0], np.float32)
    with torch.no_grad():
        before = float(
            (
                (model.policy.get_distribution(torch.as_tensor(x)).distribution.mean.numpy() - y)
                ** 2
            ).mean()
        )
    fit(model, x, y, w, epochs=40, seed=0)
    with torch.no_grad():
        mu = model.policy.get_distribution(torch.as_tensor(x)).distribution.mean.numpy()
    after = float(((mu - y) ** 2).mean())
    assert after < 0.05 * before


@pytest.mark.parametrize(
    "option, message",
    [
        (["--lean-rad", "0.5"], "--lean-rad = 0.5: allowed [0, 0.4] rad"),
        (["--lean-rad", "0.3", "--torso-scale", "0.2"], "--lean-rad = 0.3: above --torso-scale"),
        (["--steps", "0"], "--steps = 0: allowed"),
    ],
)
def test_bad_options_are_usage_errors_that_name_them(tmp_path, capsys, option, message):
    with pytest.raises(SystemExit) as e:
        distill_main(["--from", "robust_v1", "--run-dir", str(tmp_path / "r"), *option])
    assert e.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_smoke_distillation_writes_a_policy_with_the_torso_residual(tmp_path):
    run = tmp_path / "lean"
    args = ["--from", "robust_v1", "--run-dir", str(run), "--steps", "120", "--iterations", "1"]
    assert distill_main([*args, "--n-envs", "2", "--epochs", "1", "--seed", "3"]) == 0
    log = [json.loads(line) for line in (run / "distill_log.jsonl").read_text().splitlines()]
    assert [row["acting"] for row in log] == ["teacher", "student"]
    assert all(row["steps"] == 120 for row in log)
    source, student = load_policy("robust_v1"), load_policy(run)
    assert student.env_kwargs == {
        **source.env_kwargs,
        "torso_residual": True,
        "torso_scale_rad": 0.25,
    }
    assert student.action_space.shape == (source.action_space.shape[0] + 2,)
    env = student.make_env(episode_s=1.0)
    obs, _ = env.reset(seed=0)
    student.check_env(env)
    action, _ = student.predict(obs)
    assert action.shape == env.action_space.shape
    # a second distillation into the same folder is refused (it would mix two students)
    assert distill_main(args) == 2
