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

Installed like the symmetry loss (`training.aux_loss.AuxiliaryLoss`'s hooks: `grad L_anchor` is
added on each update's minibatch just before Adam's step, and the gradient clipped to
`max_grad_norm` again: `w` weighs it against PPO's gradient as SB3 clipped it, and after the
symmetry loss where both are on; docs/METHOD.md §15). Not saved with the model: a new run
saves the anchor's network and normalizer statistics as `anchor.pt` in its folder, and a
resumed run installs the anchor again from that copy (not from `init_from`, which may have
changed or moved). The buffer's observations are mapped back to raw units with the run's
statistics at the update (those of the rollout's end, not of each step: the small error the
symmetry loss makes too).
"""

from __future__ import annotations

from pathlib import Path

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecNormalize

from mahru_gym.errors import MahruGymError
from training.aux_loss import AuxiliaryLoss, normalizer_tensors
from training.sources import source_start


class AnchorLoss(AuxiliaryLoss):
    """Installs the anchor (module doc) on `model` (an SB3 PPO on `norm`), toward the network
    with `anchor_state` (a state dict of `model.policy`'s shape) on observations normalized by
    `anchor_rms`; the hooks are `training.aux_loss.AuxiliaryLoss`'s. `last_loss` is the last
    minibatch's `L_anchor / w` (TensorBoard: `train/anchor_loss`, the mean over an update)."""

    tag = "anchor_loss"

    def __init__(
        self,
        model: PPO,
        norm: VecNormalize,
        anchor_state: dict,
        anchor_rms: RunningMeanStd,
        weight: float,
        epsilon: float | None = None,
        clip_obs: float | None = None,
    ) -> None:
        self.norm = norm
        # the source's frozen statistics and normalizer settings (the run's if not given)
        eps = norm.epsilon if epsilon is None else float(epsilon)
        self.anchor_clip = norm.clip_obs if clip_obs is None else float(clip_obs)
        self.anchor_mean, self.anchor_std = normalizer_tensors(
            anchor_rms.mean, anchor_rms.var, eps, torch.float32
        )
        # a new network of the policy's class and shape (a deep copy would copy the hooks
        # installed on the policy and its optimizer, and the objects they belong to)
        policy = model.policy
        self.anchor = type(policy)(**policy._get_constructor_parameters())
        self.anchor.load_state_dict(anchor_state)
        self.anchor.set_training_mode(False)
        for p in self.anchor.parameters():
            p.requires_grad_(False)
        super().__init__(model, weight)

    def anchor_action(self, obs: torch.Tensor) -> torch.Tensor:
        """`mu_0` of observations `obs` (batch, d) normalized by the run's current statistics."""
        rms, clip = self.norm.obs_rms, self.anchor_clip
        mean, std = normalizer_tensors(rms.mean, rms.var, self.norm.epsilon, obs.dtype)
        n0 = (obs * std + mean - self.anchor_mean.to(obs.dtype)) / self.anchor_std.to(obs.dtype)
        with torch.no_grad():
            return self.anchor.get_distribution(torch.clamp(n0, -clip, clip)).distribution.mean

    def loss(self, obs: torch.Tensor) -> torch.Tensor:
        """`L_anchor / w` on normalized observations `obs` (batch, d), differentiable in the
        policy."""
        target = self.anchor_action(obs)
        mu = self.model.policy.get_distribution(obs).distribution.mean
        return torch.mean((mu - target.to(mu.dtype)) ** 2)


ANCHOR_FILE = "anchor.pt"


def install_anchor_loss(
    model: PPO,
    norm: VecNormalize,
    source: str,
    names: tuple[str, ...],
    weight: float,
    run_dir: Path,
    resume: bool,
) -> AnchorLoss:
    """`AnchorLoss` toward the fine-tuning source `source` as the run started from it. A new run
    saves that network and its normalizer statistics as `run_dir/anchor.pt`, and a resumed one
    anchors to the saved copy: the source may have changed (a re-shipped name, a run trained
    on) or moved since. `MahruGymError` if a resumed run has none."""
    path = Path(run_dir) / ANCHOR_FILE
    if resume:
        if not path.exists():
            raise MahruGymError(
                f"--resume {run_dir}: ppo.anchor_loss_weight > 0 but the run has no "
                f"{ANCHOR_FILE} (the anchor's network, saved when an anchored run starts)"
            )
        try:
            saved = torch.load(path, weights_only=True)
            rms = RunningMeanStd(shape=tuple(saved["obs_mean"].shape))
            rms.mean, rms.var = saved["obs_mean"].numpy(), saved["obs_var"].numpy()
            state, eps, clip = saved["state"], float(saved["epsilon"]), float(saved["clip_obs"])
        except Exception as exc:  # noqa: BLE001 - any failure to read is a broken run folder
            raise MahruGymError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None
    else:
        state, rms, src_norm = source_start(model, source, names)
        eps, clip = float(src_norm.epsilon), float(src_norm.clip_obs)
        path.parent.mkdir(parents=True, exist_ok=True)
        saved = {
            "source": str(source),
            "state": state,
            "obs_mean": torch.as_tensor(rms.mean),
            "obs_var": torch.as_tensor(rms.var),
            "epsilon": eps,
            "clip_obs": clip,
        }
        torch.save(saved, path)
    return AnchorLoss(model, norm, state, rms, weight, epsilon=eps, clip_obs=clip)
