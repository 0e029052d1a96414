"""Strict configuration helpers for frozen dataclass configs.

Every config in surfbench is a tree of frozen dataclasses whose fields are declared with
`knob(default, "one-line help")`. Overrides are dotted keys (`sdf.gradient=numerical`) applied by
`apply_overrides`, which rejects unknown keys (with a did-you-mean) and wrong types at once —
never a `cfg.get(key, default)` that swallows a typo.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any, Literal, Union, get_args, get_origin

import yaml

__all__ = [
    "ConfigError",
    "knob",
    "apply_overrides",
    "parse_override_args",
    "to_dict",
    "from_dict",
    "config_hash",
    "identity_dict",
    "field_help",
    "all_keys",
]


class ConfigError(ValueError):
    """A user error in a configuration: names the key, the bad value and the fix."""


_NO_NEUTRAL = object()


def knob(default: Any, help: str, *, neutral: Any = _NO_NEUTRAL) -> Any:  # noqa: A002
    """A dataclass field with a default and a one-line help text (shown in --help and legends).

    `neutral`: for a knob added after runs were made, the value that reproduces the behaviour
    from before it existed. A field at its neutral value is left out of `config_hash`, so adding
    the knob keeps the ids of earlier runs (and their checkpoints) valid; any other value, the
    default included, changes the hash as usual."""
    if isinstance(default, (list, dict, set)):
        raise TypeError("mutable defaults are not allowed in frozen configs; use a tuple")
    meta = {"help": help}
    if neutral is not _NO_NEUTRAL:
        meta["neutral"] = neutral
    if dataclasses.is_dataclass(default) and not isinstance(default, type):
        return dataclasses.field(default_factory=lambda: default, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_help(cfg_cls: type) -> dict[str, str]:
    """Dotted key -> help text for every leaf field of a config class."""
    out: dict[str, str] = {}
    hints = typing.get_type_hints(cfg_cls)
    for f in dataclasses.fields(cfg_cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            for k, v in field_help(tp).items():
                out[f"{f.name}.{k}"] = v
        else:
            out[f.name] = f.metadata.get("help", "")
    return out


def all_keys(cfg_cls: type) -> list[str]:
    """Every dotted leaf key of a config class."""
    return list(field_help(cfg_cls))


def _did_you_mean(key: str, choices: Iterable[str]) -> str:
    close = difflib.get_close_matches(key, list(choices), n=3, cutoff=0.5)
    return f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def _coerce(value: Any, tp: Any, key: str) -> Any:
    """Convert `value` (a Python value or an override string) to the field type `tp`, or raise."""
    origin = get_origin(tp)
    if isinstance(value, str) and tp is not str and origin is not Literal:
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError:
            parsed = value
        if not (isinstance(parsed, str) and _is_str_type(tp)):
            value = parsed
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            hint = _did_you_mean(str(value), map(str, allowed))
            raise ConfigError(f"{key}: {value!r} is not one of {list(allowed)}.{hint}")
        return value
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, key)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(f"{key}: {value!r} fits none of {tp}")
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], key) for v in value)
        if len(args) != len(value):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, key) for v, a in zip(value, args))
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{key}: expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, str):  # YAML 1.1 reads "1e-4" (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    if tp is Any:
        return value
    raise ConfigError(f"{key}: unsupported field type {tp}")


def _is_str_type(tp: Any) -> bool:
    if tp is str:
        return True
    if get_origin(tp) in (Union, types.UnionType):
        return str in get_args(tp)
    return False


def _set(cfg: Any, parts: list[str], value: Any, full_key: str) -> Any:
    if not dataclasses.is_dataclass(cfg):
        raise ConfigError(f"{full_key}: {'.'.join(parts)} is not a config section")
    names = {f.name: f for f in dataclasses.fields(cfg)}
    head = parts[0]
    if head not in names:
        prefix = full_key[: len(full_key) - len(".".join(parts))]
        choices = dict.fromkeys(
            [prefix + k for k in all_keys(type(cfg))] + [prefix + n for n in names]
        )
        raise ConfigError(f"unknown config key {full_key!r}.{_did_you_mean(full_key, choices)}")
    tp = typing.get_type_hints(type(cfg))[head]
    if len(parts) == 1:
        if dataclasses.is_dataclass(tp):
            if not isinstance(value, Mapping):
                raise ConfigError(
                    f"{full_key}: is a section; set its keys, e.g. {full_key}.<key>=…"
                )
            new = getattr(cfg, head)
            for k, v in value.items():
                new = _set(new, [str(k)], v, f"{full_key}.{k}")
            return dataclasses.replace(cfg, **{head: new})
        return dataclasses.replace(cfg, **{head: _coerce(value, tp, full_key)})
    return dataclasses.replace(cfg, **{head: _set(getattr(cfg, head), parts[1:], value, full_key)})


def apply_overrides(cfg: Any, overrides: Mapping[str, Any] | Iterable[str] | None) -> Any:
    """Return a copy of `cfg` with dotted-key overrides applied.

    `overrides` is a mapping {"a.b": value} (values may be strings, parsed as YAML scalars) or a
    list of "a.b=value" strings. Raises ConfigError naming the key on an unknown key or bad type.
    """
    if overrides is None:
        return cfg
    if not isinstance(overrides, Mapping):
        overrides = parse_override_args(overrides)
    for key, value in overrides.items():
        cfg = _set(cfg, str(key).split("."), value, str(key))
    return cfg


def parse_override_args(items: Iterable[str]) -> dict[str, str]:
    """["a.b=1", "c=x"] -> {"a.b": "1", "c": "x"}; raises ConfigError on a missing '='."""
    out: dict[str, str] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(
                f"override {item!r} needs the form key=value, e.g. sdf.gradient=analytic"
            )
        k, v = item.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def to_dict(cfg: Any, *, drop_neutral: bool = False) -> dict[str, Any]:
    """Nested plain dict (tuples become lists) — YAML/JSON friendly. `drop_neutral` leaves out
    the fields at their neutral value (see `knob`)."""

    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {
                f.name: conv(getattr(v, f.name))
                for f in dataclasses.fields(v)
                if not (
                    drop_neutral
                    and "neutral" in f.metadata
                    and getattr(v, f.name) == f.metadata["neutral"]
                )
            }
        if isinstance(v, tuple):
            return [conv(x) for x in v]
        return v

    return conv(cfg)


def from_dict(cfg_cls: type, data: Mapping[str, Any]) -> Any:
    """Build a config from a (possibly partial) nested dict, strictly."""
    flat: dict[str, Any] = {}

    def walk(prefix: str, d: Mapping[str, Any]) -> None:
        for k, v in d.items():
            key = f"{prefix}{k}"
            if isinstance(v, Mapping):
                walk(key + ".", v)
            else:
                flat[key] = v

    walk("", data)
    return apply_overrides(cfg_cls(), flat)


def identity_dict(cfg: Any) -> dict[str, Any]:
    """`to_dict(cfg)` without the fields at their neutral value (see `knob`): what a run's
    identity depends on."""
    return to_dict(cfg, drop_neutral=True)


def config_hash(cfg: Any, *extra: Any) -> str:
    """A short stable hash of a resolved config (plus extra keys such as scene and seed).

    A dataclass config is hashed by `identity_dict` (fields at their neutral value left out)."""
    body = identity_dict(cfg) if dataclasses.is_dataclass(cfg) else to_dict(cfg)
    payload = json.dumps([body, *extra], sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]
