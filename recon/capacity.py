"""`model.size=auto`: the model's size chosen from what the training views can support.

Before training, three numbers are read off the data (docs/capacity.md has the reasoning and
the measured figures):

- the finest resolution from the pixel footprint: a point's footprint in a view is z / f (its
  depth over the focal length in pixels); its finest one is the smallest over the training
  views whose image holds it; the scene's footprint is a quantile of that over the estimated
  surface, and the finest cell is `cell_footprints` of them: res = floor(S / (k · footprint)),
  S the edge of the normalised cube in world units;
- the table size from the surface's occupied cells at that resolution: a surface element dA
  with unit normal n crosses dA · |n|_1 / h² cells of edge h (and about twice as many vertices),
  and ∫ |n|_1 dA over a voxel surface is its count of exposed voxel faces times the face area
  (every face is axis-aligned), so no mesh is needed; T is the smallest power of two that
  holds those vertices at `table_load` per entry;
- the level count from the base and the finest resolution: the fewest levels whose ratio
  between neighbours stays at most `level_growth`.

The surface is estimated by the visual hull of the training views' masks (the object, or what is
not sky), carved on a voxel grid over the dataset's bbox: a voxel goes when some view sees it
(inside the image, in front of the camera) and no mask pixel lies within its projected radius.
Without masks the whole bbox is the hull. Of the hull's surface only the faces some training
view faces count (the underside of a scene seen from above cannot be supervised). Only poses,
intrinsics, image size and masks are read, never depth or ground truth. The same numbers size
the appearance grid.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import distance_transform_edt

from data.dataset import Dataset
from recon.config import Config, ModelConfig
from recon.fields import Frame
from schema import apply_overrides

__all__ = [
    "CAPACITY_RULE_VERSION",
    "Hull",
    "AutoSize",
    "visual_hull",
    "exposed_faces",
    "hull_faces",
    "facing_some_view",
    "point_footprints",
    "finest_resolution",
    "occupied_cells",
    "table_log2",
    "level_count",
    "choose",
    "resolve",
    "main",
]

# Joins the run id of every auto run (ablations' ReconTrainer.context): bump it whenever a change
# here can change a chosen size, so that old runs are not taken for runs of the new rule.
CAPACITY_RULE_VERSION = 1
# Bounds of the chosen table: below 2^10 even a tiny scene's coarse levels hash; above 2^24 one
# grid level alone is 128 MB of float32 features at F = 2.
MIN_LOG2_TABLE, MAX_LOG2_TABLE = 10, 24
# At most this many surface points for the footprint quantile (a fixed stride, deterministic).
MAX_FOOTPRINT_POINTS = 50_000


@dataclass(frozen=True)
class Hull:
    """A voxel set over the dataset's bbox: occupied[i, j, k] is the voxel whose min corner is
    origin + voxel · (i, j, k)."""

    occupied: np.ndarray  # [nx, ny, nz] bool
    origin: np.ndarray  # [3] world units
    voxel: float  # edge, world units
    source: str  # what it was carved from


@dataclass(frozen=True)
class AutoSize:
    """The sizes model.size=auto chose and what they were computed from (metrics.json
    `model.auto`)."""

    chosen: dict[str, int]  # dotted config keys -> values
    inputs: dict[str, Any]  # what they were computed from (and notes on fallbacks)
    seconds: float
    version: int = CAPACITY_RULE_VERSION

    def record(self) -> dict[str, Any]:
        return {
            "rule_version": self.version,
            "chosen": dict(self.chosen),
            "inputs": dict(self.inputs),
            "seconds": self.seconds,
        }


def _project(
    points: np.ndarray, K: np.ndarray, c2w: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel coordinates u, v [P] and depth z [P] of world points [P, 3] in one OpenCV camera
    (pixel (u, v) has its centre at (u + 0.5, v + 0.5))."""
    rot, centre = c2w[:3, :3], c2w[:3, 3]
    cam = (points - centre) @ rot  # [P, 3]: R^T (x - t), row-vector form
    z = cam[:, 2]
    safe = np.where(z > 0, z, 1.0)
    u = K[0, 0] * cam[:, 0] / safe + K[0, 2]
    v = K[1, 1] * cam[:, 1] / safe + K[1, 2]
    return u, v, z


