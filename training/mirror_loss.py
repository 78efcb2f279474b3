"""A symmetry loss for PPO (Yu, Turk & Liu 2018): a left-right mirrored situation should get the
mirrored action.

With the env's mirror maps (`mahru_gym.envs.mirror`: signed permutations `M_o`, `M_a`) the loss
on a minibatch of observations `o` is

    L_sym = w * mean over the batch and the action dims of (mu(o) - M_a mu(M_o o))^2,

`mu` the policy's mean action (the deterministic action), gradients through both terms. It is
added to SB3's PPO loss without changing SB3 (the saved model is a plain `MlpPolicy`) by the
hooks of `training.aux_loss.AuxiliaryLoss`: on each update's minibatch, `grad L_sym` is added
to the PPO gradient just before Adam's step, and the sum is clipped to `max_grad_norm` again:
the step is clip(clip(grad L_PPO) + grad L_sym), so `w` weighs the term against PPO's gradient
as SB3 clipped it (where that clip acts, tens of times more than in the total loss L_PPO +
L_sym; docs/METHOD.md §15 has the numbers and why it is kept).

The buffer holds *normalized* observations `n = (o - m) / s` (`VecNormalize`), so the mirror is
taken in raw units with the normalizer's current statistics: `n' = (M_o (n s + m) - m) / s`,
clipped as `VecNormalize` clips.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from mahru_gym.envs.mirror import MirrorMap, mirror_maps
from training.aux_loss import AuxiliaryLoss, normalizer_tensors


def env_mirror_maps(env_id: str, env_kwargs: dict) -> tuple[MirrorMap, MirrorMap]:
    """The observation and action mirror maps of `gymnasium.make(env_id, **env_kwargs)`."""
    env = gym.make(env_id, **env_kwargs)
    try:
        return mirror_maps(env)
    finally:
        env.close()


def mirror_normalized(obs: torch.Tensor, mirror: MirrorMap, norm: VecNormalize) -> torch.Tensor:
    """The mirror of normalized observations `obs` (batch, d) under `norm`'s statistics."""
    mean, std = normalizer_tensors(norm.obs_rms.mean, norm.obs_rms.var, norm.epsilon, obs.dtype)
    raw = obs * std + mean
    sign = torch.as_tensor(mirror.sign, dtype=obs.dtype)
    mirrored = sign * raw[:, torch.as_tensor(mirror.index)]
    return torch.clamp((mirrored - mean) / std, -norm.clip_obs, norm.clip_obs)


class MirrorLoss(AuxiliaryLoss):
    """Installs the symmetry loss (module doc) on `model` (an SB3 PPO on `norm`); the hooks are
    `training.aux_loss.AuxiliaryLoss`'s. Not saved with the model: install it again on a resumed
    one. `last_loss` is the last minibatch's `L_sym / w` (TensorBoard: `train/mirror_loss`, the
    mean over an update)."""

    tag = "mirror_loss"

    def __init__(
        self,
        model: PPO,
        norm: VecNormalize,
        obs_mirror: MirrorMap,
        act_mirror: MirrorMap,
        weight: float,
    ) -> None:
        self.norm = norm
        self.obs_mirror = obs_mirror
        self.act_index = torch.as_tensor(act_mirror.index)
        self.act_sign = torch.as_tensor(act_mirror.sign, dtype=torch.float32)
        super().__init__(model, weight)

    def loss(self, obs: torch.Tensor) -> torch.Tensor:
        """`L_sym / w` on normalized observations `obs` (batch, d), differentiable."""
        policy = self.model.policy
        mu = policy.get_distribution(obs).distribution.mean
        mu_m = policy.get_distribution(mirror_normalized(obs, self.obs_mirror, self.norm))
        mu_m = mu_m.distribution.mean
        sign = self.act_sign.to(mu.dtype)
        return torch.mean((mu - sign * mu_m[:, self.act_index]) ** 2)


def install_mirror_loss(
    model: PPO, norm: VecNormalize, env_id: str, env_kwargs: dict, weight: float
) -> MirrorLoss:
    """`MirrorLoss` with the maps of the env the model trains on."""
    obs_mirror, act_mirror = env_mirror_maps(env_id, env_kwargs)
    return MirrorLoss(model, norm, obs_mirror, act_mirror, weight)
