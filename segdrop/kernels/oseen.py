"""Oseen / Stokes pair sums (SPEC §4): fluid velocity and vorticity induced by translating spheres.

Every quantity is dimensionless (lengths in L, velocities in U). The kernels take SoA arrays —
positions, slips and outputs ``(3, N) float64`` C-contiguous, radii ``(N,)`` — because that
layout vectorises the inner loop (measured: 2.5x faster than AoS ``(N, 3)`` for the Oseen sum,
see ``segdrop bench kernel``); the Python wrappers below accept and return ``(N, 3)``.

The field of sphere j (radius a, slip s, speed S = |s|) at r = x − x_j, written so that it
needs no local frame and no unit vector e_j::

    X   = (S r + r·s) / (2 ν)              (= Re_j (r/a)(1 + cos θ)/2, radius-based Re_j)
    E   = exp(−X)
    u_r = −(a/r)³ (r̂·s)/2 − (3/4)(a/r)(S − r̂·s) E + (3/2) ν (a/r²) (1 − E)
    A   = (a/r) [ (a/r)²/4 + (3/4) E ]
    u   = (u_r − A r̂·s) r̂ + A s

which is eq. 3.1 with the source term S (a/r)² · 3/(2 Re_j) · (1 − E) simplified using
Re_j = a S/ν; 1 − E is computed without cancellation (`exp_neg_and_one_minus`), so S = 0 gives
exactly zero and small Re loses nothing. The Stokes limit (ν → ∞, where ν(1 − E) →
(S + r̂·s) r/2) is a separate kernel: Stokeslet + potential doublet.
Its curl (derived symbolically, checked against finite differences in the tests) is::

    ω = (3a / 4r²) (2 + S r/ν) E (s × r̂)

Close-pair guard (until contacts keep particles apart): if the target lies inside the source
sphere (r < a) the field is evaluated at distance a along the same direction (where it equals
the sphere's own velocity to O(Re)); a target exactly at the source centre gets u = A s with
r̂ = 0. The field therefore stays finite for any configuration.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange

TINY_SQUARED_DISTANCE = 1e-200  # keeps 1/r finite at r = 0 so that r̂ = 0 there instead of NaN
EXP_ARG_MAX = 40.0  # exp(−40) = 4e-18: beyond this E is below double precision of every term


@jit(inline="always")
def _one_minus_exp_ratio(z, top=1.0 / 39916800.0):
    """p(z) = (1 − e^{−z})/z by Horner on its Taylor series Σ_n (−z)^n/(n + 1)!, starting from ``top``
    as the coefficient of z^10: 1/11! gives degree 10 (truncation < z^11/12! < 1.5e-18 for
    0 ≤ z ≤ EXP_SHORT_MAX); 1/11! − z/12! gives degree 11 (`exp_neg_and_one_minus`)."""
    p = top
    p = p * -z + 1.0 / 3628800.0
    p = p * -z + 1.0 / 362880.0
    p = p * -z + 1.0 / 40320.0
    p = p * -z + 1.0 / 5040.0
    p = p * -z + 1.0 / 720.0
    p = p * -z + 1.0 / 120.0
    p = p * -z + 1.0 / 24.0
    p = p * -z + 1.0 / 6.0
    p = p * -z + 0.5
    return p * -z + 1.0


@jit(inline="always")
def exp_neg_and_one_minus(y):
    """(e^{−y}, 1 − e^{−y}) for y ≥ 0, branch-free and vectorisable, both to ~1e-14 relative.

    ``math.exp`` does not vectorise with the PyPI llvmlite (no SVML), so: clamp y to
    [0, EXP_ARG_MAX], take z = y/128, evaluate p(z) = (1 − e^{−z})/z by its Taylor series
    (degree 11, truncation < 2e-16 for z ≤ 0.3125), set w = e^{−z} = 1 − z p(z), then square w
    seven times. The complement comes from the telescoping product
    1 − w^128 = (1 − w) Π_{k<7} (1 + w^{2^k}) with 1 − w = z p(z), so it keeps full *relative*
    accuracy for tiny y (this replaces expm1 and needs no division). Clamping is harmless: for
    y > 40 the true values differ from the clamped ones by < 5e-18 absolute.
    """
    z = min(max(y, 0.0), EXP_ARG_MAX) * (1.0 / 128.0)
    p = _one_minus_exp_ratio(z, (1.0 / 479001600.0) * -z + 1.0 / 39916800.0)  # degree 11
    one_minus_w = z * p
    w = 1.0 - one_minus_w
    product = 1.0 + w
    w = w * w
    product *= 1.0 + w
    w = w * w
    product *= 1.0 + w
    w = w * w
    product *= 1.0 + w
    w = w * w
    product *= 1.0 + w
    w = w * w
    product *= 1.0 + w
    w = w * w
    product *= 1.0 + w
    w = w * w
    return w, one_minus_w * product


# How far the exponent of an evaluation can reach decides how `exp_neg_and_one_minus_in` computes
# e^{-y}: every pair's y = (S + r̂·s) r_eval/2ν is at most S_max max(D, a_max)/ν (D the diagonal of
# the particles' bounding box), bounded once per evaluation by `exp_range_for`. A compact droplet's
# evaluations stay below 0.125 (the 10^5 droplet: 0.017) and the thesis case's near 1, where the
# full 7-squaring form of `exp_neg_and_one_minus` wastes most of its work: the 33 flops of the
# exponential were 60% of an Oseen pair (Oseen 370 vs Stokes 1102 M pairs/s).
EXP_SHORT = 0  # y ≤ EXP_SHORT_MAX: the degree-10 series alone (13 flops)
EXP_MEDIUM = 1  # y ≤ EXP_MEDIUM_MAX: series at y/8, three squarings (22 flops)
EXP_FULL = 2  # any y: `exp_neg_and_one_minus` (33 flops)
EXP_SHORT_MAX = 0.125
EXP_MEDIUM_MAX = 8.0 * EXP_SHORT_MAX


@jit(inline="always")
def exp_neg_and_one_minus_in(y, exp_range):
    """(e^{−y}, 1 − e^{−y}) for 0 ≤ y within ``exp_range`` (a literal at the call site: EXP_SHORT for
    y ≤ EXP_SHORT_MAX, EXP_MEDIUM for y ≤ EXP_MEDIUM_MAX, EXP_FULL for any y), both to ~1e-15
    relative, branch-free. The complement keeps full relative accuracy for tiny y as in
    `exp_neg_and_one_minus` (1 − w^8 = (1 − w)(1 + w)(1 + w²)(1 + w⁴) for the medium range). A y
    slightly beyond its range (rounding in the caller's bound) loses nothing measurable: the
    series' truncation grows as y^11."""
    if exp_range == EXP_SHORT:
        z = max(y, 0.0)
        one_minus = z * _one_minus_exp_ratio(z)
        return 1.0 - one_minus, one_minus
    if exp_range == EXP_MEDIUM:
        z = max(y, 0.0) * 0.125
        one_minus_w = z * _one_minus_exp_ratio(z)
        w = 1.0 - one_minus_w
        product = 1.0 + w
        w = w * w
        product *= 1.0 + w
        w = w * w
        product *= 1.0 + w
        w = w * w
        return w, one_minus_w * product
    return exp_neg_and_one_minus(y)


def exp_range_for(bound: float) -> int:
    """The cheapest exponential range (EXP_SHORT, EXP_MEDIUM, EXP_FULL) that covers exponents up to
    ``bound`` (e.g. S_max max(D, a_max)/ν for an Oseen evaluation)."""
    if bound <= EXP_SHORT_MAX:
        return EXP_SHORT
    if bound <= EXP_MEDIUM_MAX:
        return EXP_MEDIUM
    return EXP_FULL


def oseen_exp_range(x, radius, speed, nu: float) -> int:
    """`exp_range_for` the slip-Oseen exponents of one evaluation: x (3, N) SoA, radius and speed
    |s| (N,). Every pair's (S + r̂·s) r_eval/2ν ≤ S_max max(D, a_max)/ν."""
    if speed.shape[0] == 0:
        return EXP_SHORT
    return exp_range_for(_speed_times_size(x, radius, speed) / nu)


@jit
def _speed_times_size(x, radius, speed):
    """max|s| · max(D, a_max) for x (3, N) (D: bounding-box diagonal) in one compiled pass — the
    NumPy reductions cost ~20 µs per evaluation, which a small droplet's spin evaluations felt."""
    n = speed.shape[0]
    lo0 = hi0 = x[0, 0]
    lo1 = hi1 = x[1, 0]
    lo2 = hi2 = x[2, 0]
    top_speed = 0.0
    top_radius = 0.0
    for j in range(n):
        lo0 = min(lo0, x[0, j])
        hi0 = max(hi0, x[0, j])
        lo1 = min(lo1, x[1, j])
        hi1 = max(hi1, x[1, j])
        lo2 = min(lo2, x[2, j])
        hi2 = max(hi2, x[2, j])
        top_speed = max(top_speed, speed[j])
        top_radius = max(top_radius, radius[j])
    diagonal = math.sqrt((hi0 - lo0) ** 2 + (hi1 - lo1) ** 2 + (hi2 - lo2) ** 2)
    return top_speed * max(diagonal, top_radius)


@jit(inline="always")
def _pair_velocity(rx, ry, rz, a, inv_a, sx, sy, sz, speed, nu, inv_two_nu, oseen, exp_range=EXP_FULL):
    """Velocity at offset (rx, ry, rz) from a sphere (radius a, 1/a, slip s, |s|). Returns 3 floats.
    ``exp_range`` (a literal): the range of the Oseen exponent, see `exp_neg_and_one_minus_in`.

    The source term 0.75 q (S + r̂·s) φ1 is written as (3/2) ν q (1 − E) / r_eval, with 1 − E
    from `exp_neg_and_one_minus` (no cancellation, no extra division).
    """
    r2 = max(rx * rx + ry * ry + rz * rz, TINY_SQUARED_DISTANCE)
    inv_r = 1.0 / math.sqrt(r2)
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    inv_r_eval = min(inv_r, inv_a)  # r_eval = max(r, a): the close-pair guard
    q = a * inv_r_eval
    rs = hx * sx + hy * sy + hz * sz
    if oseen:
        r_eval = max(r2 * inv_r, a)
        e, one_minus_e = exp_neg_and_one_minus_in((speed + rs) * r_eval * inv_two_nu, exp_range)
        u_r = -0.5 * q * q * q * rs - 0.75 * q * (speed - rs) * e + 1.5 * nu * q * inv_r_eval * one_minus_e
        big_a = q * (0.25 * q * q + 0.75 * e)
        radial = u_r - big_a * rs
    else:  # Stokeslet + doublet, simplified: u = 0.75 q (1 − q²)(r̂·s) r̂ + q (0.75 + 0.25 q²) s
        q2 = q * q
        radial = 0.75 * q * (1.0 - q2) * rs
        big_a = q * (0.75 + 0.25 * q2)
    return radial * hx + big_a * sx, radial * hy + big_a * sy, radial * hz + big_a * sz


@jit(inline="always")
def _pair_vorticity(rx, ry, rz, a, inv_a, sx, sy, sz, speed, nu, inv_two_nu, oseen, exp_range=EXP_FULL):
    """Vorticity at offset r from a sphere (radius a, slip s). Returns 3 floats. ``exp_range`` as in
    `_pair_velocity` (the exponent is the same)."""
    r2 = max(rx * rx + ry * ry + rz * rz, TINY_SQUARED_DISTANCE)
    inv_r = 1.0 / math.sqrt(r2)
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    inv_r_eval = min(inv_r, inv_a)
    if oseen:
        r_eval = max(r2 * inv_r, a)
        rs = hx * sx + hy * sy + hz * sz
        e, _ = exp_neg_and_one_minus_in((speed + rs) * r_eval * inv_two_nu, exp_range)
        coef = 0.75 * a * inv_r_eval * inv_r_eval * (2.0 + 2.0 * speed * r_eval * inv_two_nu) * e
    else:
        coef = 1.5 * a * inv_r_eval * inv_r_eval
    return coef * (sy * hz - sz * hy), coef * (sz * hx - sx * hz), coef * (sx * hy - sy * hx)


@jit(inline="always")
def _sum_at(px, py, pz, lo, hi, x, radius, inv_radius, slip, speed, nu, inv_two_nu, oseen, vorticity):
    """Σ over sources j in [lo, hi) at the point p. SoA inputs: x, slip (3, N)."""
    acc0 = 0.0
    acc1 = 0.0
    acc2 = 0.0
    for j in range(lo, hi):
        if vorticity:
            w0, w1, w2 = _pair_vorticity(px - x[0, j], py - x[1, j], pz - x[2, j], radius[j], inv_radius[j],
                                         slip[0, j], slip[1, j], slip[2, j], speed[j], nu, inv_two_nu, oseen)
        else:
            w0, w1, w2 = _pair_velocity(px - x[0, j], py - x[1, j], pz - x[2, j], radius[j], inv_radius[j],
                                        slip[0, j], slip[1, j], slip[2, j], speed[j], nu, inv_two_nu, oseen)
        acc0 += w0
        acc1 += w1
        acc2 += w2
    return acc0, acc1, acc2


@jit(inline="always")
def _sum_at_particle(i, x, radius, inv_radius, slip, speed, nu, inv_two_nu, oseen, vorticity):
    """Sum over j ≠ i at particle i: two loops instead of a branch, so both vectorise."""
    n = x.shape[1]
    a0, a1, a2 = _sum_at(x[0, i], x[1, i], x[2, i], 0, i, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                         oseen, vorticity)
    b0, b1, b2 = _sum_at(x[0, i], x[1, i], x[2, i], i + 1, n, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                         oseen, vorticity)
    return a0 + b0, a1 + b1, a2 + b2


@jit
def slip_speed(slip, out):
    """|s_j| for slip (3, N) into out (N,)."""
    for j in range(slip.shape[1]):
        out[j] = math.sqrt(slip[0, j] ** 2 + slip[1, j] ** 2 + slip[2, j] ** 2)


@jit(inline="always")
def _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu, oseen, exp_range=EXP_FULL,
                          vorticity=False):
    """Σ_{j≠i} at targets i1 and i2 in one pass over the sources (each source loaded once for both);
    self terms are finite (the guard) and multiplied by 0. Velocity, or vorticity if ``vorticity`` (a
    literal). Returns 6 floats."""
    p10 = x[0, i1]
    p11 = x[1, i1]
    p12 = x[2, i1]
    p20 = x[0, i2]
    p21 = x[1, i2]
    p22 = x[2, i2]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    for j in range(x.shape[1]):
        xj0 = x[0, j]
        xj1 = x[1, j]
        xj2 = x[2, j]
        aj = radius[j]
        ia = inv_radius[j]
        s0 = slip[0, j]
        s1 = slip[1, j]
        s2 = slip[2, j]
        sp = speed[j]
        if vorticity:
            w0, w1, w2 = _pair_vorticity(p10 - xj0, p11 - xj1, p12 - xj2, aj, ia, s0, s1, s2, sp, nu, inv_two_nu,
                                         oseen, exp_range)
            v0, v1, v2 = _pair_vorticity(p20 - xj0, p21 - xj1, p22 - xj2, aj, ia, s0, s1, s2, sp, nu, inv_two_nu,
                                         oseen, exp_range)
        else:
            w0, w1, w2 = _pair_velocity(p10 - xj0, p11 - xj1, p12 - xj2, aj, ia, s0, s1, s2, sp, nu, inv_two_nu,
                                        oseen, exp_range)
            v0, v1, v2 = _pair_velocity(p20 - xj0, p21 - xj1, p22 - xj2, aj, ia, s0, s1, s2, sp, nu, inv_two_nu,
                                        oseen, exp_range)
        m1 = 0.0 if j == i1 else 1.0
        m2 = 0.0 if j == i2 else 1.0
        a0 += m1 * w0
        a1 += m1 * w1
        a2 += m1 * w2
        b0 += m2 * v0
        b1 += m2 * v1
        b2 += m2 * v2
    return a0, a1, a2, b0, b1, b2


