"""Validating scene data with the scene models, and the errors that name the YAML path.

The models themselves are in synthetic/scene.py, shapes.py, materials.py and cameras.py (strict
frozen pydantic models, tagged unions by `type` / `rig`); `validate` runs one of them on YAML
data and turns pydantic's errors into one `SceneError` naming the file, the YAML path of every
problem (`objects[2].radius`) and the fix.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

from pydantic import TypeAdapter, ValidationError

from schema import problems, tagged_union

__all__ = ["SceneError", "validate", "build", "build_tagged"]


class SceneError(ValueError):
    """A user error in a scene file or override: names the file, the YAML path and the fix."""


@lru_cache(maxsize=64)
def _adapter(tp: Any) -> TypeAdapter:
    return TypeAdapter(tp)


def _at(path: str, rel: str) -> str:
    if not rel:
        return path or "<top level>"
    return rel if not path else (path + rel if rel.startswith("[") else f"{path}.{rel}")


def validate(tp: Any, data: Any, where: str, path: str = "") -> Any:
    """`data` (found at YAML path `path` of `where`) as the model or type `tp`, or SceneError
    listing every problem as "where: path: what is wrong"."""
    try:
        return _adapter(tp).validate_python(data)
    except ValidationError as e:
        found = problems(e, tp, data)
        lines = [f"{_at(path, p.path)}: {p.text}" for p in found]
        raise SceneError(f"{where}: " + "; ".join(lines)) from None


def build(cls: type, data: Any, path: str, where: str) -> Any:
    """One scene section (`cls`, e.g. SphereRig) from its mapping at `path` of file `where`."""
    return validate(cls, data, where, path)


def build_tagged(
    registry: Mapping[str, type], data: Any, path: str, where: str, tag: str = "type"
) -> Any:
    """The class named by `data[tag]` in `registry` (e.g. a material of type checker)."""
    return validate(tagged_union(tuple(registry.values()), tag), data, where, path)
