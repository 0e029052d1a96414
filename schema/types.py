"""Reading a schema's types: Annotated metadata, optional and tagged unions, containers.

The error formatter, the override parser and the docs generator all walk the same type tree:
a model's fields, then tuples / lists (by index), mappings (by key) and tagged unions (by tag).
"""

from __future__ import annotations

import types
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic.fields import FieldInfo

__all__ = [
    "unwrap",
    "is_model",
    "union_members",
    "union_tag",
    "member_tag",
    "item_type",
    "value_type",
    "accepts_str",
    "is_tag_field",
    "field_type",
]


def unwrap(tp: Any) -> tuple[Any, list[Any]]:
    """(the bare type, its metadata) with Annotated layers and a None alternative stripped.

    FieldInfo metadata (`Annotated[float, Field(gt=0)]`) is opened into its constraints.
    """
    meta: list[Any] = []
    while True:
        if get_origin(tp) is Annotated:
            args = get_args(tp)
            for m in args[1:]:
                meta += (
                    m.metadata + ([m] if m.discriminator else [])
                    if isinstance(m, FieldInfo)
                    else [m]
                )
            tp = args[0]
            continue
        if _is_union(tp):
            rest = [a for a in get_args(tp) if a is not type(None)]
            if len(rest) == 1:
                tp = rest[0]
                continue
        return tp, meta


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (Union, types.UnionType)


def is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def union_members(tp: Any) -> tuple[type[BaseModel], ...]:
    """The models of a (tagged) union of models, or ()."""
    if not _is_union(tp):
        return ()
    args = [unwrap(a)[0] for a in get_args(tp) if a is not type(None)]
    return tuple(args) if args and all(is_model(a) for a in args) else ()


def union_tag(meta: list[Any]) -> str | None:
    """The discriminator key of a tagged union, from its Field(discriminator=...) metadata."""
    for m in meta:
        if isinstance(m, FieldInfo) and isinstance(m.discriminator, str):
            return m.discriminator
    return None


def member_tag(model: type[BaseModel], tag: str) -> Any:
    """The tag value of one member of a tagged union (`Sphere` -> 'sphere')."""
    field = model.model_fields.get(tag)
    values = get_args(field.annotation) if field is not None else ()
    return values[0] if len(values) == 1 else None


def is_tag_field(field: FieldInfo) -> bool:
    """The discriminator field of a union member: a one-value Literal kept out of repr."""
    return get_origin(field.annotation) is Literal and not field.repr


def item_type(tp: Any, index: int) -> Any:
    """The type of item `index` of a tuple / list type (None when there is no such item)."""
    args = get_args(tp)
    if get_origin(tp) is list or (len(args) == 2 and args[1] is Ellipsis):
        return args[0] if args else Any
    return args[index] if 0 <= index < len(args) else None


def value_type(tp: Any) -> Any:
    """The value type of a dict type."""
    args = get_args(tp)
    return args[1] if len(args) == 2 else Any


def accepts_str(tp: Any) -> bool:
    """Whether a string is a valid value as such (str, a Literal of strings, a union with str):
    an override string for such a field is kept as typed, not parsed as YAML."""
    bare, _ = unwrap(tp)
    if bare is str or bare is Any:
        return True
    if get_origin(bare) is Literal:
        return any(isinstance(v, str) for v in get_args(bare))
    if _is_union(bare):
        return any(accepts_str(a) for a in get_args(bare))
    return False


def field_type(field: FieldInfo) -> tuple[Any, list[Any]]:
    """(the bare type, all metadata) of a model field: pydantic keeps a field's constraints and
    markers in `field.metadata` and a tagged union's key on the field itself."""
    bare, inner = unwrap(field.annotation)
    return bare, list(field.metadata) + inner + ([field] if field.discriminator else [])
