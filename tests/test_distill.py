"""The lean distillation (`training.distill`): the privileged teacher's lean, the regression, and
a smoke run whose folder loads as a policy with the torso residual."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from stable_baselines3 import PPO

from mahru_gym.policies import load_policy
from mahru_gym.policies.lean import LeanProfile
from tests.conftest import load_benchmark
from training.distill import LeanTeacher, fit, mirrored_normalized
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
    policy = model.policy
    kept = {  # the value network and the exploration: not the regression's
        k: v.clone()
        for k, v in policy.state_dict().items()
        if k.startswith(("value_net", "mlp_extractor.value_net", "log_std"))
    }
    first = policy.mlp_extractor.policy_net[0].weight.detach().clone()
    fit(model, x, y, w, epochs=40, seed=0)
    for k, v in kept.items():
        assert torch.equal(policy.state_dict()[k], v), k
    assert not torch.equal(policy.mlp_extractor.policy_net[0].weight, first)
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


def test_the_teacher_starts_the_lean_when_torso_lever_does(tmp_path):
    """On a real push the teacher (from `info["push"]`, after each step) and
    `benchmarks/torso_lever.py`'s scripted lean (from the session's active pushes, before each
    step) give the same torso action at every step, non-zero from the push on."""
    import gymnasium as gym

    lever = load_benchmark("torso_lever")
    env = gym.make("MahruWalk-v1", torso_residual=True, torso_scale_rad=0.4, episode_s=3.0)
    rule = lever.TorsoAfterPush(env, 0.2, 0.0, 0.1, 1.0, 0.6)
    teacher = LeanTeacher(1, LeanProfile(lean_rad=0.2, full_ns=10.0), scale_rad=0.4)
    obs, _ = env.reset(seed=0)
    teacher.observe([{"sim_time": 0.0}], [True])
    env.unwrapped.schedule_push((150.0, 0.0, 0.0), 0.1, start_s=1.01)  # 15 N s forward
    dt, leaned, done = env.unwrapped.dt, [], False
    while not done:
        scripted = rule.predict(obs)[0][-2:]
        np.testing.assert_allclose(teacher.lean(dt)[0], scripted, atol=1e-12)
        leaned.append(scripted[0] > 0)
        obs, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        done = term or trunc
        teacher.observe([info], [done])
    first = leaned.index(True)
    assert 1.01 <= first * dt <= 1.01 + 2 * dt and all(leaned[first : first + 50])


def test_mirrored_observations_are_the_symmetry_losss():
    """`mirrored_normalized` (numpy, the distillation's augmentation) equals
    `training.mirror_loss.mirror_normalized` (torch) and is its own inverse (off the clip)."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from training.mirror_loss import env_mirror_maps
    from training.mirror_loss import mirror_normalized as torch_mirror

    kwargs = {"torso_residual": True}
    obs_mirror, _ = env_mirror_maps("MahruWalk-v1", kwargs)
    norm = VecNormalize(DummyVecEnv([lambda: gym.make("MahruWalk-v1", **kwargs)]), training=False)
    rng = np.random.default_rng(1)
    d = norm.observation_space.shape[0]
    norm.obs_rms.mean = rng.normal(size=d)
    norm.obs_rms.var = rng.uniform(0.5, 2.0, size=d)
    x = rng.normal(size=(64, d)).astype(np.float32)
    mine = mirrored_normalized(x, obs_mirror, norm)
    theirs = torch_mirror(torch.as_tensor(x), obs_mirror, norm).numpy()
    np.testing.assert_allclose(mine, theirs, atol=1e-5)
    np.testing.assert_allclose(mirrored_normalized(mine, obs_mirror, norm), x, atol=1e-5)
    norm.close()


def test_the_timing_rule_speeds_up_toward_the_swing_foot_and_slows_down_away_from_it():
    """h = clip(cos d + s sin d): forward +1 and backward -1 in either single support; a push
    to the left +1 while the left foot swings (right support), -1 while the right one does."""
    from mahru_gym.policies.step_timing import rate_action, timing_urgency

    left_support, right_support = 1, 2
    for support in (left_support, right_support):
        assert timing_urgency(0.0, support) == pytest.approx(1.0)
        assert timing_urgency(math.pi, support) == pytest.approx(-1.0)
    assert timing_urgency(math.pi / 2, right_support) == pytest.approx(1.0)
    assert timing_urgency(math.pi / 2, left_support) == pytest.approx(-1.0)
    assert timing_urgency(-math.pi / 2, left_support) == pytest.approx(1.0)
    # 45 degrees toward the stance side: no opinion, the policy's own action
    assert timing_urgency(math.pi / 4, left_support) == pytest.approx(0.0, abs=1e-12)
    assert rate_action(0.3, 0.0, 0.5, 0.75) == pytest.approx(0.3)
    assert rate_action(0.3, 1.0, 0.5, 0.75) == pytest.approx(0.5 / 0.75)  # rate 1.5
    assert rate_action(0.3, -1.0, 0.5, 0.75) == pytest.approx(-0.5 / 0.75)  # rate 0.5
    assert rate_action(0.0, -0.5, 0.5, 0.75) == pytest.approx(-0.25 / 0.75)
    with pytest.raises(ValueError, match="support = 0"):
        timing_urgency(0.0, 0)  # double support: no foot swings


def test_the_timing_teacher_acts_for_the_rest_of_the_pushed_single_support():
    """Only the gait-rate column changes, from the first step end that shows a push in single
    support until that support ends; a push first seen in double support counts once the
    single support begins; an ended episode forgets it."""
    from training.distill import TimingTeacher

    teacher = TimingTeacher(3, index=2, rate_gain=0.5, timing_scale=0.75)
    base = np.tile(np.array([0.1, -0.2, 0.3, 0.4], np.float32), (3, 1))
    teacher.observe([{"sim_time": 0.0}] * 3, [True] * 3)
    label, on = teacher.label(base, DT)
    assert np.array_equal(label, base) and not on.any()

    def info(t, support, start=None, direction=0.0):
        push = None if start is None else {"start_s": start, "direction_rad": direction}
        return {"sim_time": t, "support": support, "push": push}

    # env 0: forward in left support; env 1: to the left in left support (right foot
    # swinging); env 2: a push in double support
    teacher.observe(
        [info(2.0, 1, 1.99), info(2.0, 1, 1.99, math.pi / 2), info(2.0, 0, 1.99)], [False] * 3
    )
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[:, [0, 1, 3]], base[:, [0, 1, 3]])
    np.testing.assert_allclose(label[:, 2], [0.5 / 0.75, -0.5 / 0.75, 0.3], atol=1e-6)
    assert on.tolist() == [True, True, False]
    # the push ends but the support does not: still on; env 2's push, still in force, now in
    # right support (the left foot swings): forward, speed up
    teacher.observe([info(2.2, 1), info(2.2, 1), info(2.06, 2, 1.99)], [False] * 3)
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[:, 2], [0.5 / 0.75, -0.5 / 0.75, 0.5 / 0.75], atol=1e-6)
    # env 0's support ends (double support), env 1's episode ends, env 2 goes on
    teacher.observe([info(2.6, 0), info(0.0, 0), info(2.3, 2)], [False, True, False])
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[:, 2], [0.3, 0.3, 0.5 / 0.75], atol=1e-6)
    assert on.tolist() == [False, False, True]
    # the same push seen again in a later single support does not restart the rule
    teacher.observe([info(2.7, 2, 1.99), info(0.1, 1), info(2.9, 1)], [False] * 3)
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[:, 2], [0.3, 0.3, 0.3], atol=1e-6)


