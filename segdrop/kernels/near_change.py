"""The near part's change for the multi-rate far field (`model.multirate`): between two full pair sums a
particle's velocity is carried as the full sum at the last refresh plus the change, since then, of the
pair terms of its near neighbours — the only terms that change on the short time scale.

For target i and each neighbour j within ``outer`` of it now::

    Δu_i = Σ_j w(|x_i − x_j|) [ u^(j)(x_i − x_j; now) − u^(j)(x̂_i − x̂_j; reference) ]

u^(j) the pair field of `kernels.fields` (any of the three, float64, full exponent range), "now" and
"reference" two float64 source arrays (SOURCE_ROWS, N) (`kernels.direct.fill_sources`) — positions,
slips and convection velocities now and at the refresh — and w the switch 1 for r ≤ inner, 0 for
r ≥ outer, smooth between (1 − 3σ² + 2σ³, σ = (r − inner)/(outer − inner)): a pair entering the near
set brings its change in gradually, so the carried field has no jump when the set changes. The
neighbour set is a CSR list over both directions (`both_ways`), each target's neighbours in increasing
index order and each target summed by one thread: the result does not depend on the thread count.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ._jit import jit, prange, specialise
from .fields import FIELD_NAMES, POS, arithmetic, pair_field
from .special import EXP_FULL


@jit
def both_ways(pairs, n):
    """CSR neighbour lists from pairs (P, 2) int64, i < j, sorted by (i, j): (start (n + 1,), neighbour
    (2P,)), target i's neighbours neighbour[start[i]:start[i + 1]] in increasing order."""
    count = np.zeros(n + 1, np.int64)
    for p in range(pairs.shape[0]):
        count[pairs[p, 0] + 1] += 1
        count[pairs[p, 1] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    neighbour = np.empty(2 * pairs.shape[0], np.int64)
    # pairs sorted by (i, j): target j's lower neighbours i arrive in increasing i before any of its
    # higher neighbours, which arrive (as j of its own rows) in increasing order after them
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        neighbour[fill[j]] = i
        fill[j] += 1
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        neighbour[fill[i]] = j
        fill[i] += 1
    return start, neighbour


@jit(inline="always")
def switch(r, inner, outer):
    """1 for r ≤ inner, 0 for r ≥ outer, 1 − 3σ² + 2σ³ between (σ = (r − inner)/(outer − inner))."""
    if r <= inner:
        return 1.0
    if r >= outer:
        return 0.0
    s = (r - inner) / (outer - inner)
    return 1.0 - s * s * (3.0 - 2.0 * s)


@functools.cache
def near_change_kernel(field: int):
    """Parallel ``(start, neighbour, now, reference, nu, inner, outer, out)``: Δu (module doc) of every
    target into out (3, N) float64; now, reference (SOURCE_ROWS, N) float64."""
    arith = arithmetic("float64")
    velocity = pair_field(field, "float64", EXP_FULL).velocity
    views, offset, point = arith.views, arith.offset, arith.point
    inv_two_nu_of = 0.5
    key = ("near_change", FIELD_NAMES[field])

    @specialise(key, parallel=True)
    def kernel(start, neighbour, now, reference, nu, inner, outer, out):
        inv_two_nu = inv_two_nu_of / nu
        n = now.shape[1]
        v_now = views(now, 0, n)
        v_ref = views(reference, 0, n)
        for i in prange(n):
            p_now = point(now[POS, i], now[POS + 1, i], now[POS + 2, i])
            p_ref = point(reference[POS, i], reference[POS + 1, i], reference[POS + 2, i])
            u0 = 0.0
            u1 = 0.0
            u2 = 0.0
            for k in range(start[i], start[i + 1]):
                j = neighbour[k]
                r0, r1, r2 = offset(p_now, v_now, j)
                w = switch(math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), inner, outer)
                if w == 0.0:
                    continue
                a0, a1, a2 = velocity(r0, r1, r2, v_now, j, nu, inv_two_nu)
                q0, q1, q2 = offset(p_ref, v_ref, j)
                b0, b1, b2 = velocity(q0, q1, q2, v_ref, j, nu, inv_two_nu)
                u0 += w * (a0 - b0)
                u1 += w * (a1 - b1)
                u2 += w * (a2 - b2)
            out[0, i] = u0
            out[1, i] = u1
            out[2, i] = u2

    return kernel
