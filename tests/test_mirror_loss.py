"""The PPO symmetry loss (training/mirror_loss.py): the normalized-space mirror, that an update
with the loss makes the policy more symmetric, and the trainer switching it on."""

from __future__ import annotations

import copy
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import mahru_gym  # noqa: F401
from training.mirror_loss import MirrorLoss, env_mirror_maps, mirror_normalized
from training.train import main as train_main

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "MahruWalkRobust-v0"
KW = {"foothold_residual": True, "episode_s": 2.0}


def _venv(n: int = 1) -> VecNormalize:
    return VecNormalize(DummyVecEnv([lambda: gym.make(ENV_ID, **KW)] * n))


def test_the_mirror_of_normalized_observations_is_the_normalized_mirror():
    obs_mirror, act_mirror = env_mirror_maps(ENV_ID, KW)
    venv = _venv()
    venv.seed(3)
    venv.reset()
    rng = np.random.default_rng(0)
    raw = []
    for _ in range(60):  # walking, with residuals: the normalizer's statistics are not trivial
        venv.step(rng.uniform(-0.3, 0.3, (1, len(act_mirror.index))).astype(np.float32))
        raw.append(venv.get_original_obs()[0].astype(np.float64))
    raw = np.array(raw)
    assert np.ptp(venv.obs_rms.mean) > 0.1 and np.ptp(venv.obs_rms.var) > 0.1
    normalized = torch.as_tensor(venv.normalize_obs(raw), dtype=torch.float64)
    got = mirror_normalized(normalized, obs_mirror, venv).numpy()
    want = venv.normalize_obs(obs_mirror(raw))
    assert np.abs(normalized.numpy()).max() < venv.clip_obs  # the input is not clipped
    np.testing.assert_allclose(got, want, atol=1e-5)  # clipped where VecNormalize clips
    assert np.mean(np.abs(got) < venv.clip_obs) > 0.9


def _tiny_ppo(seed: int = 0) -> PPO:
    """A tiny PPO whose action head has random weights (an asymmetric policy)."""
    torch.manual_seed(seed)
    model = PPO(
        "MlpPolicy",
        _venv(2),
        n_steps=64,
        batch_size=32,
        n_epochs=4,
        learning_rate=1e-3,
        policy_kwargs={"net_arch": {"pi": [32, 32], "vf": [32, 32]}, "log_std_init": -2.3},
        seed=seed,
        device="cpu",
    )
    with torch.no_grad():
        model.policy.action_net.weight.normal_(0.0, 0.3)
    return model


@pytest.mark.parametrize("weight", [0.0, 10.0])
def test_an_update_with_the_mirror_loss_makes_the_policy_more_symmetric(weight):
    model = _tiny_ppo()
    loss = MirrorLoss(model, model.get_env(), *env_mirror_maps(ENV_ID, KW), weight=weight)
    initial = copy.deepcopy(model.policy.state_dict())
    model.learn(total_timesteps=128)  # one rollout (2 x 64 steps), one update
    obs = torch.as_tensor(model.rollout_buffer.observations.reshape(128, -1))
    with torch.no_grad():
        after = float(loss.loss(obs))
        model.policy.load_state_dict(initial)
        before = float(loss.loss(obs))
    assert before > 1e-3
    if weight > 0:
        assert after < 0.5 * before, (before, after)
        assert np.isfinite(loss.last_loss)
    else:  # PPO alone (the hooks add nothing at weight 0) does not symmetrize it
        assert after > 0.8 * before, (before, after)


