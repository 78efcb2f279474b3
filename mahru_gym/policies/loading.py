"""Loading a trained residual PPO policy (a run folder or a shipped name) behind `predict`.

A policy folder holds `model.zip` (SB3 PPO), `vecnormalize.pkl` (the observation normalizer)
and `policy.json` (`env_id`, `env_kwargs`: the env it was trained on, at the final curriculum
level; optional `"mirrored": true`: the policy acts averaged with its own mirror image,
`mahru_gym.policies.MirroredPolicy`, as `training.ship --mirrored` writes it; optional
`"stabilized": true`: a residual trained on top of the classic stabilizer, which acts with it,
`mahru_gym.policies.StabilizedPolicy`, as `training.train` writes it for `stabilized: true`;
optional `"latched": true`: the policy acts with the sensed sideways lean of
`mahru_gym.policies.latch` added, `LatchedLeanPolicy`, as `training.ship --latched` writes it;
optional `"latched_sagittal": true`: its fore-and-aft lean too, `training.ship
--latched-sagittal`; optional `"gated": true`: the policy acts only once the robot is disturbed,
behind the disturbance gate of `mahru_gym.policies.gate`, `GatedPolicy`, outermost, as
`training.ship --gated` writes it).
Shipped policies (`load_policy("default")`) live in this package's `shipped/` folder with
`checksums.json` (SHA-256 of every file in the folder, checked on load). Loading unpickles
data: load only trusted files.
"""

from __future__ import annotations

import hashlib
import json
import math
import pickle
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from mahru_gym.config import is_integer, is_real, real_array
from mahru_gym.errors import MahruGymError
from mahru_gym.policies.checks import checked_observation

SHIPPED_DIR = Path(__file__).resolve().parent / "shipped"
#: `policy.json` flags that wrap the network (applied innermost first: mirrored, latched,
#: latched_sagittal, stabilized, gated; the stateful latches outside the mirror average, which
#: calls its policy twice; the gate outermost, so that a closed gate is the zero residual)
WRAPPER_FLAGS = ("mirrored", "latched", "latched_sagittal", "stabilized", "gated")
#: the flags a run can train with in the loop (training's config keys of the same names): every
#: wrapper but the mirror average
RULE_FLAGS = WRAPPER_FLAGS[1:]
FILES = ("model.zip", "vecnormalize.pkl", "policy.json")
#: the keys a `policy.json` may hold (what the trainer, `training.distill` and `training.ship`
#: write); any other is refused, so that a misspelt flag is not silently ignored
META_KEYS = ("env_id", "env_kwargs", "curriculum_level", *WRAPPER_FLAGS)
#: env keys that say how an env is computed, not what it is (`native_ik`: compiled or Python, the
#: same equations to rounding): a policy's env_kwargs leave them out (`policy_env_kwargs`)
HOW_KEYS = ("native_ik",)
#: env keys an evaluation protocol may override; every other key must match the training env
OVERRIDABLE = (
    "command",
    "pushes",
    "terrain_amplitude_m",
    "terrain_scale_m",
    "terrain_cell_m",
    "terrain_slope_rad",
    "randomize",
    "episode_s",
    "path",
    "calm_episode_prob",
    *HOW_KEYS,
)


def policy_env_kwargs(env_kwargs: dict) -> dict:
    """A training env's `env_kwargs` as a policy records them: without `HOW_KEYS`, so that a
    policy trained either way loads and is evaluated anywhere (on the Python path unless an
    evaluation asks, `make_env(native_ik=True)`); the run's config.yaml keeps them."""
    return {k: v for k, v in env_kwargs.items() if k not in HOW_KEYS}


class PolicyError(MahruGymError):
    """A policy file is missing, corrupted, or does not match the env."""


def shipped_names() -> list[str]:
    """The shipped policies' names (hidden folders, e.g. `training.ship`'s half-written one
    left by a kill, are none)."""
    return (
        sorted(
            p.name
            for p in SHIPPED_DIR.iterdir()
            if not p.name.startswith(".") and (p / "policy.json").exists()
        )
        if (SHIPPED_DIR.exists())
        else []
    )


