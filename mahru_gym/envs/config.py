"""Typed config of the Gymnasium env (`configs/env.yaml`, one section per concern).

Every field is also a keyword argument of the env (`gymnasium.make("MahruWalk-v1", pushes=True)`).
The YAML groups the same keys into sections (`SECTIONS`); a key in the wrong section, an unknown
key, a wrong type or an out-of-range value raises `ConfigError` naming the key and what is
allowed.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mahru_gym.config import finite_float, int_as_float, load_yaml, short_repr, spec, validate
from mahru_gym.errors import ConfigError
from mahru_gym.sim.config import SimConfig
from mahru_gym.sim.terrain import check_scale
from mahru_gym.walking.config import FootstepLimits, GaitConfig
from mahru_gym.walking.paths import PATHS
from mahru_gym.walking.planner import command_bounds

# the step limits' velocity ranges of the env's gait and limits (the walking defaults) [m/s, rad/s]
_VX, _VY, _WZ = (
    (round(lo, 9), round(hi, 9)) for lo, hi in command_bounds(FootstepLimits(), GaitConfig())
)
POLICY_RATES_OF = 200.0  # policy_hz must divide this [Hz] (200, 100, 50, 40, 25, 20, 10, 8, 5)
COMMAND_CHANGE_MIN_S = 0.5  # the shortest interval between mid-episode command changes [s]
_SIM = SimConfig()  # the session's defaults: 1 kHz physics, 50 Hz control (the slowest verified)


def control_rate(policy_hz: float) -> float:
    """The session's control rate for a policy rate [Hz]: the policy rate itself from the
    default 50 Hz control up (one control tick per policy step), else its smallest multiple
    >= 50 Hz that divides the 1 kHz physics (5 -> 50, 8 -> 200, 10 -> 50, 20 -> 100, 25 -> 50,
    40 -> 200)."""
    m = 1
    while True:
        rate = m * policy_hz
        per_tick = _SIM.physics_hz / rate  # physics steps per tick: a whole number
        if rate >= _SIM.control_hz - 1e-9 and abs(per_tick - round(per_tick)) < 1e-9:
            return rate
        m += 1


def flag(default: bool, doc: str) -> Any:
    return dataclasses.field(default=default, metadata={"kind": "bool", "doc": doc})


@dataclass(frozen=True)
class EnvConfig:
    """Everything the env does; see `configs/env.yaml` for the documented defaults."""

    # rates and episode
    policy_hz: float = spec(50.0, 5.0, 200.0, "Hz", "policy rate (divides 200 Hz)")
    episode_s: float = spec(
        20.0,
        0.5,
        300.0,
        "s",
        "time limit (truncation), in whole policy steps: the episode ends at the first step at "
        "or after it (0.5 s at policy_hz 5 is 3 steps, 0.6 s)",
    )
    calm_episode_prob: float = spec(
        0.0, 0.0, 1.0, "", "chance that an episode has no pushes, flat ground, nominal model"
    )
    native_ik: bool = flag(
        False,
        "the IK + feed-forward, the physics segments and measurement, and the observation (its "
        "estimator included) in compiled code (`python -m mahru_gym.native build` first; equal "
        "to the Python path to rounding)",
    )
    # commands
    # fixed (vx, vy, yaw_rate) [m/s, m/s, rad/s], for the whole episode (the mid-episode
    # changes of `command_change_*_s` draw only where it and `path` are None: a fixed command
    # and a named walk keep theirs); None: drawn at each reset
    command: tuple[float, float, float] | None = None
    path: str | None = None  # a named walk instead of velocity commands
    # drawn command ranges: within the env's step limits (`walking.planner.command_bounds`)
    command_vx_min: float = spec(-0.1, *_VX, "m/s", "drawn forward velocity, lower bound")
    command_vx_max: float = spec(0.25, *_VX, "m/s", "drawn forward velocity, upper bound")
    command_vy_min: float = spec(-0.07, *_VY, "m/s", "drawn lateral velocity, lower")
    command_vy_max: float = spec(0.07, *_VY, "m/s", "drawn lateral velocity, upper")
    command_yaw_rate_min: float = spec(-0.2, *_WZ, "rad/s", "drawn yaw rate, lower")
    command_yaw_rate_max: float = spec(0.2, *_WZ, "rad/s", "drawn yaw rate, upper")
    command_change_min_s: float = spec(
        0.0, 0.0, 300.0, "s", "mid-episode change interval, min (>= 0.5 where max > 0)"
    )
    command_change_max_s: float = spec(0.0, 0.0, 300.0, "s", "... max (0: no change)")
    # action
    foothold_residual: bool = flag(False, "add the (x, y) landing offset of the current swing")
    com_scale_m: float = spec(0.03, 0.0, 0.1, "m", "CoM offset at |action| = 1")
    ankle_pitch_scale_rad: float = spec(0.1, 0.0, 0.3, "rad", "ankle pitch offset at |a| = 1")
    ankle_roll_scale_rad: float = spec(0.1, 0.0, 0.3, "rad", "ankle roll offset at |a| = 1")
    foothold_scale_m: float = spec(0.1, 0.0, 0.2, "m", "landing offset at |action| = 1")
    foothold_cutoff: float = spec(
        0.7,
        0.1,
        0.8,
        "",
        "swing fraction after which it is fixed (at most 0.1 of the swing before the swing's "
        "horizontal motion ends, 1 - swing_horizontal_delay: a moved landing's blend)",
    )
    timing_residual: bool = flag(False, "add the gait rate: the pattern's playback rate")
    timing_scale: float = spec(0.5, 0.0, 0.9, "", "gait-rate change at |action| = 1")
    torso_residual: bool = flag(False, "add the upper body's (pitch, roll): the pelvis target")
    torso_scale_rad: float = spec(0.1, 0.0, 0.4, "rad", "pelvis pitch/roll offset at |a| = 1")
    action_filter_hz: float = spec(0.0, 0.0, 100.0, "Hz", "first-order low-pass, 0: off")
    action_deadband: float = spec(0.0, 0.0, 0.5, "", "soft dead band on |action| (0: off)")
    # pushes
    pushes: bool = flag(False, "random pushes on the torso")
    push_interval_min_s: float = spec(2.0, 0.2, 60.0, "s", "time between pushes, min")
    push_interval_max_s: float = spec(4.0, 0.2, 60.0, "s", "time between pushes, max")
    push_duration_min_s: float = spec(0.1, 0.01, 1.0, "s", "push duration, min")
    push_duration_max_s: float = spec(0.1, 0.01, 1.0, "s", "push duration, max")
    push_impulse_min_ns: float = spec(0.0, 0.0, 100.0, "N s", "push impulse, min")
    push_impulse_max_ns: float = spec(20.0, 0.0, 100.0, "N s", "push impulse, max")
    push_lateral_scale: float = spec(
        1.0, 0.1, 1.0, "", "impulse range sideways / forward (an ellipse over the direction)"
    )
    push_liftoff_window: float = spec(
        0.5,
        0.01,
        0.5,
        "stride",
        "random pushes start only within this fraction of a stride after a foot's lift-off "
        "(gait phase in [0, w) or [0.5, 0.5 + w)); 0.5: at any time",
    )
    # terrain
    terrain_amplitude_m: float = spec(0.0, 0.0, 0.1, "m", "peak bump height (0: flat scene)")
    terrain_scale_m: float = spec(0.15, 0.12, 2.0, "m", "smoothing length (>= 2 cells)")
    terrain_cell_m: float = spec(0.06, 0.03, 0.24, "m", "heightfield sample spacing")
    terrain_slope_rad: float = spec(0.0, 0.0, 0.05, "rad", "incline along +x")
    terrain_flat_radius_m: float = spec(
        0.5,
        0.0,
        3.0,
        "m",
        "flat patch around the start; with terrain it must cover the heightfield cells under "
        "the start soles (the env says how far: 0.217 m with 6 cm cells, 0.340 m with 24 cm)",
    )
    # domain randomization
    randomize: bool = flag(False, "domain randomization at every reset")
    friction_min: float = spec(0.6, 0.1, 2.0, "", "ground friction coefficient, min")
    friction_max: float = spec(1.2, 0.1, 2.0, "", "ground friction coefficient, max")
    mass_scale: float = spec(0.1, 0.0, 0.5, "", "link masses scaled by U(1 - s, 1 + s)")
    com_shift_m: float = spec(0.01, 0.0, 0.05, "m", "link CoM offsets U(-s, s) per axis")
    kp_scale: float = spec(0.1, 0.0, 0.5, "", "servo gains scaled by U(1 - s, 1 + s)")
    torque_limit_scale: float = spec(0.1, 0.0, 0.5, "", "torque limits scaled by U(1 - s, 1)")
    latency_max_s: float = spec(0.02, 0.0, 0.05, "s", "actuation latency U(0, max)")
    # the observation's version: 1 (the default, the -v1 ids) senses everything the docs say;
    # 0 (the -v0 ids, the shipped policies' training env) keeps the observation they were
    # trained on: `prev_action` one step late, `zmp_meas` from the noise-free F/T wrenches and
    # the true sole poses, the IMU tilt bias on `gravity_imu` only (the kinematics used the true
    # orientation), the reset's readings computed before the servo targets were set, and on a
    # named walk a random `command`
    obs_version: int = spec(1, 0, 1, "", "observation version (0: as the shipped policies')")
    # sensor noise
    sensor_noise: bool = flag(False, "Gaussian noise and per-episode bias on the sensors")
    noise_gyro: float = spec(0.02, 0.0, 1.0, "rad/s", "gyro noise std")
    noise_accel: float = spec(0.2, 0.0, 5.0, "m/s^2", "accelerometer noise std")
    noise_gravity: float = spec(0.01, 0.0, 0.2, "", "gravity-direction noise std")
    bias_tilt_rad: float = spec(0.01, 0.0, 0.1, "rad", "per-episode IMU tilt bias std")
    noise_joint_pos: float = spec(0.002, 0.0, 0.05, "rad", "encoder noise std")
    noise_joint_vel: float = spec(0.05, 0.0, 1.0, "rad/s", "joint velocity noise std")
    noise_force_n: float = spec(5.0, 0.0, 50.0, "N", "F/T force noise std")
    noise_torque_nm: float = spec(0.5, 0.0, 10.0, "N m", "F/T torque noise std")
    # reward
    w_alive: float = spec(1.0, 0.0, 100.0, "", "alive bonus per step")
    w_com: float = spec(1.0, 0.0, 100.0, "", "CoM tracking (relative to the stance sole)")
    w_velocity: float = spec(0.5, 0.0, 100.0, "", "CoM velocity tracking of the plan")
    w_upright: float = spec(0.5, 0.0, 100.0, "", "pelvis upright")
    w_zmp: float = spec(0.5, 0.0, 100.0, "", "ZMP margin inside the planned support")
    w_slip: float = spec(1.0, 0.0, 100.0, "", "stance-foot slip penalty per m/s")
    w_action: float = spec(0.05, 0.0, 100.0, "", "action magnitude penalty")
    w_action_rate: float = spec(0.2, 0.0, 100.0, "", "action rate penalty")
    w_fall: float = spec(20.0, 0.0, 1000.0, "", "penalty when the episode fails")
    com_sigma_m: float = spec(0.03, 0.001, 1.0, "m", "CoM error kernel width")
    velocity_sigma: float = spec(0.15, 0.001, 2.0, "m/s", "velocity error kernel width")
    zmp_margin_m: float = spec(0.03, 0.001, 0.2, "m", "ZMP margin that earns the full term")

    def __post_init__(self) -> None:
        validate(self)
        for f in dataclasses.fields(self):
            if f.metadata.get("kind") == "bool" and not isinstance(getattr(self, f.name), bool):
                raise ConfigError(
                    f"{f.name}: expected true or false, got {getattr(self, f.name)!r}"
                )
        ratio = POLICY_RATES_OF / self.policy_hz  # whole control ticks of 5 ms per step, a
        # divisor of 200 themselves (200 / 3 Hz would need a 66.7 Hz IK grid: not one)
        if abs(ratio - round(ratio)) > 1e-9 or round(POLICY_RATES_OF) % round(ratio):
            raise ConfigError(
                f"policy_hz = {self.policy_hz:.10g} is not a rate of whole control ticks; allowed "
                "200, 100, 50, 40, 25, 20, 10, 8, 5 Hz (200 / policy_hz a divisor of 200)"
            )
        for lo, hi in (
            ("command_vx_min", "command_vx_max"),
            ("command_vy_min", "command_vy_max"),
            ("command_yaw_rate_min", "command_yaw_rate_max"),
            ("command_change_min_s", "command_change_max_s"),
            ("push_interval_min_s", "push_interval_max_s"),
            ("push_duration_min_s", "push_duration_max_s"),
            ("push_impulse_min_ns", "push_impulse_max_ns"),
            ("friction_min", "friction_max"),
        ):
            if getattr(self, lo) > getattr(self, hi):
                raise ConfigError(
                    f"{lo} = {getattr(self, lo)} is above {hi} = {getattr(self, hi)}; "
                    f"allowed {lo} <= {hi}"
                )
        if self.command_change_max_s > 0 and self.command_change_min_s < COMMAND_CHANGE_MIN_S:
            raise ConfigError(
                f"command_change_min_s = {self.command_change_min_s} s with command_change_max_s "
                f"= {self.command_change_max_s} s: with command changes on (max > 0) the interval "
                f"between them must be at least {COMMAND_CHANGE_MIN_S} s; allowed "
                f"command_change_min_s in [{COMMAND_CHANGE_MIN_S}, command_change_max_s]"
            )
        if self.command is not None:
            c = self.command
            if (
                not isinstance(c, (tuple, list, np.ndarray))
                or len(c) != 3
                or not all(finite_float(v) is not None for v in c)
            ):
                raise ConfigError(
                    f"command: expected (vx, vy, yaw_rate), three finite numbers [m/s, m/s, "
                    f"rad/s], got {short_repr(c)}"
                )
            object.__setattr__(self, "command", tuple(float(v) for v in c))
        if self.path is not None and (not isinstance(self.path, str) or self.path not in PATHS):
            raise ConfigError(f"path: unknown walk {self.path!r}; allowed: {', '.join(PATHS)}")
        if self.path is not None and self.foothold_residual:
            raise ConfigError(
                "foothold_residual: needs velocity commands (path = None); a named walk's "
                "footsteps are fixed"
            )
        if self.path is not None and self.command is not None:
            raise ConfigError("path and command: give one of them (a named walk or a command)")
        if self.rough:
            check_scale(self.terrain_scale_m, self.terrain_cell_m)

    @property
    def rough(self) -> bool:
        """Whether the env walks the terrain scene (bumps or an incline), not the flat floor."""
        return self.terrain_amplitude_m > 0 or self.terrain_slope_rad > 0

    @functools.cached_property  # a frozen config: computed once (read at every env step)
    def control_hz(self) -> float:
        """The session's control rate (`control_rate`) [Hz]."""
        return control_rate(self.policy_hz)

    @functools.cached_property
    def decimation(self) -> int:
        """Control ticks per policy step."""
        return round(self.control_hz / self.policy_hz)

    def replace(self, **changes: Any) -> EnvConfig:
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ConfigError(
                f"{unknown[0]}: unknown env argument; allowed: {', '.join(sorted(names))}"
            )
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