def test_a_smoke_timing_distillation_keeps_the_source_spaces(tmp_path, capsys):
    """`--teach timing` from `lean` (timing residual on): the student has the source's env and
    spaces; a source without the timing residual is refused by name."""
    run = tmp_path / "timing"
    args = ["--from", "lean", "--run-dir", str(run), "--steps", "120", "--iterations", "1"]
    assert distill_main([*args, "--teach", "timing", "--n-envs", "2", "--epochs", "1"]) == 0
    log = [json.loads(line) for line in (run / "distill_log.jsonl").read_text().splitlines()]
    assert [row["acting"] for row in log] == ["teacher", "student"]
    assert "timing_rms_error_not" in log[1] and "rule_acting" in log[1]
    source, student = load_policy("lean"), load_policy(run)
    assert student.env_kwargs == source.env_kwargs
    assert student.action_space.shape == source.action_space.shape
    bad = ["--from", "calm", "--run-dir", str(tmp_path / "b"), "--teach", "timing"]
    assert distill_main([*bad, "--steps", "120", "--iterations", "0"]) == 2
    assert "--teach timing needs a source with the timing residual" in capsys.readouterr().err
    # a gain beyond what the source's gait-rate action reaches (lean: timing_scale 0.75)
    big = ["--from", "lean", "--run-dir", str(tmp_path / "c"), "--teach", "timing"]
    assert distill_main([*big, "--rate-gain", "0.8", "--steps", "120", "--iterations", "0"]) == 2
    assert "--rate-gain = 0.8: above the source's timing_scale 0.75" in capsys.readouterr().err


