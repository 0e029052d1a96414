"""The regime a claim is made in and the one the store tests it in (docs/ablations.md,
"Claims"): the training budget, the kind of scene, the view count and the image size.

A paper's claim holds for its own conditions. Neuralangelo's are object-centric and room-scale
captures (DTU: 49 or 64 images of 1600 × 1200; Tanks and Temples: 263-1107 images) trained for
500,000 iterations (its code's base config); MegaSurf's are airborne captures of 738-3091 drone
images trained for 200,000 iterations per block (its Sec. 4.1 and Table 2). A verdict made
elsewhere says where it departs, in words.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

__all__ = ["PaperRegime", "TestedRegime", "PAPER_REGIMES", "tested_regime", "departures"]
__all__ += ["bench_regime"]


@dataclass(frozen=True)
class PaperRegime:
    steps: int  # training iterations
    kind: str  # "object" | "airborne"
    views: tuple[int, int]  # training images, fewest to most
    image: str  # as the paper gives it

    def text(self) -> str:
        lo, hi = self.views
        views = f"{lo}" if lo == hi else f"{lo}–{hi}"
        return f"{self.steps:,} steps, {self.kind} scenes, {views} views, {self.image}"


PAPER_REGIMES = {
    "Neuralangelo": PaperRegime(500_000, "object", (49, 1107), "1600 × 1200 (DTU)"),
    "MegaSurf": PaperRegime(200_000, "airborne", (738, 3091), "drone images"),
}


@dataclass(frozen=True)
class TestedRegime:
    steps: tuple[int, ...]
    kinds: tuple[str, ...]
    views: tuple[int, ...]
    images: tuple[str, ...]

    def text(self, paper: PaperRegime | None) -> str:
        steps = "/".join(f"{s:,}" for s in self.steps) or "?"
        if paper is not None and self.steps:
            frac = max(self.steps) / paper.steps
            steps += f" ({_fraction(frac)} of the paper's)"
        views = "/".join(map(str, self.views)) or "?"
        return (f"{steps} steps, {'/'.join(self.kinds) or '?'} scenes, {views} views, "
                f"{'/'.join(self.images) or '?'}")  # fmt: skip


def _fraction(f: float) -> str:
    return f"1/{round(1 / f):,}" if f < 1 else f"{f:.3g}×"


@lru_cache(maxsize=256)
def _scene_facts(name: str, overrides: tuple[tuple[str, Any], ...]) -> tuple[str, int, str]:
    """(kind, training views, image size) of a bundled scene with its overrides."""
    from synthetic.library import load_scene
    from synthetic.schema import SceneError

    try:
        scene = load_scene(name, dict(overrides))
    except SceneError:  # a trainer's own scene, not a bundled one: nothing to say of it
        return "?", 0, "?"
    kind = "airborne" if scene.cameras.rig == "airborne" else "object"
    views = scene.cameras.views
    if scene.stress.views is not None:
        views = min(views, scene.stress.views)
    return kind, views, f"{scene.image.width} × {scene.image.height}"


def tested_regime(specs: Sequence[Any], scenes: Sequence[Any]) -> TestedRegime:
    """The regime of the runs `specs` (RunSpecs) on the matrix's scene entries `scenes`."""
    steps = sorted({(s.config.get("train") or {}).get("steps") for s in specs} - {None})
    kinds, views, images = set(), set(), set()
    for e in scenes:
        if e.data is not None:  # a real scan: an object capture, its size as read
            kinds.add("object (scan)")
            continue
        k, v, im = _scene_facts(e.name, tuple(sorted(e.overrides.items())))
        if k != "?":
            kinds.add(k)
            views.add(v)
            images.add(im)
    return TestedRegime(tuple(steps), tuple(sorted(kinds)), tuple(sorted(views)),
                        tuple(sorted(images)))  # fmt: skip


def departures(paper: PaperRegime, tested: TestedRegime) -> str:
    """Where the tested regime leaves the paper's, in words ("" when it does not)."""
    out = []
    if tested.steps and max(tested.steps) < paper.steps:
        out.append(f"a budget of {_fraction(max(tested.steps) / paper.steps)} of the paper's")
    others = [k for k in tested.kinds if not k.startswith(paper.kind)]
    if others and len(others) < len(tested.kinds):  # some of the paper's kind, some not
        out.append(f"{' and '.join(others)} scenes beside {paper.kind} ones")
    elif others:
        out.append(f"{' and '.join(others)} scenes, not {paper.kind} ones")
    if tested.views and max(tested.views) < paper.views[0]:
        out.append(f"{max(tested.views)} views or fewer against the paper's {paper.views[0]}+")
    return "; ".join(out)


def bench_regime(bench: Sequence[dict[str, Any]]) -> TestedRegime:
    """The regime of `python -m bench prior_mvs` figures: their scenes and view counts."""
    kinds, views = set(), set()
    for f in bench:
        k, _, _ = _scene_facts(str(f.get("scene")), ())
        if k != "?":
            kinds.add(k)
        if isinstance(f.get("views"), int):
            views.add(f["views"])
    return TestedRegime((), tuple(sorted(kinds)), tuple(sorted(views)), ())
