"""The hash grid's level ladder: per-level resolutions and each level's place in the flat table
(dense or hashed), shared by the encoding's reference (recon/encoding.py), its fast path
(recon/_encoding_fast.py) and the coarse-to-fine schedule (recon/schedule.py). docs/encoding.md
has the layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["HASH_PRIMES", "LevelSpec", "grid_resolutions", "level_specs"]

# Instant-NGP's spatial-hash primes (Müller et al. 2022, Sec. 3); the first is 1 so that the x
# coordinate alone is coherent in memory.
HASH_PRIMES = (1, 2654435761, 805459861)
# the largest hash table, 2^30 rows a level: the compiled kernel hashes in uint32 and keeps the
# low log2 T bits (docs/encoding.md); the config's ranges are this one
LARGEST_LOG2_TABLE = 30


@dataclass(frozen=True)
class LevelSpec:
    """Layout of one level inside the flat table."""

    resolution: int  # cells per axis; the level has (resolution + 1)^3 vertices
    dense: bool  # True: vertices indexed directly; False: hashed into `size` slots
    size: int  # rows allocated: (resolution + 1)^3 if dense else T
    offset: int  # first row of this level in the flat table


def grid_resolutions(levels: int, base_resolution: int, finest_resolution: int) -> list[int]:
    """Per-level resolutions with geometric growth.

    b = exp((ln finest − ln base) / (L − 1)),  res_l = floor(base · b^l),  l = 0 … L−1,
    evaluated exactly: res_l is the largest integer k with k^(L−1) <= base^(L−1−l) · finest^l
    (a float estimate corrected with integer arithmetic), because float round-off alone turns
    floor(exp(ln 16)) into 15 and floor(2134.9999988…) into 2135.
    Example: levels=4, base=16, finest=128 gives b = 2 and [16, 32, 64, 128].
    """
    if levels == 1:
        return [int(base_resolution)]
    n = levels - 1
    log_b = (math.log(finest_resolution) - math.log(base_resolution)) / n
    out = []
    for l in range(levels):
        bound = base_resolution ** (n - l) * finest_resolution**l  # exact integer
        k = int(math.exp(math.log(base_resolution) + l * log_b))
        while k**n > bound:
            k -= 1
        while (k + 1) ** n <= bound:
            k += 1
        out.append(k)
    return out


def level_specs(resolutions: list[int], log2_table_size: int) -> list[LevelSpec]:
    """Dense/hashed layout of each level: dense iff (res + 1)^3 <= T = 2^log2_table_size."""
    table_size = 1 << log2_table_size
    specs, offset = [], 0
    for res in resolutions:
        vertices = (res + 1) ** 3
        dense = vertices <= table_size
        size = vertices if dense else table_size
        specs.append(LevelSpec(res, dense, size, offset))
        offset += size
    return specs
