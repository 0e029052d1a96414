"""Plain dicts of configs, their identity and hash, and the one neutral-value mechanism.

`to_dict` gives the nested plain dict a run writes as config.yaml. `identity_dict` is the same
without the fields at their `Neutral` value: what a run id, a checkpoint key or a cache key
depends on. A knob added after runs were made declares as neutral the value that reproduces the
behaviour from before it existed, so adding it keeps the ids and keys made before valid; any
other value, the default included, changes them as usual. It works the same for a `StrictModel`
(recon's config) and a plain dataclass (the MVS settings behind the prior cache key).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import typing
from collections.abc import Mapping
from functools import cache
from typing import Any, TypeVar

from pydantic import BaseModel

from schema.model import Neutral
from schema.overrides import apply_overrides, flatten

__all__ = ["to_dict", "from_dict", "identity_dict", "config_hash", "neutral_values"]

M = TypeVar("M", bound=BaseModel)


@cache
def neutral_values(cls: type) -> dict[str, Any]:
    """{field: neutral value} of a model or dataclass, for the fields declared with Neutral."""
    if isinstance(cls, type) and issubclass(cls, BaseModel):
        metas = {name: f.metadata for name, f in cls.model_fields.items()}
    elif dataclasses.is_dataclass(cls):
        hints = typing.get_type_hints(cls, include_extras=True)
        metas = {
            f.name: getattr(hints[f.name], "__metadata__", ()) for f in dataclasses.fields(cls)
        }
    else:
        return {}
    return {name: m.value for name, meta in metas.items() for m in meta if isinstance(m, Neutral)}


def _field_names(obj: Any) -> list[str]:
    if isinstance(obj, BaseModel):
        return list(type(obj).model_fields)
    return [f.name for f in dataclasses.fields(obj)]


def _is_record(obj: Any) -> bool:
    return isinstance(obj, BaseModel) or (
        dataclasses.is_dataclass(obj) and not isinstance(obj, type)
    )


def to_dict(obj: Any, *, drop_neutral: bool = False) -> Any:
    """A nested plain dict (tuples become lists): YAML / JSON friendly. `drop_neutral` leaves
    out the fields at their Neutral value."""
    if _is_record(obj):
        neutral = neutral_values(type(obj)) if drop_neutral else {}
        out = {}
        for name in _field_names(obj):
            value = getattr(obj, name)
            if name in neutral and neutral[name] == value:
                continue
            out[name] = to_dict(value, drop_neutral=drop_neutral)
        return out
    if isinstance(obj, (tuple, list)):
        return [to_dict(v, drop_neutral=drop_neutral) for v in obj]
    if isinstance(obj, Mapping):
        return {k: to_dict(v, drop_neutral=drop_neutral) for k, v in obj.items()}
    return obj


def identity_dict(obj: Any) -> Any:
    """`to_dict(obj)` without the fields at their neutral value: what an identity depends on."""
    return to_dict(obj, drop_neutral=True)


def from_dict(cls: type[M], data: Mapping[str, Any]) -> M:
    """A config from a (possibly partial) nested dict, strictly (defaults fill the rest)."""
    return apply_overrides(cls(), flatten(data))


def config_hash(cfg: Any, *extra: Any) -> str:
    """16 hex digits: sha256 of the JSON of `identity_dict(cfg)` (a plain mapping as it is) and
    the `extra` keys (scene, seed, ...). Run ids and checkpoints depend on it: do not change."""
    body = identity_dict(cfg) if _is_record(cfg) else to_dict(cfg)
    payload = json.dumps([body, *extra], sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]
