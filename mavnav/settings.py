"""Typed TOML → frozen dataclass building with one clear error per bad value.

A section is a frozen dataclass; each field may carry bounds or choices through :func:`setting`.
:func:`build` walks a parsed TOML table against it and raises :class:`ConfigError` naming the
file, the dotted key, the value and what was expected. Unknown keys are errors, not ignored:
a typo must not silently fall back to a default in flight.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


class ConfigError(ValueError):
    """A configuration problem; ``str()`` is the one-line message for the user."""


def setting(default: Any, *, min: float | None = None, max: float | None = None,
            choices: tuple | None = None, unit: str = "", doc: str = "") -> Any:
    """A dataclass field with bounds (inclusive), allowed choices, a unit and a description."""
    meta = {"min": min, "max": max, "choices": choices, "unit": unit, "doc": doc}
    if isinstance(default, (list, dict, set)):
        raise TypeError("mutable defaults are not allowed in settings")
    return field(default=default, metadata=meta)


@dataclass(frozen=True, slots=True)
class _Where:
    path: Path
    key: str

    def fail(self, value: Any, expected: str) -> ConfigError:
        return ConfigError(f"{self.path}: {self.key} = {value!r}: expected {expected}")

    def child(self, name: str) -> _Where:
        return _Where(self.path, f"{self.key}.{name}" if self.key else name)


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        return f"a list of {_type_name(args[0])}" + (f" ({len(args)} items)" if args[-1] is not Ellipsis else "")
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp) if a is not type(None))
    if dataclasses.is_dataclass(tp):
        return "a table"
    return {int: "an integer", float: "a number", str: "a string", bool: "true or false"}.get(tp, str(tp))


def _convert(tp: Any, value: Any, where: _Where) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(tp) if a is not type(None)]
        for option in options:
            try:
                return _convert(option, value, where)
            except ConfigError:
                continue
        raise where.fail(value, _type_name(tp))
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise where.fail(value, "a table")
        return build(tp, value, where.path, where.key)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list):
            raise where.fail(value, _type_name(tp))
        if args[-1] is Ellipsis:
            item_types = [args[0]] * len(value)
        elif len(args) != len(value):
            raise where.fail(value, _type_name(tp))
        else:
            item_types = list(args)
        return tuple(_convert(t, v, where) for t, v in zip(item_types, value, strict=True))
    if tp is bool:
        if not isinstance(value, bool):
            raise where.fail(value, "true or false")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise where.fail(value, "an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise where.fail(value, "a number")
        if not math.isfinite(value):
            raise where.fail(value, "a finite number")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise where.fail(value, "a string")
        return value
    raise TypeError(f"unsupported setting type {tp!r}")


def _check_bounds(meta: typing.Mapping[str, Any], value: Any, where: _Where) -> None:
    items = value if isinstance(value, tuple) else (value,)
    choices, lo, hi = meta.get("choices"), meta.get("min"), meta.get("max")
    unit = f" {meta['unit']}" if meta.get("unit") else ""
    for item in items:
        if choices is not None and item not in choices:
            raise where.fail(value, "one of " + ", ".join(repr(c) for c in choices))
        if lo is not None and hi is not None and not lo <= item <= hi:
            raise where.fail(value, f"a value from {lo:g} to {hi:g}{unit}")
        if lo is not None and item < lo:
            raise where.fail(value, f"at least {lo:g}{unit}")
        if hi is not None and item > hi:
            raise where.fail(value, f"at most {hi:g}{unit}")


def build(cls: type, table: dict[str, Any], path: Path, prefix: str = "") -> Any:
    """Build dataclass ``cls`` from TOML ``table``; defaults fill keys that are absent.

    Raises
    ------
    ConfigError
        On an unknown key, a wrong type, or a value out of bounds or choices.
    """
    where = _Where(Path(path), prefix)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise where.child(key).fail(table[key], f"no such key (known here: {known})")
    values = {}
    for name, f in fields.items():
        if name not in table:
            continue
        child = where.child(name)
        value = _convert(hints[name], table[name], child)
        _check_bounds(f.metadata, value, child)
        values[name] = value
    return cls(**values)


def describe(obj: Any, prefix: str = "") -> list[str]:
    """``key = value`` lines for a built config, sections as dotted keys (for ``config check``)."""
    lines = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            lines.extend(describe(value, key + "."))
        else:
            unit = f.metadata.get("unit", "") if f.metadata else ""
            lines.append(f"{key} = {value!r}" + (f"  # {unit}" if unit else ""))
    return lines
