"""Typed configuration: YAML mappings validated into frozen dataclasses.

Every config object in carbot is a dataclass whose fields carry their own
checks (`setting(...)`). `load(cls, data, source)` walks the mapping, rejects
unknown keys, wrong types and out-of-range values with one `ConfigError` that
names the file, the key path and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml

from carbot.errors import UserError

T = TypeVar("T")


class ConfigError(UserError):
    """A configuration value is wrong; the message says where and what was expected."""

    def __init__(self, source: str, key: str, message: str):
        self.source = source
        self.key = key
        self.message = message
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {message}")


def setting(default: Any = dataclasses.MISSING, *, doc: str = "", minimum: float | None = None,
            maximum: float | None = None, above: float | None = None,
            default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with a docstring and an optional range.

    `minimum`/`maximum` are inclusive bounds, `above` an exclusive lower bound.
    """
    meta = {"doc": doc, "minimum": minimum, "maximum": maximum, "above": above}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file; a missing file or bad syntax is a ConfigError naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read file ({exc.strerror or exc})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(str(path), "", f"invalid YAML{line}: {problem}") from None


def load_file(cls: type[T], path: str | Path) -> T:
    """Read a YAML file and validate it into `cls`."""
    data = read_yaml(path)
    return load(cls, {} if data is None else data, source=str(path))


def load(cls: type[T], data: Any, source: str = "<config>", key: str = "") -> T:
    """Validate a parsed YAML value into the dataclass `cls`."""
    return _convert(cls, data, source, key)


def _convert(tp: Any, value: Any, source: str, key: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return _convert_dataclass(tp, value, source, key)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        others = [a for a in args if a is not type(None)]
        if len(others) == 1:
            return _convert(others[0], value, source, key)
        errors = []
        for option in others:
            try:
                return _convert(option, value, source, key)
            except ConfigError as exc:
                errors.append(exc.message)
        raise ConfigError(source, key, " or ".join(dict.fromkeys(errors)))
    if origin is Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ConfigError(source, key, f"expected one of {choices}, got {value!r}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, key, f"expected a list, got {_describe(value)}")
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise ConfigError(source, key, f"expected a list of {len(args)} items, got {len(value)}")
            items = [_convert(a, v, source, f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value))]
        else:
            item_type = args[0] if args else Any
            items = [_convert(item_type, v, source, f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, key, f"expected true or false, got {_describe(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, key, f"expected an integer, got {_describe(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, key, f"expected a number, got {_describe(value)}")
        if not math.isfinite(value):
            raise ConfigError(source, key, f"expected a finite number, got {value}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, key, f"expected a string, got {_describe(value)}")
        return value
    raise TypeError(f"unsupported config type {tp!r}")  # a programming error, not a user error


def _convert_dataclass(cls: Any, value: Any, source: str, key: str) -> Any:
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ConfigError(source, key or "(top level)", f"expected a mapping, got {_describe(value)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in value if k not in fields]
    if unknown:
        where = _join(key, str(unknown[0]))
        known = ", ".join(fields)
        raise ConfigError(source, where, f"unknown key (known keys here: {known})")
    kwargs = {}
    for name, f in fields.items():
        where = _join(key, name)
        if name not in value:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(source, where, "missing required key")
            continue
        converted = _convert(hints[name], value[name], source, where)
        _check_range(f, converted, source, where)
        kwargs[name] = converted
    try:
        return cls(**kwargs)
    except ValueError as exc:  # cross-field checks in __post_init__
        raise ConfigError(source, key or "(top level)", str(exc)) from None


def _check_range(f: dataclasses.Field, value: Any, source: str, key: str) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return
    lo, hi, above = f.metadata.get("minimum"), f.metadata.get("maximum"), f.metadata.get("above")
    if lo is not None and value < lo:
        raise ConfigError(source, key, f"expected a value >= {lo}, got {value}")
    if hi is not None and value > hi:
        raise ConfigError(source, key, f"expected a value <= {hi}, got {value}")
    if above is not None and value <= above:
        raise ConfigError(source, key, f"expected a value > {above}, got {value}")


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _describe(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    return f"{type(value).__name__} {value!r}"

