"""Procedural SDF scenes with exact ground truth and a sphere-tracing renderer.

import synthetic
scene = synthetic.load_scene("csg-object", {"image.width": 64, "image.height": 64})
ds = synthetic.render(scene)             # Dataset: images, masks, depth, normals, exact GT
data.save_dataset(ds, "out/", "idr")         # the data layer writes and reads datasets
"""

from __future__ import annotations

from synthetic.library import list_scenes, load_scene, scene_names
from synthetic.render import render
from synthetic.scene import Scene
from synthetic.schema import SceneError

__all__ = ["Scene", "SceneError", "list_scenes", "load_scene", "render", "scene_names"]
