"""Typed training config (`configs/train/*.yaml`): PPO, vector env, run length, curriculum."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from mahru_gym.config import int_as_float, short_repr, spec, validate
from mahru_gym.envs.config import ENV_EXTRAS, EnvConfig, check_render_mode, make_env_config
from mahru_gym.errors import ConfigError, MahruGymError
from mahru_gym.policies.latch import LATCHES
from mahru_gym.policies.loading import RULE_FLAGS
from mahru_gym.registration import ENV_IDS


@dataclass(frozen=True)
class PPOConfig:
    """SB3 PPO hyperparameters (residual-walker defaults: small initial exploration)."""

    learning_rate: float = spec(3e-4, 1e-6, 1e-2, "", "Adam learning rate")
    n_steps: int = spec(1024, 8, 100_000, "", "rollout steps per env")
    batch_size: int = spec(256, 8, 100_000, "", "minibatch size")
    n_epochs: int = spec(5, 1, 50, "", "epochs per update")
    gamma: float = spec(0.99, 0.5, 1.0, "", "discount")
    gae_lambda: float = spec(0.95, 0.5, 1.0, "", "GAE lambda")
    clip_range: float = spec(0.2, 0.01, 1.0, "", "PPO clip")
    ent_coef: float = spec(0.0, 0.0, 1.0, "", "entropy bonus")
    vf_coef: float = spec(0.5, 0.0, 10.0, "", "value loss weight")
    max_grad_norm: float = spec(0.5, 0.01, 100.0, "", "gradient clip")
    target_kl: float = spec(0.0, 0.0, 1.0, "", "stop an update's epochs past this KL (0: never)")
    log_std_init: float = spec(-2.3, -5.0, 1.0, "", "initial log std (std 0.1 over [-1, 1])")
    net_width: int = spec(128, 8, 1024, "", "hidden units per layer (2 layers, pi and vf)")
    mirror_loss_weight: float = spec(
        0.0, 0.0, 100.0, "", "weight of the symmetry loss (training/mirror_loss.py; 0: off)"
    )
    anchor_loss_weight: float = spec(
        0.0,
        0.0,
        100.0,
        "",
        "weight of the anchor to the init_from policy (training/anchor_loss.py; 0: off)",
    )
    value_warmup_steps: int = spec(
        0,
        0,
        100_000_000,
        "",
        "env steps of a run's start in which only the value network learns "
        "(training/value_warmup.py; 0: none)",
    )


@dataclass(frozen=True)
class CurriculumLevel:
    """Disturbance level: env keys set when the level is reached."""

    push_impulse_max_ns: float = spec(10.0, 0.0, 100.0, "N s", "random push impulse, max")
    terrain_amplitude_m: float = spec(0.005, 0.0, 0.1, "m", "terrain bump height")


VEC_ENVS = ("dummy", "subproc", "batched")
#: `env_kwargs.native_ik: auto`: the compiled env where its core builds, else the Python path,
#: chosen when a run starts (`training.train.resolve_native_ik`)
NATIVE_AUTO = "auto"
_LOG_STD_RANGE = PPOConfig.__dataclass_fields__["log_std_init"].metadata["range"]


@dataclass(frozen=True)
class TrainConfig:
    env_id: str = "MahruWalkRobust-v1"
    env_kwargs: dict = field(default_factory=dict)  # EnvConfig keys
    total_timesteps: int = spec(1_000_000, 16, 100_000_000, "", "env steps in all")
    n_envs: int = spec(2, 1, 64, "", "parallel envs")
    # "dummy" (in the trainer's process), "subproc" (SB3: one process per env) or "batched"
    # (mahru_gym.vec_env: n_envs split over n_workers processes; results as "dummy", bit for bit)
    vec_env: str = "dummy"
    n_workers: int = spec(
        0,
        0,
        64,
        "",
        "blocks of vec_env: batched, each in a worker process or, the first with step_in_main, "
        "in the trainer's (0: one per CPU)",
    )
    # vec_env: batched: the trainer's process steps the first block of envs itself (one of the
    # n_workers blocks) instead of waiting in a pipe read while the workers step; the results
    # are the same, bit for bit (docs/SPEED.md)
    step_in_main: bool = True
    # vec_env: subproc / batched: each worker process (and, with step_in_main, the trainer's)
    # on a CPU of its own (`mahru_gym.threads.pin_to_cpus`; nothing pinned where there are
    # fewer CPUs than processes). On the 2-core reference machine, quiet, `SubprocVecEnv(2)`
    # stepped 1.65x faster so and batched envs with step_in_main no faster (0.97x); beside
    # another busy process pinning cost 0.69-0.74x (`benchmarks/bench_pinning.py`, docs/SPEED.md)
    pin_cpus: bool = False
    # a residual on top of the classic stabilizer (`mahru_gym.policies.StabilizedEnv`): each env
    # steps with the stabilizer's action plus the policy's; the run's policy.json says
    # "stabilized": true, so `load_policy` returns it with the stabilizer (`StabilizedPolicy`)
    stabilized: bool = False
    # a residual trained with the sensed leans of `mahru_gym.policies.latch` in the loop
    # (`LatchedEnv`: the sideways one, and the fore-and-aft one around it; an env with the
    # torso residual); the run's policy.json says "latched" / "latched_sagittal": true, so
    # `load_policy` returns it with the same rules (`LatchedLeanPolicy`)
    latched: bool = False
    latched_sagittal: bool = False
    # a residual trained behind the disturbance gate of `mahru_gym.policies.gate` (`GatedEnv`,
    # the innermost wrapper: the zero residual until the sensed CoM velocity error opens it);
    # the run's policy.json says "gated": true, so `load_policy` returns it behind the same gate
    gated: bool = False
    # with gated: the agent sees only the steps in which the gate lets its action through
    # (`policies.gate.OpenGateEnv`, outside the latches): a closed gate's steps are taken inside
    # with the zero residual, their reward added to the agent's step before them; the policy acts
    # the same behind the gate (not in policy.json)
    gate_open_only: bool = False
    seed: int = spec(0, 0, 2**31 - 1, "", "seed of PPO and the envs")
    torch_threads: int = spec(1, 1, 64, "", "torch.set_num_threads")
    checkpoint_every: int = spec(
        50_000,
        8,
        100_000_000,
        "",
        "env steps between checkpoints (each at the first rollout start past its interval)",
    )
    eval_every: int = spec(100_000, 8, 100_000_000, "", "env steps between evaluations")
    eval_episodes: int = spec(4, 1, 1000, "", "episodes per evaluation")
    curriculum_window: int = spec(20, 1, 10_000, "", "episodes in the success window")
    curriculum_success: float = spec(0.8, 0.0, 1.0, "", "success rate that raises the level")
    curriculum: tuple = ()  # CurriculumLevel, in order; empty: none
    curriculum_start: int = spec(0, 0, 1000, "", "curriculum level of a new run's first episode")
    # fine-tuning: a policy folder, run folder or shipped name whose network weights (log std
    # included) and observation/reward normalizer start a new run; None: a fresh network
    init_from: str | None = None
    # with init_from: the copied policy's log std reset to this value for every action (its
    # exploration std e^x over [-1, 1]; a fine-tuned policy's std hardly moves with ent_coef 0);
    # None keeps the source's
    init_log_std: float | None = spec(
        None, *_LOG_STD_RANGE, "", "log std of a fine-tuning run's start (None: the source's)"
    )
    ppo: PPOConfig = field(default_factory=PPOConfig)

    def __post_init__(self) -> None:
        validate(self)
        if self.env_id not in ENV_IDS:
            raise ConfigError(f"env_id: unknown {self.env_id!r}; allowed: {', '.join(ENV_IDS)}")
        if self.vec_env not in VEC_ENVS:
            raise ConfigError(
                f"vec_env: {self.vec_env!r}; allowed: {', '.join(map(repr, VEC_ENVS))}"
            )
        for key in ("step_in_main", "pin_cpus"):
            if not isinstance(getattr(self, key), bool):
                raise ConfigError(f"{key}: expected true or false, got {getattr(self, key)!r}")
        pins_trainer = self.pin_cpus and self.vec_env == "batched" and self.step_in_main
        if pins_trainer and self.torch_threads > 1:
            raise ConfigError(
                f"pin_cpus with vec_env: batched and step_in_main pins the trainer's thread to one "
                f"CPU, and the torch threads it starts with it: torch_threads = "
                f"{self.torch_threads} would share that CPU; allowed torch_threads = 1, or "
                "step_in_main: false"
            )
        latch_flags = tuple(x.flag for x in LATCHES)  # "latched", "latched_sagittal"
        for key in (*RULE_FLAGS, "gate_open_only"):
            if not isinstance(getattr(self, key), bool):
                raise ConfigError(f"{key}: expected true or false, got {getattr(self, key)!r}")
        if self.gate_open_only and not self.gated:
            raise ConfigError("gate_open_only: true needs gated: true (the gate it steps past)")
        if not isinstance(self.env_kwargs, dict):
            raise ConfigError(f"env_kwargs: expected a mapping, got {self.env_kwargs!r}")
        native = self.env_kwargs.get("native_ik", False)
        if not isinstance(native, bool) and native != NATIVE_AUTO:
            raise ConfigError(
                "env_kwargs.native_ik: expected true, false or auto (the trainer's choice: "
                f"compiled where the core builds), got {native!r}"
            )
        for key in latch_flags:
            if getattr(self, key) and self.env_kwargs.get("torso_residual") is not True:
                raise ConfigError(
                    f"{key}: true needs the torso residual (env_kwargs.torso_residual: true)"
                )
        if not self.curriculum and self.curriculum_start != 0:
            raise ConfigError(
                f"curriculum_start = {self.curriculum_start}: without a curriculum (curriculum: "
                "[]) the only level is 0; allowed 0"
            )
        if self.curriculum and self.curriculum_start >= len(self.curriculum):
            raise ConfigError(
                f"curriculum_start = {self.curriculum_start} is out of range; allowed "
                f"[0, {len(self.curriculum) - 1}] (the curriculum's levels)"
            )
        check_env_levels(self)
        if self.init_from is not None and not isinstance(self.init_from, str):
            raise ConfigError(
                f"init_from: expected a policy name or folder, got {self.init_from!r}"
            )
        if self.ppo.anchor_loss_weight > 0 and self.init_from is None:
            raise ConfigError(
                "ppo.anchor_loss_weight: only with init_from (the policy it anchors to)"
            )
        if self.init_log_std is not None and self.init_from is None:
            raise ConfigError(
                "init_log_std: only with init_from (a fresh network starts at ppo.log_std_init)"
            )
        if (self.ppo.n_steps * self.n_envs) % self.ppo.batch_size:
            raise ConfigError(
                f"ppo.batch_size = {self.ppo.batch_size} must divide n_steps x n_envs = "
                f"{self.ppo.n_steps * self.n_envs}"
            )


def _hi(cls, name: str) -> int:
    return cls.__dataclass_fields__[name].metadata["range"][1]


MAX_RUN_STEPS = _hi(TrainConfig, "total_timesteps") + _hi(PPOConfig, "n_steps") * _hi(
    TrainConfig, "n_envs"
)
"""The most env steps a run can count: a run stops at the end of the first rollout at or past
its `total_timesteps`, so at most one rollout (`n_steps` x `n_envs`) beyond the largest."""

# what each config's mapping holds, for the message of a value that is not a mapping
_MAPPING_OF = {
    TrainConfig: "training keys",
    PPOConfig: "PPO keys",
    CurriculumLevel: "curriculum level keys",
}


def _key_message(prefix: str, msg: str, keys) -> str | None:
    """`msg` with `prefix` glued to the key it starts with (`foo: ...`, `foo = 1 ...`), if that
    key is one of `keys`; None otherwise."""
    head = msg.split(":", 1)[0].split(" = ", 1)[0]
    return f"{prefix}{msg}" if head in keys else None


def env_error(msg: str, env_kwargs: dict, level: dict, k: int | None, start: int | None) -> str:
    """An env's error message `msg` for the trainer's config at curriculum level `k`:
    prefixed with `curriculum[k].` where it names a key of the level, `env_kwargs.` where it
    names another env key (`env_kwargs: ` where it names none), and, past the starting level,
    the level (`curriculum[k]: env_kwargs...`: that level's keys together with env_kwargs)."""
    if k is not None:
        named = _key_message(f"curriculum[{k}].", msg, level)
        if named:
            return named
    env_keys = {f.name for f in dataclasses.fields(EnvConfig)} | set(env_kwargs) | set(ENV_EXTRAS)
    named = _key_message("env_kwargs.", msg, env_keys) or f"env_kwargs: {msg}"
    return named if k == start else f"curriculum[{k}]: {named}"


def check_env_levels(cfg: TrainConfig) -> None:
    """The env config at every curriculum level (`{**env_kwargs, **level}`, over the env id's
    registered keywords), checked as the env checks it (`EnvConfig`), and every level on the
    scene of the starting one (`set_config` cannot switch a running env between the flat
    floor and the terrain): `ConfigError` naming `env_kwargs.KEY` or `curriculum[k]`. (The
    env's own checks beyond its config, e.g. the command ranges, run when the trainer builds
    one env before its workers, `training.train.check_envs`.)"""
    check_render_mode(cfg.env_kwargs.get("render_mode"), "env_kwargs.")  # (before gym.make)
    if any(key in cfg.env_kwargs for key in ENV_EXTRAS):
        return  # `config` (a YAML base) or rendering keys: the env build checks them
    base = dict(gym.spec(cfg.env_id).kwargs)
    env_kwargs = cfg.env_kwargs
    if env_kwargs.get("native_ik") == NATIVE_AUTO:  # a run resolves it (either path: one env)
        env_kwargs = {**env_kwargs, "native_ik": False}
    levels = [None] if not cfg.curriculum else list(range(len(cfg.curriculum)))
    start = levels[0] if not cfg.curriculum else cfg.curriculum_start
    configs = {}
    for k in [start] + [k for k in levels if k != start]:  # the starting level first
        level = {} if k is None else to_plain(cfg.curriculum[k])
        try:
            configs[k] = make_env_config(None, **{**base, **env_kwargs, **level})
        except MahruGymError as exc:
            raise ConfigError(env_error(str(exc), env_kwargs, level, k, start)) from None
        except (TypeError, ValueError, AttributeError) as exc:  # a value of a foreign type
            detail = f"not a valid env config ({type(exc).__name__}: {' '.join(str(exc).split())})"
            raise ConfigError(env_error(detail[:200], env_kwargs, {}, k, start)) from None
    if cfg.curriculum:  # env_kwargs' own values of the keys every level sets: checked too,
        # on the starting level's config (the levels override them; `shadowed_env_keys`)
        for key in shadowed_env_keys(cfg, changed_only=False):
            try:
                make_env_config(configs[start], **{key: env_kwargs[key]})
            except MahruGymError as exc:
                raise ConfigError(env_error(str(exc), env_kwargs, {}, start, start)) from None
    scene = {k: "terrain" if c.rough else "flat" for k, c in configs.items()}
    for k in levels:
        if scene[k] != scene[start]:
            amp = cfg.curriculum[k].terrain_amplitude_m
            raise ConfigError(
                f"curriculum[{k}].terrain_amplitude_m = {short_repr(amp)}: would change the "
                f"scene from {scene[start]} (the envs start at curriculum[{start}]) to "
                f"{scene[k]}, which a running env cannot; allowed: every level on one scene "
                "(terrain_amplitude_m > 0 on all of them, or env_kwargs.terrain_slope_rad > 0; "
                "or 0 on all of them)"
            )


def shadowed_env_keys(cfg: TrainConfig, changed_only: bool = True) -> list[str]:
    """The `env_kwargs` keys that every curriculum level sets (`CurriculumLevel`'s), so their
    `env_kwargs` value applies at no level; with `changed_only`, only those whose value is no
    level's (a value equal to one level's, as in the shipped configs written at the final
    level, is not lost)."""
    if not cfg.curriculum:
        return []
    out = []
    for f in dataclasses.fields(CurriculumLevel):
        if f.name not in cfg.env_kwargs:
            continue
        value = cfg.env_kwargs[f.name]
        if changed_only and any(getattr(lv, f.name) == value for lv in cfg.curriculum):
            continue
        out.append(f.name)
    return out


def _build(cls, data: Any, prefix: str):
    if data is None:
        data = {}
    names = {f.name: f for f in dataclasses.fields(cls)}
    if not isinstance(data, dict):
        what = _MAPPING_OF.get(cls, "keys")
        raise ConfigError(
            f"{prefix.rstrip('.') or 'training config'}: expected a mapping of {what} "
            f"({', '.join(sorted(names))}), got {short_repr(data)}"
        )
    for key in data:
        if key not in names:
            raise ConfigError(
                f"{prefix}{key}: unknown key; allowed keys are {', '.join(sorted(names))}"
            )
    kwargs = {}
    for key, value in data.items():
        f = names[key]
        if key == "ppo":
            value = _build(PPOConfig, value, f"{prefix}ppo.")
        elif key == "curriculum":
            if not isinstance(value, list):
                raise ConfigError(f"{prefix}curriculum: expected a list of levels")
            value = tuple(
                _build(CurriculumLevel, v, f"{prefix}curriculum[{i}].") for i, v in enumerate(value)
            )
        elif (
            "range" in f.metadata
            and isinstance(value, int)
            and not isinstance(value, bool)  # True is no 1.0: `validate` names it
            and isinstance(f.default, float)
        ):
            value = int_as_float(f"{prefix}{key}", value, f.metadata)
        kwargs[key] = value
    try:
        obj = cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{prefix}{exc}") from None
    validate(obj, prefix)  # the nested configs (ppo, curriculum levels) have no __post_init__
    return obj


def train_config_from_mapping(data: dict | None) -> TrainConfig:
    return _build(TrainConfig, data, "")


def set_key(data: dict, dotted: str, value: Any) -> None:
    """`--set a.b=value`: set a nested key in a mapping."""
    keys = dotted.split(".")
    if not isinstance(data, dict):
        raise ConfigError(f"--set {dotted}: the config is not a mapping of keys, got {data!r}")
    if not dotted.strip():
        raise ConfigError(
            f"--set {dotted}={short_repr(value)}: the key is empty; expected KEY=VALUE "
            "(e.g. ppo.learning_rate=1e-4)"
        )
    if any(not k.strip() for k in keys):
        raise ConfigError(
            f"--set {dotted}: an empty key between the dots; expected a key or a dotted path "
            "of keys (e.g. ppo.learning_rate, env_kwargs.episode_s)"
        )
    node = data
    for k in keys[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise ConfigError(f"--set {dotted}: {k} is not a mapping")
    node[keys[-1]] = value


def to_plain(cfg: Any) -> Any:
    """Config as plain YAML-able data."""
    if dataclasses.is_dataclass(cfg):
        return {f.name: to_plain(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, (tuple, list)):
        return [to_plain(v) for v in cfg]
    if isinstance(cfg, dict):
        return {k: to_plain(v) for k, v in cfg.items()}
    return cfg
