"""Filling frozen dataclasses on hot paths (env step, control tick, reference sample)."""

from __future__ import annotations

from typing import Any, TypeVar

T = TypeVar("T")


def filled(cls: type[T], **fields: Any) -> T:
    """An instance of the frozen dataclass `cls` with `fields` set, without its `__init__`
    (which sets each field through `object.__setattr__`: microseconds per record). The caller
    passes every field; nothing is validated or defaulted."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj
