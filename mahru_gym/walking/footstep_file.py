"""The JSON footstep file of `python -m mahru_gym.walking --json FILE`.

    {"gait": {...GaitConfig keys...},
     "start": {"left": [x, y, yaw], "right": [x, y, yaw]},
     "footsteps": [{"foot": "right", "x": 0.2, "y": -0.09, "yaw": 0.0}, ...]}

`footsteps` are the successive landing poses [m, rad]; the first single support is on the foot
that does not move first; the last footstep closes the walk; the initial ZMP and CoM are at the
midpoint of the start feet, at rest; the final ZMP at the midpoint of the last two feet.
`gait` is optional; if given it must be an object (`null`, numbers, strings and lists are
errors). Numbers must be finite and fit a float (an integer literal of hundreds of digits is an
error). The file must be UTF-8 text.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mahru_gym.config import from_mapping, short_repr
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
    if not isinstance(value, bool) and isinstance(value, (int, float)):
        try:
            out = float(value)
        except OverflowError:  # an int literal too large for a float
            out = math.inf
        if math.isfinite(out):
            return out
    raise FootstepError(f"{where}: expected a finite number, got {short_repr(value)}")


def _pose(value: Any, side: str) -> Footstep:
    where = f"start.{side}"
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise FootstepError(f"{where}: expected [x, y, yaw], got {short_repr(value)}")
    x, y, yaw = (_number(v, f"{where}[{i}]") for i, v in enumerate(value))
    return Footstep(side, x, y, yaw)  # type: ignore[arg-type]


def _step(value: Any, i: int) -> Footstep:
    where = f"footsteps[{i}]"
    if not isinstance(value, dict):
        raise FootstepError(f"{where}: expected an object with keys foot, x, y, yaw")
    unknown = sorted(set(value) - set(STEP_KEYS), key=str)
    if unknown:
        raise FootstepError(f"{where}.{unknown[0]}: unknown key; allowed {', '.join(STEP_KEYS)}")
    for key in ("foot", "x", "y", "yaw"):
        if key not in value:
            raise FootstepError(f"{where}.{key}: missing")
    if value["foot"] not in ("left", "right"):
        got = short_repr(value["foot"])
        raise FootstepError(f"{where}.foot: expected 'left' or 'right', got {got}")
    nums = {k: _number(value[k], f"{where}.{k}") for k in ("x", "y", "yaw")}
    z = _number(value.get("z", 0.0), f"{where}.z")
    return Footstep(value["foot"], nums["x"], nums["y"], nums["yaw"], z)


def parse_footstep_file(data: Any, base_gait: GaitConfig | None = None) -> FootstepFile:
    """Validate a decoded JSON document (see module doc); errors name the offending field."""
    if not isinstance(data, dict):
        raise ConfigError("top level: expected a JSON object with keys gait, start, footsteps")
    unknown = sorted(set(data) - set(TOP_KEYS), key=str)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key; allowed {', '.join(TOP_KEYS)}")
    gait_data = data.get("gait", {})
    if not isinstance(gait_data, Mapping):
        raise ConfigError(
            "gait: expected an object of GaitConfig keys (leave it out for the defaults), "
            f"got {'null' if gait_data is None else short_repr(gait_data)}"
        )
    base = {} if base_gait is None else base_gait.__dict__
    gait = from_mapping(GaitConfig, {**base, **gait_data}, prefix="gait.")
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


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs: list) -> dict:
    """A JSON object with each key once (Python's json keeps the last of two silently)."""
    out = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def load_footstep_file(path: str | Path, base_gait: GaitConfig | None = None) -> FootstepFile:
    """Read and validate a UTF-8 JSON footstep file.

    Raises:
        ConfigError: if the file is missing, a directory, unreadable, not UTF-8 or not valid JSON,
            or a key is unknown or out of range (one line, naming the file or the field).
        FootstepError: if a footstep or the start is malformed.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise ConfigError(f"--json: file not found: {path}") from exc
    except IsADirectoryError as exc:
        raise ConfigError(f"--json: {path} is a directory, expected a JSON file") from exc
    except OSError as exc:
        raise ConfigError(f"--json: cannot read {path} ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"--json: {path} is not UTF-8 text (byte {exc.start})") from exc
    try:
        data = json.loads(text, object_pairs_hook=_unique_keys)
    except _DuplicateKey as exc:
        raise ConfigError(f"{path}: key {exc.args[0]!r} is given twice in one object") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}: not valid JSON ({exc})") from exc
    except RecursionError as exc:
        raise ConfigError(f"{path}: not valid JSON (nested too deeply)") from exc
    except ValueError as exc:  # an integer literal over Python's str-conversion digit limit
        raise ConfigError(f"{path}: not valid JSON ({str(exc).split(':')[0]})") from exc
    return parse_footstep_file(data, base_gait)


def footsteps_to_json(
    gait: GaitConfig, left: Footstep, right: Footstep, steps: list[Footstep]
) -> dict:
    """The inverse of `parse_footstep_file` (for writing example files); a step's `z` is
    written where it is not 0 (the parser's default), so a walk with step heights survives the
    round trip."""

    def step(s: Footstep) -> dict:
        out = {"foot": s.side, "x": s.x, "y": s.y, "yaw": s.yaw}
        return {**out, "z": s.z} if s.z != 0.0 else out

    return {
        "gait": {k: getattr(gait, k) for k in gait.__dataclass_fields__},
        "start": {"left": [left.x, left.y, left.yaw], "right": [right.x, right.y, right.yaw]},
        "footsteps": [step(s) for s in steps],
    }