def resolve(path_or_name: str | Path) -> Path:
    """A folder path, a run folder (its `checkpoint/` if the run has no final model yet), or the
    name of a shipped policy. A shipped name given as a string (`"default"`) is the shipped
    policy even where the working directory holds a folder of that name (a training run's
    `runs/default`, seen from `runs/`): scripts find it from anywhere. That folder is reached
    as a path: `"./default"` or `Path("default")`, and a path that does not exist is refused
    (it never falls back on the shipped policy of its name)."""
    if not isinstance(path_or_name, (str, Path)) or not str(path_or_name).strip():
        raise PolicyError(
            "policy: expected a policy folder, a run folder or a shipped name "
            f"({', '.join(shipped_names()) or 'none shipped'}), got {path_or_name!r}"
        )
    if isinstance(path_or_name, str) and path_or_name in shipped_names():
        return SHIPPED_DIR / path_or_name
    p = Path(path_or_name)
    if p.is_dir():
        if not (p / "model.zip").exists() and (p / "checkpoint" / "model.zip").exists():
            return p / "checkpoint"
        return p
    if p.is_file():  # e.g. the model.zip itself: its folder holds the normalizer and the env
        hint = (
            f", e.g. {str(p.parent)!r}"
            if (p.parent / "model.zip").is_file()
            else f"; {str(p.parent)!r} holds no model.zip"
        )
        raise PolicyError(
            f"policy {str(path_or_name)!r}: a file; give the folder that holds its model.zip "
            f"with vecnormalize.pkl and policy.json (a run folder or its checkpoint/){hint}"
        )
    names = ", ".join(shipped_names()) or "none"
    raise PolicyError(
        f"policy {str(path_or_name)!r}: no such folder and no shipped policy of that name "
        f"(shipped: {names})"
    )


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_checksums(folder: Path) -> None:
    """`checksums.json`: the SHA-256 of every file in `folder` (the policy's three and what is
    shipped beside them: `config.yaml`, which `training.distill` reads from a source, the
    evaluation, the plots, the run's records)."""
    names = sorted(p.name for p in folder.iterdir() if p.is_file() and p.name != "checksums.json")
    sums = {name: sha256(folder / name) for name in names}
    (folder / "checksums.json").write_text(json.dumps(sums, indent=2) + "\n")


def run_meta(run_dir: Path) -> dict:
    """`policy.json` contents derived from a training run folder (`config.yaml` and the
    checkpoint's curriculum level)."""
    from mahru_gym.config import load_yaml
    from mahru_gym.errors import ConfigError

    try:
        cfg = load_yaml(run_dir / "config.yaml")  # as the trainer reads it
    except (ConfigError, OSError) as exc:
        raise PolicyError(f"run folder {run_dir}: config.yaml: {exc}") from None
    level = 0
    state = run_dir / "checkpoint" / "state.json"
    try:
        if state.exists():
            level = int(json.loads(state.read_text()).get("curriculum", {}).get("level", 0))
        kwargs = dict(cfg.get("env_kwargs") or {})
        levels = cfg.get("curriculum") or []
        if levels:
            kwargs.update(levels[min(max(level, 0), len(levels) - 1)])
        meta = {"env_id": cfg["env_id"], "env_kwargs": kwargs, "curriculum_level": level}
        # the rules it trained with in the loop (training.callbacks.policy_meta writes them too)
        meta.update({k: True for k in RULE_FLAGS if cfg.get(k) is True})
        return meta
    except (ValueError, TypeError, AttributeError, KeyError, UnicodeDecodeError) as exc:
        raise PolicyError(
            f"run folder {run_dir}: its config.yaml or checkpoint/state.json does not say "
            f"which env it trained on ({type(exc).__name__}: {exc})"
        ) from None


def _derived_run(folder: Path) -> Path | None:
    """The training run whose `config.yaml` stands in for the missing `policy.json` of
    `folder` (a run folder, with its `checkpoint/`, written before every model had one beside
    it), or None. A shipped policy's folder (`checksums.json`, no `checkpoint/`), or a copy of
    one, never: its `policy.json` carries what shipping added (the gate, the latches), which no
    training config holds."""
    if (folder / "policy.json").exists() or (folder / "checksums.json").exists():
        return None
    run = folder.parent if folder.name == "checkpoint" else folder
    if (run / "config.yaml").is_file() and (run / "checkpoint").is_dir():
        return run
    return None