def _seen(u: np.ndarray, v: np.ndarray, z: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """Points in front of the camera whose projection lies inside the image."""
    h, w = hw
    return (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)


def _grid(bbox: np.ndarray, resolution: int) -> tuple[np.ndarray, float, tuple[int, ...]]:
    """Origin, voxel edge and shape of cubic voxels over `bbox`, `resolution` along its longest
    side (each side gets ceil(side / voxel) voxels)."""
    lo, hi = np.asarray(bbox[0], dtype=np.float64), np.asarray(bbox[1], dtype=np.float64)
    voxel = float((hi - lo).max()) / resolution
    shape = tuple(max(1, int(math.ceil((hi - lo)[a] / voxel - 1e-9))) for a in range(3))
    return lo, voxel, shape


def visual_hull(
    K: np.ndarray,  # [V, 3, 3]
    c2w: np.ndarray,  # [V, 4, 4]
    masks: np.ndarray | None,  # [V, H, W] bool, True on the surface; None: no masks
    hw: tuple[int, int],
    bbox: np.ndarray,  # [2, 3]
    resolution: int,
) -> Hull:
    """The voxels over `bbox` that no view carves away (conservative: a voxel stays unless no
    mask pixel lies within its projected radius, r = (√3/2) · voxel · f / z, plus half a pixel
    diagonal for where its centre falls in its pixel). Views that do not see a voxel say nothing
    about it. Without masks every voxel stays."""
    origin, voxel, shape = _grid(bbox, resolution)
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    centres = origin + (idx + 0.5) * voxel  # [N, 3]
    keep = np.ones(len(centres), dtype=bool)
    if masks is None:
        return Hull(keep.reshape(shape), origin, voxel, "bbox (no masks)")
    half_diagonal = 0.5 * math.sqrt(3.0) * voxel
    for view in range(len(c2w)):
        u, v, z = _project(centres, K[view], c2w[view])
        seen = _seen(u, v, z, hw) & keep
        if not seen.any():
            continue
        # distance (pixels) from each pixel centre to the nearest mask pixel centre; 0 on the mask
        dist = distance_transform_edt(~masks[view])
        focal = 0.5 * (K[view][0, 0] + K[view][1, 1])
        radius = half_diagonal * focal / z[seen] + math.sqrt(0.5)
        d = dist[v[seen].astype(np.int64), u[seen].astype(np.int64)]
        keep[np.flatnonzero(seen)[d > radius]] = False
    return Hull(keep.reshape(shape), origin, voxel, "visual hull of the training masks")


def exposed_faces(occupied: np.ndarray) -> int:
    """Faces between an occupied voxel and an empty one or the grid's outside, i.e. the voxel
    surface's ∫ |n|_1 dA in units of face area. E.g. one voxel: 6; a 2 × 2 × 1 slab: 16."""
    pad = np.pad(occupied.astype(np.int8), 1)
    return int(sum(np.count_nonzero(np.diff(pad, axis=a)) for a in range(3)))


def hull_faces(hull: Hull) -> tuple[np.ndarray, np.ndarray]:
    """Centres [F, 3] (world units) and outward unit normals [F, 3] of the hull's exposed faces
    (those `exposed_faces` counts), axis by axis."""
    pad = np.pad(hull.occupied.astype(np.int8), 1)
    centres, normals = [], []
    for a in range(3):
        step = np.diff(pad, axis=a)  # +1: empty -> occupied along a (outward normal -a)
        where = np.argwhere(step != 0)
        pos = where.astype(np.float64) - 0.5  # other axes: voxel centres (unpadded index + 0.5)
        pos[:, a] += 0.5  # along a: the face between voxels index - 1 and index
        centres.append(hull.origin + pos * hull.voxel)
        n = np.zeros((len(where), 3))
        n[:, a] = -step[tuple(where.T)]
        normals.append(n)
    return np.concatenate(centres), np.concatenate(normals)


def facing_some_view(
    points: np.ndarray, normals: np.ndarray, K: np.ndarray, c2w: np.ndarray, hw: tuple[int, int]
) -> np.ndarray:
    """Per face [F]: whether some view holds its centre in its image and lies on its outer side,
    n · (camera centre − p) > 0 (a face no camera faces cannot be supervised; occlusion by the
    hull itself is not modelled)."""
    out = np.zeros(len(points), dtype=bool)
    for view in range(len(c2w)):
        u, v, z = _project(points, K[view], c2w[view])
        towards = ((c2w[view][:3, 3] - points) * normals).sum(-1) > 0
        out |= _seen(u, v, z, hw) & towards
    return out


def point_footprints(
    points: np.ndarray, K: np.ndarray, c2w: np.ndarray, hw: tuple[int, int]
) -> np.ndarray:
    """Per point [P] the finest pixel footprint any view gives it, min over views of z / f (f
    the mean focal length in pixels), over the views whose image holds it; inf where none does.
    Occlusion is not modelled (the surface is not known yet)."""
    best = np.full(len(points), np.inf)
    for view in range(len(c2w)):
        u, v, z = _project(points, K[view], c2w[view])
        seen = _seen(u, v, z, hw)
        focal = 0.5 * (K[view][0, 0] + K[view][1, 1])
        best[seen] = np.minimum(best[seen], z[seen] / focal)
    return best


def finest_resolution(cube_side: float, footprint: float, cell_footprints: float, base: int) -> int:
    """res = floor(S / (k · footprint)), at least the base resolution: the finest cell spans
    k footprints of the cube edge S. E.g. S = 2.1, footprint 0.014, k = 1: floor(150) = 150."""
    return max(int(base), int(math.floor(cube_side / (cell_footprints * footprint) + 1e-9)))


def occupied_cells(l1_area: float, cell: float) -> float:
    """Expected cells of edge h a surface crosses: ∫ |n|_1 dA / h² (a plane crosses the cells
    whose centre lies within h · |n|_1 / 2 of it). E.g. an axis-aligned unit square, h = 0.1:
    100; a unit sphere: 6π / h² (|n|_1 averages 1.5 over directions)."""
    return l1_area / (cell * cell)


def table_log2(vertices: float, load: float) -> int:
    """The smallest power of two T with vertices / T <= load: log2 T = ceil(log2(vertices /
    load)), within [MIN_LOG2_TABLE, MAX_LOG2_TABLE], so the load lands in (load / 2, load]. E.g.
    100,000 vertices at load 16: log2(6,250) = 12.61, so 13 (load 12.2)."""
    if vertices <= 0:
        return MIN_LOG2_TABLE
    log2_t = math.ceil(math.log2(vertices / load) - 1e-9)
    return int(min(MAX_LOG2_TABLE, max(MIN_LOG2_TABLE, log2_t)))


def level_count(base: int, finest: int, growth: float) -> int:
    """The fewest levels from base to finest with a ratio of at most `growth` between
    neighbours: 1 + ceil(ln(finest / base) / ln(growth)). E.g. 16 → 256 at 1.5: 1 + ceil(6.84)
    = 8 (today's default); 16 → 16: 1."""
    if finest <= base:
        return 1
    return 1 + int(math.ceil(math.log(finest / base) / math.log(growth) - 1e-9))


def _footprint(dataset: Dataset, points: np.ndarray, quantile: float, views: list[int]) -> float:
    """The quantile over surface points [P, 3] of their finest footprint (the bbox's centre's
    when no view sees any of them)."""
    if len(points) > MAX_FOOTPRINT_POINTS:
        points = points[:: int(math.ceil(len(points) / MAX_FOOTPRINT_POINTS))]
    fp = point_footprints(points, dataset.K[views], dataset.c2w[views], dataset.hw)
    fp = fp[np.isfinite(fp)]
    if len(fp) == 0:
        centre = np.asarray(dataset.bbox, dtype=np.float64).mean(0, keepdims=True)
        fp = point_footprints(centre, dataset.K[views], dataset.c2w[views], dataset.hw)
        fp = fp[np.isfinite(fp)]
        if len(fp) == 0:
            raise ValueError(
                f"model.size=auto: no training view of dataset {dataset.name!r} sees its bbox"
            )
    return float(np.quantile(fp, quantile))


def _surface(
    dataset: Dataset, views: list[int], resolution: int
) -> tuple[Hull, np.ndarray, np.ndarray, list[str]]:
    """The training views' hull, its face centres [F, 3], which of them some view faces [F]
    and notes on the fallbacks taken."""
    masks = None if dataset.masks is None else np.asarray(dataset.masks[views], dtype=bool)
    K, c2w = dataset.K[views], dataset.c2w[views]
    hull = visual_hull(K, c2w, masks, dataset.hw, dataset.bbox, resolution)
    notes = []
    if not hull.occupied.any():  # the masks carved everything: nothing to go on
        hull = Hull(np.ones_like(hull.occupied), hull.origin, hull.voxel, "bbox (empty hull)")
        notes.append("the masks carved the whole bbox away; the bbox stands for the surface")
    centres, normals = hull_faces(hull)
    faced = facing_some_view(centres, normals, K, c2w, dataset.hw)
    if not faced.any():
        notes.append("no training view faces the hull; all its faces stand for the surface")
        faced[:] = True
    return hull, centres, faced, notes


def choose(cfg: Config, dataset: Dataset) -> AutoSize:
    """The sizes model.size=auto picks for `dataset` under `cfg.model`'s rule settings."""
    t0 = time.perf_counter()
    mc, enc = cfg.model, cfg.encoding
    views = list(dataset.train_ids)
    hull, centres, faced, notes = _surface(dataset, views, mc.hull_resolution)
    cube = 2.0 * Frame.from_bbox(dataset.bbox, cfg.sdf.bbox_padding).scale  # the encoding's [0, 1]
    footprint = _footprint(dataset, centres[faced], mc.footprint_quantile, views)
    finest = finest_resolution(cube, footprint, mc.cell_footprints, enc.base_resolution)
    faces = int(faced.sum())
    l1_area = faces * hull.voxel**2
    cells = occupied_cells(l1_area, cube / finest)
    log2_t = table_log2(2.0 * cells, mc.table_load)
    levels = level_count(enc.base_resolution, finest, mc.level_growth)
    chosen = {
        "encoding.levels": levels,
        "encoding.finest_resolution": finest,
        "encoding.log2_table_size": log2_t,
    }
    if cfg.color.grid_levels > 0:  # the appearance grid sees the same pixels
        chosen |= {
            "color.grid_levels": levels,
            "color.grid_finest_resolution": finest,
            "color.grid_log2_table_size": log2_t,
        }
    inputs = {
        "views": len(views),
        "image_hw": list(dataset.hw),
        "surface_source": hull.source,
        "hull_resolution": mc.hull_resolution,
        "hull_voxel": hull.voxel,
        "hull_voxels": int(hull.occupied.sum()),
        "hull_faces": int(len(faced)),
        "faced_faces": faces,
        "l1_area": l1_area,
        "cube_side": cube,
        "footprint": footprint,
        "footprint_quantile": mc.footprint_quantile,
        "cell_footprints": mc.cell_footprints,
        "occupied_cells": cells,
        "surface_vertices": 2.0 * cells,
        "table_load": mc.table_load,
        "base_resolution": enc.base_resolution,
        "level_growth": mc.level_growth,
        "notes": notes,
    }
    return AutoSize(chosen, inputs, time.perf_counter() - t0)


def resolve(cfg: Config, dataset: Dataset) -> tuple[Config, AutoSize | None]:
    """(the config to train, the choice): with model.size=auto, cfg with the chosen sizes and
    the model section back at its defaults (model.size=manual: the sizes are now the config's,
    and the choice is recorded in metrics.json instead); otherwise (cfg, None)."""
    if cfg.model.size != "auto":
        return cfg, None
    auto = choose(cfg, dataset)
    reset = {f"model.{k}": f.default for k, f in ModelConfig.model_fields.items()}
    return apply_overrides(cfg, {**reset, **auto.chosen}), auto


def _parser() -> argparse.ArgumentParser:
    from schema.console import OneLineParser

    p = OneLineParser(
        prog="python -m recon.capacity",
        description="Print the sizes model.size=auto picks for a scene, and the parameter "
        "count of the model they make, as JSON (nothing is trained).",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--scene", help="a bundled scene name")
    src.add_argument("--scene-file", help="a scene YAML file")
    p.add_argument("--scene-set", action="extend", nargs="+", default=[], metavar="KEY=VALUE")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE")
    return p


def main(argv: list[str] | None = None) -> int:
    """`python -m recon.capacity --scene NAME [--set model.table_load=4 ...]`: one JSON line."""
    import synthetic
    from recon.config import ConfigError, make_config
    from recon.model import SurfaceModel, count_params
    from schema import parse_override_args
    from schema.console import UsageError, user_error, write_stdout

    prog = "python -m recon.capacity"
    try:
        args = _parser().parse_args(argv)
        overrides = {"model.size": "auto", **parse_override_args(args.set)}
        cfg = make_config(overrides)
        scene_set = parse_override_args(args.scene_set, synthetic.SceneError, "image.width=64")
        scene = synthetic.load_scene(args.scene or args.scene_file, scene_set or None)
    except (UsageError, ConfigError, synthetic.SceneError) as e:
        return user_error(prog, e)
    t0 = time.perf_counter()
    dataset = synthetic.render(scene, ground_truth=False)
    render_s = time.perf_counter() - t0
    resolved, auto = resolve(cfg, dataset)
    out = {
        "scene": scene.name,
        **auto.record(),
        "params": count_params(SurfaceModel.from_config(resolved)),
        "render_s": render_s,
    }
    return 0 if write_stdout(json.dumps(out)) else user_error(prog, "stdout was closed")


if __name__ == "__main__":
    raise SystemExit(main())