def test_the_timing_teacher_acts_when_the_benchmark_rule_does():
    """On real pushes the teacher (from `info`, after each step) and
    `benchmarks/timing_rule.py`'s rule (from the session's active pushes and the env's
    `last_push`, before each step) give the same actions at every step, the policy's own
    blended in: pushes to the right and backward-left (|h| < 1 in right support), one of
    them starting in a double support and still in force when the single support begins."""
    import gymnasium as gym

    from training.distill import TimingTeacher

    bench = load_benchmark("timing_rule")
    env = gym.make("MahruWalk-v1", timing_residual=True, episode_s=2.6)
    n = env.action_space.shape[0]
    own = np.full(n, 0.1, np.float32)

    class Constant:
        def predict(self, obs, deterministic=True):
            return own.copy(), None

    u = env.unwrapped
    seen_in_double = acted_after_double = episodes_acted = 0
    back_left = (-38.3, 92.4, 0.0)  # 10 N s at 112.5 degrees: |h| = 0.54 in right support
    right = (0.0, -100.0, 0.0)
    # the walk: double support to 0.96 s, left support to 1.72, double to 1.92, right support
    for start, force in [(1.21, right), (1.41, back_left), (1.85, right), (2.01, back_left)]:
        rule = bench.TimingAfterPush(env, Constant(), 0.5)
        teacher = TimingTeacher(1, rule.index, 0.5, u.config.timing_scale)
        obs, _ = env.reset(seed=0)
        teacher.observe([{"sim_time": 0.0}], [True])
        u.schedule_push(force, 0.1, start_s=start)
        acted, supports, done = [], [], False
        while not done:
            scripted = rule.predict(obs)[0]
            label, _ = teacher.label(own[None], 0.02)
            np.testing.assert_allclose(label[0], scripted, atol=1e-6)
            acted.append(bool(scripted[rule.index] != own[rule.index]))
            obs, _, term, trunc, info = env.step(scripted)
            supports.append(info["support"])
            done = term or trunc
            teacher.observe([info], [done])
        first_push_step = round(start / 0.02)
        episodes_acted += any(acted)  # a push at 45 degrees toward the stance side: h = 0
        if supports[first_push_step] == 0:  # the push began in a double support
            seen_in_double += 1
            acted_after_double += any(acted[first_push_step : first_push_step + 5])
    assert episodes_acted == 4 and seen_in_double == 1 and acted_after_double == 1


