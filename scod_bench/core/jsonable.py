"""Helpers between plain JSON values and config dataclasses."""

from __future__ import annotations

import math
import os
from typing import Any

from .errors import ConfigError


def to_jsonable(x: Any) -> Any:
    """``x`` with tuples as lists, paths as strings and infinities as strings (``"inf"``; strict
    JSON has none); dict keys and every other value are left as they are."""
    if isinstance(x, dict):
        return {k: to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, float) and math.isinf(x):
        return str(x)
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return x


def dataclass_fields(cls: type, d: dict, what: str) -> dict[str, Any]:
    """The keys of JSON object ``d`` as keyword arguments of dataclass ``cls`` (lists as tuples, ``_doc``
    dropped); an unknown key is a ``ConfigError`` naming ``what`` and the known fields."""
    known = set(cls.__dataclass_fields__)
    unknown = set(d) - known - {"_doc"}
    if unknown:
        raise ConfigError(f"{what} has no field(s) {sorted(unknown)}; fields: {sorted(known)}")
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if k != "_doc"}


def validated_dataclass(cls: type, d: dict, what: str) -> Any:
    """``cls`` built from JSON object ``d`` (``dataclass_fields``), then its ``validate()`` run (raises
    ``ConfigError``); the shared body of the spec sections' ``from_dict``."""
    obj = cls(**dataclass_fields(cls, d, what))
    obj.validate()
    return obj


def check_fraction(what: str, value: float) -> None:
    """``ConfigError`` unless ``value`` is in [0, 1]; ``what`` names the field (e.g. "object_nudge share")."""
    if not 0.0 <= value <= 1.0:
        raise ConfigError(f"{what} {value}: need a fraction in [0, 1]")


def check_positive_ranges(section: str, obj: Any, names: tuple[str, ...]) -> None:
    """``ConfigError`` unless each field ``names`` of ``obj`` is a (low, high) pair with 0 < low <= high."""
    for name in names:
        lo, hi = getattr(obj, name)
        if not 0 < lo <= hi:
            raise ConfigError(f"{section} {name} {lo, hi}: need 0 < low <= high")
