"""Viewpoints of the error pictures: per scene, 2–3 directions that show its hard parts.

A matrix sets them per scene name under `pictures.views` (docs/ablations.md); otherwise the
bundled scenes get the defaults below, chosen from their geometry (synthetic/scenes/*.yaml; z
is up, each direction points from the object's centre towards the camera), and any other
scene the matrix's single `pictures.direction`.
"""

from __future__ import annotations

from ablations.matrix.model import PictureSpec, ViewSpec

__all__ = ["DEFAULT_VIEWS", "scene_views"]

_Z = (0.0, 0.0, 1.0)

DEFAULT_VIEWS: dict[str, tuple[ViewSpec, ...]] = {
    # the dent (a sphere cut into the box's top) under the torus handle; the tunnel (a cylinder
    # along x through the box at z = -0.45); the handle, a ring in the xz plane, face on
    "csg-object": (
        ViewSpec("dent and handle, from above", (0.35, -0.55, 1.0), _Z),
        ViewSpec("tunnel, along its axis (x)", (1.0, 0.12, -0.05), _Z),
        ViewSpec("handle, face on (from −y)", (0.12, -1.0, 0.3), _Z),
    ),
    # the inside of the shell (and the ball in it) from above; the outer wall from the side
    "bowl": (
        ViewSpec("inside, from above", (0.2, -0.3, 1.0), _Z),
        ViewSpec("inside, oblique over the rim", (0.8, -0.9, 0.9), _Z),
        ViewSpec("outer wall, from the side", (1.0, -0.8, 0.05), _Z),
    ),
    # four upright rods of radius 0.015–0.05 side by side; the top cross and the ring from
    # above; the diagonal rod and the ring at a low angle
    "thin-rods": (
        ViewSpec("upright rods, from the side", (1.0, -0.35, 0.12), _Z),
        ViewSpec("top cross and ring, from above", (0.25, -0.3, 1.0), _Z),
        ViewSpec("diagonal rod, oblique", (1.0, -1.2, 0.6), _Z),
    ),
    # into the open corner: the floor and both walls; the block and the ball at a low angle
    "textureless-planes": (
        ViewSpec("open corner, walls and floor", (1.0, 1.0, 0.9), _Z),
        ViewSpec("block and ball, low", (1.0, 0.45, 0.2), _Z),
    ),
    "sphere": (ViewSpec("oblique", (1.0, -1.2, 0.8), _Z),),
}


def scene_views(spec: PictureSpec, scene_name: str) -> tuple[ViewSpec, ...]:
    """The matrix's views for the scene, else the bundled default, else its one direction."""
    if scene_name in spec.views:
        return spec.views[scene_name]
    if scene_name in DEFAULT_VIEWS:
        return DEFAULT_VIEWS[scene_name]
    return (ViewSpec("view", spec.direction, spec.up),)
