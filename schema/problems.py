"""Pydantic's validation errors as this project's problems: a YAML path and a phrase each.

Pydantic locates an error by a tuple such as ('objects', 2, 'torus', 'radius'): the union tag
('torus') and inlined fields are its own bookkeeping. `problems()` walks that tuple through the
schema's types and gives the path a user wrote (`objects[2].radius`, `variants[3].overrides`,
`sdf.init_radius`) and a phrase in the project's words ("-3 must be >= 1", "unknown key. Did you
mean 'minor_radius'?"), with the allowed keys and values at hand for each caller's wording.

A validator that knows a more precise place than its own field raises `located(...)`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel, ValidationError
from pydantic_core import PydanticCustomError

from schema.model import Explain, Inline
from schema.suggest import did_you_mean
from schema.types import (
    field_type,
    is_model,
    is_tag_field,
    item_type,
    member_tag,
    union_members,
    union_tag,
    unwrap,
    value_type,
)

__all__ = ["Problem", "problems", "located", "ABSENT", "join_path", "public_keys"]


class _Absent:
    def __repr__(self) -> str:
        return "<absent>"


ABSENT: Any = _Absent()

_TYPE_WORDS = {
    "int_type": "an integer", "int_parsing": "an integer", "int_from_float": "an integer",
    "float_type": "a number", "float_parsing": "a number",
    "bool_type": "true or false", "bool_parsing": "true or false",
    "string_type": "a string",
    "tuple_type": "a list", "list_type": "a list", "set_type": "a list",
}  # fmt: skip
_MAPPING_TYPES = ("dict_type", "model_type", "model_attributes_type")
# the errors an Explain rewords: a wrong shape or value, not a validator's own message
_STRUCTURAL = {*_TYPE_WORDS, *_MAPPING_TYPES, "too_short", "too_long"}
_STRUCTURAL |= {"greater_than", "greater_than_equal", "less_than", "less_than_equal"}
_STRUCTURAL |= {"finite_number", "literal_error", "union_tag_invalid", "union_tag_not_found"}
_BOUNDS = {
    "greater_than": ">",
    "greater_than_equal": ">=",
    "less_than": "<",
    "less_than_equal": "<=",
}


@dataclass(frozen=True)
class Problem:
    """One problem at one place. `kind` is one of: unknown (key), missing (key), type, mapping,
    bound, choice, explained, message. `detail` is the kind's phrase without the value: the
    expected type ("an integer"), the rule ("must be > 0"), the allowed values, the message."""

    path: str  # "" = the document (or config) itself
    kind: str
    detail: str = ""
    value: Any = ABSENT
    key: str = ""  # unknown: the key; missing: the key
    choices: tuple[str, ...] = ()  # unknown: the allowed keys; choice: the allowed values
    parent: Any = None  # unknown: the model the key was found in
    node: Any = None  # the type at `path`

    @property
    def text(self) -> str:
        """The phrase after 'path: ' in the project's default wording."""
        v = self.value
        if self.kind == "unknown":
            allowed = ", ".join(self.choices)
            return f"unknown key.{did_you_mean(self.key, self.choices)} Allowed: {allowed}."
        if self.kind == "missing":
            return (
                f"missing required key ({self.detail})" if self.detail else "missing required key"
            )
        if self.kind == "type":
            return f"expected {self.detail}, got {v!r}{_yaml_hint(v, self.detail)}"
        if self.kind == "mapping":
            return f"expected a mapping, got {type(v).__name__} {v!r}"
        if self.kind == "bound":
            return f"{v!r} {self.detail}"
        if self.kind == "choice":
            hint = did_you_mean(str(v), map(str, self.choices))
            return f"{v!r} is not one of {list(self.choices)}.{hint}"
        if self.kind == "explained":
            return f"{self.detail}, got {v!r}"
        return self.detail

    def __str__(self) -> str:
        return f"{self.path or '<top level>'}: {self.text}"


def _yaml_hint(value: Any, expected: str) -> str:
    # YAML 1.1 reads 1e-5 (no dot) as a string: say so where a number was asked for
    if expected == "a number" and isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return f" (YAML reads {value} as a string: write it with a dot, e.g. 1.0e-5)"
    return ""