def _check_files(folder: Path) -> None:
    for name in FILES:
        if name == "policy.json" and _derived_run(folder) is not None:
            continue  # read_meta derives it from the run's config (nothing is written)
        if not (folder / name).is_file():
            raise PolicyError(f"policy folder {folder}: missing {name}")
    sums_file = folder / "checksums.json"
    if not sums_file.exists() and folder.resolve().parent == SHIPPED_DIR.resolve():
        raise PolicyError(
            f"shipped policy folder {folder}: missing checksums.json (every shipped policy "
            "carries one, checked on load; reinstall the package)"
        )
    if sums_file.exists():
        try:
            sums = json.loads(sums_file.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise PolicyError(f"{sums_file}: unreadable or not JSON ({exc})") from None
        if not isinstance(sums, dict):
            raise PolicyError(f"{sums_file}: expected an object of file name -> SHA-256")
        for name in (*FILES, *sorted(set(sums) - set(FILES))):  # the three, then the rest listed
            f = folder / name
            if not f.is_file():
                raise PolicyError(
                    f"policy folder {folder}: {name} is listed in checksums.json but missing"
                )
            if sums.get(name) != sha256(f):
                raise PolicyError(
                    f"policy folder {folder}: {name} does not match its SHA-256 in "
                    f"checksums.json (corrupted or edited)"
                )


class TrainedPolicy:
    """A PPO policy with its observation normalizer: SB3-style `predict` on raw observations.

    Attributes:
        env_id, env_kwargs: the env it was trained on (`gymnasium.make(env_id, **env_kwargs)`).
        folder: where it was loaded from.
    """

    def __init__(self, folder: Path, model, obs_rms, clip_obs: float, epsilon: float, meta: dict):
        self.folder = folder
        self.model = model
        self._mean = np.asarray(obs_rms.mean, dtype=np.float64)
        self._std = np.sqrt(np.asarray(obs_rms.var, dtype=np.float64) + epsilon)
        self._clip = float(clip_obs)
        self.env_id: str = meta["env_id"]
        self.env_kwargs: dict[str, Any] = dict(meta["env_kwargs"])
        if "command" in self.env_kwargs and isinstance(self.env_kwargs["command"], list):
            self.env_kwargs["command"] = tuple(self.env_kwargs["command"])
        self.meta = meta

    @property
    def observation_space(self):
        return self.model.observation_space

    @property
    def action_space(self):
        return self.model.action_space

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - self._mean) / self._std, -self._clip, self._clip).astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """The action (float32, clipped to [-1, 1]) for a raw observation (n,) or a batch (b, n).

        SB3's `model.predict` on the normalized observation, bit for bit. For a deterministic
        action of a plain Gaussian policy (every policy this project trains) it is computed
        here without SB3's per-call overhead (SB3 sets the network's training mode on every
        call and builds a torch distribution: about 40 % of its 0.36-0.41 ms here): the
        Gaussian's mean, the distribution's `mode()`, under `no_grad`, clipped to the action
        space as SB3 clips it. Anything else (a sampled action, a squashed or state-dependent
        distribution) goes through `model.predict`."""
        import torch  # with SB3, loaded by `load_policy`
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import BaseModel

        obs = checked_observation(observation, self.observation_space.shape[0])
        x = self.normalize(obs)
        policy = self.model.policy
        plain = type(policy.action_dist) is DiagGaussianDistribution and not policy.squash_output
        if not (deterministic and plain):
            action, _ = self.model.predict(x, deterministic=deterministic)
            return np.clip(action, -1.0, 1.0).astype(np.float32), state
        if policy.training:  # once: the network in evaluation mode (as SB3's predict sets it)
            policy.set_training_mode(False)
        batched = x.ndim == 2
        with torch.no_grad():
            t = torch.as_tensor(x if batched else x[None])
            features = BaseModel.extract_features(policy, t, policy.pi_features_extractor)
            action = policy.action_net(policy.mlp_extractor.forward_actor(features))
        space = self.action_space
        action = np.clip(action.numpy().reshape((-1, *space.shape)), space.low, space.high)
        if not batched:
            action = action[0]
        return np.clip(action, -1.0, 1.0).astype(np.float32), state

    def make_env(self, **overrides: Any):
        """The training env with protocol overrides (only the keys in `OVERRIDABLE`)."""
        import gymnasium as gym

        import mahru_gym  # noqa: F401

        bad = sorted(set(overrides) - set(OVERRIDABLE))
        if bad:
            raise PolicyError(
                f"{bad[0]}: an evaluation may override only {', '.join(OVERRIDABLE)}; every other "
                f"key must match the policy's training env"
            )
        with warnings.catch_warnings():  # a policy trained on a -v0 id needs that id
            warnings.filterwarnings(
                "ignore", message=".*is out of date", category=DeprecationWarning
            )
            return gym.make(self.env_id, **{**self.env_kwargs, **overrides})

    def check_env(self, env) -> None:
        """Refuse an env whose spaces or fixed config differ from the training env's."""
        if env.observation_space.shape != self.observation_space.shape:
            raise PolicyError(
                f"observation space {env.observation_space.shape} differs from the policy's "
                f"{self.observation_space.shape}"
            )
        if env.action_space.shape != self.action_space.shape:
            raise PolicyError(
                f"action space {env.action_space.shape} differs from the policy's "
                f"{self.action_space.shape}"
            )
        from mahru_gym.envs.config import resolved_env_config

        cfg = env.unwrapped.config.to_dict()
        try:  # the training env's config, without building it (0.1 s per evaluation job)
            ref = resolved_env_config(self.env_id, self.env_kwargs).to_dict()
        except MahruGymError:  # a `config` YAML base not found from here: as the env finds it
            ref = self.make_env().unwrapped.config.to_dict()
        diff = sorted(k for k in cfg if k not in OVERRIDABLE and cfg[k] != ref[k])
        if diff:
            k = diff[0]
            raise PolicyError(f"env key {k} = {cfg[k]!r} differs from the policy's {ref[k]!r}")


