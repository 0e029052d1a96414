"""Dotted-key overrides (`sdf.init_radius=0.3`): parsing, flattening, applying to a model.

One parser for every `--set` / `--scene-set` / matrix override: `parse_override_args` splits
"key=value"; `parse_value` reads the value as a YAML scalar unless the field takes a string as
such. `apply_overrides` sets the keys on a copy of a config and validates the whole of it, so an
unknown key or a wrong type is a `ConfigError` naming the key (with a did-you-mean), never a
silently ignored setting.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from schema.problems import Problem, join_path, problems
from schema.suggest import did_you_mean
from schema.types import accepts_str, is_model, unwrap

__all__ = [
    "ConfigError",
    "parse_override_args",
    "parse_value",
    "flatten",
    "unflatten",
    "apply_overrides",
    "field_type",
    "all_keys",
    "field_help",
    "config_message",
]

M = TypeVar("M", bound=BaseModel)

# YAML 1.1 reads 1e-4 (an exponent without a dot) as a string; an override means the number
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


class ConfigError(ValueError):
    """A user error in a configuration: names the key, the bad value and the fix."""


def parse_override_args(
    items: Iterable[str],
    error: type[ValueError] = ConfigError,
    example: str = "sdf.init_radius=0.3",
) -> dict[str, str]:
    """["a.b=1", "c=x"] -> {"a.b": "1", "c": "x"}; raises `error` on an item without '='."""
    out: dict[str, str] = {}
    for item in items:
        if "=" not in str(item):
            raise error(f"override {item!r} needs the form key=value, e.g. {example}")
        key, value = str(item).split("=", 1)
        out[key.strip()] = value.strip()
    return out


def parse_value(text: str, keep_str: bool = False) -> Any:
    """An override string as a value: a YAML scalar or list ("[1, 2]", "true", "null"), with
    1e-4 read as a number; kept as typed where the field takes the string itself (`keep_str`)."""
    if keep_str:
        return text
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if isinstance(value, str) and _NUMBER.fullmatch(value):
        return float(value)
    return value


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"a": {"b": 1}, "c.d": 2} -> {"a.b": 1, "c.d": 2}; an empty mapping sets nothing."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """{"a.b": 1, "c": 2} -> {"a": {"b": 1}, "c": 2}; raises ConfigError where a key is both a
    value and a section ("a=1" and "a.b=2")."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        _set(out, str(key).split("."), value, str(key))
    return out


def _set(tree: dict[str, Any], parts: list[str], value: Any, key: str) -> None:
    node = tree
    for i, part in enumerate(parts[:-1]):
        sub = node.setdefault(part, {})
        if not isinstance(sub, dict):
            section = ".".join(parts[: i + 1])
            raise ConfigError(f"{key}: {section} is not a config section")
        node = sub
    node[parts[-1]] = value


def field_type(model: type[BaseModel], key: str) -> Any:
    """The annotation of a dotted key of a model (None if there is no such key)."""
    tp: Any = model
    for part in key.split("."):
        bare, _ = unwrap(tp)
        if not is_model(bare) or part not in bare.model_fields:
            return None
        tp = bare.model_fields[part].annotation
    return tp


def all_keys(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every dotted leaf key of a model (sections opened)."""
    out: list[str] = []
    for name, f in model.model_fields.items():
        bare, _ = unwrap(f.annotation)
        if is_model(bare):
            out += all_keys(bare, f"{prefix}{name}.")
        else:
            out.append(prefix + name)
    return out


def field_help(model: type[BaseModel], prefix: str = "") -> dict[str, str]:
    """Dotted leaf key -> help text (its Field description), sections opened."""
    out: dict[str, str] = {}
    for name, f in model.model_fields.items():
        bare, _ = unwrap(f.annotation)
        if is_model(bare):
            out.update(field_help(bare, f"{prefix}{name}."))
        else:
            out[prefix + name] = f.description or ""
    return out


def _values(model: BaseModel) -> dict[str, Any]:
    """The field values as nested dicts (sections opened), tuples kept."""
    return {
        name: _values(v) if isinstance(v, BaseModel) else v
        for name in type(model).model_fields
        for v in [getattr(model, name)]
    }


def apply_overrides(model: M, overrides: Mapping[str, Any] | Iterable[str] | None) -> M:
    """A copy of `model` with dotted-key overrides, validated as a whole.

    `overrides` is a mapping {"a.b": value} (string values are parsed by `parse_value`; a
    nested mapping sets the keys of a section) or a list of "a.b=value" strings. Raises
    ConfigError naming every unknown key (with a did-you-mean) and every bad value.
    """
    if overrides is None:
        return model
    if not isinstance(overrides, Mapping):
        overrides = parse_override_args(overrides)
    cls = type(model)
    data = _values(model)
    for key, value in flatten(overrides).items():
        if isinstance(value, str):
            tp = field_type(cls, key)
            value = parse_value(value, keep_str=tp is not None and accepts_str(tp))
        _set(data, str(key).split("."), value, str(key))
    try:
        return cls.model_validate(data)
    except ValidationError as e:
        raise ConfigError(config_message(problems(e, cls, data), cls)) from None


def config_message(found: list[Problem], root: type[BaseModel]) -> str:
    """The problems of a config in one line, each naming its dotted key."""
    return "; ".join(_config_line(p, root) for p in found)


def _config_line(p: Problem, root: type[BaseModel]) -> str:
    if p.kind == "unknown":
        parent = p.path.rsplit(".", 1)[0] if "." in p.path else ""
        section = field_type(root, parent) if parent else root
        bare, _ = unwrap(section)
        prefix = f"{parent}." if parent else ""
        choices = [prefix + k for k in all_keys(bare)] + [prefix + n for n in bare.model_fields]
        keys = [join_path(p.path, k) for k in flatten(p.value)] if isinstance(p.value, dict) else []
        key = keys[0] if len(keys) == 1 else p.path
        return f"unknown config key {key!r}.{did_you_mean(key, choices)}"
    if p.kind == "mapping" and is_model(p.node):
        return f"{p.path}: is a section; set its keys, e.g. {p.path}.<key>=…"
    if p.kind == "bound":
        return f"{p.path} {p.detail}, got {p.value!r}"
    if p.kind == "message" and (not p.path or is_model(p.node)):
        return p.detail  # a rule across fields names its keys itself
    if p.kind == "message":
        return f"{p.path} {p.detail}, got {p.value!r}"
    return str(p)
