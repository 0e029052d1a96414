"""Reference docs from the schemas: markdown tables for docs/config.md and `--help` text.

    python -m schema.docs recon.config:Config synthetic.scene:Scene ablations.matrix.file:MatrixFile

prints the reference page of the named models (docs/config.md is its output): every key with its
type, constraints, default and the help of its `Field(description=...)`. Sections (nested models)
are opened into dotted keys; lists, mappings and tagged unions of models get a table each.
"""

from __future__ import annotations

import importlib
import inspect
import sys
import textwrap
from dataclasses import dataclass
from typing import Any, Literal, get_args, get_origin

from annotated_types import Ge, Gt, Le, Lt, MaxLen, MinLen
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from schema.model import Inline
from schema.types import (
    field_type,
    is_model,
    is_tag_field,
    member_tag,
    union_members,
    union_tag,
    unwrap,
)

__all__ = ["Row", "rows", "type_text", "default_text", "markdown", "help_text", "page", "main"]


@dataclass(frozen=True)
class Row:
    key: str
    type: str
    default: str
    help: str


def _bounds(meta: list[Any]) -> str:
    lo = next((("(", m.gt) for m in meta if isinstance(m, Gt)), None)
    lo = lo or next((("[", m.ge) for m in meta if isinstance(m, Ge)), None)
    hi = next(((m.lt, ")") for m in meta if isinstance(m, Lt)), None)
    hi = hi or next(((m.le, "]") for m in meta if isinstance(m, Le)), None)
    if lo and hi:
        return f" in {lo[0]}{_scalar(lo[1])}, {_scalar(hi[0])}{hi[1]}"
    if lo:
        return f" {'>' if lo[0] == '(' else '>='} {_scalar(lo[1])}"
    if hi:
        return f" {'<' if hi[1] == ')' else '<='} {_scalar(hi[0])}"
    return ""


def _lengths(meta: list[Any]) -> str:
    lo = next((m.min_length for m in meta if isinstance(m, MinLen)), 0)
    hi = next((m.max_length for m in meta if isinstance(m, MaxLen)), None)
    if lo == 1 and hi is None:
        return " (non-empty)"
    return f" ({lo} to {hi} items)" if hi is not None else (f" (>= {lo} items)" if lo else "")


def type_text(tp: Any, meta: list[Any] | None = None) -> str:
    """'int >= 1', 'float in (0, 1]', '`grid`, `neus` or `proposal`', 'list of int >= 2', ..."""
    bare, inner = unwrap(tp)
    meta = list(meta or []) + inner
    optional = get_origin(tp) is not None and type(None) in get_args(tp)
    text = _bare_text(bare, meta)
    return f"{text} or null" if optional else text


def _bare_text(bare: Any, meta: list[Any]) -> str:
    if bare in (int, float):
        return bare.__name__ + _bounds(meta)
    if bare in (bool, str):
        return bare.__name__
    if bare is Any:
        return "any value"
    origin, args = get_origin(bare), get_args(bare)
    if origin is Literal:
        names = [f"`{_scalar(a)}`" for a in args]
        return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
    if origin in (tuple, list):
        if origin is list or (len(args) == 2 and args[1] is Ellipsis):
            return f"list of {type_text(args[0])}{_lengths(meta)}"
        items = [type_text(a) for a in args]
        if len(set(items)) == 1:
            item = items[0] if " " not in items[0] else f"({items[0]})"
            return f"{len(items)} × {item}"
        return f"[{', '.join(items)}]"
    if origin is dict:
        if unwrap(args[1])[0] is Any:
            return f"mapping{_lengths(meta)}"
        return f"mapping of names to {type_text(args[1])}{_lengths(meta)}"
    if union_members(bare):
        return f"mapping by `{union_tag(meta) or 'type'}`"
    if is_model(bare):
        return "mapping"
    return getattr(bare, "__name__", str(bare))


def _scalar(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_scalar(x)}" for k, x in v.items()) + "}"
    if isinstance(v, BaseModel):  # a default member of a union: its tag and what differs
        fields = type(v).model_fields
        keys = [k for k, f in fields.items() if is_tag_field(f)]
        keys += [k for k, f in fields.items() if k not in keys and getattr(v, k) != f.default]
        return _scalar({k: getattr(v, k) for k in keys})
    return str(v)


def default_text(field: Any) -> str:
    """The default as YAML would write it, or 'required'."""
    if field.default is PydanticUndefined and field.default_factory is None:
        return "required"
    value = field.default_factory() if field.default_factory is not None else field.default
    return _scalar(value)


def _inner_models(tp: Any, meta: list[Any] | None = None) -> list[tuple[str, Any, list[Any]]]:
    """(path suffix, type, metadata) of the models below a field's type that get a table of
    their own: list items, mapping values, tagged unions."""
    bare, inner = unwrap(tp)
    meta = list(meta or []) + inner
    if is_model(bare) or union_members(bare):
        return [("", bare, meta)]
    origin, args = get_origin(bare), get_args(bare)
    if origin in (tuple, list) and args and (origin is list or args[-1] is Ellipsis):
        return [("[i]" + s, t, m) for s, t, m in _inner_models(args[0])]
    if origin is dict:
        return [(".<name>" + s, t, m) for s, t, m in _inner_models(args[1])]
    return []