#: YAML sections and their keys (every field of `EnvConfig` in exactly one section).
SECTIONS: dict[str, tuple[str, ...]] = {
    "episode": ("policy_hz", "episode_s", "calm_episode_prob", "native_ik"),
    "command": (
        "command",
        "path",
        "command_vx_min",
        "command_vx_max",
        "command_vy_min",
        "command_vy_max",
        "command_yaw_rate_min",
        "command_yaw_rate_max",
        "command_change_min_s",
        "command_change_max_s",
    ),
    "action": (
        "foothold_residual",
        "com_scale_m",
        "ankle_pitch_scale_rad",
        "ankle_roll_scale_rad",
        "foothold_scale_m",
        "foothold_cutoff",
        "timing_residual",
        "timing_scale",
        "torso_residual",
        "torso_scale_rad",
        "action_filter_hz",
        "action_deadband",
    ),
    "pushes": (
        "pushes",
        "push_interval_min_s",
        "push_interval_max_s",
        "push_duration_min_s",
        "push_duration_max_s",
        "push_impulse_min_ns",
        "push_impulse_max_ns",
        "push_lateral_scale",
        "push_liftoff_window",
    ),
    "terrain": (
        "terrain_amplitude_m",
        "terrain_scale_m",
        "terrain_cell_m",
        "terrain_slope_rad",
        "terrain_flat_radius_m",
    ),
    "randomization": (
        "randomize",
        "friction_min",
        "friction_max",
        "mass_scale",
        "com_shift_m",
        "kp_scale",
        "torque_limit_scale",
        "latency_max_s",
    ),
    "noise": (
        "obs_version",
        "sensor_noise",
        "noise_gyro",
        "noise_accel",
        "noise_gravity",
        "bias_tilt_rad",
        "noise_joint_pos",
        "noise_joint_vel",
        "noise_force_n",
        "noise_torque_nm",
    ),
    "reward": (
        "w_alive",
        "w_com",
        "w_velocity",
        "w_upright",
        "w_zmp",
        "w_slip",
        "w_action",
        "w_action_rate",
        "w_fall",
        "com_sigma_m",
        "velocity_sigma",
        "zmp_margin_m",
    ),
}


