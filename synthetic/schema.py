"""Strict parsing of scene YAML into frozen dataclasses, with errors that name the YAML path.

Every section of a scene file is a dataclass whose fields are declared with `param(help, ...)`.
`build(cls, data, path)` checks unknown keys (with a did-you-mean), missing required keys, types
and per-field checks, and raises `SceneError` naming the YAML path (e.g. `objects[2].radius`) and
the fix. Polymorphic sections (materials, shapes, camera rigs, backgrounds) pick their class by a
`type` (or `rig`) key through `build_tagged`.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any, Literal, Union, get_args, get_origin

__all__ = [
    "SceneError",
    "param",
    "build",
    "build_tagged",
    "did_you_mean",
    "positive",
    "non_negative",
    "at_least",
    "in_range",
    "unit_interval",
]


class SceneError(ValueError):
    """A user error in a scene file or override: names the file, the YAML path and the fix."""


Check = Callable[[Any], "str | None"]


def param(help: str, default: Any = dataclasses.MISSING, check: Check | None = None) -> Any:  # noqa: A002
    """A scene field with a one-line help (shown in docs/scenes.md) and an optional check.

    `check(value)` returns None when fine, or a phrase such as "must be > 0".
    """
    meta = {"help": help, "check": check}
    return dataclasses.field(default=default, metadata=meta)


def _flat(v: Any) -> list[float]:
    if isinstance(v, tuple):
        return [x for item in v for x in _flat(item)]
    return [v]


def positive(v: Any) -> str | None:
    return None if all(x > 0 for x in _flat(v)) else "must be > 0"


def non_negative(v: Any) -> str | None:
    return None if all(x >= 0 for x in _flat(v)) else "must be >= 0"


def at_least(lo: float) -> Check:
    return lambda v: None if all(x >= lo for x in _flat(v)) else f"must be >= {lo}"


def in_range(lo: float, hi: float) -> Check:
    return lambda v: None if all(lo <= x <= hi for x in _flat(v)) else f"must be in [{lo}, {hi}]"


def unit_interval(v: Any) -> str | None:
    ok = all(0.0 <= x <= 1.0 for x in _flat(v))
    return None if ok else "must be in [0, 1] (RGB colour)"


def did_you_mean(key: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(key, choices, n=3, cutoff=0.5)
    return f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def _fail(where: str, path: str, msg: str) -> SceneError:
    return SceneError(f"{where}: {path}: {msg}")


def _coerce(value: Any, tp: Any, path: str, where: str) -> Any:
    """Convert a YAML value to the annotated type `tp` or raise SceneError naming `path`."""
    origin = get_origin(tp)
    if origin is Literal:
        allowed = list(get_args(tp))
        if value not in allowed:
            hint = did_you_mean(str(value), [str(a) for a in allowed])
            raise _fail(where, path, f"{value!r} is not one of {allowed}.{hint}")
        return value
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(get_args(tp)):
            return None
        return _coerce(value, args[0], path, where)
    if origin is tuple:
        return _coerce_tuple(value, get_args(tp), path, where)
    if tp is bool:
        if not isinstance(value, bool):
            raise _fail(where, path, f"expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(where, path, f"expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(where, path, f"expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise _fail(where, path, f"expected a string, got {value!r}")
        return value
    registry = getattr(tp, "_tagged_registry", None)
    if registry is not None:  # a polymorphic node (e.g. a Shape): its class comes from `type`
        return build_tagged(registry, value, path, where)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, path, where)
    raise TypeError(f"schema: unsupported field type {tp} at {path}")


def _coerce_tuple(value: Any, args: tuple, path: str, where: str) -> tuple:
    if not isinstance(value, (list, tuple)):
        raise _fail(where, path, f"expected a list, got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_coerce(v, args[0], f"{path}[{i}]", where) for i, v in enumerate(value))
    if len(args) != len(value):
        raise _fail(where, path, f"expected a list of {len(args)} values, got {len(value)}")
    return tuple(_coerce(v, a, f"{path}[{i}]", where) for i, (v, a) in enumerate(zip(value, args)))


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def build(cls: type, data: Any, path: str, where: str, skip: tuple[str, ...] = ()) -> Any:
    """Build dataclass `cls` from the mapping `data` found at YAML path `path` of file `where`.

    Keys in `skip` are ignored (they were consumed by the caller, e.g. a `type` tag).
    """
    if not isinstance(data, Mapping):
        raise _fail(where, path or "<top level>", f"expected a mapping, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    hints = typing.get_type_hints(cls)
    for key in data:
        if key not in fields and key not in skip:
            hint = did_you_mean(str(key), list(fields))
            allowed = ", ".join(fields)
            raise _fail(where, _join(path, str(key)), f"unknown key.{hint} Allowed: {allowed}.")
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        sub = _join(path, name)
        if name not in data:
            no_default = f.default is dataclasses.MISSING
            if no_default and f.default_factory is dataclasses.MISSING:
                raise _fail(where, sub, f"missing required key ({f.metadata.get('help', '')})")
            continue
        value = _coerce(data[name], hints[name], sub, where)
        check = f.metadata.get("check")
        problem = check(value) if check is not None and value is not None else None
        if problem:
            raise _fail(where, sub, f"{value!r} {problem}")
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except ValueError as e:  # cross-field checks in __post_init__ name the key themselves
        raise _fail(where, path or "<top level>", str(e)) from None


def build_tagged(
    registry: Mapping[str, type], data: Any, path: str, where: str, tag: str = "type"
) -> Any:
    """Build the class named by `data[tag]` in `registry` (e.g. a material of type checker)."""
    if not isinstance(data, Mapping):
        raise _fail(where, path, f"expected a mapping with a {tag!r} key, got {data!r}")
    if tag not in data:
        raise _fail(where, _join(path, tag), f"missing required key; one of {list(registry)}")
    kind = data[tag]
    if kind not in registry:
        hint = did_you_mean(str(kind), list(registry))
        raise _fail(where, _join(path, tag), f"{kind!r} is not one of {list(registry)}.{hint}")
    return build(registry[kind], data, path, where, skip=(tag,))
