"""Typed config of the simulated walking loop (`configs/sim.yaml`)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

from mahru_gym.config import from_mapping, spec, validate
from mahru_gym.errors import ConfigError

MAX_WALK_S = 600.0
"""Longest walk [s] that `sim.runner.run_walk` and `python -m mahru_gym.walk` simulate: the time
from the start to a command schedule's stop request (the sum of the walk CLI's `--duration`s), or
the planned duration of a footstep walk (a named path). Checked before simulating (`ConfigError`);
the closing steps after the stop and the session's `tail_s` are simulated beyond it."""


@dataclass(frozen=True)
class SimConfig:
    """Rates, controller switches and the episode-end rules of a walking session."""

    control_hz: float = spec(
        50.0,
        50.0,
        1000.0,
        "Hz",
        "reference sampling + servo command rate; MuJoCo ramps the servo targets linearly from "
        "one command to the next at the physics rate",
    )
    physics_hz: float = spec(
        1000.0, 200.0, 5000.0, "Hz", "MuJoCo step rate (a multiple of control_hz)"
    )
    ik_hz: float = spec(
        50.0,
        10.0,
        1000.0,
        "Hz",
        "IK + feed-forward solve rate (divides control_hz); between solves the servo targets "
        "follow a cubic Hermite curve through the solutions and their joint velocities",
    )
    ik_iterations: int = spec(
        1,
        1,
        10,
        "",
        "Newton steps of the IK per solve (warm-started from the last); at ik_hz 50 one step "
        "leaves a task residual of about 1e-4 (at most 6e-4, m and rad), at 10 Hz up to 1.6e-2: "
        "raise it for slow solve rates (3 steps at 10 Hz: 2e-7)",
    )
    feedforward: int = spec(
        1,
        0,
        1,
        "",
        "1: add the inverse-dynamics torque feed-forward; 0 is an ablation only: without it the "
        "servos sag and the open-loop gait falls (docs/METHOD.md §13)",
    )
    native_ik: int = spec(
        0,
        0,
        1,
        "",
        "1: the IK + feed-forward of each solve in compiled code (mahru_gym.native; build it "
        "first with `python -m mahru_gym.native build`): the same equations, equal to rounding "
        "(about 1e-13 rad), and the physics segments and measurement (bit for bit); 0: the "
        "Python path",
    )
    fall_height_m: float = spec(
        0.45,
        0.1,
        1.0,
        "m",
        "the episode ends if the pelvis drops below; must be below the start pose's pelvis "
        "height (about 0.66 m for the default gait; `WalkSession.reset` checks it)",
    )
    fall_tilt_rad: float = spec(0.8, 0.1, 1.5, "rad", "the episode ends if the pelvis tilts beyond")
    tail_s: float = spec(1.0, 0.0, 10.0, "s", "standing time simulated after the walk ends")

    def __post_init__(self) -> None:
        validate(self)
        ratio = self.physics_hz / self.control_hz
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"physics_hz / control_hz = {ratio:g} must be an integer >= 1 "
                f"(physics {self.physics_hz} Hz, control {self.control_hz} Hz)"
            )
        ratio = self.control_hz / self.ik_hz
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"control_hz / ik_hz = {ratio:g} must be an integer >= 1 "
                f"(control {self.control_hz} Hz, IK {self.ik_hz} Hz)"
            )

    @functools.cached_property  # (read every control tick; the config is frozen)
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return round(self.physics_hz / self.control_hz)

    @functools.cached_property
    def ik_every(self) -> int:
        """Control ticks per IK solve."""
        return round(self.control_hz / self.ik_hz)


def load_sim_config(data: dict[str, Any] | None) -> SimConfig:
    """Validate a mapping of `SimConfig` keys (`configs/sim.yaml`)."""
    return from_mapping(SimConfig, data)
