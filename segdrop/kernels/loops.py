"""The loops that sum the pair fields — each written once, specialised by factory for a field
(`kernels.fields`), a precision and an exponent range (`kernels.special`):

* `near_pair_loop`: the exact pair terms of the sources [a, b) at *two* targets per pass (register
  blocking: each source is loaded once for both; measured 1.5–1.7x over one target per pass),
  velocity, vorticity or both (`VELOCITY`, `VORTICITY`, `BOTH`: the fused pass shares 1/r, r̂ and the
  exponential), each target's own source masked (multiplied by 0, not branched: the loop stays
  vectorisable). ``lanes`` = 0 runs a plain loop; ``lanes`` = L runs blocks of L sources with a
  constant trip count (one full vector, no scalar remainder — in a range of ~50 sources the
  remainder cost as much as the vector part), reading past b into padding columns the caller
  provides (finite values) and masking them out.
* `staged_pair_loop`: `near_pair_loop`'s velocity (no lanes) as three loops over blocks of sources,
  one per stage of the pair field (loop fission: shorter dependency chains in flight at once); the
  direct sums of the Oseen fields run it, and the treecode's gathered float32 near field in the full range.
* `far_pair_loop`: the proxies [f0, f1) at two targets (the treecode's far field).
* `near_loop` / `far_loop`: one target, sources with or without a masked own source (field points,
  Gauss–Seidel, the treecode's exact checks) or proxies (the treecode's vorticity traversal).
* `blocked_near_sum` / `blocked_far_sum`: float32 terms summed in float32 over blocks of
  SOURCE_BLOCK sources, the block sums added in float64, so the rounding of a sum does not grow
  with N (GROMACS and HOOMD-blue sum their mixed-precision forces the same way); float64 runs the
  loop over the whole range.

Every loop visits its sources in a fixed order and returns float64 values; the callers write each
output element from one thread, so results are bitwise independent of the thread count. Arrays:
`kernels.fields` (sources (SOURCE_ROWS, N), proxies (PROXY_ROWS, F), C-contiguous); a target point
is 6 values (`fields.arithmetic(...).point`: hi, lo in float32; p, 0 in float64).
"""
from __future__ import annotations

import functools

import numpy as np

from ._jit import LOOP_FISSION, specialise
from .fields import FIELD_NAMES, OSEEN_PARTICLE, OSEEN_SLIP, arithmetic, pair_field
from .special import EXP_FULL

VELOCITY = 1
VORTICITY = 2
BOTH = VELOCITY | VORTICITY
LANES = 16  # float32 lanes of a 512-bit vector: the blocked loops run in blocks of LANES
SOURCE_BLOCK = 512  # float32 terms summed in float32 over this many sources before joining the float64 total
STAGE_BLOCK = 128  # sources per stage of `staged_pair_loop` (its 8 scratch rows: 8 KB in float64, in L1)
STAGE_ROWS = 8
# the fields whose velocity loops run staged: the Oseen fields (their exponential is the long chain);
# Stokes measured no faster staged (its fused loop is short enough for the reorder window)
STAGED_FIELDS = (OSEEN_SLIP, OSEEN_PARTICLE)


def runs_staged(field: int, precision: str, exp_range: int, mode: int, lanes: int) -> bool:
    """Whether `blocked_near_sum` runs `staged_pair_loop`: velocity only, no lanes, an Oseen field, loop
    fission on for this CPU (`_jit.LOOP_FISSION`), and in float32 only the full exponent range: in the
    short and medium ranges the float32 series has degree 5 and its fused loop is short already —
    measured 0.88x staged in the medium range (A/B in one process, 2-core Zen 3, N = 3000)."""
    return (LOOP_FISSION and mode == VELOCITY and lanes == 0 and field in STAGED_FIELDS
            and (precision == "float64" or exp_range == EXP_FULL))


def _key(name, field, precision, exp_range, *rest):
    return (name, FIELD_NAMES[field], precision, exp_range) + rest


