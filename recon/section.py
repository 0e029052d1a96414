"""Cross-sections of trained SDFs over the exact one: where a surface is missing, filled or capped.

    python -m recon.section --scene bowl --plane y=0.05 --out section.png RUN_DIR [RUN_DIR ...]

Each RUN_DIR is a `recon-train` output folder (config.yaml + checkpoint.pt). The figure draws, on
one axis-aligned plane in world units, the scene's exact zero level set (black) and each run's
(red), one panel per run. The metrics say how much completeness a part lacks; a section says
why: a lid over a concavity, a filled tunnel, a thin part that never formed (docs/findings.md
has examples).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
import yaml

from recon.config import Config
from recon.fields import Frame
from recon.model import SurfaceModel
from recon.schedule import step_state
from schema import from_dict

__all__ = ["Plane", "parse_plane", "plane_points", "load_trained_sdf", "section_values", "main"]

CHUNK = 65536


class Plane(NamedTuple):
    axis: int  # 0, 1, 2: the plane is x[axis] = value
    value: float

    @property
    def in_plane(self) -> tuple[int, int]:
        """The two axes that span the plane, in order (the figure's horizontal, vertical)."""
        a, b = (i for i in range(3) if i != self.axis)
        return a, b


def parse_plane(text: str) -> Plane:
    """'y=0.05' -> Plane(1, 0.05); a clear error for anything else."""
    name, sep, value = text.partition("=")
    name = name.strip().lower()
    if not sep or name not in ("x", "y", "z"):
        raise ValueError(f"plane {text!r}: expected AXIS=VALUE with AXIS one of x, y, z (y=0.05)")
    try:
        return Plane("xyz".index(name), float(value))
    except ValueError:
        raise ValueError(f"plane {text!r}: {value!r} is not a number") from None


def plane_points(plane: Plane, lo: float, hi: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """An n x n grid on the plane over [lo, hi]^2: the points [n*n, 3] (float32) and the
    in-plane coordinates [n] shared by both axes (row i has the second in-plane axis at u[i])."""
    u = np.linspace(lo, hi, n)
    uu, vv = np.meshgrid(u, u)
    pts = np.empty((n * n, 3), np.float32)
    a, b = plane.in_plane
    pts[:, plane.axis] = plane.value
    pts[:, a] = uu.ravel()
    pts[:, b] = vv.ravel()
    return pts, u


def load_trained_sdf(run_dir: str | Path, bbox: np.ndarray) -> tuple[Callable, int]:
    """The world-space SDF of a run's checkpoint, (points [N, 3] -> [N] world units), and its step.

    `bbox` is the dataset's (it fixes the MLP frame, as in training)."""
    run_dir = Path(run_dir)
    for name in ("config.yaml", "checkpoint.pt"):
        if not (run_dir / name).exists():
            raise FileNotFoundError(f"{run_dir / name}: not a recon-train output folder")
    cfg = from_dict(Config, yaml.safe_load((run_dir / "config.yaml").read_text()))
    ck = torch.load(run_dir / "checkpoint.pt", map_location="cpu", weights_only=False)
    model = SurfaceModel.from_config(cfg)
    model.load_state_dict(ck["model"])
    model.eval()
    step = int(ck["step"])
    levels = step_state(cfg, max(step - 1, 0)).active_levels  # the levels of its last step
    frame = Frame.from_bbox(bbox, cfg.sdf.bbox_padding)

    @torch.no_grad()
    def sdf(points: torch.Tensor) -> torch.Tensor:
        out = [model.sdf(frame.to_mlp(p), levels) for p in points.split(CHUNK)]
        return torch.cat(out) * frame.scale

    return sdf, step


def section_values(sdf: Callable, points: np.ndarray, n: int) -> np.ndarray:
    """SDF values [n, n] of one grid of `plane_points`."""
    values = sdf(torch.from_numpy(points))
    return values.double().reshape(n, n).numpy()


def _plot(
    out: Path,
    title: str,
    plane: Plane,
    u: np.ndarray,
    gt: np.ndarray,
    panels: Sequence[tuple[str, np.ndarray]],
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 4.5), squeeze=False)
    a, b = plane.in_plane
    for ax, (label, values) in zip(axes[0], panels):
        ax.contour(u, u, gt, levels=[0.0], colors="k", linewidths=1.5)
        if values.min() < 0 < values.max():
            ax.contour(u, u, values, levels=[0.0], colors="r", linewidths=1.0)
        ax.set_title(label, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("xyz"[a])
        ax.set_ylabel("xyz"[b])
    fig.suptitle(f"{title}: exact surface black, trained red")
    fig.savefig(out, dpi=80, bbox_inches="tight")
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m recon.section", description=__doc__.split("\n")[0])
    p.add_argument(
        "runs", nargs="+", help="recon-train output folders (config.yaml, checkpoint.pt)"
    )
    p.add_argument("--scene", required=True, help="the bundled synthetic scene the runs trained on")
    p.add_argument("--plane", required=True, help="axis-aligned plane in world units, e.g. y=0.05")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--resolution", type=int, default=300, help="grid points per side")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    import synthetic

    try:
        plane = parse_plane(args.plane)
        scene = synthetic.load_scene(args.scene)
        bbox = np.asarray(scene.bbox, dtype=np.float64)
        loaded = [(Path(r), *load_trained_sdf(r, bbox)) for r in args.runs]
    except (ValueError, FileNotFoundError, KeyError) as e:
        print(f"recon.section: {e}", file=sys.stderr)
        return 2
    n = args.resolution
    half = 0.5 * float(np.max(bbox[1] - bbox[0]))
    center = 0.5 * (bbox[0] + bbox[1])
    a, b = plane.in_plane
    lo = float(min(center[a], center[b]) - 1.05 * half)
    hi = float(max(center[a], center[b]) + 1.05 * half)
    pts, u = plane_points(plane, lo, hi, n)
    gt = section_values(lambda p: scene.sdf(p.double()), pts, n)
    panels = [(f"{r.name} (step {step})", section_values(f, pts, n)) for r, f, step in loaded]
    _plot(Path(args.out), f"{args.scene}, plane {args.plane}", plane, u, gt, panels)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
