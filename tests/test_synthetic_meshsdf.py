"""Mesh-backed SDF: data-path lookup, normalisation, sign against the winding number, gradient."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import yaml

import synthetic
from synthetic.meshsdf import MeshSdf, load_normalised_mesh, resolve_data_path
from synthetic.shapes import MeshShape

BUNNY_SMALL = "stanford_bunny/bun_zipper_res2.ply"


def winding_number(q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Generalised winding number (solid angle / 4π, van Oosterom-Strackee) of points q [P, 3]."""
    a, b, c = (v[f[:, i]][None] - q[:, None] for i in range(3))  # [P, F, 3]
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    det = np.einsum("pfk,pfk->pf", a, np.cross(b, c))
    dot = lambda x, y: np.einsum("pfk,pfk->pf", x, y)  # noqa: E731
    den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb
    return (2 * np.arctan2(det, den)).sum(axis=1) / (4 * np.pi)


@pytest.mark.scan
def test_data_path_lookup_order(tmp_path, monkeypatch):
    (tmp_path / "stanford_bunny").mkdir()
    (tmp_path / BUNNY_SMALL).write_text("ply")
    monkeypatch.setenv("SURFBENCH_DATA", str(tmp_path))
    assert resolve_data_path(BUNNY_SMALL) == tmp_path / BUNNY_SMALL  # the env var comes first
    monkeypatch.delenv("SURFBENCH_DATA")
    assert resolve_data_path(BUNNY_SMALL).is_file()  # ../shared/data beside the repo
    with pytest.raises(ValueError, match="not found under the data roots.*SURFBENCH_DATA"):
        resolve_data_path("nothing/here.ply")
    with pytest.raises(ValueError, match="does not exist"):
        resolve_data_path(tmp_path / "absent.ply")


def test_bad_mesh_path_in_a_scene_names_the_key(tmp_path):
    data = yaml.safe_load(open(synthetic.library.scene_path("bunny")))
    data["objects"][0]["path"] = "stanford_bunny/missing.ply"
    path = tmp_path / "b.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(synthetic.SceneError, match=r"objects\[0\].*missing.ply.*not found"):
        synthetic.load_scene(path)


@pytest.mark.scan
def test_normalisation_centres_and_fits_the_margin():
    mesh = load_normalised_mesh(str(resolve_data_path(BUNNY_SMALL)), True, 0.25)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    assert np.allclose((lo + hi) / 2, 0.0, atol=1e-12)
    assert (hi - lo).max() / 2 == pytest.approx(0.75)
    assert mesh.volume > 0  # faces wound outward


@pytest.mark.scan
def test_sign_agrees_with_the_winding_number_despite_the_holes():
    mesh = load_normalised_mesh(str(resolve_data_path(BUNNY_SMALL)), True, 0.1)
    assert not mesh.is_watertight  # the scan is open at its base
    q = np.random.default_rng(1).uniform(-0.9, 0.9, size=(150, 3)).astype(np.float32)
    inside_wn = winding_number(q.astype(np.float64), mesh.vertices, mesh.faces) > 0.5
    inside = MeshSdf(mesh, 7).inside(q)
    assert 0.05 < inside_wn.mean() < 0.5  # the sample has points on both sides
    assert (inside == inside_wn).mean() >= 0.99


@pytest.mark.scan
def test_distance_and_gradient_of_the_mesh_shape():
    shape = MeshShape(path=BUNNY_SMALL, margin=0.1)
    mesh = shape.mesh
    v = torch.tensor(np.asarray(mesh.vertices[:50]), dtype=torch.float64)
    n = torch.tensor(np.asarray(mesh.vertex_normals[:50]), dtype=torch.float64)
    off = v + 0.01 * n
    assert torch.allclose(shape(v), torch.zeros(50, dtype=v.dtype), atol=1e-6)
    p = off.clone().requires_grad_(True)
    f = shape(p)
    (g,) = torch.autograd.grad(f.sum(), p)
    assert torch.allclose(g.norm(dim=-1), torch.ones(50, dtype=g.dtype), atol=1e-5)
    # Central differences along the gradient: the distance grows at unit rate, except at the few
    # points that sit on the medial axis of a concave spot (the closest triangle switches there).
    h = 1e-4
    fd = (shape(off + h * g) - shape(off - h * g)) / (2 * h)
    assert ((fd - 1).abs() < 1e-2).float().mean() >= 0.9 and fd.median() > 0.999
    assert shape(torch.zeros(0, 3)).shape == (0,)


def test_sign_rays_must_be_odd():
    with pytest.raises(ValueError, match="odd"):
        MeshShape(path=BUNNY_SMALL, sign_rays=4)