@functools.cache
def near_pair_loop(field: int, precision: str, exp_range: int, mode: int, lanes: int = 0):
    """Inlined ``(p1, own1, p2, own2, sources, a, b, nu, inv_two_nu) -> 12 float64``: Σ over the sources
    [a, b) of u at p1, u at p2, ω at p1, ω at p2 (3 each; the parts ``mode`` leaves out are 0). own1,
    own2: the column (relative to a) of each target's own source, masked (−1 or any column outside:
    none). With ``lanes`` the sources must have finite padding columns up to a + ⌈(b − a)/lanes⌉ lanes."""
    arith = arithmetic(precision)
    pair = pair_field(field, precision, exp_range)
    dtype, zero, one = arith.dtype, arith.zero, arith.one
    views, offset = arith.views, arith.offset
    velocity, vorticity = pair.velocity, pair.vorticity
    with_velocity = bool(mode & VELOCITY)
    with_vorticity = bool(mode & VORTICITY)
    key = _key("near_pair_loop", field, precision, exp_range, mode, lanes)

    @specialise(key, inline="always")
    def masked_add(a0, a1, a2, b0, b1, b2, m1, m2, u, w):
        """(a + m1 u, b + m2 w) for the two targets' running sums a, b and terms u, w (3 each)."""
        return a0 + m1 * u[0], a1 + m1 * u[1], a2 + m1 * u[2], b0 + m2 * w[0], b1 + m2 * w[1], b2 + m2 * w[2]

    @specialise(key, inline="always")
    def accumulate(acc, p1, own1, p2, own2, v, t, count, nu, inv_two_nu):
        a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2 = acc
        r10, r11, r12 = offset(p1, v, t)
        r20, r21, r22 = offset(p2, v, t)
        if lanes:
            m1 = zero if (t == own1 or t >= count) else one
            m2 = zero if (t == own2 or t >= count) else one
        else:
            m1 = zero if t == own1 else one
            m2 = zero if t == own2 else one
        if with_velocity:
            a0, a1, a2, b0, b1, b2 = masked_add(a0, a1, a2, b0, b1, b2, m1, m2,
                                                velocity(r10, r11, r12, v, t, nu, inv_two_nu),
                                                velocity(r20, r21, r22, v, t, nu, inv_two_nu))
        if with_vorticity:
            c0, c1, c2, d0, d1, d2 = masked_add(c0, c1, c2, d0, d1, d2, m1, m2,
                                                vorticity(r10, r11, r12, v, t, nu, inv_two_nu),
                                                vorticity(r20, r21, r22, v, t, nu, inv_two_nu))
        return a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2

    @specialise(key, inline="always")
    def loop(p1, own1, p2, own2, sources, a, b, nu, inv_two_nu):
        nu_p = dtype(nu)
        inv_two_nu_p = dtype(inv_two_nu)
        count = b - a
        acc = (zero, zero, zero, zero, zero, zero, zero, zero, zero, zero, zero, zero)
        if lanes:
            blocks = (count + lanes - 1) // lanes
            v = views(sources, a, a + blocks * lanes)
            for block in range(blocks):
                for lane in range(lanes):
                    acc = accumulate(acc, p1, own1, p2, own2, v, block * lanes + lane, count, nu_p, inv_two_nu_p)
        else:
            v = views(sources, a, b)
            for t in range(count):
                acc = accumulate(acc, p1, own1, p2, own2, v, t, count, nu_p, inv_two_nu_p)
        a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2 = acc
        return (np.float64(a0), np.float64(a1), np.float64(a2), np.float64(b0), np.float64(b1), np.float64(b2),
                np.float64(c0), np.float64(c1), np.float64(c2), np.float64(d0), np.float64(d1), np.float64(d2))

    return loop