def rows(model: type[BaseModel], prefix: str = "") -> tuple[list[Row], list[tuple[str, Any, list]]]:
    """(the rows of a model's keys, sections opened into dotted keys; the models below that get
    a table of their own, as (key, type, metadata))."""
    out: list[Row] = []
    below: list[tuple[str, Any, list]] = []
    for name, f in model.model_fields.items():
        if is_tag_field(f):
            continue
        bare, meta = field_type(f)
        inline = any(isinstance(m, Inline) for m in meta)
        if is_model(bare):  # a section (or inlined keys): its keys, dotted
            sub, more = rows(bare, prefix if inline else f"{prefix}{name}.")
            out, below = out + sub, below + more
            continue
        if inline:  # the keys of one member of a tagged union, beside the siblings
            tag = union_tag(meta) or "type"
            tags = type_text(Literal[tuple(member_tag(m, tag) for m in union_members(bare))])
            out.append(Row(prefix + tag, tags, "required", f.description or ""))
            below.append((prefix.rstrip("."), bare, meta))
            continue
        key = prefix + name
        out.append(Row(key, type_text(f.annotation, meta), default_text(f), f.description or ""))
        below += [(key + s, t, m) for s, t, m in _inner_models(f.annotation, meta)]
    return out, below


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def markdown(table: list[Row]) -> str:
    """A markdown table: key | type | default | meaning."""
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for r in table:
        default = r.default if r.default == "required" else f"`{_cell(r.default)}`"
        lines.append(f"| `{r.key}` | {_cell(r.type)} | {default} | {_cell(r.help)} |")
    return "\n".join(lines)


def _doc(model: type) -> str:
    """The first paragraph of the model's own docstring (not an inherited one)."""
    text = inspect.cleandoc(model.__dict__.get("__doc__") or "")
    return " ".join(text.split("\n\n")[0].split())


def _join(path: str, rel: str) -> str:
    if not path or not rel:
        return path or rel
    return path + rel if rel.startswith("[") else f"{path}.{rel}"


def _section(path: str, tp: Any, meta: list[Any], level: int, seen: dict[Any, str]) -> list[str]:
    """The heading and table of a model (or of each member of a tagged union) at `path`."""
    members = union_members(tp)
    key = members or tp
    if key in seen:  # documented at seen[key] (a CSG operation's children are shapes)
        return []
    seen[key] = path
    hashes = "#" * level
    if not members:
        return [f"{hashes} `{path}`", ""] + _table_and_below(tp, path, level, seen)
    tag = union_tag(meta) or "type"
    out = [f"{hashes} `{path}`: one of, by `{tag}`", ""]
    for m in members:
        out += [f"{hashes}# `{path}` with `{tag}: {member_tag(m, tag)}`", ""]
        out += _table_and_below(m, path, level + 1, seen)
    return out


def _table_and_below(model: type[BaseModel], path: str, level: int, seen: dict) -> list[str]:
    table, below = rows(model)
    out = ([_doc(model), ""] if _doc(model) else []) + [markdown(table), ""]
    for rel, tp, meta in below:
        out += _section(_join(path, rel), tp, meta, level + 1, seen)
    return out


def page(specs: list[str]) -> str:
    """The reference page of the models named "module:Model"."""
    out = [
        "# Configuration reference",
        "",
        "Every key of the recon config (`recon-train --set`, matrix overrides), of scene files "
        "and of matrix files, with its type, default and meaning. Generated from the schemas by",
        "",
        f"    python -m schema.docs {' '.join(specs)} > docs/config.md",
        "",
        "(tests/test_config_docs.py fails when this file is not that command's output). Sections "
        "are opened into dotted keys; `a[i]` is an item of the list `a`. Every number must be "
        "finite (`.nan` and `.inf` are rejected) and unknown keys are errors.",
        "",
    ]
    seen: dict[Any, str] = {}
    for spec in specs:
        module, _, name = spec.partition(":")
        model = getattr(importlib.import_module(module), name)
        out += [f"## `{module}.{name}`", ""]
        out += _table_and_below(model, "", 2, seen)
    return "\n".join(out).rstrip() + "\n"


def help_text(model: type[BaseModel], width: int = 100) -> str:
    """Every key of a model for an argparse epilog: key, type, default, then the help."""
    table, _ = rows(model)
    lines = []
    for r in table:
        lines.append(f"  {r.key}  ({r.type}; default {r.default})")
        lines += textwrap.wrap(r.help, width, initial_indent="      ", subsequent_indent="      ")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    specs = sys.argv[1:] if argv is None else argv
    if not specs or any(":" not in s for s in specs):
        print("usage: python -m schema.docs MODULE:MODEL [MODULE:MODEL ...]", file=sys.stderr)
        return 2
    sys.stdout.write(page(specs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
