"""The strict frozen base model of every schema, the markers fields carry, and number types.

Every config, scene and matrix section is a `StrictModel`: frozen, unknown keys forbidden
(`extra="forbid"`), strict types (no "3" for an int, no 1 for a bool), and NaN / inf rejected in
every float field. Help texts go in `Field(description=...)`; markers in `Annotated[...]`:

- `Neutral(value)`: the value of a knob added after runs were made that reproduces the behaviour
  from before it existed; `identity_dict` leaves the field out there, so run ids and cache keys
  made before the knob existed stay valid (docs/ablations.md, "Runs and their ids").
- `Inline()`: the field's keys are written beside its siblings in the file (a scene object is a
  shape mapping plus a `material` key); the base model gathers them into the field.
- `Explain(text)`: every problem below the field is reported as one "text, got VALUE" at it.
- `AS_TUPLE`: a tuple field that takes a list (YAML has no tuples); its items stay strict.
"""

from __future__ import annotations

from typing import Annotated, Any, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "StrictModel",
    "Neutral",
    "Inline",
    "Explain",
    "AS_TUPLE",
    "tagged_union",
    "tag_field",
    "inline_field",
    "Positive",
    "NonNegative",
    "Unit",
    "Count",
    "NonNegativeInt",
]


class Neutral:
    """`Annotated[T, Neutral(v)]`: at value v the field is left out of a config's identity."""

    __slots__ = ("value",)

    def __init__(self, value: Any) -> None:
        self.value = value

    def __repr__(self) -> str:
        return f"Neutral({self.value!r})"


class Inline:
    """`Annotated[Model, Inline()]`: the model's keys sit in the parent mapping, not under a key."""

    def __repr__(self) -> str:
        return "Inline()"


class Explain:
    """`Annotated[T, Explain("expected ...")]`: one problem "expected ..., got VALUE" for the
    whole field instead of one per item (a list the user should rewrite as a whole)."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return f"Explain({self.text!r})"


AS_TUPLE = Field(strict=False)

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Unit = Annotated[float, Field(ge=0, le=1)]
Count = Annotated[int, Field(ge=1)]
NonNegativeInt = Annotated[int, Field(ge=0)]


class StrictModel(BaseModel):
    """Frozen, strict, no unknown keys, finite floats (see the module docstring)."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=True, allow_inf_nan=False, validate_default=False
    )

    @model_validator(mode="before")
    @classmethod
    def _gather_inline(cls, data: Any) -> Any:
        """Move the keys that are not the siblings' into the `Inline()` field."""
        inline = inline_field(cls)
        if inline is None or not isinstance(data, dict) or inline in data:
            return data
        own = {k: v for k, v in data.items() if k in cls.model_fields and k != inline}
        return {**own, inline: {k: v for k, v in data.items() if k not in own}}


_INLINE: dict[type, str | None] = {}


def inline_field(cls: type[BaseModel]) -> str | None:
    """The name of the model's `Inline()` field, or None."""
    if cls not in _INLINE:
        _INLINE[cls] = next(
            (
                n
                for n, f in cls.model_fields.items()
                if any(isinstance(m, Inline) for m in f.metadata)
            ),
            None,
        )
    return _INLINE[cls]


def tag_field(value: str, description: str) -> Any:
    """The discriminator field of one member of a tagged union (`type: sphere`): its only value
    is its default, and it stays out of repr (which keys caches, e.g. the GT's geometry key)."""
    return Field(value, repr=False, description=description)


def tagged_union(members: tuple[type[BaseModel], ...], tag: str = "type") -> Any:
    """`Annotated[Union[members], Field(discriminator=tag)]`: the member is picked by `tag`."""
    return Annotated[Union[members], Field(discriminator=tag)]  # noqa: UP007 - a runtime tuple