@functools.cache
def staged_pair_loop(field: int, precision: str, exp_range: int):
    """Inlined ``(p1, own1, p2, own2, sources, a, b, nu, inv_two_nu, scratch) -> 12 float64``: what
    `near_pair_loop` (mode VELOCITY, no lanes) returns — the velocity at two targets, the vorticity
    slots 0 — by loop fission: over blocks of STAGE_BLOCK sources, one loop computes every pair's 1/r
    and Oseen exponent, a second the exponential's values from them, a third the terms and the masked
    sums (`pair_field`'s three velocity stages; the same operations as the fused loop). scratch:
    (STAGE_ROWS, STAGE_BLOCK) of the precision's type, overwritten.

    Why: a fused Oseen iteration (8 pairs on AVX2) is ~245 instructions whose dependency chain (√, ÷,
    the exponential's series and squarings, the terms) is ~160 cycles; Zen 3's reorder window holds
    about one such iteration, so the loop ran at its chain's latency (docs/performance.md). Each
    stage's iteration is short and independent of the last, so several are in flight at once. Measured
    on the 2-core Zen 3, N = 3000 and 10^4, 2 threads (A/B in one process): slip Oseen 1.20–1.28x,
    particle-convected 1.20–1.26x."""
    arith = arithmetic(precision)
    pair = pair_field(field, precision, exp_range)
    dtype, zero, one = arith.dtype, arith.zero, arith.one
    views, offset = arith.views, arith.offset
    exponent, special, terms = pair.velocity_exponent, pair.velocity_special, pair.velocity_terms
    key = _key("staged_pair_loop", field, precision, exp_range)

    @specialise(key, inline="always")
    def loop(p1, own1, p2, own2, sources, a, b, nu, inv_two_nu, scratch):
        nu_p = dtype(nu)
        inv_two_nu_p = dtype(inv_two_nu)
        inv1 = scratch[0]
        y1 = scratch[1]
        e1 = scratch[2]
        f1 = scratch[3]
        inv2 = scratch[4]
        y2 = scratch[5]
        e2 = scratch[6]
        f2 = scratch[7]
        a0 = a1 = a2 = b0 = b1 = b2 = zero
        for lo in range(a, b, STAGE_BLOCK):
            count = min(lo + STAGE_BLOCK, b) - lo
            v = views(sources, lo, lo + count)
            for t in range(count):
                r10, r11, r12 = offset(p1, v, t)
                r20, r21, r22 = offset(p2, v, t)
                i, y = exponent(r10, r11, r12, v, t, inv_two_nu_p)
                inv1[t] = i
                y1[t] = y
                i, y = exponent(r20, r21, r22, v, t, inv_two_nu_p)
                inv2[t] = i
                y2[t] = y
            for t in range(count):
                e, f = special(y1[t])
                e1[t] = e
                f1[t] = f
                e, f = special(y2[t])
                e2[t] = e
                f2[t] = f
            o1 = own1 - (lo - a)
            o2 = own2 - (lo - a)
            for t in range(count):
                r10, r11, r12 = offset(p1, v, t)
                r20, r21, r22 = offset(p2, v, t)
                m1 = zero if t == o1 else one
                m2 = zero if t == o2 else one
                u0, u1, u2 = terms(r10, r11, r12, inv1[t], y1[t], e1[t], f1[t], v, t, nu_p)
                w0, w1, w2 = terms(r20, r21, r22, inv2[t], y2[t], e2[t], f2[t], v, t, nu_p)
                a0 += m1 * u0
                a1 += m1 * u1
                a2 += m1 * u2
                b0 += m2 * w0
                b1 += m2 * w1
                b2 += m2 * w2
        z = 0.0
        return (np.float64(a0), np.float64(a1), np.float64(a2), np.float64(b0), np.float64(b1), np.float64(b2),
                z, z, z, z, z, z)

    return loop