def located(loc: tuple[str | int, ...], message: str) -> PydanticCustomError:
    """An error for a validator to raise at `loc` below its own place (e.g. (1, 'id'))."""
    return PydanticCustomError("located", "{message}", {"message": message, "loc": tuple(loc)})


def join_path(path: str, step: str | int) -> str:
    if isinstance(step, int):
        return f"{path}[{step}]"
    return f"{path}.{step}" if path else str(step)


def public_keys(model: type[BaseModel]) -> tuple[str, ...]:
    """The keys a user may write for `model`: its fields (an inline field's keys instead of its
    name), without a tagged union's tag field."""
    out: list[str] = []
    for name, f in model.model_fields.items():
        bare, meta = field_type(f)
        if not any(isinstance(m, Inline) for m in meta):
            out += [] if is_tag_field(f) else [name]
        elif is_model(bare):
            out += public_keys(bare)
        else:  # a tagged union's keys: its tag, then the member's own
            out.append(union_tag(meta) or "type")
    return tuple(out)


@dataclass
class _Place:
    path: str = ""
    node: Any = None  # the bare type here
    meta: list[Any] = field(default_factory=list)
    value: Any = ABSENT  # the input here
    parent: Any = None  # the innermost model on the way
    help: str = ""
    # (path, text, value, the rest of the loc) at the outermost Explain on the way
    explain: tuple[str, str, Any, tuple] | None = None


def _step_value(value: Any, step: str | int) -> Any:
    if isinstance(value, Mapping) and step in value:
        return value[step]
    if (
        isinstance(value, (list, tuple))
        and isinstance(step, int)
        and -len(value) <= step < len(value)
    ):
        return value[step]
    return ABSENT


def _walk(root: Any, loc: tuple[str | int, ...], data: Any) -> _Place:
    """Follow `loc` through the types from `root` (and through the input `data`)."""
    here = _Place(value=data)
    here.node, here.meta = unwrap(root)
    for i, step in enumerate(loc):
        node, meta = here.node, here.meta
        members = union_members(node)
        tag = union_tag(meta)
        if members and isinstance(step, str):  # the union's bookkeeping: the member's tag
            pick = next((m for m in members if tag and member_tag(m, tag) == step), None)
            if pick is not None:
                here.node, here.meta = pick, []
                continue
        if is_model(node):
            here.parent = node
            f = node.model_fields.get(step) if isinstance(step, str) else None
            if f is None:  # an unknown key
                here.path = join_path(here.path, step)
                here.value = _step_value(here.value, step)
                here.node, here.meta = None, []
                continue
            here.node, here.meta = field_type(f)
            if any(isinstance(m, Inline) for m in here.meta):
                continue  # its keys sit beside the siblings': neither path nor value moves
            here.path = join_path(here.path, step)
            here.value = _step_value(here.value, step)
            here.help = f.description or ""
        elif get_origin(node) in (tuple, list) and isinstance(step, int):
            here.path = join_path(here.path, step)
            here.value = _step_value(here.value, step)
            here.node, here.meta = unwrap(item_type(node, step))
        elif get_origin(node) is dict:
            if step == "[key]":
                continue
            here.path = join_path(here.path, str(step))
            here.value = _step_value(here.value, step)
            here.node, here.meta = unwrap(value_type(node))
        else:
            here.path = join_path(here.path, step)
            here.value = _step_value(here.value, step)
            here.node, here.meta = None, []
        explain = next((m for m in here.meta if isinstance(m, Explain)), None)
        if explain is not None and here.explain is None:
            here.explain = (here.path, explain.text, here.value, tuple(loc[i + 1 :]))
    return here