@jit(inline="always")
def _velocity_and_vorticity_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu, oseen,
                                             exp_range):
    """As `_sum_at_two_particles`, velocity and vorticity together in one pass over the sources: the
    two pair functions are inlined side by side, so the compiler computes their common terms (1/r,
    r̂, the exponential) once. Returns 12 floats: u at i1, u at i2, ω at i1, ω at i2."""
    p10 = x[0, i1]
    p11 = x[1, i1]
    p12 = x[2, i1]
    p20 = x[0, i2]
    p21 = x[1, i2]
    p22 = x[2, i2]
    a0 = a1 = a2 = b0 = b1 = b2 = 0.0
    c0 = c1 = c2 = d0 = d1 = d2 = 0.0
    for j in range(x.shape[1]):
        xj0 = x[0, j]
        xj1 = x[1, j]
        xj2 = x[2, j]
        aj = radius[j]
        ia = inv_radius[j]
        s0 = slip[0, j]
        s1 = slip[1, j]
        s2 = slip[2, j]
        sp = speed[j]
        r10 = p10 - xj0
        r11 = p11 - xj1
        r12 = p12 - xj2
        r20 = p20 - xj0
        r21 = p21 - xj1
        r22 = p22 - xj2
        u0, u1, u2 = _pair_velocity(r10, r11, r12, aj, ia, s0, s1, s2, sp, nu, inv_two_nu, oseen, exp_range)
        v0, v1, v2 = _pair_velocity(r20, r21, r22, aj, ia, s0, s1, s2, sp, nu, inv_two_nu, oseen, exp_range)
        w0, w1, w2 = _pair_vorticity(r10, r11, r12, aj, ia, s0, s1, s2, sp, nu, inv_two_nu, oseen, exp_range)
        z0, z1, z2 = _pair_vorticity(r20, r21, r22, aj, ia, s0, s1, s2, sp, nu, inv_two_nu, oseen, exp_range)
        m1 = 0.0 if j == i1 else 1.0
        m2 = 0.0 if j == i2 else 1.0
        a0 += m1 * u0
        a1 += m1 * u1
        a2 += m1 * u2
        b0 += m2 * v0
        b1 += m2 * v1
        b2 += m2 * v2
        c0 += m1 * w0
        c1 += m1 * w1
        c2 += m1 * w2
        d0 += m2 * z0
        d1 += m2 * z1
        d2 += m2 * z2
    return a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2


