"""Geometric reductions over particle pairs (diagnostics): pure Numba."""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange
from .neighbours import neighbour_pairs


@jit(parallel=True)
def nearest_gap(x, radius, out):
    """out[i] = min_{j≠i} (|x_i − x_j| − a_i − a_j): surface gap to the nearest sphere (N,). O(N²): the
    plain reference of `smallest_gap` (tests), not for runs."""
    n = x.shape[0]
    for i in prange(n):
        best = math.inf
        for j in range(n):
            if j != i:
                d = math.sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
                best = min(best, d - radius[i] - radius[j])
        out[i] = best


@jit
def _smallest_listed_gap(x, radius, pairs):
    """min over the pairs (P, 2) of |x_i − x_j| − a_i − a_j, each pair in both orders of the radii's
    subtraction, so that the value is `nearest_gap`'s minimum to the bit."""
    best = math.inf
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        d = math.sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
        best = min(best, d - radius[i] - radius[j], d - radius[j] - radius[i])
    return best


def smallest_gap(x: np.ndarray, radius: np.ndarray) -> float:
    """The smallest surface gap min_{i≠j} (|x_i − x_j| − a_i − a_j) in L of positions x (N, 3) and radii
    (N,) (inf below two particles), exactly — equal to ``nearest_gap(...).min()`` — in O(N log N): the
    pairs within a_i + a_j + skin (`neighbours.neighbour_pairs`, a cell list) for a skin that grows
    fourfold from 2 a_max until a listed pair's gap is at most skin/2; every unlisted pair's gap is ≥ skin, so
    that pair is the smallest. Why: the O(N²) scan ran at every frame and took 15 s at N = 10^5 on the
    2-core Zen 3 — 170 s of a 10^5-droplet run to t* = 1 (docs/performance.md)."""
    if x.shape[0] < 2:
        return math.inf
    x = np.ascontiguousarray(x, dtype=np.float64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    largest = float(radius.max())
    skin = 2.0 * largest if largest > 0.0 else 1e-12
    while True:
        pairs = neighbour_pairs(x, radius, skin)
        if len(pairs):
            best = _smallest_listed_gap(x, radius, pairs)
            if best <= 0.5 * skin:
                return float(best)
        skin *= 4.0  # (a dilute droplet's closest pair lies ~100 diameters apart: a few passes, not a dozen)
