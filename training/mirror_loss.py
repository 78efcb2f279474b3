"""A symmetry loss for PPO (Yu, Turk & Liu 2018): a left-right mirrored situation should get the
mirrored action.

With the env's mirror maps (`mahru_gym.envs.mirror`: signed permutations `M_o`, `M_a`) the loss
on a minibatch of observations `o` is

    L_sym = w * mean over the batch and the action dims of (mu(o) - M_a mu(M_o o))^2,

`mu` the policy's mean action (the deterministic action), gradients through both terms. It is
added to SB3's PPO loss without changing SB3 (the saved model is a plain `MlpPolicy`): a
forward pre-hook on the policy's feature extractor keeps the last observations it saw (in an
update, the minibatch of `evaluate_actions`), and an optimizer step pre-hook adds
`grad L_sym` to the PPO gradient just before Adam's step, then clips the sum to
`max_grad_norm` again (SB3 has clipped its own part already).

The buffer holds *normalized* observations `n = (o - m) / s` (`VecNormalize`), so the mirror is
taken in raw units with the normalizer's current statistics: `n' = (M_o (n s + m) - m) / s`,
clipped as `VecNormalize` clips.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from mahru_gym.envs.mirror import MirrorMap, mirror_maps


def env_mirror_maps(env_id: str, env_kwargs: dict) -> tuple[MirrorMap, MirrorMap]:
    """The observation and action mirror maps of `gymnasium.make(env_id, **env_kwargs)`."""
    env = gym.make(env_id, **env_kwargs)
    try:
        return mirror_maps(env)
    finally:
        env.close()


def mirror_normalized(obs: torch.Tensor, mirror: MirrorMap, norm: VecNormalize) -> torch.Tensor:
    """The mirror of normalized observations `obs` (batch, d) under `norm`'s statistics."""
    rms = norm.obs_rms
    std = torch.as_tensor(np.sqrt(rms.var + norm.epsilon), dtype=obs.dtype)
    mean = torch.as_tensor(rms.mean, dtype=obs.dtype)
    raw = obs * std + mean
    sign = torch.as_tensor(mirror.sign, dtype=obs.dtype)
    mirrored = sign * raw[:, torch.as_tensor(mirror.index)]
    return torch.clamp((mirrored - mean) / std, -norm.clip_obs, norm.clip_obs)


class MirrorLoss:
    """Installs the symmetry loss (module doc) on `model` (an SB3 PPO on `norm`). Not saved with
    the model: install it again on a resumed one. `last_loss` is the last minibatch's `L_sym / w`
    (TensorBoard: `train/mirror_loss`, the mean over an update)."""

    def __init__(
        self,
        model: PPO,
        norm: VecNormalize,
        obs_mirror: MirrorMap,
        act_mirror: MirrorMap,
        weight: float,
    ) -> None:
        self.model, self.norm, self.weight = model, norm, float(weight)
        self.obs_mirror = obs_mirror
        self.act_index = torch.as_tensor(act_mirror.index)
        self.act_sign = torch.as_tensor(act_mirror.sign, dtype=torch.float32)
        self.last_loss = float("nan")
        self._obs: torch.Tensor | None = None
        self._busy = False
        model.policy.features_extractor.register_forward_pre_hook(self._capture)
        model.policy.optimizer.register_step_pre_hook(self._add_gradient)

    def loss(self, obs: torch.Tensor) -> torch.Tensor:
        """`L_sym / w` on normalized observations `obs` (batch, d), differentiable."""
        policy = self.model.policy
        mu = policy.get_distribution(obs).distribution.mean
        mu_m = policy.get_distribution(mirror_normalized(obs, self.obs_mirror, self.norm))
        mu_m = mu_m.distribution.mean
        sign = self.act_sign.to(mu.dtype)
        return torch.mean((mu - sign * mu_m[:, self.act_index]) ** 2)

    def _capture(self, module, args) -> None:
        if not self._busy and torch.is_grad_enabled():  # an update's forward, not a rollout's
            self._obs = args[0].detach()

    def _add_gradient(self, optimizer, args, kwargs) -> None:
        if self._obs is None:
            return
        obs, self._obs = self._obs, None
        self._busy = True
        try:
            with torch.enable_grad():
                loss = self.loss(obs)
                (self.weight * loss).backward()
        finally:
            self._busy = False
        params = self.model.policy.parameters()
        torch.nn.utils.clip_grad_norm_(params, self.model.max_grad_norm)
        self.last_loss = float(loss.detach())
        self.model.logger.record_mean("train/mirror_loss", self.last_loss)


def install_mirror_loss(
    model: PPO, norm: VecNormalize, env_id: str, env_kwargs: dict, weight: float
) -> MirrorLoss:
    """`MirrorLoss` with the maps of the env the model trains on."""
    obs_mirror, act_mirror = env_mirror_maps(env_id, env_kwargs)
    return MirrorLoss(model, norm, obs_mirror, act_mirror, weight)
