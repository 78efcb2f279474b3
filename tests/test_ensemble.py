"""The mean of several trained policies' actions (`policies.ensemble`, spec `mean:A+B`)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mahru_gym.evaluation import load_named, make_controller, policy_spec
from mahru_gym.policies import PolicyError, load_policy
from mahru_gym.policies.ensemble import EnsemblePolicy, load_ensemble


def _observations(policy, n: int = 20) -> np.ndarray:
    env = policy.make_env(pushes=False)
    obs, _ = env.reset(seed=3)
    out = []
    for _ in range(n):
        out.append(obs)
        obs, *_ = env.step(policy.predict(obs)[0])
    env.close()
    return np.array(out)


def test_the_ensemble_acts_the_mean_of_its_members():
    a, b = load_policy("symmetric"), load_policy("symmetric")
    with torch.no_grad():  # a second member that acts otherwise
        b.model.policy.action_net.bias.add_(0.2)
    ens = EnsemblePolicy([a, b])
    o = _observations(a)
    for x in o:
        pa, pb, pe = a.predict(x)[0], b.predict(x)[0], ens.predict(x)[0]
        assert pe.dtype == np.float32
        np.testing.assert_array_equal(pe, ((pa.astype(np.float64) + pb) / 2).astype(np.float32))
        assert not np.array_equal(pe, pa) and not np.array_equal(pe, pb)
    batch = ens.predict(o)[0]  # batched as its members
    np.testing.assert_allclose(batch, np.array([ens.predict(x)[0] for x in o]), atol=1e-6)
    assert ens.env_id == a.env_id and ens.env_kwargs == a.env_kwargs


def test_ensemble_specs_load_in_the_evaluation_and_rebuild_from_their_spec():
    ens = load_named("mean:symmetric+symmetric")
    assert isinstance(ens, EnsemblePolicy) and len(ens.members) == 2
    spec = policy_spec(ens)
    assert spec.startswith("mean:") and spec.count("+") == 1
    env = ens.make_env()
    ctrl = make_controller(spec, env)  # what a worker builds from the spec
    assert isinstance(ctrl, EnsemblePolicy)
    assert [str(m.folder) for m in ctrl.members] == [str(m.folder) for m in ens.members]
    assert policy_spec(load_policy("symmetric")) == str(load_policy("symmetric").folder)


def test_an_ensemble_of_other_envs_or_of_one_policy_is_refused():
    with pytest.raises(PolicyError, match="trained on MahruWalkRobust-v0 .* must share their env"):
        load_ensemble("mean:symmetric+timing")
    with pytest.raises(PolicyError, match=r"at least 2 policies joined by '\+', got 1"):
        load_ensemble("mean:symmetric")
    with pytest.raises(PolicyError, match="an empty policy name"):
        load_ensemble("mean:symmetric+")
    with pytest.raises(PolicyError, match="no shipped policy of that name"):
        load_ensemble("mean:symmetric+nonesuch")


def test_an_ensembles_reset_resets_every_member():
    """`reset` forgets every member's gate and latches; `__getattr__` handed out the first
    member's `reset`, so the second member's gate stayed open into the next episode."""
    ens = load_ensemble("mean:lean+default")
    lean, default = ens.members
    env = lean.make_env(pushes=False)
    obs, _ = env.reset(seed=0)
    for _ in range(120):
        obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    v = env.unwrapped.observation_layout.slices["com_vel_meas"]
    obs = obs.copy()
    obs[v.start : v.start + 2] += 0.5  # as after a push: every gate and latch opens
    ens.predict(obs)
    env.close()
    assert lean.rule.since == 0 and default.rule.since == 0 and default.policy.rule.since == 0
    ens.reset()
    assert lean.rule.since is None
    assert default.rule.since is None and default.policy.rule.since is None  # the 2nd member
