"""Oseen / Stokes pair sums (SPEC §4): fluid velocity and vorticity induced by translating spheres.

Every quantity is dimensionless (lengths in L, velocities in U). Layout is AoS: positions,
slips and outputs are ``(N, 3) float64`` C-contiguous arrays, radii ``(N,) float64``.

The field of sphere j (radius a, slip s, speed S = |s|) at r = x − x_j, written so that it
needs no local frame and no unit vector e_j::

    X   = (S r + r·s) / (2 ν)              (= Re_j (r/a)(1 + cos θ)/2, radius-based Re_j)
    E   = exp(−X)
    φ1  = (1 − E)/X = −expm1(−X)/X        (→ 1 as X → 0: no cancellation, S = 0 is exact)
    u_r = −(a/r)³ (r̂·s)/2 − (3/4)(a/r)(S − r̂·s) E + (3/4)(a/r)(S + r̂·s) φ1
    A   = (a/r) [ (a/r)²/4 + (3/4) E ]
    u   = (u_r − A r̂·s) r̂ + A s

which is eq. 3.1 with the source term 3/(2 Re_j)·(1 − E)·S(a/r)² rewritten through φ1. The
Stokes limit (ν → ∞) is the same code with E = φ1 = 1, i.e. Stokeslet + potential doublet.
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

TINY_DISTANCE = 1e-300


@jit(inline="always")
def _pair_velocity(rx, ry, rz, a, sx, sy, sz, speed, inv_two_nu, oseen):
    """Velocity at offset (rx, ry, rz) from a sphere of radius a with slip s. Returns 3 floats."""
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    inv_r = 1.0 / max(r, TINY_DISTANCE)
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    r_eval = max(r, a)
    q = a / r_eval
    rs = hx * sx + hy * sy + hz * sz
    if oseen:
        arg = (speed + rs) * r_eval * inv_two_nu
        e = math.exp(-arg)
        phi1 = -math.expm1(-arg) / arg if arg > 1e-300 else 1.0
    else:
        e = 1.0
        phi1 = 1.0
    u_r = -0.5 * q * q * q * rs - 0.75 * q * (speed - rs) * e + 0.75 * q * (speed + rs) * phi1
    big_a = q * (0.25 * q * q + 0.75 * e)
    radial = u_r - big_a * rs
    return radial * hx + big_a * sx, radial * hy + big_a * sy, radial * hz + big_a * sz


@jit(inline="always")
def _pair_vorticity(rx, ry, rz, a, sx, sy, sz, speed, inv_two_nu, oseen):
    """Vorticity at offset r from a sphere of radius a with slip s. Returns 3 floats."""
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    inv_r = 1.0 / max(r, TINY_DISTANCE)
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    r_eval = max(r, a)
    if oseen:
        rs = hx * sx + hy * sy + hz * sz
        e = math.exp(-(speed + rs) * r_eval * inv_two_nu)
        coef = 0.75 * a / (r_eval * r_eval) * (2.0 + 2.0 * speed * r_eval * inv_two_nu) * e
    else:
        coef = 1.5 * a / (r_eval * r_eval)
    return coef * (sy * hz - sz * hy), coef * (sz * hx - sx * hz), coef * (sx * hy - sy * hx)


@jit(inline="always")
def _sum_at_particle(i, x, radius, slip, speed, inv_two_nu, oseen, vorticity):
    """Sum over sources j ≠ i at particle i; split loops instead of a branch so both vectorise."""
    xi0 = x[i, 0]
    xi1 = x[i, 1]
    xi2 = x[i, 2]
    acc0 = 0.0
    acc1 = 0.0
    acc2 = 0.0
    for j in range(i):
        if vorticity:
            w0, w1, w2 = _pair_vorticity(xi0 - x[j, 0], xi1 - x[j, 1], xi2 - x[j, 2], radius[j],
                                         slip[j, 0], slip[j, 1], slip[j, 2], speed[j], inv_two_nu, oseen)
        else:
            w0, w1, w2 = _pair_velocity(xi0 - x[j, 0], xi1 - x[j, 1], xi2 - x[j, 2], radius[j],
                                        slip[j, 0], slip[j, 1], slip[j, 2], speed[j], inv_two_nu, oseen)
        acc0 += w0
        acc1 += w1
        acc2 += w2
    for j in range(i + 1, x.shape[0]):
        if vorticity:
            w0, w1, w2 = _pair_vorticity(xi0 - x[j, 0], xi1 - x[j, 1], xi2 - x[j, 2], radius[j],
                                         slip[j, 0], slip[j, 1], slip[j, 2], speed[j], inv_two_nu, oseen)
        else:
            w0, w1, w2 = _pair_velocity(xi0 - x[j, 0], xi1 - x[j, 1], xi2 - x[j, 2], radius[j],
                                        slip[j, 0], slip[j, 1], slip[j, 2], speed[j], inv_two_nu, oseen)
        acc0 += w0
        acc1 += w1
        acc2 += w2
    return acc0, acc1, acc2


@jit
def slip_speed(slip, out):
    """|s_j| for slip (N, 3) into out (N,)."""
    for j in range(slip.shape[0]):
        out[j] = math.sqrt(slip[j, 0] ** 2 + slip[j, 1] ** 2 + slip[j, 2] ** 2)


@jit(parallel=True)
def velocity_at_particles_oseen(x, radius, slip, speed, inv_two_nu, out):
    """u_i = Σ_{j≠i} u^(j)(x_i), Oseen field. x, slip, out: (N, 3); radius, speed: (N,); inv_two_nu = 1/(2ν*)."""
    for i in prange(x.shape[0]):
        u0, u1, u2 = _sum_at_particle(i, x, radius, slip, speed, inv_two_nu, True, False)
        out[i, 0] = u0
        out[i, 1] = u1
        out[i, 2] = u2


@jit(parallel=True)
def velocity_at_particles_stokes(x, radius, slip, speed, inv_two_nu, out):
    """As `velocity_at_particles_oseen` with the Stokes field (inv_two_nu ignored)."""
    for i in prange(x.shape[0]):
        u0, u1, u2 = _sum_at_particle(i, x, radius, slip, speed, 0.0, False, False)
        out[i, 0] = u0
        out[i, 1] = u1
        out[i, 2] = u2


@jit(parallel=True)
def vorticity_at_particles_oseen(x, radius, slip, speed, inv_two_nu, out):
    """ω_i = curl of Σ_{j≠i} u^(j) at x_i, Oseen field. Shapes as `velocity_at_particles_oseen`."""
    for i in prange(x.shape[0]):
        w0, w1, w2 = _sum_at_particle(i, x, radius, slip, speed, inv_two_nu, True, True)
        out[i, 0] = w0
        out[i, 1] = w1
        out[i, 2] = w2


@jit(parallel=True)
def vorticity_at_particles_stokes(x, radius, slip, speed, inv_two_nu, out):
    """ω_i for the Stokes field (inv_two_nu ignored)."""
    for i in prange(x.shape[0]):
        w0, w1, w2 = _sum_at_particle(i, x, radius, slip, speed, 0.0, False, True)
        out[i, 0] = w0
        out[i, 1] = w1
        out[i, 2] = w2


@jit(parallel=True)
def velocity_at_points(points, x, radius, slip, speed, inv_two_nu, oseen, out):
    """Fluid velocity at field points (M, 3) induced by all N spheres (no exclusion) into out (M, 3)."""
    n = x.shape[0]
    for m in prange(points.shape[0]):
        p0 = points[m, 0]
        p1 = points[m, 1]
        p2 = points[m, 2]
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        for j in range(n):
            if oseen:
                w0, w1, w2 = _pair_velocity(p0 - x[j, 0], p1 - x[j, 1], p2 - x[j, 2], radius[j],
                                            slip[j, 0], slip[j, 1], slip[j, 2], speed[j], inv_two_nu, True)
            else:
                w0, w1, w2 = _pair_velocity(p0 - x[j, 0], p1 - x[j, 1], p2 - x[j, 2], radius[j],
                                            slip[j, 0], slip[j, 1], slip[j, 2], speed[j], 0.0, False)
            acc0 += w0
            acc1 += w1
            acc2 += w2
        out[m, 0] = acc0
        out[m, 1] = acc1
        out[m, 2] = acc2


@jit
def gauss_seidel_sweep(x, radius, slip, speed, inv_two_nu, oseen, rhs, kappa):
    """One in-place Gauss–Seidel sweep of s_i = rhs_i − κ_i Σ_{j≠i} u^(j)(x_i; s_j); kappa: (N,).

    Each particle's Oseen field uses its *current* slip and speed (Re lagged by one update, as in
    the thesis); slip (N, 3) and speed (N,) are updated in place. Sequential by nature.
    """
    for i in range(x.shape[0]):
        if oseen:
            u0, u1, u2 = _sum_at_particle(i, x, radius, slip, speed, inv_two_nu, True, False)
        else:
            u0, u1, u2 = _sum_at_particle(i, x, radius, slip, speed, 0.0, False, False)
        slip[i, 0] = rhs[i, 0] - kappa[i] * u0
        slip[i, 1] = rhs[i, 1] - kappa[i] * u1
        slip[i, 2] = rhs[i, 2] - kappa[i] * u2
        speed[i] = math.sqrt(slip[i, 0] ** 2 + slip[i, 1] ** 2 + slip[i, 2] ** 2)


@jit
def serial_dot(a, b):
    """Σ a_k b_k over flattened float64 arrays, in a fixed order (bitwise reproducible)."""
    fa = a.ravel()
    fb = b.ravel()
    acc = 0.0
    for k in range(fa.shape[0]):
        acc += fa[k] * fb[k]
    return acc


def induced_velocity(x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float, oseen: bool,
                     out: np.ndarray | None = None) -> np.ndarray:
    """u at every particle from all others. x, slip: (N, 3); radius: (N,); nu = ν*; returns (N, 3)."""
    x, slip, radius = _prepare(x, slip, radius)
    out = np.empty_like(x) if out is None else out
    speed = np.empty(x.shape[0])
    slip_speed(slip, speed)
    if oseen:
        velocity_at_particles_oseen(x, radius, slip, speed, 0.5 / nu, out)
    else:
        velocity_at_particles_stokes(x, radius, slip, speed, 0.0, out)
    return out


def induced_vorticity(x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float, oseen: bool) -> np.ndarray:
    """ω at every particle from all others; shapes as `induced_velocity`."""
    x, slip, radius = _prepare(x, slip, radius)
    out = np.empty_like(x)
    speed = np.empty(x.shape[0])
    slip_speed(slip, speed)
    if oseen:
        vorticity_at_particles_oseen(x, radius, slip, speed, 0.5 / nu, out)
    else:
        vorticity_at_particles_stokes(x, radius, slip, speed, 0.0, out)
    return out


def field_velocity(points: np.ndarray, x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float,
                   oseen: bool) -> np.ndarray:
    """u at arbitrary points (M, 3) from all N spheres (no exclusion); returns (M, 3)."""
    x, slip, radius = _prepare(x, slip, radius)
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.empty_like(points)
    speed = np.empty(x.shape[0])
    slip_speed(slip, speed)
    velocity_at_points(points, x, radius, slip, speed, 0.5 / nu if oseen else 0.0, oseen, out)
    return out


def _prepare(x, slip, radius):
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, 3)
    slip = np.ascontiguousarray(slip, dtype=np.float64).reshape(-1, 3)
    radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
    if not (x.shape == slip.shape and radius.shape[0] == x.shape[0]):
        raise ValueError(f"shape mismatch: x {x.shape}, slip {slip.shape}, radius {radius.shape}")
    return x, slip, radius
