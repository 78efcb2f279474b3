"""Typed, strictly validated configuration.

Every concern has one frozen dataclass whose fields carry their allowed range and unit in the
field metadata. `from_mapping` builds an instance from a (YAML/JSON) mapping: unknown keys, wrong
types and out-of-range values raise `ConfigError` naming the key and what is allowed. Defaults live
in the dataclasses; the YAML files in the repository's `configs/` folder spell the same values out
for users to copy and edit (a test keeps them equal).
"""

from __future__ import annotations

import dataclasses
import io
import math
import numbers
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from mahru_gym.errors import ConfigError

T = TypeVar("T")


def spec(default: Any, lo: float, hi: float, unit: str, doc: str, *, open_lo: bool = False) -> Any:
    """A dataclass field with an allowed closed range `[lo, hi]` (or `(lo, hi]` if `open_lo`)."""
    return dataclasses.field(
        default=default, metadata={"range": (lo, hi), "open_lo": open_lo, "unit": unit, "doc": doc}
    )


def _range_text(meta: Mapping[str, Any]) -> str:
    lo, hi = meta["range"]
    left = "(" if meta.get("open_lo") else "["
    return f"{left}{lo}, {hi}] {meta['unit']}".rstrip()


def short_repr(value: Any, limit: int = 40) -> str:
    """`repr(value)` shortened to about `limit` characters (error messages stay one short line)."""
    try:
        text = repr(value)
    except ValueError:  # an int over Python's str-conversion digit limit
        return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    if len(text) <= limit:
        return text
    return f"{text[: limit // 2]}...{text[-8:]} ({len(text)} characters)"


