"""A value-network warm-up for fine-tuning: for a run's first env steps only the critic learns.

A fine-tuning run copies its source's value network with the policy (`init_from`); where the
source's policy was not trained by PPO with this reward (a distilled student,
`training/distill.py`, whose critic is its teacher's source's), the copied critic predicts
another policy's returns, and the first PPO updates follow advantages computed from it. With
`ppo.value_warmup_steps = N` the policy's parameters (its MLP, action head and log std) are
left out of every optimizer step while the run's step count is at most N: the rollouts are
the source policy's, the value loss fits the critic to them, and from then on PPO updates
both. It is a hook on the optimizer's step (run after the symmetry loss's, which adds policy
gradients that are then dropped as well), not saved with the model: install it on a resumed
run too. Adam skips a parameter whose gradient is `None`, so its moments and the parameter
stay as they were; the policy's gradients are also zeroed as they are computed (tensor hooks),
so that the gradient clipping to `max_grad_norm` sees the critic's alone. "The first N env
steps" counts the run's steps across resumes: an update whose rollout ended at step <= N.
"""

from __future__ import annotations

import torch
from stable_baselines3 import PPO

#: SB3 `ActorCriticPolicy` parameter names of the critic (separate pi / vf networks).
VALUE_PREFIXES = ("mlp_extractor.value_net.", "value_net.")


class ValueWarmup:
    """Drops the policy's gradients from `model`'s optimizer steps while
    `model.num_timesteps <= until_steps` (module doc). `active` says whether it does now;
    TensorBoard `train/value_warmup` is 1 for an update that left the policy alone."""

    def __init__(self, model: PPO, until_steps: int) -> None:
        self.model, self.until_steps = model, int(until_steps)
        named = list(model.policy.named_parameters())
        self.policy_params = [p for n, p in named if not n.startswith(VALUE_PREFIXES)]
        self.value_params = [p for n, p in named if n.startswith(VALUE_PREFIXES)]
        if not self.value_params:
            raise ValueError("value warm-up: the policy has no separate value network")
        # the policy's gradients are zeroed as they are computed (so that no clipping to
        # max_grad_norm, SB3's or an auxiliary loss's, scales the critic's by them) and dropped
        # before the step (so that Adam leaves the policy and its moments alone)
        for p in self.policy_params:
            p.register_hook(self._zero_while_active)
        model.policy.optimizer.register_step_pre_hook(self._drop_policy_gradients)

    @property
    def active(self) -> bool:
        return self.model.num_timesteps <= self.until_steps

    def _zero_while_active(self, grad: torch.Tensor) -> torch.Tensor:
        return torch.zeros_like(grad) if self.active else grad

    def _drop_policy_gradients(self, optimizer, args, kwargs) -> None:
        active = self.active
        if active:
            for p in self.policy_params:
                p.grad = None
        self.model.logger.record_mean("train/value_warmup", float(active))


def install_value_warmup(model: PPO, until_steps: int) -> ValueWarmup | None:
    """`ValueWarmup` on `model` if `until_steps > 0`, else nothing."""
    return ValueWarmup(model, until_steps) if until_steps > 0 else None