@jit(parallel=True)
def velocity_and_vorticity_at_particles(x, radius, inv_radius, slip, speed, nu, oseen, order, flagged, out, omega,
                                        exp_range=EXP_FULL):
    """u at every particle into out (3, N) and, in the same pass over the sources, ω at the first
    ``flagged`` particles of ``order`` (N,: a permutation of the targets, those needing ω first) into
    omega (3, flagged), in order. Targets two per pass as `velocity_at_particles_oseen` (pairs of
    consecutive entries of order), each pair written by one thread: thread-count independent."""
    inv_two_nu = 0.5 / nu if oseen else 0.0
    n = x.shape[1]
    for b in prange((n + 1) // 2):
        p1 = 2 * b
        p2 = min(p1 + 1, n - 1)
        i1 = order[p1]
        i2 = order[p2]
        if p1 < flagged:
            if not oseen:
                a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2 = _velocity_and_vorticity_at_two_particles(
                    i1, i2, x, radius, inv_radius, slip, speed, nu, 0.0, False, EXP_FULL)
            elif exp_range == EXP_SHORT:
                a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2 = _velocity_and_vorticity_at_two_particles(
                    i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu, True, EXP_SHORT)
            elif exp_range == EXP_MEDIUM:
                a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2 = _velocity_and_vorticity_at_two_particles(
                    i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu, True, EXP_MEDIUM)
            else:
                a0, a1, a2, b0, b1, b2, c0, c1, c2, d0, d1, d2 = _velocity_and_vorticity_at_two_particles(
                    i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu, True, EXP_FULL)
            omega[0, p1] = c0
            omega[1, p1] = c1
            omega[2, p1] = c2
            if p2 < flagged:
                omega[0, p2] = d0
                omega[1, p2] = d1
                omega[2, p2] = d2
        elif not oseen:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, 1.0, 0.0, False)
        elif exp_range == EXP_SHORT:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                                                           True, EXP_SHORT)
        elif exp_range == EXP_MEDIUM:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                                                           True, EXP_MEDIUM)
        else:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                                                           True, EXP_FULL)
        out[0, i1] = a0
        out[1, i1] = a1
        out[2, i1] = a2
        out[0, i2] = b0
        out[1, i2] = b1
        out[2, i2] = b2