def test_a_source_with_the_torso_residual_is_taught_the_lean_in_its_own_angles():
    """From a source with the torso residual (scale 0.25) into an env of scale 0.4: the source
    sees its torso previous actions in its own units; its torso actions are kept as the same
    angles until a push is seen, replaced by the lean while the profile acts, kept again after;
    only the lean marks the taught samples."""
    teacher = LeanTeacher(2, LeanProfile(lean_rad=0.3), scale_rad=0.4, source_scale_rad=0.25)
    obs = np.array([[0.5, 0.2, -0.4], [0.1, 0.0, 0.8]])
    np.testing.assert_allclose(teacher.source_obs(obs), [[0.5, 0.32, -0.64], [0.1, 0.0, 1.28]])
    assert np.array_equal(obs[:, 1:], [[0.2, -0.4], [0.0, 0.8]])  # not changed in place
    base = np.array([[0.1, 0.3, 0.8], [0.2, -0.5, 0.1]], np.float32)  # (..., pitch, roll)
    teacher.observe([{"sim_time": 0.0}] * 2, [True] * 2)
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[:, 0], base[:, 0])
    np.testing.assert_allclose(label[:, 1:], base[:, 1:] * 0.25 / 0.4, atol=1e-7)
    assert not on.any()
    # env 0 pushed to the left (20 N s: the full 0.3 rad roll to the left, negative)
    teacher.observe([push_info(2.0, 1.99, math.pi / 2, 20.0), {"sim_time": 2.0}], [False] * 2)
    teacher.observe([{"sim_time": 2.5, "push": None}, {"sim_time": 2.5}], [False] * 2)
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[0, 1:], [0.0, -0.3 / 0.4], atol=1e-7)
    np.testing.assert_allclose(label[1, 1:], base[1, 1:] * 0.25 / 0.4, atol=1e-7)
    assert on.tolist() == [True, False]
    # roll only (`--lean-axes roll`): the pitch stays its own while the roll leans
    roll = LeanTeacher(2, LeanProfile(lean_rad=0.3), 0.4, source_scale_rad=0.25, roll_only=True)
    roll.observe([{"sim_time": 0.0}] * 2, [True] * 2)
    roll.observe([push_info(2.0, 1.99, math.pi / 4, 20.0), {"sim_time": 2.0}], [False] * 2)
    roll.observe([{"sim_time": 2.5, "push": None}, {"sim_time": 2.5}], [False] * 2)
    rolled, on_roll = roll.label(base, DT)
    np.testing.assert_allclose(rolled[0, 1:], [0.3 * 0.25 / 0.4, -0.3 * math.sqrt(0.5) / 0.4])
    assert on_roll.tolist() == [True, False]
    # the profile over (1.7 s after the push was seen): its own torso again
    teacher.observe([{"sim_time": 3.8, "push": None}, {"sim_time": 3.8}], [False] * 2)
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[:, 1:], base[:, 1:] * 0.25 / 0.4, atol=1e-7)
    assert not on.any()


def test_a_lateral_additive_lean_leaves_sagittal_pushes_to_the_source():
    """`--lean-pushes lateral --lean-mode add`: a near-forward push (which would roll the lean
    a little) leaves the source's own labels; a push to the side adds the lean to the source's
    own torso action (clipped to the action's range); a near-forward push after it ends the
    lean."""
    teacher = LeanTeacher(
        2,
        LeanProfile(lean_rad=0.2),
        scale_rad=0.25,
        source_scale_rad=0.25,
        roll_only=True,
        lateral_only=True,
        additive=True,
    )
    base = np.array([[0.1, 0.3, 0.2], [0.2, -0.5, 0.9]], np.float32)  # (..., pitch, roll)
    left, fwd = math.pi / 2, 0.35  # fwd: 20 deg left of forward, not within 60 deg of sideways
    teacher.observe([{"sim_time": 0.0}] * 2, [True] * 2)
    teacher.observe(
        [push_info(2.0, 1.99, fwd, 20.0), push_info(2.0, 1.99, -left, 20.0)], [False] * 2
    )
    teacher.observe([{"sim_time": 2.5, "push": None}] * 2, [False] * 2)  # in the hold
    label, on = teacher.label(base, DT)
    np.testing.assert_array_equal(label[0], base[0])  # near forward: its own
    # to the right: its own roll plus 0.2 rad to the right (0.8 units), clipped at 1
    np.testing.assert_allclose(label[1], [0.2, -0.5, 1.0], atol=1e-7)
    assert on.tolist() == [False, True]
    teacher.observe([push_info(2.6, 2.59, left, 20.0), {"sim_time": 2.6}], [False] * 2)
    teacher.observe([{"sim_time": 2.9, "push": None}, {"sim_time": 2.9}], [False] * 2)
    label, on = teacher.label(base, DT)
    np.testing.assert_allclose(label[0], [0.1, 0.3, 0.2 - 0.8], atol=1e-6)  # left: -0.2 rad
    assert on.tolist() == [True, True]
    teacher.observe([push_info(3.0, 2.99, fwd, 20.0), {"sim_time": 3.0}], [False] * 2)
    label, on = teacher.label(base, DT)
    np.testing.assert_array_equal(label[0], base[0])  # a forward push ends the lean
    np.testing.assert_allclose(label[1], [0.2, -0.5, 1.0], atol=1e-7)
    assert on.tolist() == [False, True]


