"""Geometric reductions over particle pairs (diagnostics): pure Numba."""
from __future__ import annotations

import math

from ._jit import jit, prange


@jit(parallel=True)
def nearest_gap(x, radius, out):
    """out[i] = min_{j≠i} (|x_i − x_j| − a_i − a_j): surface gap to the nearest sphere (N,)."""
    n = x.shape[0]
    for i in prange(n):
        best = math.inf
        for j in range(n):
            if j != i:
                d = math.sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
                best = min(best, d - radius[i] - radius[j])
        out[i] = best