def velocity_at_particles_oseen(x, radius, inv_radius, slip, speed, nu, out, exp_range=EXP_FULL):
    """u_i = Σ_{j≠i} u^(j)(x_i), Oseen field. x, slip, out: (3, N) SoA; radius, 1/radius, speed: (N,); nu = ν*;
    exp_range: a bound on every pair's Oseen exponent (`oseen_exp_range`; EXP_FULL is always right).

    `velocity_and_vorticity_at_particles` with no vorticity targets, in index order: targets are
    processed in pairs (register blocking: one load of each source serves two targets; measured
    1.5–1.7x over one target per pass). Each pair of outputs is written by one thread, in a fixed
    source order, so results do not depend on the thread count. The exponent's range is switched
    outside the source loop, so each of the three loops vectorises.
    """
    velocity_and_vorticity_at_particles(x, radius, inv_radius, slip, speed, nu, True, np.arange(x.shape[1]), 0, out,
                                        _NO_VORTICITY, exp_range)


def velocity_at_particles_stokes(x, radius, inv_radius, slip, speed, nu, out):
    """As `velocity_at_particles_oseen` with the Stokes field (nu ignored)."""
    velocity_and_vorticity_at_particles(x, radius, inv_radius, slip, speed, 1.0, False, np.arange(x.shape[1]), 0, out,
                                        _NO_VORTICITY, EXP_FULL)


