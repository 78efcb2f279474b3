"""An anchor for PPO fine-tuning: a behaviour-cloning term that keeps the policy near the run's
source (`init_from`).

PPO fine-tuning of a distilled policy (`training/distill.py`) takes apart what the teacher
taught where the reward does not pay for it in training (docs/EXPERIMENTS.md: the lean of
`lean`). With the source's network `mu_0` frozen, the loss on a minibatch of observations `o` is

    L_anchor = w * mean over the batch and the action dims of (mu(o) - mu_0(o))^2,

`mu` the policy's mean action, `mu_0(o)` the source's on the same raw observation under the
source's own (frozen) normalizer statistics: the buffer holds observations normalized by the
run's current statistics, `n = (o - m) / s`, so `mu_0` sees `clip((n s + m - m_0) / s_0)`. Grown
runs (a residual added) compare the source grown as the run started (`train.source_start`: zero
weights to the new actions), so the new actions are drawn toward 0, the nominal value.

Installed like the symmetry loss (`training/mirror_loss.py`, the same hooks): a forward
pre-hook keeps the first observations the policy sees after each optimizer step (an update's
minibatch, not the symmetry loss's own forward passes), and an optimizer step pre-hook adds
`grad L_anchor` and clips the gradient to `max_grad_norm` again. Not saved with the model;
install it again on a resumed run (the source is read again from `init_from`).
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize


def _torch(x: np.ndarray, dtype) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x), dtype=dtype)


class AnchorLoss:
    """Installs the anchor (module doc) on `model` (an SB3 PPO on `norm`), toward the network
    with `anchor_state` (a state dict of `model.policy`'s shape) on observations normalized by
    `anchor_rms`. `last_loss` is the last minibatch's `L_anchor / w` (TensorBoard:
    `train/anchor_loss`, the mean over an update)."""

    def __init__(
        self,
        model: PPO,
        norm: VecNormalize,
        anchor_state: dict,
        anchor_rms: RunningMeanStd,
        weight: float,
    ) -> None:
        self.model, self.norm, self.weight = model, norm, float(weight)
        # a new network of the policy's class and shape (a deep copy would copy the hooks
        # installed on the policy and its optimizer, and the objects they belong to)
        policy = model.policy
        self.anchor = type(policy)(**policy._get_constructor_parameters())
        self.anchor.load_state_dict(anchor_state)
        self.anchor.set_training_mode(False)
        for p in self.anchor.parameters():
            p.requires_grad_(False)
        self.anchor_rms = anchor_rms.copy()
        self.last_loss = float("nan")
        self._obs: torch.Tensor | None = None
        self._busy = False
        model.policy.features_extractor.register_forward_pre_hook(self._capture)
        model.policy.optimizer.register_step_pre_hook(self._add_gradient)

    def anchor_action(self, obs: torch.Tensor) -> torch.Tensor:
        """`mu_0` of observations `obs` (batch, d) normalized by the run's current statistics."""
        rms, a_rms = self.norm.obs_rms, self.anchor_rms
        eps, clip = self.norm.epsilon, self.norm.clip_obs
        raw = obs * _torch(np.sqrt(rms.var + eps), obs.dtype) + _torch(rms.mean, obs.dtype)
        n0 = (raw - _torch(a_rms.mean, obs.dtype)) / _torch(np.sqrt(a_rms.var + eps), obs.dtype)
        with torch.no_grad():
            return self.anchor.get_distribution(torch.clamp(n0, -clip, clip)).distribution.mean

    def loss(self, obs: torch.Tensor) -> torch.Tensor:
        """`L_anchor / w` on normalized observations `obs` (batch, d), differentiable in the
        policy."""
        target = self.anchor_action(obs)
        mu = self.model.policy.get_distribution(obs).distribution.mean
        return torch.mean((mu - target.to(mu.dtype)) ** 2)

    def _capture(self, module, args) -> None:
        if self._obs is None and not self._busy and torch.is_grad_enabled():
            self._obs = args[0].detach()

    def _add_gradient(self, optimizer, args, kwargs) -> None:
        if self._obs is None:
            return
        obs = self._obs
        self._busy = True
        try:
            with torch.enable_grad():
                loss = self.loss(obs)
                (self.weight * loss).backward()
        finally:
            self._busy = False
            self._obs = None  # the next minibatch's forward is captured
        params = self.model.policy.parameters()
        torch.nn.utils.clip_grad_norm_(params, self.model.max_grad_norm)
        self.last_loss = float(loss.detach())
        self.model.logger.record_mean("train/anchor_loss", self.last_loss)


def install_anchor_loss(
    model: PPO, norm: VecNormalize, source: str, names: tuple[str, ...], weight: float
) -> AnchorLoss:
    """`AnchorLoss` toward the fine-tuning source `source` as the run started from it."""
    from training.train import source_start  # the trainer imports this module

    state, rms, _ = source_start(model, source, names)
    return AnchorLoss(model, norm, state, rms, weight)