def test_the_lean_and_timing_teacher_gives_both_labels():
    """`--teach lean+timing`: the lean's torso columns and the rule's gait rate, each marked in
    its own column, equal to what each teacher gives alone."""
    from training.distill import LeanAndTimingTeacher, TimingTeacher

    def pair():
        return (
            LeanTeacher(2, LeanProfile(lean_rad=0.3), scale_rad=0.4, source_scale_rad=0.25),
            TimingTeacher(2, index=1, rate_gain=0.5, timing_scale=0.75),
        )

    both, alone = LeanAndTimingTeacher(*pair()), pair()
    base = np.array([[0.1, 0.2, 0.3, 0.4], [0.0, -0.2, -0.1, 0.2]], np.float32)
    infos = [
        {**push_info(2.0, 1.99, 0.0, 20.0), "support": 1},  # forward, in left support
        {"sim_time": 2.0, "support": 0, "push": None},
    ]
    for t in (both, *alone):
        t.observe([{"sim_time": 0.0}] * 2, [True] * 2)
        t.observe(infos, [False] * 2)
    label, on = both.label(base, DT)
    lean, on_lean = alone[0].label(base, DT)
    timed, on_timing = alone[1].label(base, DT)
    np.testing.assert_array_equal(label[:, 2:], lean[:, 2:])
    np.testing.assert_array_equal(label[:, :2], timed[:, :2])
    assert label[0, 1] != base[0, 1] and label[0, 2] != base[0, 2] * 0.25 / 0.4
    assert on.tolist() == [[True, True], [False, False]]
    assert on[:, 0].tolist() == on_lean.tolist() and on[:, 1].tolist() == on_timing.tolist()
    assert np.array_equal(both.source_obs(base), alone[0].source_obs(base))


def test_a_smoke_lean_and_timing_distillation_keeps_the_network_and_raises_the_scale(tmp_path):
    """`--teach lean+timing` from `lean` (torso and timing residuals): the student keeps the
    source's spaces, its env the torso scale given; the log has both parts' columns."""
    run = tmp_path / "both"
    args = ["--from", "lean", "--run-dir", str(run), "--steps", "120", "--iterations", "1"]
    args += ["--teach", "lean+timing", "--lean-rad", "0.3", "--torso-scale", "0.4"]
    assert distill_main([*args, "--n-envs", "2", "--epochs", "1"]) == 0
    log = [json.loads(line) for line in (run / "distill_log.jsonl").read_text().splitlines()]
    for key in ("lean_rms_error_not", "leaning", "timing_rms_error_not", "rule_acting"):
        assert key in log[1], key
    source, student = load_policy("lean"), load_policy(run)
    assert student.env_kwargs == {**source.env_kwargs, "torso_scale_rad": 0.4}
    assert student.action_space.shape == source.action_space.shape
    assert student.observation_space.shape == source.observation_space.shape