_NO_VORTICITY = np.empty((3, 0))


@jit(parallel=True)
def vorticity_at_particles(x, radius, inv_radius, slip, speed, nu, oseen, out):
    """ω_i = curl of Σ_{j≠i} u^(j) at x_i. Shapes as `velocity_at_particles_oseen`."""
    inv_two_nu = 0.5 / nu if oseen else 0.0
    for i in prange(x.shape[1]):
        if oseen:
            w0, w1, w2 = _sum_at_particle(i, x, radius, inv_radius, slip, speed, nu, inv_two_nu, True, True)
        else:
            w0, w1, w2 = _sum_at_particle(i, x, radius, inv_radius, slip, speed, nu, 0.0, False, True)
        out[0, i] = w0
        out[1, i] = w1
        out[2, i] = w2


@jit(parallel=True)
def vorticity_at_targets(targets, x, radius, inv_radius, slip, speed, nu, oseen, out, exp_range=EXP_FULL):
    """ω at the particles listed in targets (M,) from all others (self excluded) into out (3, M);
    exp_range as in `velocity_at_particles_oseen`. Targets two per pass over the sources (as the
    velocity), each pair written by one thread: thread-count independent."""
    inv_two_nu = 0.5 / nu if oseen else 0.0
    m_total = targets.shape[0]
    for b in prange((m_total + 1) // 2):
        m1 = 2 * b
        m2 = min(m1 + 1, m_total - 1)
        i1 = targets[m1]
        i2 = targets[m2]
        if not oseen:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, 0.0, False,
                                                           EXP_FULL, True)
        elif exp_range == EXP_SHORT:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                                                           True, EXP_SHORT, True)
        elif exp_range == EXP_MEDIUM:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                                                           True, EXP_MEDIUM, True)
        else:
            a0, a1, a2, b0, b1, b2 = _sum_at_two_particles(i1, i2, x, radius, inv_radius, slip, speed, nu, inv_two_nu,
                                                           True, EXP_FULL, True)
        out[0, m1] = a0
        out[1, m1] = a1
        out[2, m1] = a2
        out[0, m2] = b0
        out[1, m2] = b1
        out[2, m2] = b2


