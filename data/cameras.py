"""Pinhole intrinsics for layouts without skew (NeRF's transforms.json, COLMAP's PINHOLE).

A K read from a projection matrix (IDR/NeuS's world_mat, by RQ decomposition) carries
round-off in its skew term K[0, 1]: ~1e-14 px in this project's own float64 exports, about f
times float32's 6e-8 in a float32 matrix (DTU's). Such a skew is no skew: a skew s moves the
pixel at row v by s · (v − c_y) / f_y along x, so over an image of height H dropping it moves
no pixel by more than |s| · max(c_y, H − c_y) / f_y. Below SKEW_TOLERANCE_PX that is taken as
zero; above it the camera really is skewed and cannot be written without skew (the error names
the view).
"""

from __future__ import annotations

import numpy as np

from data.errors import FormatError

__all__ = ["SKEW_TOLERANCE_PX", "skew_shift_px", "pinhole_params"]

# a hundredth of a pixel: far below what SIFT or a photometric loss resolves (~0.1 px), and
# far above float32 round-off (a skew of 6e-8 f shifts a pixel by about 6e-8 H / 2)
SKEW_TOLERANCE_PX = 0.01


def skew_shift_px(K: np.ndarray, height: int) -> float:
    """The largest shift (pixels) of any pixel of an image `height` rows high when the skew
    K[0, 1] of K [3, 3] is dropped: |s| · max(c_y, H − c_y) / f_y."""
    K = np.asarray(K, dtype=np.float64)
    return abs(float(K[0, 1])) * max(abs(K[1, 2]), abs(height - K[1, 2])) / abs(float(K[1, 1]))


def pinhole_params(K: np.ndarray, height: int, view: int, target: str) -> list[float]:
    """[f_x, f_y, c_x, c_y] of view `view`'s K [3, 3], its round-off skew taken as zero.

    Raises FormatError naming the view, the skew and `target` (what cannot hold it) when
    dropping the skew would move a pixel by SKEW_TOLERANCE_PX or more.
    """
    K = np.asarray(K, dtype=np.float64)
    shift = skew_shift_px(K, height)
    if shift >= SKEW_TOLERANCE_PX:
        raise FormatError(
            f"view {view}: K has a skew K[0, 1] = {K[0, 1]:.6g} px (dropping it would move "
            f"pixels by up to {shift:.3g} px, over the {SKEW_TOLERANCE_PX} px taken as "
            f"round-off); {target} cannot store a skewed K: export with fmt='idr' instead"
        )
    return [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])]
