"""Auxiliary losses added to SB3's PPO loss without changing SB3: the machinery shared by the
symmetry loss (`training/mirror_loss.py`) and the anchor (`training/anchor_loss.py`).

A forward pre-hook on the policy's feature extractor keeps the last observations it saw with
gradients enabled (in an update, the minibatch of `evaluate_actions`; rollouts run without
gradients), and an optimizer step pre-hook adds `grad (w * loss(obs))` to the PPO gradient just
before Adam's step, then clips the sum to `max_grad_norm` again (SB3 has clipped its own part
already). While any auxiliary loss computes, no hook captures: the forward passes of one loss
are never taken for the next loss's minibatch. The saved model stays a plain `MlpPolicy`;
install the losses again on a resumed run.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO


def normalizer_tensors(mean, var, epsilon: float, dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """`VecNormalize` statistics as tensors: (mean, sqrt(var + epsilon)), so that normalized
    observations are `(raw - mean) / std` and raw ones `normalized * std + mean`."""
    mean_t = torch.as_tensor(np.asarray(mean), dtype=dtype)
    return mean_t, torch.as_tensor(np.sqrt(np.asarray(var) + epsilon), dtype=dtype)


class AuxiliaryLoss:
    """Adds `weight * loss(obs)` (a subclass's differentiable `loss`) to every PPO optimizer
    step of `model`, on the update's minibatch. `last_loss` is the last minibatch's `loss`
    (TensorBoard: `train/<tag>`, the mean over an update)."""

    tag = "aux_loss"
    _computing = False  # class-wide: set while any auxiliary loss computes

    def __init__(self, model: PPO, weight: float) -> None:
        self.model, self.weight = model, float(weight)
        self.last_loss = float("nan")
        self._obs: torch.Tensor | None = None
        model.policy.features_extractor.register_forward_pre_hook(self._capture)
        model.policy.optimizer.register_step_pre_hook(self._add_gradient)

    def loss(self, obs: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def _capture(self, module, args) -> None:
        if not AuxiliaryLoss._computing and torch.is_grad_enabled():  # an update's forward
            self._obs = args[0].detach()

    def _add_gradient(self, optimizer, args, kwargs) -> None:
        if self._obs is None:
            return
        obs, self._obs = self._obs, None
        AuxiliaryLoss._computing = True
        try:
            with torch.enable_grad():
                loss = self.loss(obs)
                (self.weight * loss).backward()
        finally:
            AuxiliaryLoss._computing = False
        torch.nn.utils.clip_grad_norm_(self.model.policy.parameters(), self.model.max_grad_norm)
        self.last_loss = float(loss.detach())
        self.model.logger.record_mean(f"train/{self.tag}", self.last_loss)