def _check_spaces_of_env(folder: Path, policy: TrainedPolicy) -> None:
    """`PolicyError` where the model's spaces are not those of the env its `policy.json` names
    (a residual added or dropped there: the policy loaded and failed at its first step)."""
    from mahru_gym.envs.config import resolved_env_config
    from mahru_gym.envs.observations import ObservationLayout

    try:
        cfg = resolved_env_config(policy.env_id, policy.env_kwargs)
    except MahruGymError:  # a `config` YAML base not found from here: the env's to report
        return
    layout = ObservationLayout(cfg.foothold_residual, cfg.timing_residual, cfg.torso_residual)
    n_obs, n_act = layout.size, len(layout.action_names)
    model_obs, model_act = policy.observation_space.shape, policy.action_space.shape
    if model_obs != (n_obs,) or model_act != (n_act,):
        raise PolicyError(
            f"{folder}: the model's spaces (observation {model_obs}, action {model_act}) are not "
            f"those of the env its policy.json names ({policy.env_id}: ({n_obs},), ({n_act},)); "
            "its residual switches (foothold, timing, torso) differ from the training env's"
        )


def check_normalizer(path: Path, obs_rms, clip_obs, eps, model) -> None:
    """The normalizer's statistics as `TrainedPolicy.normalize` uses them: `obs_rms.mean` and
    `var` real arrays of the model's observation shape, finite, the variance >= 0; `clip_obs`
    a number > 0 (inf: no clipping); `epsilon` a finite number >= 0, and > 0 where a
    variance is 0. Anything else would load and then
    give NaN or meaningless actions (or fail inside NumPy at the first `predict`)."""
    want = tuple(model.observation_space.shape)
    arrays = {}
    for name in ("mean", "var"):
        value = getattr(obs_rms, name, None)
        a = arrays[name] = real_array(value)
        if a is None:
            got = getattr(value, "dtype", None)
            got = f"{got} values" if got is not None else type(value).__name__
            raise PolicyError(f"{path}: obs_rms.{name} is not an array of real numbers ({got})")
        if a.shape != want:
            raise PolicyError(
                f"{path}: normalizer shape {a.shape} (obs_rms.{name}) differs from the "
                f"model's {want}"
            )
        if not np.isfinite(a).all():
            raise PolicyError(f"{path}: obs_rms.{name} holds non-finite values")
        if name == "var" and (a < 0).any():
            raise PolicyError(f"{path}: obs_rms.var holds negative values; allowed >= 0")
    for name, value, allowed, ok in (  # (clip_obs inf: no clipping, as VecNormalize takes it)
        ("clip_obs", clip_obs, "a number > 0 (inf: no clipping)", lambda v: v > 0),
        ("epsilon", eps, "a finite number >= 0", lambda v: math.isfinite(v) and v >= 0),
    ):
        if not is_real(value) or math.isnan(value) or not ok(value):
            raise PolicyError(f"{path}: {name} = {value!r}; allowed {allowed}")
    if not (arrays["var"] + eps > 0).all():
        raise PolicyError(
            f"{path}: obs_rms.var + epsilon is 0 for some observation (epsilon = {eps!r}): its "
            "normalized value would be NaN; allowed epsilon > 0 where a variance is 0"
        )