def _coerce(name: str, value: Any) -> Any:
    """NumPy scalars as Python numbers, integers for float fields, lists for the command
    tuple."""
    f = {f.name: f for f in dataclasses.fields(EnvConfig)}.get(name)
    if f is None:
        return value  # unknown: EnvConfig.replace names it
    if isinstance(value, np.bool_) and f.metadata.get("kind") == "bool":
        return bool(value)  # np.True_ for a flag (for a number it stays, and is refused)
    if isinstance(value, np.generic) and not isinstance(value, np.bool_):
        value = value.item()  # np.float32(0.01) is a number (np.bool_ stays: not a number)
    is_float = isinstance(f.default, float)
    if (
        is_float
        and "range" in f.metadata
        and isinstance(value, int)
        and not isinstance(value, bool)
    ):
        return int_as_float(name, value, f.metadata)
    if name == "command" and isinstance(value, list):
        return tuple(value)
    return value


def env_config_from_sections(data: Mapping[str, Any] | None) -> EnvConfig:
    """Build an `EnvConfig` from the sectioned mapping of `configs/env.yaml`."""
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(f"env config: expected a mapping of sections, got {data!r}")
    flat: dict[str, Any] = {}
    for section, keys in data.items():
        if section not in SECTIONS:
            raise ConfigError(
                f"{section}: unknown section; allowed sections are {', '.join(SECTIONS)}"
            )
        if keys is None:
            continue
        if not isinstance(keys, Mapping):
            raise ConfigError(f"{section}: expected a mapping of keys, got {keys!r}")
        for key, value in keys.items():
            if key not in SECTIONS[section]:
                raise ConfigError(
                    f"{section}.{key}: unknown key; allowed keys are {', '.join(SECTIONS[section])}"
                )
            flat[key] = _coerce(key, value)
    try:
        return EnvConfig(**flat)
    except ConfigError:
        raise
    except TypeError as exc:  # pragma: no cover - every key was checked above
        raise ConfigError(str(exc)) from None


