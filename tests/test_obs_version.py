"""Observation version 1 (the -v1 ids) senses what the docs say; version 0 (the -v0 ids, the
shipped policies' training env) keeps the observation they were trained on. Both walk the same
physics for the same actions."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401
from mahru_gym.policies import load_policy
from mahru_gym.policies.loading import PolicyError


def make(version: int, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # "-v0 is out of date"
        return gym.make(f"MahruWalk-v{version}", **{"episode_s": 6.0, **kwargs})


def rollout(env, steps: int, seed: int = 0, scale: float = 0.3):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [(obs, None)]
    for _ in range(steps):
        a = rng.uniform(-scale, scale, env.action_space.shape).astype(np.float32)
        obs, *_ = env.step(a)
        out.append((obs, a))
    return out


def test_prev_action_is_the_action_just_applied_in_v1_and_the_one_before_in_v0():
    """Mutation caught (seen failing): v1 writing the action after the observation."""
    runs = {v: rollout(make(v), 60) for v in (0, 1)}
    lay = make(1).unwrapped.observation_layout["prev_action"]
    for obs, a in runs[1][1:]:
        np.testing.assert_allclose(obs[lay], a, atol=1e-7)
    for (obs, _), (_, prev_a) in zip(runs[0][2:], runs[0][1:-1], strict=True):
        np.testing.assert_allclose(obs[lay], prev_a, atol=1e-7)


def test_the_same_actions_walk_the_same_physics_in_both_versions():
    envs = {v: make(v, sensor_noise=True) for v in (0, 1)}
    for env in envs.values():
        rollout(env, 80, seed=3)
    a, b = (envs[v].unwrapped.data for v in (0, 1))
    np.testing.assert_array_equal(a.qpos, b.qpos)
    np.testing.assert_array_equal(a.qvel, b.qvel)


def test_v1_reset_readings_are_those_of_the_servos_holding_the_start_pose():
    """v0 read the start state's sensors before the servo targets were set: about 8 g on the
    accelerometer. Mutation caught (seen failing): the forward pass before the targets."""
    lay = make(1).unwrapped.observation_layout
    obs1, _ = make(1).reset(seed=0)
    obs0, _ = make(0).reset(seed=0)
    assert np.linalg.norm(obs1[lay["accel"]]) < 1.5  # [g]
    assert np.linalg.norm(obs0[lay["accel"]]) > 5.0
    # both feet carry about half the weight each (force z of the ankle on the foot: -0.5 m g)
    fz = obs1[lay["ankle_force"]][[2, 5]]
    assert np.all((fz < -0.02) & (fz > -0.6)), fz


def test_v1_zmp_meas_comes_from_the_sensed_wrenches_in_the_estimated_frames():
    """Without noise and randomization the estimate is the simulator's F/T ZMP (v0's entry, to
    float32 rounding); with sensor noise v1's entry carries the F/T noise and v0's does not.
    Mutation caught (seen failing): v1 observing the noise-free ZMP."""
    lay = make(1).unwrapped.observation_layout["zmp_meas"]
    clean = {v: np.array([o for o, _ in rollout(make(v), 100)]) for v in (0, 1)}
    # (from the first step on: v0's reset reading is the one before the servo targets)
    np.testing.assert_allclose(clean[1][1:, lay], clean[0][1:, lay], atol=2e-5)
    assert np.abs(clean[1][:, lay]).max() > 0.02  # the ZMP moves under the soles
    noisy = {v: np.array([o for o, _ in rollout(make(v, sensor_noise=True), 100)]) for v in (0, 1)}
    d1 = np.abs(noisy[1][1:, lay] - clean[1][1:, lay])
    d0 = np.abs(noisy[0][1:, lay] - clean[0][1:, lay])
    m0, m1 = np.median(d0), np.median(d1)
    assert m1 > 5e-4 and m0 < m1 / 5, (m0, m1)


def test_v1_imu_tilt_bias_enters_the_kinematic_estimate():
    """The bias is an orientation error: in v1 it moves `com_meas` by about bias x CoM height,
    in v0 it reached only `gravity_imu`. Mutation caught (seen failing): the true orientation
    passed to the estimator."""
    shifts = {}
    for v in (0, 1):
        kw = dict(sensor_noise=True, bias_tilt_rad=0.03, noise_joint_pos=0.0, noise_gravity=0.0)
        env, ref = make(v, **kw), make(v)
        lay = env.unwrapped.observation_layout["com_meas"]
        a, b = rollout(env, 40, seed=3, scale=0.0), rollout(ref, 40, seed=3, scale=0.0)
        bias = env.unwrapped._bias
        d = np.mean([o[lay][:2] - r[lay][:2] for (o, _), (r, _) in zip(a, b, strict=True)], 0)
        shifts[v] = (d, bias)
    d1, bias = shifts[1]
    # a roll bias bx tilts the estimated body about x: the CoM moves by about -bx h along y
    h = 0.6
    assert np.linalg.norm(d1) > 0.5 * np.linalg.norm(bias) * h
    assert np.linalg.norm(shifts[0][0]) < 1e-3


def test_shipped_policies_keep_their_v0_env_and_refuse_a_v1_one():
    policy = load_policy("calm")
    assert policy.env_id.endswith("-v0")
    assert policy.make_env().unwrapped.config.obs_version == 0
    with pytest.raises(PolicyError, match="obs_version"):
        policy.check_env(gym.make("MahruWalkRobust-v1", **policy.env_kwargs))


def test_v1_observes_the_command_of_the_named_walks_step_in_progress():
    """On a named walk v1's `command` is the step command the swinging footstep was placed
    from (v0: an unrelated random draw); checked against the plan: in each single support the
    swing foot lands on the footstep of that command. Mutation caught (seen failing): the
    command index one phase late."""
    from mahru_gym.walking.paths import named_path
    from mahru_gym.walking.phase import Support

    path = named_path("square")
    env = make(1, path="square", episode_s=30.0)
    u = env.unwrapped
    lay = u.observation_layout["command"]
    env.reset(seed=0)
    seen = 0
    for _ in range(1200):
        obs, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        r = u._tick.reference
        if r.support != Support.DOUBLE:
            j = (r.phase_index - 2) // 2
            np.testing.assert_allclose(obs[lay], path.commands[j], atol=1e-6)
            ref = u.session.reference
            end = ref.sample(r.t + (1.0 - r.phase_progress) * u.gait.ssp_duration + 0.05)
            foot = end.left_foot if r.support == Support.RIGHT else end.right_foot
            f = path.footsteps[j]
            np.testing.assert_allclose([foot[0], foot[1], foot[3]], [f.x, f.y, f.yaw], atol=1e-9)
            assert info["command"] == tuple(path.commands[j])
            seen += 1
        if term or trunc:
            break
    assert seen > 500
    assert len({tuple(c) for c in path.commands}) == 2  # forward and turning steps
    obs0, _ = make(0, path="square").reset(seed=0)
    assert not np.allclose(obs0[lay], path.commands[0])  # v0: the random draw


def test_the_observation_version_cannot_change_on_a_made_env():
    from mahru_gym.errors import ConfigError

    env = make(1)
    with pytest.raises(ConfigError, match="obs_version: cannot change"):
        env.unwrapped.set_config(obs_version=0)
    with pytest.raises(ConfigError, match="obs_version"):
        make(1, obs_version=2)
