"""Particle-convected Oseenlets (SPEC §4 variant ``oseen_velocity: particle``): the full Oseen tensor.

Sphere j (radius a, slip s = v − u, lab velocity c) exerts the point force f = 6πμ a s on the fluid
and moves with velocity c through liquid at rest at infinity. Linearising Navier–Stokes about that
quiescent ambient, its disturbance is steady in the particle's frame and solves the Oseen equations

    −(c·∇) u = −∇p/ρ + ν ∇²u + f δ(r)/ρ,   ∇·u = 0,

whose solution (Oseen 1910; derivation in docs/decisions.md) is u = (1/μ)(I ∇² − ∇∇) χ · f with
χ = g(X)/(8πk), g(X) = ∫₀^X (1 − e^{−t})/t dt, k = |c|/(2ν), w = c/|c| and

    X = k r (1 + r̂·w)   (= 0 in the wake, which lies behind the particle's *own* motion).

Carrying out the derivatives (∇²χ = E/(4πr), E = e^{−X}) and adding the finite-size potential
doublet (a³/4)(I − 3 r̂r̂)/r³ · s that the slip variant has too::

    h = (1 − E)/X,   m = dh/dX = −γ(2, X)/X² = −(1 − (1 + X)E)/X²,   q = a/r
    u = s [ (3/2) q E − (3/4) q h + q³/4 ] + r̂ (r̂·s) [ (3/4) q h − (3/4) q³ ]
        − (3/4) a k m (r̂ + w) ((r̂ + w)·s)

m is taken from its Taylor series for X < 1 (no cancellation as X → 0), h = E − X m needs no
division, so |c| → 0 (k → 0) is exactly the Stokeslet + doublet and the wake axis (X = 0) is exact.
When w ∥ s this is eq. 3.1 (the slip variant's field) with the convection speed |c|; the tests check
both. The vorticity (the doublet is irrotational, ∇∇χ is curl-free)::

    ω = (3/2) q (E/r) s × [ r̂ (1 + k r) + k r w ]

Same close-pair guard as `kernels.oseen` (a target inside the source sphere sees the field at r = a).
Inputs are SoA ``(3, N)``: positions, slips, unit convection directions w; ``(N,)``: radius, 1/radius,
k = |c|/(2ν*). Every output element is written by one thread in a fixed source order.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange
from .oseen import (EXP_FULL, EXP_MEDIUM, EXP_SHORT, TINY_SQUARED_DISTANCE, exp_neg_and_one_minus,
                    exp_neg_and_one_minus_in, exp_range_for)

SERIES_LIMIT = 1.0  # below this X, m(X) from its Taylor series (degree 18: truncation < 1e-17)


@jit(inline="always")
def _m_series(x):
    """−m(X) = Σ_{n≥0} (−X)^n (n + 1)/(n + 2)! to degree 18 by Horner (truncation < 1e-17 below
    X = SERIES_LIMIT)."""
    p = 19.0 / 2432902008176640000.0
    p = p * -x + 18.0 / 121645100408832000.0
    p = p * -x + 17.0 / 6402373705728000.0
    p = p * -x + 16.0 / 355687428096000.0
    p = p * -x + 15.0 / 20922789888000.0
    p = p * -x + 14.0 / 1307674368000.0
    p = p * -x + 13.0 / 87178291200.0
    p = p * -x + 12.0 / 6227020800.0
    p = p * -x + 11.0 / 479001600.0
    p = p * -x + 10.0 / 39916800.0
    return _m_series_low(x, p)


@jit(inline="always")
def _m_series_low(x, p):
    """The last nine Horner steps of `_m_series` (coefficients of X^8 … X^0) from p at X^9; from
    p = 10/11! alone it is the series to degree 9 (truncation < X^10 11/12! < 2e-17 for X ≤ 0.125)."""
    p = p * -x + 9.0 / 3628800.0
    p = p * -x + 8.0 / 362880.0
    p = p * -x + 7.0 / 40320.0
    p = p * -x + 6.0 / 5040.0
    p = p * -x + 5.0 / 720.0
    p = p * -x + 4.0 / 120.0
    p = p * -x + 3.0 / 24.0
    p = p * -x + 2.0 / 6.0
    return p * -x + 1.0 / 2.0


@jit(inline="always")
def _m_of(x, e, one_minus_e):
    """m(X) = −(1 − (1 + X) e^{−X})/X² for X ≥ 0, full relative accuracy (series below X = 1).

    Series: m = −Σ_{n≥0} (−X)^n (n + 1)/(n + 2)!. Both branches are computed (branch-free, so
    the pair loop vectorises) and one is selected.
    """
    p = _m_series(x)
    xs = max(x, SERIES_LIMIT)
    direct = (xs * e - one_minus_e) / (xs * xs)
    return -p if x < SERIES_LIMIT else direct


@jit(inline="always")
def _m_of_in(x, e, one_minus_e, exp_range):
    """`_m_of` for 0 ≤ X within ``exp_range`` (a literal; `kernels.oseen.exp_neg_and_one_minus_in`):
    below EXP_SHORT_MAX the series to degree 9 (truncation < X^10 11/12! < 2e-17), below
    EXP_MEDIUM_MAX (= SERIES_LIMIT) the whole series without the direct branch's division."""
    if exp_range == EXP_SHORT:
        return -_m_series_low(x, 10.0 / 39916800.0)
    if exp_range == EXP_MEDIUM:
        return -_m_series(x)
    return _m_of(x, e, one_minus_e)


