"""Fine-tuning sources (`init_from`): reading a saved policy and growing its network and
normalizer statistics into a run's (`source_start`), shared by the trainer's start
(`train.init_from_policy`) and the anchor (`training/anchor_loss.py`)."""

from __future__ import annotations

import pickle
import sys

import numpy as np
from stable_baselines3 import PPO

import mahru_gym  # noqa: F401  (registers the ids that env_action_names looks up)
from mahru_gym.envs.config import env_action_names
from mahru_gym.errors import MahruGymError
from mahru_gym.policies.loading import check_normalizer, policy_folder, read_meta


def read_init_source(source: str):
    """The model, normalizer and `policy.json` (`read_meta`) of a fine-tuning source (`init_from`);
    `MahruGymError` if it is missing, unreadable or inconsistent. A mirror-averaged source
    (`"mirrored": true`) gives its plain network, and a line on stderr says so."""
    folder = policy_folder(source)
    try:
        src = PPO.load(folder / "model.zip", device="cpu")
        with (folder / "vecnormalize.pkl").open("rb") as fh:
            norm = pickle.load(fh)  # noqa: S301 - trusted files only (README)
        norm.ret_rms, norm.norm_reward, norm.gamma  # noqa: B018 - a complete VecNormalize
        stats = (norm.obs_rms, norm.clip_obs, norm.epsilon)
        meta = read_meta(folder)
    except Exception as exc:  # noqa: BLE001 - any failure to read is a bad source
        raise MahruGymError(
            f"init_from {source}: unreadable ({type(exc).__name__}: {exc})"
        ) from None
    try:  # its statistics as the model and the trained policy use them
        check_normalizer(folder / "vecnormalize.pkl", *stats, src)
    except MahruGymError as exc:
        raise MahruGymError(f"init_from {source}: {exc}") from None
    from mahru_gym.policies.latch import LATCHES

    latched = [x.flag for x in LATCHES if meta.get(x.flag, False)]
    if latched:
        print(
            f"init_from {source}: a latched policy (policy.json: {', '.join(latched)}: true); "
            "this run starts from its network, without the sensed leans of policies.latch",
            file=sys.stderr,
        )
    if meta.get("gated", False):
        print(
            f"init_from {source}: a gated policy (policy.json: gated: true); this run starts "
            "from its network, without the disturbance gate of policies.gate",
            file=sys.stderr,
        )
    if meta.get("mirrored", False):
        print(
            f"init_from {source}: a mirror-averaged policy (policy.json: mirrored: true); this run "
            "starts from its plain network, which is not symmetric (ppo.mirror_loss_weight > 0 "
            "trains one that is)",
            file=sys.stderr,
        )
    return src, norm, meta


def grown_state_dict(mine: dict, theirs: dict, n_new: int) -> dict:
    """The source network `theirs` (a `state_dict`) grown into this run's `mine` by `n_new`
    trailing action dims and as many trailing observation dims (the previous action is the
    observation's last block): the source's weights where it has them, zero weights from the new
    inputs and to the new action means (so the grown policy acts as the source did, with the new
    actions at 0, the nominal value), this run's own initial log std for the new actions. Every
    other tensor must have the same shape."""
    out = {}
    for key, w in mine.items():
        src = theirs[key]
        if src.shape == w.shape:
            out[key] = src.clone()
            continue
        grown = w.clone()
        if key == "log_std" or key == "action_net.bias" or key == "action_net.weight":
            if src.shape[0] + n_new != w.shape[0] or src.shape[1:] != w.shape[1:]:
                raise RuntimeError(f"{key}: {tuple(src.shape)} cannot grow into {tuple(w.shape)}")
            if key != "log_std":
                grown[src.shape[0] :] = 0.0
            grown[: src.shape[0]] = src
        elif w.ndim == 2 and w.shape[0] == src.shape[0] and w.shape[1] == src.shape[1] + n_new:
            grown[:, src.shape[1] :] = 0.0  # a first layer: the new observation inputs
            grown[:, : src.shape[1]] = src
        else:
            raise RuntimeError(f"{key}: {tuple(src.shape)} cannot grow into {tuple(w.shape)}")
        out[key] = grown
    return out


def source_start(model: PPO, source: str, names: tuple[str, ...]):
    """A fine-tuning source's network weights and observation statistics as `model`'s run
    starts from them: (state dict for `model.policy`, `RunningMeanStd`, the source's
    `VecNormalize`). The spaces must match, or this run's may add trailing action dims (a
    residual switched on) with the observation grown by as many (their previous values), the
    source's action names being the first of `names` (this run's): `grown_state_dict`, the new
    inputs' statistics at mean 0 and the source's mean previous-action variance."""
    src, norm, meta = read_init_source(source)
    (n_act,), (n_src_act,) = model.action_space.shape, src.action_space.shape
    (n_obs,), (n_src_obs,) = model.observation_space.shape, src.observation_space.shape
    n_new = n_act - n_src_act
    if n_new < 0 or n_obs - n_src_obs != n_new:
        raise MahruGymError(
            f"init_from {source}: its spaces (observation {n_src_obs}, action {n_src_act}) "
            f"differ from this run's ({n_obs}, {n_act}); allowed: equal, or this run adding "
            "trailing actions with as many trailing observations"
        )
    # the source's actions must be this run's first ones, in order: also when the counts
    # match (a foothold source and a torso run both have 8 actions)
    theirs = env_action_names(meta["env_id"], meta["env_kwargs"])
    if tuple(names[:n_src_act]) != theirs:
        raise MahruGymError(
            f"init_from {source}: its actions {', '.join(theirs)} are not the first ones of "
            f"this run's {', '.join(names)}; a grown network keeps the source's in order"
        )
    try:
        state = grown_state_dict(model.policy.state_dict(), src.policy.state_dict(), n_new)
    except (RuntimeError, KeyError) as exc:  # another network shape (ppo.net_width)
        raise MahruGymError(f"init_from {source}: network does not match ({exc})") from None
    rms = norm.obs_rms.copy()
    if n_new:  # the new previous actions: mean 0, the source's mean previous-action variance
        var = float(np.mean(rms.var[n_src_obs - n_src_act :]))
        rms.mean = np.concatenate([rms.mean, np.zeros(n_new)])
        rms.var = np.concatenate([rms.var, np.full(n_new, var)])
    return state, rms, norm