def test_the_trainer_switches_the_mirror_loss_on_and_keeps_it_on_resume(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    d = tmp_path / "mirror"
    smoke = str(ROOT / "configs" / "train" / "smoke.yaml")
    args = ["--set", "ppo.mirror_loss_weight=2.0", "--no-progress"]
    assert train_main(["--config", smoke, "--run-dir", str(d), *args]) == 0
    # two updates each: SB3 writes an update's numbers at the next rollout's end
    assert train_main(["--resume", str(d), "--set", "total_timesteps=512", "--no-progress"]) == 0
    files = sorted((d / "tb").glob("*/events*"))
    assert len(files) == 2
    for f in files:  # the first run and the resumed one both log the loss
        ea = EventAccumulator(str(f))
        ea.Reload()
        values = [e.value for e in ea.Scalars("train/mirror_loss")]
        assert values and all(np.isfinite(values)) and all(v > 0 for v in values)


def test_the_symmetry_loss_and_the_anchor_both_see_each_updates_minibatch():
    """Installed together (the symmetry loss first, as the trainer does), each auxiliary loss
    computes on the minibatch PPO just stepped on, never on another loss's forward passes (the
    symmetry loss's mirrored observations)."""
    from training.anchor_loss import AnchorLoss

    model = _tiny_ppo()
    venv = model.get_env()
    mirror = MirrorLoss(model, venv, *env_mirror_maps(ENV_ID, KW), weight=1.0)
    anchor = AnchorLoss(model, venv, model.policy.state_dict(), venv.obs_rms, weight=1.0)
    seen = {"mirror": [], "anchor": []}
    batches = []
    for name, aux in (("mirror", mirror), ("anchor", anchor)):
        aux.loss = (lambda f, key: lambda obs: (seen[key].append(obs), f(obs))[1])(aux.loss, name)
    evaluate = model.policy.evaluate_actions
    model.policy.evaluate_actions = lambda obs, act: (batches.append(obs), evaluate(obs, act))[1]
    model.learn(total_timesteps=128)  # one update: 4 epochs x 4 minibatches of 32
    assert len(batches) == 16 and len(seen["mirror"]) == len(seen["anchor"]) == 16
    for batch, m, a in zip(batches, seen["mirror"], seen["anchor"], strict=True):
        assert torch.equal(m, batch) and torch.equal(a, batch)


def test_a_minibatch_evaluated_without_a_step_is_not_used_for_the_next_one():
    """SB3 stops an update's epochs past `target_kl` after `evaluate_actions` and before the
    step: the next step's auxiliary loss is computed on its own minibatch, not that one."""
    from stable_baselines3.common.logger import configure

    from training.anchor_loss import AnchorLoss

    model = _tiny_ppo()
    model.set_logger(configure(None, []))
    venv = model.get_env()
    anchor = AnchorLoss(model, venv, model.policy.state_dict(), venv.obs_rms, weight=1.0)
    seen = []
    anchor.loss = (lambda f: lambda obs: (seen.append(obs), f(obs))[1])(anchor.loss)
    policy = model.policy
    a = torch.randn(8, policy.observation_space.shape[0])
    b = torch.randn(8, policy.observation_space.shape[0])
    act = torch.zeros(8, policy.action_space.shape[0])
    policy.evaluate_actions(a, act)  # an update stopped here
    values, log_prob, _ = policy.evaluate_actions(b, act)  # the next update's first minibatch
    policy.optimizer.zero_grad()
    (values.sum() + log_prob.sum()).backward()
    policy.optimizer.step()
    assert len(seen) == 1 and torch.equal(seen[0], b)


def _first_step_gradient(max_grad_norm: float, weight: float) -> torch.Tensor:
    """The gradient Adam steps along at the first step of a tiny PPO's first update, the
    symmetry loss on at `weight` (its hook installed before the recording one)."""
    from stable_baselines3.common.logger import configure

    model = _tiny_ppo()
    model.max_grad_norm = max_grad_norm
    model.n_epochs = 1
    model.set_logger(configure(None, []))
    venv = model.get_env()
    MirrorLoss(model, venv, *env_mirror_maps(ENV_ID, KW), weight=weight)
    seen = []

    def record(optimizer, args, kwargs):
        seen.append(torch.cat([p.grad.flatten() for p in model.policy.parameters()]).clone())

    model.policy.optimizer.register_step_pre_hook(record)
    model.learn(128)
    return seen[0]


def _clipped(g: torch.Tensor, max_norm: float) -> torch.Tensor:
    return g * min(1.0, max_norm / (float(g.norm()) + 1e-6))


def test_the_symmetry_gradient_is_added_to_ppos_clipped_gradient_then_clipped_again():
    """The update rule docs/METHOD.md §15 states: clip(clip(grad L_PPO) + w grad L_sym), not the
    clipped gradient of the total loss (the shipped runs' weights were chosen under it)."""
    ppo_free, total_free = _first_step_gradient(1e9, 0.0), _first_step_gradient(1e9, 1.0)
    aux = total_free - ppo_free  # w grad L_sym at w = 1
    assert float(ppo_free.norm()) > 0.5 and float(aux.norm()) > 0.01  # the clip acts
    step = _first_step_gradient(0.5, 1.0)
    want = _clipped(_clipped(ppo_free, 0.5) + aux, 0.5)
    np.testing.assert_allclose(step.numpy(), want.numpy(), atol=1e-5)
    total = _clipped(total_free, 0.5)  # the total loss's: another direction
    assert float(step @ total / (step.norm() * total.norm())) < 0.999
