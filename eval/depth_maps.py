"""Per-pixel figures of depth maps with a confidence mask (MegaSurf's MVS prior) against the
exact depth of a synthetic scene, or, without it, against the masks of a capture.

Arrays only, one entry per view: `depth` [V, H, W] z-depth (world units; any value where not
confident), `confident` [V, H, W] bool, `exact` [V, H, W] the exact z-depth, `foreground`
[V, H, W] bool (the pixels that see the surface), and optionally `part_labels` [V, H, W] int,
each foreground pixel's part as an index into `part_names` (synthetic.parts labels the exact
surface point of the pixel).

    depth_accuracy(depth, confident, exact, np.isfinite(exact))
    confident_coverage(confident, masks)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["depth_accuracy", "confident_coverage"]


def depth_accuracy(
    depth: np.ndarray,
    confident: np.ndarray,
    exact: np.ndarray,
    foreground: np.ndarray,
    taus: tuple[float, ...] = (0.01, 0.02),
    part_labels: np.ndarray | None = None,
    part_names: Sequence[str] = (),
) -> dict[str, Any]:
    """Coverage and accuracy of confident depth against the exact one.

    coverage = |confident ∩ foreground| / |foreground|; outside_foreground = the confident
    pixels that see no surface; abs_err_median / abs_err_mean of |depth − exact| over the
    confident foreground pixels, and `within_<tau>` the share of them with an error < tau
    (world units); None where no pixel is confident. With `part_labels`, `parts` holds, per
    part that has foreground pixels: `pixels`, `coverage`, `abs_err_median` and `within_<tau>`.
    """
    m = confident & foreground
    err = np.abs(depth - exact)[m]
    out: dict[str, Any] = {
        "coverage": float(m.sum() / max(foreground.sum(), 1)),
        "outside_foreground": int((confident & ~foreground).sum()),
        "abs_err_median": float(np.median(err)) if err.size else None,
        "abs_err_mean": float(err.mean()) if err.size else None,
        **_within(err, taus),
    }
    if part_labels is not None:
        out["parts"] = _part_accuracy(
            depth, confident, exact, foreground, taus, part_labels, part_names
        )
    return out


def _within(err: np.ndarray, taus: tuple[float, ...]) -> dict[str, float | None]:
    return {f"within_{t:g}": float((err < t).mean()) if err.size else None for t in taus}


def _part_accuracy(depth, confident, exact, foreground, taus, labels, names) -> dict[str, Any]:
    """`depth_accuracy`'s figures per part, over the foreground pixels labelled with it."""
    err = np.abs(depth[foreground] - exact[foreground])
    conf = confident[foreground]
    lab = labels[foreground]
    out = {}
    for k, name in enumerate(names):
        sel = lab == k
        if not sel.any():
            continue
        e = err[sel & conf]
        out[name] = {
            "pixels": int(sel.sum()),
            "coverage": float(conf[sel].mean()),
            "abs_err_median": float(np.median(e)) if e.size else None,
            **_within(e, taus),
        }
    return out


def confident_coverage(confident: np.ndarray, masks: np.ndarray | None = None) -> dict[str, Any]:
    """What can be said of confident depth without exact depth (a real capture): the share of
    confident pixels over all pixels (`coverage_all`, None without pixels) and, with the masks
    [V, H, W] bool, over the masks (`coverage_mask`) with the confident pixels outside them
    (`outside_mask`)."""
    out: dict[str, Any] = {"coverage_all": float(confident.mean()) if confident.size else None}
    if masks is not None:
        out["coverage_mask"] = float((confident & masks).sum() / max(masks.sum(), 1))
        out["outside_mask"] = int((confident & ~masks).sum())
    return out