@jit(parallel=True)
def velocity_at_points(points, x, radius, inv_radius, slip, speed, nu, oseen, out):
    """Fluid velocity at field points (3, M) induced by all N spheres (no exclusion) into out (3, M)."""
    n = x.shape[1]
    inv_two_nu = 0.5 / nu if oseen else 0.0
    for m in prange(points.shape[1]):
        if oseen:
            u0, u1, u2 = _sum_at(points[0, m], points[1, m], points[2, m], 0, n, x, radius, inv_radius, slip, speed,
                                 nu, inv_two_nu, True, False)
        else:
            u0, u1, u2 = _sum_at(points[0, m], points[1, m], points[2, m], 0, n, x, radius, inv_radius, slip, speed,
                                 nu, 0.0, False, False)
        out[0, m] = u0
        out[1, m] = u1
        out[2, m] = u2


@jit
def gauss_seidel_sweep(x, radius, inv_radius, slip, speed, nu, oseen, rhs, kappa):
    """One in-place Gauss–Seidel sweep of s_i = rhs_i − κ_i Σ_{j≠i} u^(j)(x_i; s_j); SoA (3, N), kappa (N,).

    Each particle's field uses its *current* slip and speed (Re lagged by one update, as in the
    thesis); slip and speed are updated in place. Sequential by nature.
    """
    inv_two_nu = 0.5 / nu if oseen else 0.0
    for i in range(x.shape[1]):
        if oseen:
            u0, u1, u2 = _sum_at_particle(i, x, radius, inv_radius, slip, speed, nu, inv_two_nu, True, False)
        else:
            u0, u1, u2 = _sum_at_particle(i, x, radius, inv_radius, slip, speed, nu, 0.0, False, False)
        slip[0, i] = rhs[0, i] - kappa[i] * u0
        slip[1, i] = rhs[1, i] - kappa[i] * u1
        slip[2, i] = rhs[2, i] - kappa[i] * u2
        speed[i] = math.sqrt(slip[0, i] ** 2 + slip[1, i] ** 2 + slip[2, i] ** 2)