def is_real(value: Any) -> bool:
    """A real number, Python's or NumPy's, not a bool (NumPy's bool is no `numbers.Real`)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _real_scalar(x: Any) -> bool:
    """`is_real`, or a 0-d array or tensor of a real dtype (not a bool's)."""
    if is_real(x):
        return True
    try:
        return np.asarray(x).dtype.kind in "fiu"
    except (TypeError, ValueError):
        return False


def real_array(value: Any, copy: bool = False) -> np.ndarray | None:
    """`value` as a float64 array where it holds real numbers only, else None. Taken: Python's
    and NumPy's ints and floats, 0-d arrays, and arrays (or array-likes such as tensors, and
    lists of any of these) of them. Refused: booleans (also a bool among numbers in a list,
    which NumPy turns into 1 or 0), complex numbers, strings and other objects. `copy`: a new
    array even where `value` is a float64 array already."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind == "O" or isinstance(value, (list, tuple)):
            if not all(_real_scalar(x) for x in np.asarray(value, dtype=object).ravel()):
                return None
        elif raw.dtype.kind not in "fiu":
            return None
        return raw.astype(np.float64, copy=copy)
    except (TypeError, ValueError, OverflowError):
        return None


def is_integer(value: Any) -> bool:
    """An integer, Python's or NumPy's, not a bool (NumPy's bool is no `numbers.Integral`)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def finite_float(value: Any) -> float | None:
    """A real number (`is_real`) as a finite float; None for anything else: not a number, a
    bool, NaN, an infinity, an integer beyond a float (10**400)."""
    if not is_real(value):
        return None
    try:
        x = float(value)
    except (OverflowError, ValueError):
        return None
    return x if math.isfinite(x) else None


def check_optional_type(value: Any, cls: type, name: str, error: type = ConfigError) -> None:
    """Raise `error` naming `name` unless `value` is None or a `cls`."""
    if value is not None and not isinstance(value, cls):
        raise error(
            f"{name}: expected a {cls.__name__} or None, got {type(value).__name__} "
            f"{short_repr(value)}"
        )


def _finite(value: int | float) -> bool:
    return isinstance(value, int) or math.isfinite(value)  # ints are exact (no float overflow)


def int_as_float(key: str, value: int, meta: Mapping[str, Any]) -> float:
    """An integer (a YAML `1`) for a ranged float field; `ConfigError` naming `key` and the
    field's range (`meta`, a `spec` field's metadata) for one beyond a float (10**400)."""
    try:
        return float(value)
    except OverflowError:
        raise ConfigError(
            f"{key} = {short_repr(value)} is out of range; allowed {_range_text(meta)}"
        ) from None


def validate(obj: Any, prefix: str = "") -> None:
    """Check every ranged field of a config dataclass; raise `ConfigError` if one is off. A
    ranged field whose default is None is optional: None passes."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        meta = f.metadata
        if "range" not in meta or (value is None and f.default is None):
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(
                f"{key}: expected a number in {_range_text(meta)}, got {short_repr(value)}"
            )
        if (
            isinstance(f.default, int)
            and not isinstance(f.default, bool)
            and not isinstance(value, int)
        ):
            raise ConfigError(
                f"{key}: expected an integer in {_range_text(meta)}, got {short_repr(value)}"
            )
        lo, hi = meta["range"]
        bad_lo = value <= lo if meta.get("open_lo") else value < lo
        if not _finite(value) or bad_lo or value > hi:
            raise ConfigError(
                f"{key} = {short_repr(value)} is out of range; allowed {_range_text(meta)}"
            )


def from_mapping(cls: type[T], data: Mapping[str, Any] | None, prefix: str = "") -> T:
    """Build config `cls` from `data`, keys not given take their default. Strict: see module doc."""
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"{prefix.rstrip('.') or cls.__name__}: expected a mapping, got {short_repr(data)}"
        )
    names = {f.name: f for f in dataclasses.fields(cls)}
    allowed = f"allowed keys are {', '.join(sorted(names))}"
    for key in data:
        if not isinstance(key, str):
            raise ConfigError(f"{prefix}{short_repr(key)}: unknown key (not a string); {allowed}")
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key; {allowed}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        f = names[name]
        if dataclasses.is_dataclass(f.type) or (
            isinstance(f.default_factory, type) and dataclasses.is_dataclass(f.default_factory)
        ):
            sub = f.default_factory if isinstance(f.default_factory, type) else f.type
            kwargs[name] = from_mapping(sub, value, prefix=f"{prefix}{name}.")
        elif "range" in f.metadata and isinstance(value, int) and not isinstance(value, bool):
            is_float = isinstance(f.default, float)
            kwargs[name] = int_as_float(f"{prefix}{name}", value, f.metadata) if is_float else value
        else:
            kwargs[name] = value
    try:
        obj = cls(**kwargs)  # configs with a __post_init__ validate themselves (no prefix)
    except ConfigError as exc:
        raise ConfigError(f"{prefix}{exc}") from None
    validate(obj, prefix)
    return obj


class YamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2's floats, booleans and integers: YAML 1.1 (PyYAML)
    reads `1e-5`, a number without a dot, as the string "1e-5", so `learning_rate: 1e-5` failed
    as a string; it reads `yes`, `no`, `on`, `off`, `y` and `n` as booleans and `1:30` as the
    base-60 number 90, so `--set env_kwargs.episode_s=1:30` walked 90 s and `--set
    stabilized=yes` trained on the stabilizer. Here only `true` and `false` are booleans and
    base-60 numbers are strings (which the typed configs refuse by name). A key given twice in
    one mapping is an error (PyYAML keeps the last one silently)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:  # its own keys (a `<<` merge may be overridden)
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=deep)
                try:
                    repeated = key in seen
                except TypeError:  # unhashable: the base class says so
                    continue
                if repeated:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} is given twice", key_node.start_mark
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1's booleans, integers and floats out (the last for its base-60 form); YAML 1.2's in
_REPLACED = {"tag:yaml.org,2002:bool", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"}
YamlLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in _REPLACED]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:int",
    re.compile(r"^(?:[-+]?[0-9][0-9_]*|0x[0-9a-fA-F_]+|0o[0-7_]+)$"),
    list("-+0123456789"),
)


def _yaml12_int(loader: YamlLoader, node) -> int:
    """YAML 1.2's integers: decimal (a leading 0 too: `017` is 17, not YAML 1.1's octal 15),
    `0x` hexadecimal and `0o` octal; `_` separators allowed, as PyYAML allows them."""
    text = loader.construct_scalar(node).replace("_", "")
    sign = -1 if text.startswith("-") else 1
    digits = text.lstrip("+-")
    if digits.startswith("0x"):
        return sign * int(digits[2:], 16)
    if digits.startswith("0o"):
        return sign * int(digits[2:], 8)
    return sign * int(digits, 10)


YamlLoader.add_constructor("tag:yaml.org,2002:int", _yaml12_int)
YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


class YamlDumper(yaml.SafeDumper):
    """PyYAML's safe dumper that quotes every string `YamlLoader` would read as another type
    (YAML 1.2's `08`, `1e5`, `0o17`) as well as those YAML 1.1 would (`yes`, `1:30`), so a file
    it writes reads back as written (the trainer's `config.yaml`, read again by `--resume`)."""


YamlDumper.yaml_implicit_resolvers = {
    first: list(YamlLoader.yaml_implicit_resolvers.get(first, []))
    + list(yaml.SafeDumper.yaml_implicit_resolvers.get(first, []))
    for first in set(YamlLoader.yaml_implicit_resolvers)
    | set(yaml.SafeDumper.yaml_implicit_resolvers)
}


def dump_yaml(data: Any) -> str:
    """`data` as YAML that `load_yaml` reads back as it is (`YamlDumper`), keys in their order."""
    return yaml.dump(data, Dumper=YamlDumper, sort_keys=False)


def yaml_value(text: str) -> Any:
    """One YAML value (a command line's `--set key=VALUE`), read as `load_yaml` reads files."""
    return yaml.load(text, Loader=YamlLoader)  # noqa: S506  (a SafeLoader subclass)


def load_yaml(path: str | Path, allow_empty: bool = True) -> dict[str, Any]:
    """Read a UTF-8 YAML file into a dict (an empty file, or one of comments only, gives `{}`,
    or with `allow_empty=False` a `ConfigError`: for the files that start a long job, where an
    empty one is more likely truncated than meant as "all the defaults").

    Raises:
        ConfigError: if the file is missing, a directory, unreadable, not UTF-8, not valid YAML
            or not a mapping at the top level (one line, naming the file).
    """
    path = Path(path)
    try:
        stream = io.StringIO(path.read_bytes().decode("utf-8"))
        stream.name = str(path)  # type: ignore[misc]  # named in YAML error marks
        data = yaml.load(stream, Loader=YamlLoader)  # noqa: S506  (a SafeLoader subclass)
    except FileNotFoundError as exc:
        raise ConfigError(f"config file not found: {path}") from exc
    except IsADirectoryError as exc:
        raise ConfigError(f"config file {path}: is a directory, expected a YAML file") from exc
    except OSError as exc:
        raise ConfigError(f"config file {path}: cannot read it ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {path}: not UTF-8 text (byte {exc.start})") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({' '.join(str(exc).split())})") from exc
    except RecursionError as exc:
        raise ConfigError(f"{path}: not valid YAML (nested too deeply)") from exc
    except ValueError as exc:  # e.g. an integer literal over Python's digit limit
        raise ConfigError(f"{path}: not valid YAML ({str(exc).split(':')[0]})") from exc
    if data is None:  # nothing, or comments only (`{}` is a mapping: all the defaults)
        if not allow_empty:
            raise ConfigError(
                f"config file {path}: empty (no key set); give the keys to change, or `{{}}` "
                "for all the defaults"
            )
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    return data


def to_dict(obj: Any) -> dict[str, Any]:
    """Plain-dict view of a config dataclass (for saving the resolved config of a run)."""
    return dataclasses.asdict(obj)
