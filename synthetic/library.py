"""The bundled scene library (synthetic/scenes/*.yaml) and name-or-path lookup."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from schema import did_you_mean
from synthetic.scene import Scene, load_scene_file
from synthetic.schema import SceneError

__all__ = ["SCENES_DIR", "scene_names", "scene_path", "list_scenes", "load_scene"]

SCENES_DIR = Path(__file__).resolve().parent / "scenes"


def scene_names() -> list[str]:
    """Names of the bundled scenes (file stems), sorted."""
    return sorted(p.stem for p in SCENES_DIR.glob("*.yaml"))


def scene_path(name: str) -> Path:
    """The bundled file of a scene name, or SceneError listing the names."""
    path = SCENES_DIR / f"{name}.yaml"
    if not path.is_file():
        names = scene_names()
        raise SceneError(
            f"unknown scene {name!r}.{did_you_mean(name, names)} Bundled scenes: "
            f"{', '.join(names)}; or pass a YAML file path (e.g. --scene-file my.yaml)"
        )
    return path


def list_scenes() -> list[tuple[str, str]]:
    """(name, one-line statement of what it tests) for every bundled scene."""
    out = []
    for name in scene_names():
        data = yaml.safe_load(scene_path(name).read_text())
        out.append((name, " ".join(str(data.get("description", "")).split())))
    return out


def _looks_like_path(s: str) -> bool:
    return "/" in s or "\\" in s or s.endswith((".yaml", ".yml"))


def load_scene(
    name_or_path: str | Path, overrides: Mapping[str, Any] | list[str] | None = None
) -> Scene:
    """A bundled scene by bare name (synthetic/scenes/NAME.yaml) or a user's YAML file by path.

    `overrides` are dotted keys into the YAML ({"image.width": 32} or ["cameras.views=8"]),
    validated like the file. Raises SceneError naming the file, the YAML path and the fix.
    """
    if isinstance(name_or_path, Path) or _looks_like_path(str(name_or_path)):
        path = Path(name_or_path).expanduser()
        if not path.is_file():
            raise SceneError(f"scene file {str(path)!r} does not exist; check the path")
    else:
        path = scene_path(str(name_or_path))
    return load_scene_file(path, overrides)
