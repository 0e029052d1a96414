"""Procedural SDF scenes with exact ground truth, a sphere-tracing renderer and dataset formats.

    import synthetic
    scene = synthetic.load_scene("csg-object", {"image.width": 64, "image.height": 64})
    ds = synthetic.render(scene)             # Dataset: images, masks, depth, normals, exact GT
    synthetic.save_dataset(ds, "out/", "idr")

`save_dataset` / `load_dataset` live in synthetic.formats and are imported on first use.
"""

from __future__ import annotations

from typing import Any

from synthetic.dataset import Dataset, pixel_rays
from synthetic.library import list_scenes, load_scene, scene_names
from synthetic.render import render
from synthetic.scene import Scene
from synthetic.schema import SceneError

__all__ = [
    "Dataset",
    "Scene",
    "SceneError",
    "list_scenes",
    "load_dataset",
    "load_scene",
    "pixel_rays",
    "render",
    "save_dataset",
    "scene_names",
]


def save_dataset(ds: Dataset, out_dir: Any, fmt: str = "idr") -> Any:
    """Write a Dataset in layout idr | nerf | colmap (synthetic.formats.save_dataset)."""
    from synthetic.formats import save_dataset as _save

    return _save(ds, out_dir, fmt)


def load_dataset(path: Any) -> Dataset:
    """Read a dataset folder back (synthetic.formats.load_dataset)."""
    from synthetic.formats import load_dataset as _load

    return _load(path)