#: keyword arguments of the env that are not `EnvConfig` keys (`MahruWalkEnv.__init__`)
ENV_EXTRAS = ("config", "render_mode", "width", "height")
RENDER_MODES = ("human", "rgb_array")


def check_render_mode(render_mode: Any, prefix: str = "") -> None:
    """`render_mode`: None or one of `RENDER_MODES` (`ConfigError` naming it otherwise). The
    env checks it; a config or `policy.json` that hands it to `gymnasium.make` must check it
    first, since `make` itself fails inside on a value that is not a string (an int's missing
    `endswith`)."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ConfigError(
            f"{prefix}render_mode = {render_mode!r}; allowed: None, {', '.join(RENDER_MODES)}"
        )


def make_env_config(base: EnvConfig | None = None, **overrides: Any) -> EnvConfig:
    """`base` (default `EnvConfig()`) with keyword overrides, validated."""
    base = base or EnvConfig()
    return base.replace(**{k: _coerce(k, v) for k, v in overrides.items()}) if overrides else base


def resolved_env_config(env_id: str, env_kwargs: Mapping[str, Any]) -> EnvConfig:
    """The `EnvConfig` of `gymnasium.make(env_id, **env_kwargs)`, without building the env: the
    id's registered keys, a `config` YAML file's (or `EnvConfig`), then the keywords, checked as
    the env checks them (`ConfigError`)."""
    import gymnasium as gym

    try:
        registered = gym.spec(env_id).kwargs or {}
    except gym.error.Error as exc:  # not registered (or another namespace)
        raise ConfigError(f"env_id {env_id!r}: not a registered env ({exc})") from None
    kw = {**registered, **env_kwargs}
    base = kw.pop("config", None)
    for extra in ENV_EXTRAS:
        kw.pop(extra, None)
    return env_config_over(base, **kw)


def env_config_over(base: Any = None, **overrides: Any) -> EnvConfig:
    """The env's config: `base` (an `EnvConfig`, a YAML file of `configs/env.yaml`'s sections,
    or None for the defaults) with keyword `overrides` (`make_env_config`), as
    `MahruWalkEnv(config=..., **kwargs)` resolves it."""
    if isinstance(base, (str, Path)):
        base = env_config_from_sections(load_yaml(base))
    elif base is not None and not isinstance(base, EnvConfig):
        raise ConfigError(f"config: expected an EnvConfig or a YAML path, got {base!r}")
    return make_env_config(base, **overrides)


def env_action_names(env_id: str, env_kwargs: Mapping[str, Any]) -> tuple[str, ...]:
    """The action names of `gymnasium.make(env_id, **env_kwargs)` (`resolved_env_config`)."""
    from mahru_gym.control.residual import action_names

    cfg = resolved_env_config(env_id, env_kwargs)
    return action_names(cfg.foothold_residual, cfg.timing_residual, cfg.torso_residual)