@jit
def serial_dot(a, b):
    """Σ a_k b_k over flattened float64 arrays, in a fixed order (bitwise reproducible)."""
    fa = a.ravel()
    fb = b.ravel()
    acc = 0.0
    for k in range(fa.shape[0]):
        acc += fa[k] * fb[k]
    return acc


class PairSumWorkspace:
    """Reusable SoA buffers for repeated pair sums over one set of spheres (radii fixed)."""

    def __init__(self, radius: np.ndarray, nu: float, oseen: bool):
        self.radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
        self.inv_radius = 1.0 / self.radius
        self.nu = float(nu) if oseen else 1.0
        self.oseen = bool(oseen)
        n = self.radius.shape[0]
        self.x = np.empty((3, n))
        self.slip = np.empty((3, n))
        self.out = np.empty((3, n))
        self.speed = np.empty(n)

    def load(self, x: np.ndarray, slip: np.ndarray) -> None:
        """Copy positions and slips (N, 3) into the SoA buffers and update |s|."""
        self.x[...] = x.T
        self.slip[...] = slip.T
        slip_speed(self.slip, self.speed)

    def _exp_range(self) -> int:
        return oseen_exp_range(self.x, self.radius, self.speed, self.nu) if self.oseen else EXP_FULL

    def _sum(self, order: np.ndarray, flagged: int, omega: np.ndarray) -> None:
        """u at every loaded particle into self.out, ω at the first ``flagged`` of ``order`` into omega."""
        velocity_and_vorticity_at_particles(self.x, self.radius, self.inv_radius, self.slip, self.speed, self.nu,
                                            self.oseen, order, flagged, self.out, omega, self._exp_range())

    def velocity(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) from all others driven by slip (N, 3) (the fused pass
        with no vorticity targets, in index order: `velocity_at_particles_oseen`)."""
        self.load(x, slip)
        self._sum(np.arange(self.x.shape[1]), 0, _NO_VORTICITY)
        if out is None:
            return self.out.T.copy()
        out[...] = self.out.T
        return out

    def velocity_and_vorticity(self, x: np.ndarray, slip: np.ndarray, targets: np.ndarray,
                               out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(u (N, 3) at every particle, ω (M, 3) at the particles targets (M,)) in one pass over the
        sources (`velocity_and_vorticity_at_particles`); equal to `velocity` and `induced_vorticity_at`
        to rounding."""
        self.load(x, slip)
        targets, order = vorticity_targets_first(targets, self.x.shape[1])
        omega = np.empty((3, targets.shape[0]))
        self._sum(order, targets.shape[0], omega)
        if out is None:
            out = self.out.T.copy()
        else:
            out[...] = self.out.T
        return out, omega.T.copy()