def _bound_rule(meta: list[Any], kind: str, ctx: Mapping[str, Any]) -> str:
    """'must be > 0', or 'must be in [0, 1]' where the field has bounds on both sides."""
    lo = next(((m.gt, "(") for m in meta if isinstance(m, Gt)), None)
    lo = lo or next(((m.ge, "[") for m in meta if isinstance(m, Ge)), None)
    hi = next(((m.lt, ")") for m in meta if isinstance(m, Lt)), None)
    hi = hi or next(((m.le, "]") for m in meta if isinstance(m, Le)), None)
    if lo and hi:
        return f"must be in {lo[1]}{_num(lo[0])}, {_num(hi[0])}{hi[1]}"
    op = _BOUNDS[kind]
    limit = next(iter(ctx.values())) if ctx else "?"
    return f"must be {op} {_num(limit)}"


def _num(x: Any) -> str:
    return str(int(x)) if isinstance(x, float) and x.is_integer() else str(x)


def _one(err: Mapping[str, Any], root: Any, data: Any) -> Problem | None:
    kind, ctx = err["type"], err.get("ctx") or {}
    loc = tuple(err["loc"]) + tuple(ctx.get("loc", ()))
    value = err.get("input", ABSENT)
    if kind == "missing" and loc and isinstance(loc[-1], int):
        loc, kind = loc[:-1], "too_short"  # a fixed-length list with too few items
    here = _walk(root, loc, data)
    if here.explain is not None and kind in _STRUCTURAL:
        path, text, at, rest = here.explain
        if len(rest) == 0 or (len(rest) == 1 and isinstance(rest[0], int)):  # it or an item
            return Problem(path, "explained", text, at if at is not ABSENT else value)
    node, meta, path = here.node, here.meta, here.path
    if kind == "extra_forbidden":
        parent = here.parent
        keys = public_keys(parent) if parent is not None else ()
        return Problem(path, "unknown", value=value, key=str(loc[-1]), choices=keys, parent=parent)
    if kind == "missing":
        return Problem(path, "missing", here.help, key=str(loc[-1]), node=node)
    if kind in _TYPE_WORDS:
        return Problem(path, "type", _TYPE_WORDS[kind], value, node=node)
    if kind in _MAPPING_TYPES:
        return Problem(path, "mapping", value=value, node=node)
    if kind in ("too_short", "too_long"):
        args = get_args(node)
        if get_origin(node) is tuple and args and args[-1] is not Ellipsis:
            return Problem(path, "type", f"a list of {len(args)} values", here.value, node=node)
        length = len(value) if hasattr(value, "__len__") else -1
        if kind == "too_short" and length >= ctx.get("min_length", 0):
            return None  # pydantic counts only the items that validated: the items' errors say it
        word = "at least" if kind == "too_short" else "at most"
        n = ctx.get("min_length" if kind == "too_short" else "max_length")
        items = "item" if n == 1 else "items"
        return Problem(path, "bound", f"needs {word} {n} {items}", value, node=node)
    if kind in _BOUNDS:
        return Problem(path, "bound", _bound_rule(meta, kind, ctx), value, node=node)
    if kind == "finite_number":
        return Problem(path, "bound", "must be a finite number", value, node=node)
    if kind == "literal_error":
        return Problem(path, "choice", value=value, choices=tuple(get_args(node)), node=node)
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        tag = str(ctx.get("discriminator", "type")).strip("'")
        tags = tuple(member_tag(m, tag) for m in union_members(node))
        if kind == "union_tag_not_found":
            return Problem(join_path(path, tag), "missing", f"one of {list(tags)}", key=tag)
        return Problem(join_path(path, tag), "choice", value=ctx.get("tag"), choices=tags)
    if kind in ("value_error", "assertion_error"):
        return Problem(path, "message", str(ctx.get("error", err["msg"])), value, node=node)
    return Problem(path, "message", str(err["msg"]), value, node=node)


def problems(exc: ValidationError, root: Any, data: Any = ABSENT) -> list[Problem]:
    """Every problem of a pydantic ValidationError of `root` (a model or type) on input `data`,
    each once, in the order pydantic found them."""
    out: list[Problem] = []
    seen: set[tuple[str, str]] = set()
    for err in exc.errors(include_url=False):
        p = _one(err, root, data)
        if p is not None and (p.path, p.text) not in seen:
            seen.add((p.path, p.text))
            out.append(p)
    return out