def run_folder_of(folder: Path) -> Path:
    """The training run a policy folder belongs to: the folder itself, or for a run's
    `checkpoint/` or `best/` (policy folders of their own, without the run's records) the run
    folder above it, where its `config.yaml` is."""
    folder = Path(folder)
    if folder.name in ("checkpoint", "best") and not (folder / "config.yaml").is_file():
        if (folder.parent / "config.yaml").is_file():
            return folder.parent
    return folder


def policy_folder(path_or_name: str | Path) -> Path:
    """The folder of a policy folder, run folder or shipped name, its files present and their
    checksums (if any) checked. Raises `PolicyError`."""
    folder = resolve(path_or_name)
    _check_files(folder)
    return folder


def read_meta(folder: Path) -> dict:
    """A policy folder's `policy.json`: `env_id`, `env_kwargs` and the optional flags of
    `WRAPPER_FLAGS` (bools) checked; for a training run folder without one, what `run_meta`
    derives from its config (in memory: a loader writes nothing). Raises `PolicyError`."""
    try:
        run = _derived_run(folder)
        if run is not None:
            meta = run_meta(run)
        else:
            meta = json.loads((folder / "policy.json").read_text())
        meta["env_id"], meta["env_kwargs"]
        flags = {k: meta.get(k, False) for k in WRAPPER_FLAGS}
    except (
        OSError,
        json.JSONDecodeError,
        KeyError,
        TypeError,
        AttributeError,
        UnicodeDecodeError,
    ) as exc:
        raise PolicyError(f"{folder / 'policy.json'}: unreadable ({exc})") from None
    if not isinstance(meta["env_id"], str) or not isinstance(meta["env_kwargs"], dict):
        raise PolicyError(
            f"{folder / 'policy.json'}: expected env_id a string and env_kwargs an object, got "
            f"{meta['env_id']!r} and {type(meta['env_kwargs']).__name__}"
        )
    import gymnasium as gym

    import mahru_gym  # noqa: F401  (registers the ids)
    from mahru_gym.envs.config import ENV_EXTRAS, check_render_mode, make_env_config
    from mahru_gym.envs.rendering import check_frame_size
    from mahru_gym.errors import ConfigError
    from mahru_gym.registration import ENV_IDS

    if meta["env_id"] not in ENV_IDS:  # any other registered env (CartPole-v1) is no policy's
        raise PolicyError(
            f"{folder / 'policy.json'}: env_id {meta['env_id']!r} is not one of this "
            f"project's envs ({', '.join(ENV_IDS)})"
        )
    # (whatever an older policy.json or a run's config.yaml recorded of how it was computed)
    meta["env_kwargs"] = policy_env_kwargs(meta["env_kwargs"])
    kwargs = {**(gym.spec(meta["env_id"]).kwargs or {}), **meta["env_kwargs"]}
    try:  # its env config is checked here, not at the first gymnasium.make (a YAML `config`
        # base and the rendering keys, which are not config keys, are the env's to check)
        check_render_mode(kwargs.get("render_mode"))
        for key in ("width", "height"):  # the frame size, the env's `SceneView` checks it
            if key in kwargs:
                check_frame_size(key, kwargs[key])
        if "config" not in kwargs:
            make_env_config(**{k: v for k, v in kwargs.items() if k not in ENV_EXTRAS})
    except ConfigError as exc:
        raise PolicyError(f"{folder / 'policy.json'}: env_kwargs: {exc}") from None
    for key, value in flags.items():
        if not isinstance(value, bool):
            raise PolicyError(
                f"{folder / 'policy.json'}: {key} = {value!r}; expected true or false"
            )
    level = meta.get("curriculum_level", 0)  # the level of its env_kwargs (fine-tuning starts)
    if not is_integer(level) or not 0 <= level <= 1000:
        raise PolicyError(
            f"{folder / 'policy.json'}: curriculum_level = {level!r}; expected an integer in "
            "[0, 1000]"
        )
    unknown = sorted(set(meta) - set(META_KEYS))
    if unknown:  # a misspelt flag ("gatd") would load the policy without its rule
        import difflib

        close = difflib.get_close_matches(unknown[0], META_KEYS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise PolicyError(
            f"{folder / 'policy.json'}: unknown key {unknown[0]!r}{hint}; allowed: "
            f"{', '.join(META_KEYS)}"
        )
    return meta


def load_policy(path_or_name: str | Path):
    """Load a policy folder, run folder or shipped name (module doc): a `TrainedPolicy`, a
    `MirroredPolicy` around it when its `policy.json` says `"mirrored": true`, a
    `LatchedLeanPolicy` around that when it says `"latched": true` (the lateral latch), another
    around that when it says `"latched_sagittal": true` (the sagittal one), a `StabilizedPolicy`
    around that when it says `"stabilized": true`, and a `GatedPolicy` around all of it when it
    says `"gated": true`. Raises `PolicyError`."""
    folder = policy_folder(path_or_name)
    meta = read_meta(folder)
    try:
        with (folder / "vecnormalize.pkl").open("rb") as fh:
            norm = pickle.load(fh)  # noqa: S301 - trusted files only (module doc)
        obs_rms, clip_obs, eps = norm.obs_rms, norm.clip_obs, norm.epsilon
    except Exception as exc:  # noqa: BLE001 - any unpickling failure is a corrupted file
        raise PolicyError(
            f"{folder / 'vecnormalize.pkl'}: corrupted or not a VecNormalize file "
            f"({type(exc).__name__})"
        ) from None
    try:
        with zipfile.ZipFile(folder / "model.zip") as zf:
            bad = zf.testzip()
        if bad is not None:
            raise zipfile.BadZipFile(f"bad entry {bad}")
        from stable_baselines3 import PPO

        model = PPO.load(folder / "model.zip", device="cpu")
    except Exception as exc:  # noqa: BLE001
        raise PolicyError(
            f"{folder / 'model.zip'}: corrupted or not an SB3 PPO model "
            f"({type(exc).__name__}: {exc})"
        ) from None
    check_normalizer(folder / "vecnormalize.pkl", obs_rms, clip_obs, eps, model)
    policy = TrainedPolicy(folder, model, obs_rms, clip_obs, eps, meta)
    _check_spaces_of_env(folder, policy)
    if not any(meta.get(k, False) for k in WRAPPER_FLAGS):
        return policy
    from mahru_gym.policies.gate import GatedPolicy
    from mahru_gym.policies.latch import LATCHES, LatchedLeanPolicy
    from mahru_gym.policies.mirrored import MirroredPolicy
    from mahru_gym.policies.stabilized import StabilizedPolicy

    # its observation layout, action scales and robot model give the mirror maps, the
    # stabilizer's gains in action units and the latch's signals
    try:
        env = policy.make_env()
    except MahruGymError as exc:  # what only gymnasium.make checks (a `config` YAML base)
        raise PolicyError(f"{folder / 'policy.json'}: env_kwargs: {exc}") from None
    wrappers = {
        "mirrored": lambda p: MirroredPolicy(p, env),
        **{x.flag: (lambda p, x=x: LatchedLeanPolicy(p, env, x)) for x in LATCHES},
        "stabilized": lambda p: StabilizedPolicy(p, env),
        "gated": lambda p: GatedPolicy(p, env),
    }
    out = policy
    try:
        for flag in WRAPPER_FLAGS:  # innermost first
            if meta.get(flag, False):
                try:
                    out = wrappers[flag](out)
                except MahruGymError as exc:  # e.g. latched without the torso residual
                    raise PolicyError(f"{folder / 'policy.json'}: {flag}: true: {exc}") from None
        return out
    finally:
        env.close()
