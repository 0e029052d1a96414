"""Scene files: strict validation with YAML paths, overrides, the bundled library."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml

import synthetic
from synthetic.cameras import AirborneRig, HemisphereRig, SphereRig
from synthetic.scene import apply_yaml_overrides
from synthetic.schema import SceneError

MINIMAL = {
    "name": "tiny",
    "description": "a sphere and a box",
    "cameras": {"rig": "sphere", "views": 4, "test_views": 1},
    "materials": {"red": {"type": "constant", "color": [0.8, 0.1, 0.1]}},
    "objects": [
        {"type": "sphere", "radius": 0.5, "material": "red"},
        {"type": "box", "half_size": [0.2, 0.2, 0.2], "translate": [0.7, 0, 0], "material": "red"},
        {"type": "torus", "major_radius": 0.4, "minor_radius": 0.05, "material": "red"},
    ],
}


def write(tmp_path: Path, data: dict, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def edited(**changes) -> dict:
    data = yaml.safe_load(yaml.safe_dump(MINIMAL))
    for key, value in changes.items():
        apply = apply_yaml_overrides(data, {key.replace("__", "."): value})
        data = apply
    return data


def test_minimal_file_loads_with_defaults(tmp_path):
    scene = synthetic.load_scene(write(tmp_path, MINIMAL))
    assert scene.name == "tiny" and scene.image.width == 128 and scene.gt.mesh_resolution == 512
    assert isinstance(scene.cameras, SphereRig) and scene.cameras.views == 4
    assert scene.bbox == ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    d = scene.sdf(torch.tensor([[0.0, 0.0, 0.0], [0.7, 0.0, 0.0], [0.0, 0.0, 2.0]]))
    assert torch.allclose(d, torch.tensor([-0.5, -0.2, 1.5]))
    assert scene.file_hash and scene.source.endswith("s.yaml")


def test_unknown_key_names_the_yaml_path_and_suggests(tmp_path):
    bad = edited()
    bad["objects"][2]["radius"] = 0.3  # a torus has major_radius / minor_radius
    with pytest.raises(SceneError) as err:
        synthetic.load_scene(write(tmp_path, bad))
    msg = str(err.value)
    assert "objects[2].radius" in msg and "major_radius" in msg and "s.yaml" in msg


def test_top_level_typo_gets_did_you_mean(tmp_path):
    bad = dict(MINIMAL, camera={"rig": "sphere"})
    with pytest.raises(SceneError, match="camera: unknown key. Did you mean 'cameras'"):
        synthetic.load_scene(write(tmp_path, bad))


def test_bad_enum_lists_the_allowed_values(tmp_path):
    with pytest.raises(SceneError, match=r"cameras\.rig: 'spher' is not one of .*'sphere'"):
        synthetic.load_scene(write(tmp_path, edited(cameras__rig="spher")))
    bad = edited()
    bad["objects"][0]["type"] = "ball"
    with pytest.raises(SceneError, match=r"objects\[0\]\.type: 'ball' is not one of"):
        synthetic.load_scene(write(tmp_path, bad))


def test_missing_required_keys(tmp_path):
    bad = edited()
    del bad["objects"][0]["radius"]
    with pytest.raises(SceneError, match=r"objects\[0\]\.radius: missing required key"):
        synthetic.load_scene(write(tmp_path, bad))
    no_name = {k: v for k, v in MINIMAL.items() if k != "name"}
    with pytest.raises(SceneError, match="name: missing required key"):
        synthetic.load_scene(write(tmp_path, no_name))


def test_bad_values_types_and_materials(tmp_path):
    cases = [
        (edited(image__width=-3), r"image\.width: -3 must be >= 1"),
        (edited(image__width="wide"), r"image\.width: expected an integer"),
        (edited(seed=1.5), r"seed: expected an integer"),
        (edited(materials__red__color=[2, 0, 0]), r"materials\.red\.color.*\[0, 1\]"),
        (edited(**{"objects.0.material": "blue"}), r"objects\[0\]\.material: 'blue' is not a"),
        (edited(bbox=[[0, 0, 0], [0, 1, 1]]), r"bbox: min corner"),
    ]
    for data, pattern in cases:
        with pytest.raises(SceneError, match=pattern):
            synthetic.load_scene(write(tmp_path, data))


def test_cross_field_check_rounded_box(tmp_path):
    bad = edited()
    bad["objects"][1] = {
        "type": "rounded_box",
        "half_size": [0.2, 0.2, 0.2],
        "radius": 0.5,
        "material": "red",
    }
    with pytest.raises(SceneError, match=r"objects\[1\]: radius 0.5 exceeds"):
        synthetic.load_scene(write(tmp_path, bad))


def test_malformed_and_missing_files(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: [unclosed\n")
    with pytest.raises(SceneError, match="broken.yaml.*not valid YAML"):
        synthetic.load_scene(broken)
    with pytest.raises(SceneError, match="does not exist"):
        synthetic.load_scene(tmp_path / "nope.yaml")
    with pytest.raises(SceneError, match="unknown scene 'csg-objet'. Did you mean 'csg-object'"):
        synthetic.load_scene("csg-objet")


def test_overrides_required_keys_exist_and_apply():
    scene = synthetic.load_scene(
        "csg-object",
        {
            "image.width": 32,
            "image.height": 24,
            "cameras.views": 8,
            "cameras.test_views": 2,
            "seed": 3,
            "gt.mesh_resolution": 64,
        },
    )
    assert (scene.image.width, scene.image.height) == (32, 24)
    assert (scene.cameras.views, scene.cameras.test_views, scene.seed) == (8, 2, 3)
    assert scene.gt.mesh_resolution == 64
    listed = synthetic.load_scene("sphere", ["image.width=16", "objects[0].radius=0.5"])
    assert listed.image.width == 16 and listed.objects[0].shape.radius == 0.5


def test_overrides_are_validated_like_the_file():
    with pytest.raises(SceneError, match=r"with overrides.*image\.widht: unknown key.*'width'"):
        synthetic.load_scene("sphere", {"image.widht": 32})
    with pytest.raises(SceneError, match=r"cameras\.views: 0 must be >= 1"):
        synthetic.load_scene("sphere", ["cameras.views=0"])
    with pytest.raises(SceneError, match="needs the form key=value"):
        synthetic.load_scene("sphere", ["cameras.views"])
    with pytest.raises(SceneError, match="not an existing list item"):
        synthetic.load_scene("sphere", {"objects.5.radius": 1.0})


def test_library_lists_at_least_eight_scenes_with_the_required_names():
    scenes = dict(synthetic.list_scenes())
    required = {"sphere", "csg-object", "thin-rods", "bowl", "textureless-planes"}
    required |= {"city-block", "bunny"}
    assert len(scenes) >= 8 and required <= set(scenes)
    assert all(desc and "\n" not in desc for desc in scenes.values())


@pytest.mark.parametrize("name", synthetic.scene_names())
def test_every_bundled_scene_loads(name):
    scene = synthetic.load_scene(name)
    assert scene.name == name and scene.description
    if name == "city-block":
        assert isinstance(scene.cameras, AirborneRig) and scene.bbox[1][0] == 8.0
        assert scene.lights.variation.exposure_std > 0
    elif name == "city-block-wide":  # city-block's layout twice along x (docs/capacity.md)
        assert isinstance(scene.cameras, AirborneRig) and scene.bbox[1][0] == 24.0
    elif name == "city-shadows":  # a low sun and more than 100 training views
        assert isinstance(scene.cameras, AirborneRig) and scene.cameras.views >= 100
        assert scene.lights.sun.elevation_deg <= 20 and scene.lights.sun.shadows
    elif name == "city-plaza":  # low texture, strong exposure changes
        assert isinstance(scene.cameras, AirborneRig)
        assert scene.lights.variation.exposure_std >= 0.3
    else:  # object scenes: inside [-1, 1]^3, cameras at radius ~3 with a 40-50 degree fov
        assert scene.bbox == ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
        assert isinstance(scene.cameras, (SphereRig, HemisphereRig))
        assert scene.cameras.radius == 3.0 and 40 <= scene.cameras.fov_deg <= 50


def test_default_scene_size():
    scene = synthetic.load_scene("csg-object")
    assert (scene.cameras.views, scene.cameras.test_views) == (48, 8)
    assert (scene.image.width, scene.image.height) == (128, 128)


def test_geometry_key_ignores_appearance_but_not_geometry():
    base = synthetic.load_scene("sphere")
    assert synthetic.load_scene("sphere", {"seed": 5}).geometry_key() == base.geometry_key()
    assert synthetic.load_scene("sphere", {"image.width": 8}).geometry_key() == base.geometry_key()
    moved = synthetic.load_scene("sphere", {"objects.0.radius": 0.7})
    assert moved.geometry_key() != base.geometry_key()
    finer = synthetic.load_scene("sphere", {"gt.mesh_resolution": 128})
    assert finer.geometry_key() != base.geometry_key()


def test_the_example_in_docs_scenes_md_is_a_valid_scene(tmp_path):
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "scenes.md").read_text()
    block = re.search(r"## A complete small scene file\n\n```yaml\n(.*?)```", text, re.S)
    assert block, "docs/scenes.md lost its example"
    path = tmp_path / "mug.yaml"
    path.write_text(block.group(1))
    scene = synthetic.load_scene(path)
    assert scene.name == "mug" and len(scene.objects) == 3 and scene.gt.mesh_resolution == 256


# Scene.geometry_key of the bundled scenes as the dataclass scene models gave it: the GT cache
# key and the seed of the GT point sampling, so every figure measured on a GT depends on it
PINNED_GEOMETRY = {
    "bowl": "09221869188f86b2a0a4",
    "bunny": "b534321e0ad8301b6484",
    "chain": "74d28ea0a05296004790",
    "city-block": "567d922903b9a790c384",
    "csg-object": "b83e214e06c3bd43747b",
    "sphere": "f9b54c97c690a437cefe",
    "textureless-planes": "47f0a8dc083917656384",
    "thin-rods": "7dd1ecdbefb235565b9a",
    "varying-light": "b83e214e06c3bd43747b",
}


@pytest.mark.parametrize("name", sorted(PINNED_GEOMETRY))
def test_geometry_keys_are_the_ones_gt_caches_were_made_under(name):
    assert synthetic.load_scene(name).geometry_key() == PINNED_GEOMETRY[name]


def test_geometry_key_of_an_overridden_scene_is_pinned_too():
    scene = synthetic.load_scene("csg-object", {"objects.0.scale": 1, "gt.mesh_resolution": 64})
    assert scene.geometry_key() == "95545c3c14f876825c9e"


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        ({"objects.0.radius": float("inf")}, r"objects\[0\]\.radius: inf must be a finite number"),
        ({"objects.0.radius": float("nan")}, r"objects\[0\]\.radius: nan must be a finite number"),
        (
            {"objects.1.half_size": [0.2, -0.2, 0.2]},
            r"objects\[1\]\.half_size\[1\]: -0\.2 must be > 0",
        ),
        (
            {"objects.1.translate": [float("inf"), 0, 0]},
            r"objects\[1\]\.translate\[0\]: inf must be a fin",
        ),
        ({"objects.0.scale": 0}, r"objects\[0\]\.scale: 0 must be > 0"),
        ({"cameras.radius": float("inf")}, r"cameras\.radius: inf must be a finite number"),
        ({"cameras.views": 0}, r"cameras\.views: 0 must be >= 1"),
        ({"cameras.test_views": -1}, r"cameras\.test_views: -1 must be >= 0"),
        ({"cameras.fov_deg": 180}, r"cameras\.fov_deg: 180 must be in \[1, 170\]"),
        ({"lights.ambient": -0.1}, r"lights\.ambient: -0\.1 must be >= 0"),
        ({"lights.sun.intensity": float("nan")}, r"lights\.sun\.intensity: nan must be a finite"),
        (
            {"lights.variation.exposure_std": -1},
            r"lights\.variation\.exposure_std: -1 must be >= 0",
        ),
        (
            {"materials.red.color": [0.5, float("nan"), 0]},
            r"materials\.red\.color\[1\]: nan must be",
        ),
        ({"bbox": [[-1, -1, -1], [1, 1, float("inf")]]}, r"bbox\[1\]\[2\]: inf must be a finite"),
        ({"gt.points": -5}, r"gt\.points: -5 must be >= 0"),
        ({"gt.mesh_resolution": 4}, r"gt\.mesh_resolution: 4 must be >= 8"),
        ({"render.step_scale": 0}, r"render\.step_scale: 0 must be in \(0, 1\]"),
        ({"render.hit_eps": float("inf")}, r"render\.hit_eps: inf must be a finite number"),
        ({"seed": -1}, r"seed: -1 must be >= 0"),
        ({"seed": True}, r"seed: expected an integer, got True"),
        ({"image.width": 2.0}, r"image\.width: expected an integer, got 2\.0"),
    ],
)
def test_nan_inf_and_negative_values_are_rejected(tmp_path, changes, pattern):
    with pytest.raises(SceneError, match=pattern):
        synthetic.load_scene(write(tmp_path, edited(**changes)))


def test_every_problem_of_a_file_is_in_its_one_line_message(tmp_path):
    bad = edited(image__width=0, cameras__views=-2)
    bad["objects"][0]["radius"] = -1.0
    with pytest.raises(SceneError) as err:
        synthetic.load_scene(write(tmp_path, bad))
    msg = str(err.value)
    assert "\n" not in msg and msg.count("s.yaml") == 1
    for part in ("image.width: 0 must be >= 1", "cameras.views: -2", "objects[0].radius: -1.0"):
        assert part in msg


def test_a_float_written_like_1e_5_gets_a_hint(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(MINIMAL) + "render: {hit_eps: 1e-5}\n")
    with pytest.raises(SceneError, match=r"render\.hit_eps: expected a number, got '1e-5' \(YAML"):
        synthetic.load_scene(path)
