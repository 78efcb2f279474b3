"""The classic stabilizer with a policy's residual on top (`policies.StabilizedPolicy`,
evaluation spec `stabilized:NAME`)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from mahru_gym import evaluation
from mahru_gym.evaluation import controller_env_kwargs, make_controller, split_spec
from mahru_gym.policies import ClassicStabilizer, StabilizedPolicy, load_policy
from mahru_gym.policies.mirrored import MirroredPolicy

ROOT = Path(__file__).resolve().parents[1]


def test_specs_split_into_their_wrappers_and_the_name_under_them():
    assert split_spec("symmetric") == ("", "symmetric")
    assert split_spec("stabilized:mirrored:runs/x") == ("stabilized:mirrored:", "runs/x")
    assert split_spec("mirrored:stabilized:zero") == ("mirrored:stabilized:", "zero")
    # the baselines keep their own env (no action dead band, no action filter) under any
    # wrapper; policies theirs
    interface = {"action_deadband": 0.3, "action_filter_hz": 5.0}
    assert controller_env_kwargs("stabilized:zero", interface) == {
        "action_deadband": 0.0,
        "action_filter_hz": 0.0,
    }
    assert controller_env_kwargs("stabilized:runs/x", interface) == interface
    env = gym.make("MahruWalk-v0")
    ctrl = make_controller("stabilized:mirrored:zero", env)
    assert isinstance(ctrl, StabilizedPolicy) and isinstance(ctrl.policy, MirroredPolicy)


def test_the_stabilized_policy_acts_the_stabilizers_action_plus_the_policys():
    """On a walk of the shipped `symmetric` (9-D actions: the stabilizer's capture-point stepping
    too), every action is clip(stabilizer + policy), the stabilizer's internal state (its DCM
    low-pass) carried along as in a stabilizer run alone. Mutation caught (seen failing): the sum
    without the stabilizer's action."""
    policy = load_policy("symmetric")
    env = policy.make_env(pushes=False, randomize=False, terrain_amplitude_m=0.0)
    ctrl = StabilizedPolicy(policy, env)
    alone = ClassicStabilizer(env)
    obs, _ = env.reset(seed=0)
    sums = []
    for _ in range(120):
        a, _ = ctrl.predict(obs)
        s, _ = alone.predict(obs)
        p, _ = policy.predict(obs, deterministic=True)
        np.testing.assert_allclose(a, np.clip(s.astype(np.float64) + p, -1, 1), atol=1e-6)
        sums.append(np.abs(s).max())
        obs, _, term, trunc, _ = env.step(a)
        assert not (term or trunc)
    assert max(sums) > 0.05  # the stabilizer did act
    assert ctrl.env_id == policy.env_id and ctrl.env_kwargs == policy.env_kwargs  # delegated


def test_the_stabilized_zero_residual_evaluates_as_the_stabilizer():
    """`stabilized:zero` is the stabilizer plus nothing: the same push result and the same flat
    walk, to the last digit of its tracking errors (which differ from the zero residual's), in the
    same protocol run. Mutation caught (seen failing): the sum without the stabilizer's action."""
    protocol = evaluation.load_protocol(ROOT / "configs" / "eval" / "tiny.yaml")
    evaluation._ENVS.clear()
    res = evaluation.evaluate(
        ["stabilizer", "stabilized:zero", "zero"],
        "MahruWalk-v0",
        {},
        protocol,
        parts=("push", "nominal"),
        progress=False,
    )
    evaluation._ENVS.clear()
    c = res["controllers"]
    assert c["stabilized:zero"]["push"] == c["stabilizer"]["push"]
    assert c["stabilized:zero"]["nominal"] == c["stabilizer"]["nominal"]
    assert c["stabilizer"]["nominal"] != c["zero"]["nominal"]


def test_a_policy_in_the_stabilized_env_walks_as_its_stabilized_policy_in_the_plain_env():
    """`StabilizedEnv` (training's side) and `StabilizedPolicy` (evaluation's side) are the same
    controller: the same observations, bit for bit, over a walk with a push. Mutation caught
    (seen failing): the wrapper's stabilizer left on the first observation of the episode."""
    from mahru_gym.policies import StabilizedEnv

    policy = load_policy("symmetric")
    kw = {"pushes": False, "randomize": False, "terrain_amplitude_m": 0.0}
    walks = []
    for side in ("env", "policy"):
        env = policy.make_env(**kw)
        ctrl = policy if side == "env" else StabilizedPolicy(policy, env)
        if side == "env":
            env = StabilizedEnv(env)
        obs, _ = env.reset(seed=1)
        seen = [obs]
        for k in range(150):
            if k == 60:
                env.unwrapped.schedule_push((0.0, 120.0, 0.0), 0.1)
            obs, _, term, trunc, _ = env.step(ctrl.predict(obs, deterministic=True)[0])
            seen.append(obs)
            assert not (term or trunc)
        walks.append(np.array(seen))
    np.testing.assert_array_equal(walks[0], walks[1])


def test_a_run_trained_on_the_stabilizer_loads_with_it(tmp_path):
    """`stabilized: true` trains in `StabilizedEnv` and says so in the run's `policy.json` (the
    checkpoint's too), so `load_policy` returns the run as a `StabilizedPolicy`; a non-bool flag
    is refused by name, in the config and in a policy file."""
    import json

    import pytest

    from mahru_gym.errors import ConfigError
    from mahru_gym.policies import PolicyError
    from training.config import train_config_from_mapping
    from training.train import main as train_main

    run = tmp_path / "stab"
    smoke = ROOT / "configs" / "train" / "smoke.yaml"
    args = ["--config", str(smoke), "--run-dir", str(run), "--no-progress"]
    assert train_main([*args, "--set", "stabilized=true"]) == 0
    for folder in (run, run / "checkpoint"):
        assert json.loads((folder / "policy.json").read_text())["stabilized"] is True
    loaded = load_policy(run)
    assert isinstance(loaded, StabilizedPolicy)
    with pytest.raises(ConfigError, match="stabilizer already"):  # not twice
        make_controller(f"stabilized:{run}", loaded.make_env())
    with pytest.raises(ConfigError, match="stabilized"):
        train_config_from_mapping({"stabilized": "yes"})
    meta = json.loads((run / "policy.json").read_text())
    (run / "policy.json").write_text(json.dumps({**meta, "stabilized": 1}))
    with pytest.raises(PolicyError, match="stabilized"):
        load_policy(run)
