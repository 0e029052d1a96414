"""Procedural SDF scenes with exact ground truth and a sphere-tracing renderer.

    import synthetic
    scene = synthetic.load_scene("csg-object", {"image.width": 64, "image.height": 64})
    ds = synthetic.render(scene)             # Dataset: images, masks, depth, normals, exact GT
    synthetic.save_dataset(ds, "out/", "idr")

`Dataset`, `save_dataset` and `load_dataset` are the data layer's (the `data` package), kept
here so that a scene's user needs one import.
"""

from __future__ import annotations

from typing import Any

import data
from data.dataset import Dataset, pixel_rays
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
    """Write a Dataset in layout idr | nerf | colmap (data.save_dataset)."""
    return data.save_dataset(ds, out_dir, fmt)


def load_dataset(path: Any) -> Dataset:
    """Read a dataset folder back (data.load_dataset)."""
    return data.load_dataset(path)
