"""Mends after an audit of the policy wrappers (`mahru_gym.policies`): a gate inside an
ensemble member, the latch's reset, the scales after `set_config`, the action layout a wrapper
is built for, the stabilizer's batch checks and `StabilizedPolicy.reset`."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mahru_gym  # noqa: F401
from mahru_gym.errors import ConfigError, ObservationError
from mahru_gym.evaluation import make_controller
from mahru_gym.policies import ClassicStabilizer, ZeroResidual, load_policy
from mahru_gym.policies.latch import LATERAL, LatchedEnv, LatchedLeanPolicy, LatchRule
from mahru_gym.policies.stabilized import StabilizedPolicy


@pytest.fixture(scope="module")
def torso_env():
    env = gym.make("MahruWalk-v0", torso_residual=True)
    yield env
    env.close()


def test_a_gate_inside_an_ensemble_member_is_refused_as_a_second_gate():
    lean = load_policy("lean")
    env = lean.make_env(pushes=False, terrain_amplitude_m=0.0, randomize=False)
    try:
        make_controller("mean:default+lean", env)  # one gate (default's), inside: allowed
        with pytest.raises(ConfigError, match="gated already"):
            make_controller("gated:mean:default+lean", env)  # default's gate twice
    finally:
        env.close()


def _obs(layout, err_y: float, plan: float, phase=(0.0, 1.0)) -> np.ndarray:
    o = np.zeros(layout.size)
    o[layout.slices["com_vel_plan"]] = plan
    o[layout.slices["com_vel_meas"]] = plan
    o[layout.slices["com_vel_meas"].start + 1] += err_y
    o[layout.slices["gait_phase"]] = phase
    return o


def test_a_push_in_the_first_second_latches_once_and_plays_the_profile(torso_env):
    """Before the first lift-off the gait phase is held at exactly 0 while the plan moves: the
    latch resets on a reset's own observation only (the plan at rest), so a push there triggers
    it once and its lean rises (it used to reset and re-trigger at every step)."""
    layout = torso_env.unwrapped.observation_layout
    rule = LatchRule(layout, LATERAL, 0.02)
    assert rule.lean_rad(_obs(layout, 0.0, 0.0)) == 0.0  # the reset's observation
    leans = [rule.lean_rad(_obs(layout, 0.3, 0.05)) for _ in range(5)]  # pushed, phase held
    assert rule.triggers == 1
    assert all(b < a < 0.0 for a, b in zip(leans, leans[1:], strict=False))  # rising, to +y
    rule.lean_rad(_obs(layout, 0.0, 0.0))  # a new episode's reset observation
    assert rule.since is None


def test_the_baselines_and_latches_read_the_scales_after_set_config(torso_env):
    u = torso_env.unwrapped
    stab = ClassicStabilizer(torso_env)
    policy = LatchedLeanPolicy(ZeroResidual(torso_env), torso_env)
    latched = LatchedEnv(torso_env)
    old = (u.config.com_scale_m, u.config.torso_scale_rad)
    try:
        u.set_config(com_scale_m=0.05, torso_scale_rad=0.2)
        assert stab.scales.com_m == 0.05
        assert policy._scale == 0.2
        # the lean the rule asks for, in action units of the scale now: half at 0.2 of 0.1 rad
        latched.reset(seed=0)
        latched.step(np.zeros(latched.action_space.shape))  # past the reset's own observation
        acts = []
        for _ in range(2):
            latched.rule.since, latched.rule.peak, latched.rule.sign = 0, 1.0, 1.0
            acts.append(latched._act(np.zeros(latched.action_space.shape))[latched._index])
            u.set_config(torso_scale_rad=0.1)
        assert acts[0] == pytest.approx(0.5 * acts[1]) and acts[1] != 0.0
    finally:
        u.set_config(com_scale_m=old[0], torso_scale_rad=old[1])


def test_a_wrapper_refuses_a_policy_of_other_residuals_with_the_same_observation_size(torso_env):
    foothold = load_policy("foothold")  # foothold residual: 79 observations, as the torso env's
    foothold_env = foothold.make_env()
    try:
        assert foothold_env.observation_space.shape == torso_env.observation_space.shape
        with pytest.raises(ObservationError, match="policy only: \\['foothold_x'"):
            StabilizedPolicy(foothold, torso_env)
        with pytest.raises(ObservationError, match="env only: \\['torso_pitch'"):
            LatchedLeanPolicy(ClassicStabilizer(foothold_env), torso_env)
        StabilizedPolicy(foothold, foothold_env)  # its own env: accepted
    finally:
        foothold_env.close()


def test_the_stabilizer_checks_episode_start_against_the_batch(torso_env):
    stab = ClassicStabilizer(torso_env)
    obs = np.zeros((3, torso_env.observation_space.shape[0]))
    for starts in ([True], [True, False, False, True]):
        with pytest.raises(ConfigError, match="episode_start has"):
            stab.predict(obs, episode_start=np.array(starts))
    assert stab.predict(obs, episode_start=np.array([True, False, False]))[0].shape == (3, 8)


def test_stabilized_policy_reset_forgets_the_stabilizer_and_the_inner_state(torso_env):
    policy = StabilizedPolicy(LatchedLeanPolicy(ZeroResidual(torso_env), torso_env), torso_env)
    obs, _ = torso_env.reset(seed=0)
    for _ in range(60):  # past the first lift-off: the filter and the last support are set
        obs, *_ = torso_env.step(policy.predict(obs)[0])
    policy.predict(np.stack([obs, obs]))  # a batch's rows
    inner = policy.policy.rule
    inner.since = 3  # as if latched
    assert policy.stabilizer._filt is not None and policy.stabilizer._rows
    policy.reset()
    assert policy.stabilizer._filt is None and not policy.stabilizer._rows
    assert inner.since is None
    StabilizedPolicy(ZeroResidual(torso_env), torso_env).reset()  # no inner reset: fine


def test_a_trained_policys_actions_are_read_from_its_env_config_file_too(tmp_path):
    """A policy trained with `env_kwargs.config: FILE.yaml` has the residuals of that file: the
    wrappers' layout check reads them as the env does (top-level keys alone miss them)."""
    from types import SimpleNamespace

    from mahru_gym.policies.checks import policy_action_names

    f = tmp_path / "env.yaml"
    f.write_text("action: {torso_residual: true}\n")
    meta = SimpleNamespace(env_id="MahruWalk-v0", env_kwargs={"config": str(f)})
    assert policy_action_names(meta)[-2:] == ("torso_pitch", "torso_roll")
    env = gym.make("MahruWalk-v0", config=str(f))
    try:
        LatchedLeanPolicy(ZeroResidual(env), env)  # the same residuals: accepted
        plain = gym.make("MahruWalk-v0")
        with pytest.raises(ObservationError, match="policy only: \\['torso_pitch'"):
            StabilizedPolicy(SimpleNamespace(**vars(meta), predict=None), plain)
        plain.close()
    finally:
        env.close()


@pytest.mark.parametrize("name", ["calm", "default"])  # a plain policy, a wrapped one
@pytest.mark.parametrize(("key", "value"), [("height", "x"), ("width", 5)])
def test_a_bad_frame_size_in_policy_json_is_a_policy_error_naming_it(tmp_path, name, key, value):
    """The frame size is checked with the env's other kwargs at load: a plain policy loaded and
    failed at its first `make_env`, a wrapped one inside `load_policy` with a `ConfigError`
    that did not name the file."""
    import json
    import shutil

    from mahru_gym.policies import PolicyError
    from mahru_gym.policies.loading import SHIPPED_DIR

    folder = tmp_path / name
    shutil.copytree(SHIPPED_DIR / name, folder)
    (folder / "checksums.json").unlink()  # (a run folder has none)
    meta = json.loads((folder / "policy.json").read_text())
    meta["env_kwargs"][key] = value
    (folder / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyError, match=rf"policy\.json: env_kwargs: {key}: expected an integer"):
        load_policy(folder)
