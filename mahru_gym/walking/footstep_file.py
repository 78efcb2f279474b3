"""The JSON footstep file of `python -m mahru_gym.walking --json FILE`.

    {"gait": {...GaitConfig keys...},
     "start": {"left": [x, y, yaw], "right": [x, y, yaw]},
     "footsteps": [{"foot": "right", "x": 0.2, "y": -0.09, "yaw": 0.0}, ...]}

`footsteps` are the successive landing poses [m, rad]; the first single support is on the foot
that does not move first; the last footstep closes the walk; the initial ZMP and CoM are at the
midpoint of the start feet, at rest; the final ZMP at the midpoint of the last two feet.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mahru_gym.config import from_mapping
from mahru_gym.errors import ConfigError, FootstepError
from mahru_gym.walking.config import GaitConfig
from mahru_gym.walking.footsteps import Footstep

TOP_KEYS = ("gait", "start", "footsteps")
STEP_KEYS = ("foot", "x", "y", "yaw", "z")


@dataclass(frozen=True)
class FootstepFile:
    gait: GaitConfig
    start_left: Footstep
    start_right: Footstep
    footsteps: list[Footstep]


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise FootstepError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _pose(value: Any, side: str) -> Footstep:
    where = f"start.{side}"
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise FootstepError(f"{where}: expected [x, y, yaw], got {value!r}")
    x, y, yaw = (_number(v, f"{where}[{i}]") for i, v in enumerate(value))
    return Footstep(side, x, y, yaw)  # type: ignore[arg-type]


def _step(value: Any, i: int) -> Footstep:
    where = f"footsteps[{i}]"
    if not isinstance(value, dict):
        raise FootstepError(f"{where}: expected an object with keys foot, x, y, yaw")
    unknown = sorted(set(value) - set(STEP_KEYS))
    if unknown:
        raise FootstepError(f"{where}.{unknown[0]}: unknown key; allowed {', '.join(STEP_KEYS)}")
    for key in ("foot", "x", "y", "yaw"):
        if key not in value:
            raise FootstepError(f"{where}.{key}: missing")
    if value["foot"] not in ("left", "right"):
        raise FootstepError(f"{where}.foot: expected 'left' or 'right', got {value['foot']!r}")
    nums = {k: _number(value[k], f"{where}.{k}") for k in ("x", "y", "yaw")}
    z = _number(value.get("z", 0.0), f"{where}.z")
    return Footstep(value["foot"], nums["x"], nums["y"], nums["yaw"], z)


def parse_footstep_file(data: Any, base_gait: GaitConfig | None = None) -> FootstepFile:
    """Validate a decoded JSON document (see module doc); errors name the offending field."""
    if not isinstance(data, dict):
        raise ConfigError("top level: expected a JSON object with keys gait, start, footsteps")
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key; allowed {', '.join(TOP_KEYS)}")
    base = {} if base_gait is None else base_gait.__dict__
    gait = from_mapping(GaitConfig, {**base, **(data.get("gait") or {})}, prefix="gait.")
    start = data.get("start")
    if not isinstance(start, dict) or set(start) != {"left", "right"}:
        raise FootstepError('start: expected {"left": [x, y, yaw], "right": [x, y, yaw]}')
    steps = data.get("footsteps")
    if not isinstance(steps, list):
        raise FootstepError("footsteps: expected a list of footstep objects")
    return FootstepFile(
        gait,
        _pose(start["left"], "left"),
        _pose(start["right"], "right"),
        [_step(s, i) for i, s in enumerate(steps)],
    )


def load_footstep_file(path: str | Path, base_gait: GaitConfig | None = None) -> FootstepFile:
    """Read and validate a JSON footstep file."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"--json: file not found: {path}") from exc
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from exc
    return parse_footstep_file(data, base_gait)


def footsteps_to_json(
    gait: GaitConfig, left: Footstep, right: Footstep, steps: list[Footstep]
) -> dict:
    """The inverse of `parse_footstep_file` (for writing example files)."""
    return {
        "gait": {k: getattr(gait, k) for k in gait.__dataclass_fields__},
        "start": {"left": [left.x, left.y, left.yaw], "right": [right.x, right.y, right.yaw]},
        "footsteps": [{"foot": s.side, "x": s.x, "y": s.y, "yaw": s.yaw} for s in steps],
    }
