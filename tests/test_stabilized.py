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
    # the baselines keep their own env (no action dead band) under any wrapper; policies theirs
    assert controller_env_kwargs("stabilized:zero", {"action_deadband": 0.3}) == {
        "action_deadband": 0.0
    }
    assert controller_env_kwargs("stabilized:runs/x", {"action_deadband": 0.3}) == {
        "action_deadband": 0.3
    }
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