@pytest.mark.parametrize(
    "roll_only, lateral, additive",
    [(False, False, False), (True, False, False), (True, True, True)],
)
def test_the_lean_and_timing_teacher_acts_when_the_benchmark_rule_does(
    roll_only, lateral, additive
):
    """`benchmarks/timing_rule.py --lean-rad 0.3 --torso-scale 0.3` on a policy trained at
    scale 0.25 and `--teach lean+timing`'s teacher give the same actions, bit for bit, at every
    step of a pushed walk: the lean from the first step that sees the push, the rule's gait
    rate, and the policy's own torso actions (here its torso previous actions, as it sees them)
    in the env's units elsewhere (a scale ratio that binary fractions do not hold exactly)."""
    import gymnasium as gym

    from training.distill import LeanAndTimingTeacher, TimingTeacher

    bench = load_benchmark("timing_rule")
    env = gym.make(
        "MahruWalk-v1",
        timing_residual=True,
        torso_residual=True,
        torso_scale_rad=0.3,
        episode_s=3.0,
    )
    n = env.action_space.shape[0]

    class Echo:  # its torso actions: its torso previous actions (its own units) plus 0.05
        def predict(self, obs, deterministic=True):
            a = np.full(n, 0.1, np.float32)
            a[-2:] = np.asarray(obs[-2:], np.float32) + 0.05
            return a, None

    u = env.unwrapped
    prof = LeanProfile(lean_rad=0.3)
    scripted_policy = bench.TimingAfterPush(
        env, Echo(), 0.5, prof, 0.25, roll_only, lateral, additive
    )
    teacher = LeanAndTimingTeacher(
        LeanTeacher(1, prof, 0.3, 0.25, roll_only, lateral_only=lateral, additive=additive),
        TimingTeacher(1, scripted_policy.index, 0.5, u.config.timing_scale),
    )
    obs, _ = env.reset(seed=0)
    teacher.observe([{"sim_time": 0.0}], [True])
    u.schedule_push((60.0, 120.0, 0.0), 0.1, start_s=1.21)  # 13.4 N s forward-left
    leaned = timed = 0
    done = False
    while not done:
        scripted = scripted_policy.predict(obs)[0]
        base, _ = Echo().predict(teacher.source_obs(obs[None])[0])
        label, on = teacher.label(base[None], 0.02)
        np.testing.assert_array_equal(label[0], scripted)
        leaned, timed = leaned + on[0, 0], timed + on[0, 1]
        obs, _, term, trunc, info = env.step(scripted)
        done = term or trunc
        teacher.observe([info], [done])
    assert leaned > 20 and timed > 5