@functools.cache
def far_pair_loop(field: int, precision: str, exp_range: int):
    """Inlined ``(p1, p2, proxies, f0, f1, nu, inv_two_nu) -> 6 float64``: the velocity of the proxies
    [f0, f1) at the points p1 and p2."""
    arith = arithmetic(precision)
    far_velocity = pair_field(field, precision, exp_range).far_velocity
    dtype, zero = arith.dtype, arith.zero
    proxy_views, offset = arith.proxy_views, arith.offset
    key = _key("far_pair_loop", field, precision, exp_range)

    @specialise(key, inline="always")
    def loop(p1, p2, proxies, f0, f1, nu, inv_two_nu):
        nu_p = dtype(nu)
        inv_two_nu_p = dtype(inv_two_nu)
        pv = proxy_views(proxies, f0, f1)
        a0 = a1 = a2 = b0 = b1 = b2 = zero
        for f in range(f1 - f0):
            r10, r11, r12 = offset(p1, pv, f)
            r20, r21, r22 = offset(p2, pv, f)
            u0, u1, u2 = far_velocity(r10, r11, r12, pv, f, nu_p, inv_two_nu_p)
            w0, w1, w2 = far_velocity(r20, r21, r22, pv, f, nu_p, inv_two_nu_p)
            a0 += u0
            a1 += u1
            a2 += u2
            b0 += w0
            b1 += w1
            b2 += w2
        return np.float64(a0), np.float64(a1), np.float64(a2), np.float64(b0), np.float64(b1), np.float64(b2)

    return loop


@functools.cache
def near_loop(field: int, precision: str, exp_range: int, vorticity: bool, masked: bool):
    """Inlined ``(acc, p, own, sources, a, b, nu, inv_two_nu) -> 3 float64``: acc (3 float64) plus, added
    one by one, the velocity (or, if ``vorticity``, the vorticity) of the sources [a, b) at the point
    p; with ``masked`` the source at column own (relative to a) is left out."""
    arith = arithmetic(precision)
    pair = pair_field(field, precision, exp_range)
    term = pair.vorticity if vorticity else pair.velocity
    dtype, zero, one = arith.dtype, arith.zero, arith.one
    views, offset = arith.views, arith.offset
    key = _key("near_loop", field, precision, exp_range, vorticity, masked)

    @specialise(key, inline="always")
    def loop(acc, p, own, sources, a, b, nu, inv_two_nu):
        nu_p = dtype(nu)
        inv_two_nu_p = dtype(inv_two_nu)
        v = views(sources, a, b)
        u0 = dtype(acc[0])
        u1 = dtype(acc[1])
        u2 = dtype(acc[2])
        for t in range(b - a):
            r0, r1, r2 = offset(p, v, t)
            w0, w1, w2 = term(r0, r1, r2, v, t, nu_p, inv_two_nu_p)
            if masked:
                mask = zero if t == own else one
                u0 += mask * w0
                u1 += mask * w1
                u2 += mask * w2
            else:
                u0 += w0
                u1 += w1
                u2 += w2
        return np.float64(u0), np.float64(u1), np.float64(u2)

    return loop


@functools.cache
def far_loop(field: int, precision: str, exp_range: int, vorticity: bool):
    """Inlined ``(acc, p, proxies, f0, f1, nu, inv_two_nu) -> 3 float64``: acc (3 float64) plus, added one
    by one, the velocity (or, if ``vorticity``, the vorticity) of the proxies [f0, f1) at the point p."""
    arith = arithmetic(precision)
    pair = pair_field(field, precision, exp_range)
    term = pair.far_vorticity if vorticity else pair.far_velocity
    dtype = arith.dtype
    proxy_views, offset = arith.proxy_views, arith.offset
    key = _key("far_loop", field, precision, exp_range, vorticity)

    @specialise(key, inline="always")
    def loop(acc, p, proxies, f0, f1, nu, inv_two_nu):
        nu_p = dtype(nu)
        inv_two_nu_p = dtype(inv_two_nu)
        pv = proxy_views(proxies, f0, f1)
        u0 = dtype(acc[0])
        u1 = dtype(acc[1])
        u2 = dtype(acc[2])
        for f in range(f1 - f0):
            r0, r1, r2 = offset(p, pv, f)
            w0, w1, w2 = term(r0, r1, r2, pv, f, nu_p, inv_two_nu_p)
            u0 += w0
            u1 += w1
            u2 += w2
        return np.float64(u0), np.float64(u1), np.float64(u2)

    return loop