def convected_exp_range(x, radius, k) -> int:
    """`exp_range_for` the exponents X = k r_eval (1 + r̂·ŵ) ≤ 2 k_max max(D, a_max) of one
    evaluation: x (3, N) SoA, radius and k = |c|/2ν (N,)."""
    if k.shape[0] == 0:
        return EXP_SHORT
    diagonal = float(np.sqrt(np.sum((x.max(axis=1) - x.min(axis=1)) ** 2)))
    return exp_range_for(2.0 * float(k.max()) * max(diagonal, float(radius.max())))


@jit(inline="always")
def _guarded_direction(rx, ry, rz, a, inv_a):
    """r̂ (3 floats), 1/r_eval and r_eval = max(r, a) for the offset r: the close-pair guard."""
    r2 = max(rx * rx + ry * ry + rz * rz, TINY_SQUARED_DISTANCE)
    inv_r = 1.0 / math.sqrt(r2)
    return rx * inv_r, ry * inv_r, rz * inv_r, min(inv_r, inv_a), max(r2 * inv_r, a)


@jit(inline="always")
def _pair_velocity_convected(rx, ry, rz, a, inv_a, sx, sy, sz, wx, wy, wz, k, exp_range=EXP_FULL):
    """Velocity at offset r from a sphere (radius a, slip s) convected along unit w with k = |c|/2ν;
    exp_range (a literal) bounds the exponent X (`convected_exp_range`)."""
    hx, hy, hz, inv_r_eval, r_eval = _guarded_direction(rx, ry, rz, a, inv_a)
    q = a * inv_r_eval
    x = k * r_eval * (1.0 + hx * wx + hy * wy + hz * wz)
    e, one_minus_e = exp_neg_and_one_minus_in(x, exp_range)
    m = _m_of_in(x, e, one_minus_e, exp_range)
    h = e - x * m
    rs = hx * sx + hy * sy + hz * sz
    px = hx + wx
    py = hy + wy
    pz = hz + wz
    wake = -0.75 * a * k * m * (px * sx + py * sy + pz * sz)
    iso = q * (1.5 * e - 0.75 * h + 0.25 * q * q)
    radial = 0.75 * q * (h - q * q) * rs
    return (iso * sx + radial * hx + wake * px, iso * sy + radial * hy + wake * py,
            iso * sz + radial * hz + wake * pz)


@jit(inline="always")
def _pair_vorticity_convected(rx, ry, rz, a, inv_a, sx, sy, sz, wx, wy, wz, k):
    """Vorticity at offset r from a convected sphere (see module doc)."""
    hx, hy, hz, inv_r_eval, r_eval = _guarded_direction(rx, ry, rz, a, inv_a)
    kr = k * r_eval
    e, _ = exp_neg_and_one_minus(kr * (1.0 + hx * wx + hy * wy + hz * wz))
    coef = 1.5 * a * inv_r_eval * inv_r_eval * e
    bx = hx * (1.0 + kr) + kr * wx
    by = hy * (1.0 + kr) + kr * wy
    bz = hz * (1.0 + kr) + kr * wz
    return coef * (sy * bz - sz * by), coef * (sz * bx - sx * bz), coef * (sx * by - sy * bx)