def test_a_torso_source_keeps_its_scale_unless_told_and_never_shrinks_it(tmp_path, capsys):
    """`--teach lean` from a policy with the torso residual at 0.3 rad (a smoke student of
    `lean` at `--torso-scale 0.3`): without `--torso-scale` the student's env keeps 0.3 (not
    0.25, the default for a source without it); a smaller scale is refused by name before
    anything runs, in the distillation and in the benchmark."""
    smoke = ["--steps", "120", "--iterations", "0", "--n-envs", "2", "--epochs", "1"]
    source = tmp_path / "at03"
    assert (
        distill_main(["--from", "lean", "--run-dir", str(source), "--torso-scale", "0.3", *smoke])
        == 0
    )
    run = tmp_path / "same"
    assert distill_main(["--from", str(source), "--run-dir", str(run), *smoke]) == 0
    assert load_policy(run).env_kwargs["torso_scale_rad"] == 0.3
    small = ["--from", str(source), "--run-dir", str(tmp_path / "s"), "--torso-scale", "0.25"]
    with pytest.raises(SystemExit) as e:
        distill_main([*small, "--lean-rad", "0.1"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--torso-scale = 0.25: below the source's torso_scale_rad 0.3" in err
    assert not (tmp_path / "s").exists()
    bench = load_benchmark("timing_rule")
    for argv, message in [
        (["--torso-scale", "0.2"], "--torso-scale: 0.2 outside [0.25, 0.4] rad"),
        (["--lean-rad", "0.2", "--trace"], "--trace reads the policy alone"),
        (["--policy", "robust_v1", "--lean-rad", "0.1"], "has no torso residual"),
    ]:
        import sys

        old_argv = sys.argv
        sys.argv = ["timing_rule.py", *argv]
        try:
            with pytest.raises(SystemExit) as e:
                bench.main()
        finally:
            sys.argv = old_argv
        assert e.value.code == 2
        assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("teach", "option", "kind"),
    [
        ("timing", "--lean-rad", "a lean"),
        ("timing", "--torso-scale", "a lean"),
        ("timing", "--lean-weight", "a lean"),
        ("lean", "--rate-gain", "a timing"),
        ("lean", "--timing-weight", "a timing"),
        ("latch", "--rate-gain", "a timing"),
    ],
)
def test_an_option_the_teaching_does_not_use_is_refused(tmp_path, capsys, teach, option, kind):
    """They were accepted and ignored (a --teach timing run with --lean-rad 0.3 ran as without)."""
    argv = ["--teach", teach, "--from", "lean", "--run-dir", str(tmp_path / "x"), option, "0.3"]
    with pytest.raises(SystemExit):
        distill_main(argv)
    assert f"{option}: {kind} option, which --teach {teach} does not use" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
def test_the_student_env_is_compiled_where_the_core_loads_and_policy_json_leaves_it_out(
    tmp_path, monkeypatch, capsys, compiled
):
    from mahru_gym import native

    if compiled and os.environ.get(native.SKIP_ENV) == "1":
        pytest.skip(f"{native.SKIP_ENV}=1")
    if not compiled:
        monkeypatch.setenv(native.SKIP_ENV, "1")  # `--native-ik auto` then picks Python
    run = tmp_path / "lean"
    args = ["--from", "robust_v1", "--run-dir", str(run), "--steps", "60", "--iterations", "0"]
    assert distill_main([*args, "--n-envs", "1", "--epochs", "1"]) == 0
    path = "the compiled core" if compiled else "the Python path"
    assert f"native_ik = auto: {path}" in capsys.readouterr().err
    assert yaml.safe_load((run / "config.yaml").read_text())["env_kwargs"]["native_ik"] is compiled
    assert "native_ik" not in json.loads((run / "policy.json").read_text())["env_kwargs"]


@pytest.mark.parametrize(
    "option, message",
    [
        (["--seed", str(10**23)], "--seed = 100000000000000000000000: allowed [0, 2.14748e+09]"),
        (["--seed", "-1"], "--seed = -1: allowed"),
        (["--run-dir", ""], "argument --run-dir: expected a folder path, got ''"),
    ],
)
def test_a_bad_seed_or_an_empty_run_folder_is_a_usage_error(tmp_path, capsys, option, message):
    """--seed 10**23 was a torch traceback after the envs were built; --run-dir '' wrote the run
    into the current folder."""
    argv = ["--from", "robust_v1", "--run-dir", str(tmp_path / "r"), *option]
    with pytest.raises(SystemExit) as e:
        distill_main(argv)
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def _damaged_source(tmp_path, config: bytes | None = None, **meta) -> str:
    """A copy of `calm`'s folder as a run folder (no checksums) with a damaged file."""
    import shutil

    from mahru_gym.policies.loading import SHIPPED_DIR

    src = tmp_path / "src"
    shutil.copytree(SHIPPED_DIR / "calm", src)
    (src / "checksums.json").unlink()
    if config is not None:
        (src / "config.yaml").write_bytes(config)
    if meta:
        data = json.loads((src / "policy.json").read_text())
        data.update(meta)
        (src / "policy.json").write_text(json.dumps(data))
    return str(src)


@pytest.mark.parametrize(
    "config, meta, message",
    [
        (b"junk: [", {}, "config.yaml: not valid YAML"),
        (b"", {}, "config.yaml: empty"),
        (b"- 1\n", {}, "config.yaml: top level must be a mapping"),
        (b"\xff\xfe", {}, "config.yaml: not UTF-8"),
        (None, {"curriculum_level": "abc"}, "policy.json: curriculum_level = 'abc'; expected"),
        (None, {"curriculum_level": 2.7}, "policy.json: curriculum_level = 2.7; expected"),
        (None, {"curriculum_level": 99}, "policy.json: curriculum_level = 99 is out of range"),
    ],
)
def test_a_damaged_source_is_one_error_naming_its_file(tmp_path, capsys, config, meta, message):
    """Tracebacks from yaml, AttributeError or int() before, or a silent truncation (2.7)."""
    src = _damaged_source(tmp_path, config, **meta)
    argv = ["--from", src, "--run-dir", str(tmp_path / "r"), "--steps", "8", "--iterations", "0"]
    assert distill_main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def test_a_bad_key_of_the_source_config_is_named_with_its_file(tmp_path, capsys):
    text = (Path(_damaged_source(tmp_path)) / "config.yaml").read_text()
    src = _damaged_source(tmp_path / "b", (text + "gated: 'no'\nbogus_key: 1\n").encode())
    argv = ["--from", src, "--run-dir", str(tmp_path / "r"), "--steps", "8", "--iterations", "0"]
    assert distill_main(argv) == 2
    err = capsys.readouterr().err
    assert f"--from {src}: {src}/config.yaml (with {src}/policy.json's env): " in err
    assert "gated: true in its config.yaml" not in err  # 'no' is no true