@functools.cache
def blocked_near_sum(field: int, precision: str, exp_range: int, mode: int, lanes: int = 0):
    """Inlined ``(p1, own1, p2, own2, sources, n, nu, inv_two_nu) -> 12 float64``: `near_pair_loop` over
    the sources [0, n) — in float32 over blocks of SOURCE_BLOCK, each block's float32 sum added to
    float64 totals; in float64 over the whole range at once. own1, own2: columns in [0, n). Where
    `runs_staged` says so, the loop is `staged_pair_loop`, with its scratch allocated once per call."""
    staged = runs_staged(field, precision, exp_range, mode, lanes)
    loop = staged_pair_loop(field, precision, exp_range) if staged else near_pair_loop(field, precision, exp_range,
                                                                                         mode, lanes)
    dtype = np.dtype(precision).type
    blocked = precision == "float32"
    key = _key("blocked_near_sum", field, precision, exp_range, mode, lanes)

    @specialise(key, inline="always")
    def total(p1, own1, p2, own2, sources, n, nu, inv_two_nu):
        if staged:  # a compile-time constant: the other branch is not compiled
            scratch = np.empty((STAGE_ROWS, STAGE_BLOCK), dtype)
            if not blocked:
                return loop(p1, own1, p2, own2, sources, 0, n, nu, inv_two_nu, scratch)
        elif not blocked:
            return loop(p1, own1, p2, own2, sources, 0, n, nu, inv_two_nu)
        t0 = t1 = t2 = t3 = t4 = t5 = t6 = t7 = t8 = t9 = t10 = t11 = 0.0
        for lo in range(0, n, SOURCE_BLOCK):
            if staged:
                r = loop(p1, own1 - lo, p2, own2 - lo, sources, lo, min(lo + SOURCE_BLOCK, n), nu, inv_two_nu,
                         scratch)
            else:
                r = loop(p1, own1 - lo, p2, own2 - lo, sources, lo, min(lo + SOURCE_BLOCK, n), nu, inv_two_nu)
            t0 += r[0]
            t1 += r[1]
            t2 += r[2]
            t3 += r[3]
            t4 += r[4]
            t5 += r[5]
            t6 += r[6]
            t7 += r[7]
            t8 += r[8]
            t9 += r[9]
            t10 += r[10]
            t11 += r[11]
        return t0, t1, t2, t3, t4, t5, t6, t7, t8, t9, t10, t11

    return total


@functools.cache
def blocked_far_sum(field: int, precision: str, exp_range: int):
    """Inlined ``(acc, p1, p2, proxies, f, nu, inv_two_nu) -> 6 float64``: acc (6 float64) plus
    `far_pair_loop` over the proxies [0, f), blocked as `blocked_near_sum` (continuing from acc, so a
    near and a far sum add up in one sequence)."""
    loop = far_pair_loop(field, precision, exp_range)
    blocked = precision == "float32"
    key = _key("blocked_far_sum", field, precision, exp_range)

    @specialise(key, inline="always")
    def total(acc, p1, p2, proxies, f, nu, inv_two_nu):
        t0, t1, t2, t3, t4, t5 = acc
        step = SOURCE_BLOCK if blocked else max(f, 1)
        for lo in range(0, f, step):
            r = loop(p1, p2, proxies, lo, min(lo + step, f), nu, inv_two_nu)
            t0 += r[0]
            t1 += r[1]
            t2 += r[2]
            t3 += r[3]
            t4 += r[4]
            t5 += r[5]
        return t0, t1, t2, t3, t4, t5

    return total