@jit(inline="always")
def _sum_two_targets(i1, i2, x, radius, inv_radius, slip, direction, k, exp_range):
    """Σ_{j≠i} at targets i1, i2 in one pass over the sources (self terms multiplied by 0)."""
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
        w0 = direction[0, j]
        w1 = direction[1, j]
        w2 = direction[2, j]
        kj = k[j]
        u0, u1, u2 = _pair_velocity_convected(p10 - xj0, p11 - xj1, p12 - xj2, aj, ia, s0, s1, s2, w0, w1, w2, kj,
                                              exp_range)
        v0, v1, v2 = _pair_velocity_convected(p20 - xj0, p21 - xj1, p22 - xj2, aj, ia, s0, s1, s2, w0, w1, w2, kj,
                                              exp_range)
        m1 = 0.0 if j == i1 else 1.0
        m2 = 0.0 if j == i2 else 1.0
        a0 += m1 * u0
        a1 += m1 * u1
        a2 += m1 * u2
        b0 += m2 * v0
        b1 += m2 * v1
        b2 += m2 * v2
    return a0, a1, a2, b0, b1, b2


@jit(parallel=True)
def velocity_at_particles(x, radius, inv_radius, slip, direction, k, out, exp_range=EXP_FULL):
    """u_i = Σ_{j≠i} u^(j)(x_i). x, slip, direction, out: (3, N); radius, inv_radius, k: (N,);
    exp_range bounds every pair's exponent (`convected_exp_range`; EXP_FULL is always right)."""
    n = x.shape[1]
    for b in prange((n + 1) // 2):
        i1 = 2 * b
        i2 = min(i1 + 1, n - 1)
        if exp_range == EXP_SHORT:
            a0, a1, a2, b0, b1, b2 = _sum_two_targets(i1, i2, x, radius, inv_radius, slip, direction, k, EXP_SHORT)
        elif exp_range == EXP_MEDIUM:
            a0, a1, a2, b0, b1, b2 = _sum_two_targets(i1, i2, x, radius, inv_radius, slip, direction, k, EXP_MEDIUM)
        else:
            a0, a1, a2, b0, b1, b2 = _sum_two_targets(i1, i2, x, radius, inv_radius, slip, direction, k, EXP_FULL)
        out[0, i1] = a0
        out[1, i1] = a1
        out[2, i1] = a2
        out[0, i2] = b0
        out[1, i2] = b1
        out[2, i2] = b2


@jit(parallel=True)
def velocity_at_points(points, x, radius, inv_radius, slip, direction, k, out):
    """u at field points (3, M) from all N sources (no exclusion) into out (3, M)."""
    for m in prange(points.shape[1]):
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        for j in range(x.shape[1]):
            u0, u1, u2 = _pair_velocity_convected(points[0, m] - x[0, j], points[1, m] - x[1, j],
                                                  points[2, m] - x[2, j], radius[j], inv_radius[j], slip[0, j],
                                                  slip[1, j], slip[2, j], direction[0, j], direction[1, j],
                                                  direction[2, j], k[j])
            acc0 += u0
            acc1 += u1
            acc2 += u2
        out[0, m] = acc0
        out[1, m] = acc1
        out[2, m] = acc2


@jit(parallel=True)
def vorticity_at_targets(targets, x, radius, inv_radius, slip, direction, k, out):
    """ω at the particles listed in targets (M,) from all others (self excluded) into out (3, M)."""
    for m in prange(targets.shape[0]):
        i = targets[m]
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        for j in range(x.shape[1]):
            w0, w1, w2 = _pair_vorticity_convected(x[0, i] - x[0, j], x[1, i] - x[1, j], x[2, i] - x[2, j],
                                                   radius[j], inv_radius[j], slip[0, j], slip[1, j], slip[2, j],
                                                   direction[0, j], direction[1, j], direction[2, j], k[j])
            mask = 0.0 if j == i else 1.0
            acc0 += mask * w0
            acc1 += mask * w1
            acc2 += mask * w2
        out[0, m] = acc0
        out[1, m] = acc1
        out[2, m] = acc2


@jit
def convection_terms(convection, nu, direction, k):
    """Unit directions w = c/|c| (3, N) (0 where c = 0) and k = |c|/(2ν*) (N,) from c (3, N)."""
    inv_two_nu = 0.5 / nu
    for j in range(convection.shape[1]):
        speed = math.sqrt(convection[0, j] ** 2 + convection[1, j] ** 2 + convection[2, j] ** 2)
        scale = 1.0 / speed if speed > 0.0 else 0.0
        for d in range(3):
            direction[d, j] = convection[d, j] * scale
        k[j] = speed * inv_two_nu


class ConvectedWorkspace:
    """Reusable SoA buffers for the particle-convected pair sum over one set of spheres."""

    def __init__(self, radius: np.ndarray, nu: float):
        self.radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
        self.inv_radius = 1.0 / self.radius
        self.nu = float(nu)
        n = self.radius.shape[0]
        self.x = np.empty((3, n))
        self.slip = np.empty((3, n))
        self.convection = np.empty((3, n))
        self.direction = np.empty((3, n))
        self.k = np.empty(n)
        self.out = np.empty((3, n))

    def load(self, x: np.ndarray, slip: np.ndarray, convection: np.ndarray) -> None:
        """Copy positions, slips and convection velocities (N, 3) into the SoA buffers."""
        self.x[...] = x.T
        self.slip[...] = slip.T
        self.convection[...] = convection.T
        convection_terms(self.convection, self.nu, self.direction, self.k)

    def velocity(self, x, slip, convection, out=None) -> np.ndarray:
        """u (N, 3) at the particles from all others; x, slip, convection: (N, 3)."""
        self.load(x, slip, convection)
        velocity_at_particles(self.x, self.radius, self.inv_radius, self.slip, self.direction, self.k, self.out,
                              convected_exp_range(self.x, self.radius, self.k))
        if out is None:
            return self.out.T.copy()
        out[...] = self.out.T
        return out

    def vorticity_at(self, targets, x, slip, convection) -> np.ndarray:
        """ω (M, 3) at the particles with indices targets (M,)."""
        self.load(x, slip, convection)
        targets = np.ascontiguousarray(targets, dtype=np.int64)
        out = np.empty((3, targets.shape[0]))
        vorticity_at_targets(targets, self.x, self.radius, self.inv_radius, self.slip, self.direction, self.k, out)
        return out.T.copy()


def induced_velocity(x, radius, slip, convection, nu) -> np.ndarray:
    """u at every particle from all others. x, slip, convection: (N, 3); radius: (N,); returns (N, 3)."""
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    return ConvectedWorkspace(radius, nu).velocity(x, np.asarray(slip, float).reshape(-1, 3),
                                                   np.asarray(convection, float).reshape(-1, 3))


def induced_vorticity_at(targets, x, radius, slip, convection, nu) -> np.ndarray:
    """ω (M, 3) at the particles targets (M,) from all others."""
    x = np.asarray(x, dtype=float).reshape(-1, 3)
    return ConvectedWorkspace(radius, nu).vorticity_at(targets, x, np.asarray(slip, float).reshape(-1, 3),
                                                       np.asarray(convection, float).reshape(-1, 3))


def field_velocity(points, x, radius, slip, convection, nu) -> np.ndarray:
    """u at arbitrary points (M, 3) from all N convected spheres (no exclusion); returns (M, 3)."""
    ws = ConvectedWorkspace(radius, nu)
    ws.load(np.asarray(x, float).reshape(-1, 3), np.asarray(slip, float).reshape(-1, 3),
            np.asarray(convection, float).reshape(-1, 3))
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3).T)
    out = np.empty_like(pts)
    velocity_at_points(pts, ws.x, ws.radius, ws.inv_radius, ws.slip, ws.direction, ws.k, out)
    return out.T.copy()