def vorticity_targets_first(targets: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(targets as int64 (M,), order (n,): the targets first, then every other particle) for the fused
    velocity-and-vorticity passes; the targets must be distinct."""
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    if np.unique(targets).shape[0] != targets.shape[0]:
        raise ValueError("velocity_and_vorticity: targets must be distinct")
    rest = np.ones(n, np.bool_)
    rest[targets] = False
    return targets, np.concatenate([targets, np.flatnonzero(rest)])


def induced_velocity(x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float, oseen: bool) -> np.ndarray:
    """u at every particle from all others. x, slip: (N, 3); radius: (N,); nu = ν*; returns (N, 3)."""
    x, slip, radius = _prepare(x, slip, radius)
    return PairSumWorkspace(radius, nu, oseen).velocity(x, slip)


def induced_vorticity(x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float, oseen: bool) -> np.ndarray:
    """ω at every particle from all others; shapes as `induced_velocity`."""
    x, slip, radius = _prepare(x, slip, radius)
    ws = PairSumWorkspace(radius, nu, oseen)
    ws.load(x, slip)
    vorticity_at_particles(ws.x, ws.radius, ws.inv_radius, ws.slip, ws.speed, ws.nu, ws.oseen, ws.out)
    return ws.out.T.copy()


def induced_vorticity_at(targets: np.ndarray, x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float,
                         oseen: bool) -> np.ndarray:
    """ω (M, 3) at the particles with indices targets (M,) from all other particles."""
    x, slip, radius = _prepare(x, slip, radius)
    ws = PairSumWorkspace(radius, nu, oseen)
    ws.load(x, slip)
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    out = np.empty((3, targets.shape[0]))
    if targets.shape[0]:
        exp_range = oseen_exp_range(ws.x, ws.radius, ws.speed, ws.nu) if oseen else EXP_FULL
        vorticity_at_targets(targets, ws.x, ws.radius, ws.inv_radius, ws.slip, ws.speed, ws.nu, ws.oseen, out,
                             exp_range)
    return out.T.copy()


def field_velocity(points: np.ndarray, x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float,
                   oseen: bool) -> np.ndarray:
    """u at arbitrary points (M, 3) from all N spheres (no exclusion); returns (M, 3)."""
    x, slip, radius = _prepare(x, slip, radius)
    points_soa = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3).T)
    ws = PairSumWorkspace(radius, nu, oseen)
    ws.load(x, slip)
    out = np.empty_like(points_soa)
    velocity_at_points(points_soa, ws.x, ws.radius, ws.inv_radius, ws.slip, ws.speed, ws.nu, ws.oseen, out)
    return out.T.copy()


def _prepare(x, slip, radius):
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    slip = np.asarray(slip, dtype=np.float64).reshape(-1, 3)
    radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
    if not (x.shape == slip.shape and radius.shape[0] == x.shape[0]):
        raise ValueError(f"shape mismatch: x {x.shape}, slip {slip.shape}, radius {radius.shape}")
    return x, slip, radius
