"""Mixed-precision pair sums (``numerics.precision: mixed``): the fields of `kernels.oseen`, each pair
term in float32, the totals in float64.

Why: the pair terms set the pace of a large droplet (one direct sum per step at N = 10^4), and in
float32 a 512-bit vector holds 16 of them instead of 8 — measured on the 2-core Xeon ≈ 2× the pairs
per second of the double kernel (`segdrop bench kernel --precision mixed`). GROMACS and HOOMD-blue
run their pair forces in mixed precision for the same reason.

What keeps it accurate (every claim is a test in tests/test_mixed_precision.py):

* **Offsets, not positions, in float32.** A position is stored as a pair of floats x = hi + lo
  (hi = fl32(x), lo = fl32(x − hi)); the offset of target p from source j is
  (p_hi − x_hi) + (p_lo − x_lo). The first difference is exact for close pairs (Sterbenz), so the
  offset carries float32 *relative* precision wherever the pair sits — a pair of touching spheres
  1000 L down a tail keeps its 1e-7 (plain float32 positions would lose 6e-5 L there, a relative
  6e-3 at contact).
* **Totals in float64.** Each target sums its pair terms in float32 over blocks of SOURCE_BLOCK
  sources and adds the block sums in float64, so the rounding of the sum does not grow with N.
* **The exponential to float32 accuracy.** The same three ranges as the double kernel, with series
  of the degree float32 needs (below).

Measured: relative RMS error 1e-7 (largest component 1e-6 of the field's scale) against the double
sum, in every exponent range, for Stokes and for vorticity. The double kernel stays the default:
the thesis cases and every analytic check run in it, bit for bit as before.

Arrays as in `kernels.oseen` (SoA (3, N), C-contiguous): positions as hi and lo float32 (3, N), radii,
1/radii, slips and |s| float32; outputs float64.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange
from .oseen import EXP_FULL, EXP_MEDIUM, EXP_SHORT, PairSumWorkspace, exp_neg_and_one_minus

F32 = np.float32
SOURCE_BLOCK = 512  # sources summed in float32 before their sum joins the float64 total
_TINY = F32(1e-30)  # r² floor: 1/r stays finite at r = 0 (then r̂ = 0), as TINY_SQUARED_DISTANCE
_ZERO = F32(0.0)
_ONE = F32(1.0)
_HALF = F32(0.5)
_QUARTER = F32(0.25)
_THREE_QUARTERS = F32(0.75)
_THREE_HALVES = F32(1.5)
_TWO = F32(2.0)
_EIGHTH = F32(0.125)
# Taylor coefficients of (1 − e^{−z})/z = Σ (−z)^n/(n + 1)!
_C2 = F32(1.0 / 6.0)
_C3 = F32(1.0 / 24.0)
_C4 = F32(1.0 / 120.0)
_C5 = F32(1.0 / 720.0)


@jit(inline="always")
def _one_minus_exp_ratio5(z):
    """(1 − e^{−z})/z to degree 5: truncation < z^6/7! < 8e-10 for z ≤ 1/8 (float32 ε = 6e-8)."""
    p = _C5 * -z + _C4
    p = p * -z + _C3
    p = p * -z + _C2
    p = p * -z + _HALF
    return p * -z + _ONE


@jit(inline="always")
def _exp_neg_and_one_minus32(y, exp_range):
    """(e^{−y}, 1 − e^{−y}) in float32 for y ≥ 0 within ``exp_range`` (a literal; as
    `oseen.exp_neg_and_one_minus_in`). Short: the series alone (y ≤ 1/8); medium: the series at y/8
    and three squarings (y ≤ 1: the squarings double the relative error each, 8 × 3e-8); full: the
    double `exp_neg_and_one_minus` — in float32 its seven squarings would grow the rounding of
    e^{−y/128} 128-fold, to 4e-6. The complement keeps its relative accuracy for tiny y through the
    telescoping product, as in the double kernel."""
    if exp_range == EXP_SHORT:
        z = max(y, _ZERO)
        one_minus = z * _one_minus_exp_ratio5(z)
        return _ONE - one_minus, one_minus
    if exp_range == EXP_MEDIUM:
        z = max(y, _ZERO) * _EIGHTH
        one_minus_w = z * _one_minus_exp_ratio5(z)
        w = _ONE - one_minus_w
        product = _ONE + w
        w = w * w
        product *= _ONE + w
        w = w * w
        product *= _ONE + w
        w = w * w
        return w, one_minus_w * product
    e, one_minus = exp_neg_and_one_minus(np.float64(y))
    return F32(e), F32(one_minus)


@jit(inline="always")
def _pair_fields32(rx, ry, rz, a, inv_a, sx, sy, sz, speed, nu, inv_two_nu, oseen, exp_range, vorticity):
    """Velocity and (if ``vorticity``, a literal) vorticity at offset r from one sphere, float32: the
    formulas of `oseen._pair_velocity` / `oseen._pair_vorticity` (module docstring there), the
    close-pair guard included. Returns 6 floats (the vorticity zeros when not asked for)."""
    r2 = max(rx * rx + ry * ry + rz * rz, _TINY)
    inv_r = _ONE / math.sqrt(r2)
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    inv_r_eval = min(inv_r, inv_a)
    q = a * inv_r_eval
    rs = hx * sx + hy * sy + hz * sz
    if oseen:
        r_eval = max(r2 * inv_r, a)
        e, one_minus_e = _exp_neg_and_one_minus32((speed + rs) * r_eval * inv_two_nu, exp_range)
        u_r = (-_HALF * q * q * q * rs - _THREE_QUARTERS * q * (speed - rs) * e
               + _THREE_HALVES * nu * q * inv_r_eval * one_minus_e)
        big_a = q * (_QUARTER * q * q + _THREE_QUARTERS * e)
        radial = u_r - big_a * rs
        coef = _THREE_QUARTERS * q * inv_r_eval * (_TWO + _TWO * speed * r_eval * inv_two_nu) * e
    else:
        q2 = q * q
        radial = _THREE_QUARTERS * q * (_ONE - q2) * rs
        big_a = q * (_THREE_QUARTERS + _QUARTER * q2)
        coef = _THREE_HALVES * q * inv_r_eval
    if vorticity:
        w0 = coef * (sy * hz - sz * hy)
        w1 = coef * (sz * hx - sx * hz)
        w2 = coef * (sx * hy - sy * hx)
    else:
        w0 = w1 = w2 = _ZERO
    return radial * hx + big_a * sx, radial * hy + big_a * sy, radial * hz + big_a * sz, w0, w1, w2


@jit(inline="always")
def _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu, inv_two_nu, oseen, exp_range, vorticity):
    """Σ_{j≠i} at particles i1 and i2 in one pass over the sources (each source loaded once for both),
    pair terms in float32, per-block sums added in float64. Returns 12 floats: u at i1, u at i2, ω
    at i1, ω at i2 (ω zeros unless ``vorticity``). Self terms are finite (the guard) and masked."""
    h10 = xh[0, i1]
    h11 = xh[1, i1]
    h12 = xh[2, i1]
    l10 = xl[0, i1]
    l11 = xl[1, i1]
    l12 = xl[2, i1]
    h20 = xh[0, i2]
    h21 = xh[1, i2]
    h22 = xh[2, i2]
    l20 = xl[0, i2]
    l21 = xl[1, i2]
    l22 = xl[2, i2]
    ta0 = ta1 = ta2 = tb0 = tb1 = tb2 = 0.0
    tc0 = tc1 = tc2 = td0 = td1 = td2 = 0.0
    n = xh.shape[1]
    for lo in range(0, n, SOURCE_BLOCK):
        hi = min(lo + SOURCE_BLOCK, n)
        # One-dimensional views of the block, indexed from 0: with range(lo, hi) on the full arrays
        # LLVM cannot prove the index non-negative (Numba wraps negative indices) and gathers every
        # load (vgatherqps: measured 1.9x slower).
        hx0 = xh[0, lo:hi]
        hx1 = xh[1, lo:hi]
        hx2 = xh[2, lo:hi]
        lx0 = xl[0, lo:hi]
        lx1 = xl[1, lo:hi]
        lx2 = xl[2, lo:hi]
        rad = radius[lo:hi]
        inv_rad = inv_radius[lo:hi]
        sl0 = slip[0, lo:hi]
        sl1 = slip[1, lo:hi]
        sl2 = slip[2, lo:hi]
        spd = speed[lo:hi]
        own1 = i1 - lo
        own2 = i2 - lo
        a0 = a1 = a2 = b0 = b1 = b2 = _ZERO
        c0 = c1 = c2 = d0 = d1 = d2 = _ZERO
        for j in range(hi - lo):
            xj0 = hx0[j]
            xj1 = hx1[j]
            xj2 = hx2[j]
            yj0 = lx0[j]
            yj1 = lx1[j]
            yj2 = lx2[j]
            aj = rad[j]
            ia = inv_rad[j]
            s0 = sl0[j]
            s1 = sl1[j]
            s2 = sl2[j]
            sp = spd[j]
            u0, u1, u2, w0, w1, w2 = _pair_fields32((h10 - xj0) + (l10 - yj0), (h11 - xj1) + (l11 - yj1),
                                                    (h12 - xj2) + (l12 - yj2), aj, ia, s0, s1, s2, sp, nu,
                                                    inv_two_nu, oseen, exp_range, vorticity)
            v0, v1, v2, z0, z1, z2 = _pair_fields32((h20 - xj0) + (l20 - yj0), (h21 - xj1) + (l21 - yj1),
                                                    (h22 - xj2) + (l22 - yj2), aj, ia, s0, s1, s2, sp, nu,
                                                    inv_two_nu, oseen, exp_range, vorticity)
            m1 = _ZERO if j == own1 else _ONE
            m2 = _ZERO if j == own2 else _ONE
            a0 += m1 * u0
            a1 += m1 * u1
            a2 += m1 * u2
            b0 += m2 * v0
            b1 += m2 * v1
            b2 += m2 * v2
            if vorticity:
                c0 += m1 * w0
                c1 += m1 * w1
                c2 += m1 * w2
                d0 += m2 * z0
                d1 += m2 * z1
                d2 += m2 * z2
        ta0 += a0
        ta1 += a1
        ta2 += a2
        tb0 += b0
        tb1 += b1
        tb2 += b2
        tc0 += c0
        tc1 += c1
        tc2 += c2
        td0 += d0
        td1 += d1
        td2 += d2
    return ta0, ta1, ta2, tb0, tb1, tb2, tc0, tc1, tc2, td0, td1, td2


@jit(parallel=True)
def velocity_and_vorticity_at_particles_mixed(xh, xl, radius, inv_radius, slip, speed, nu, oseen, order, flagged,
                                              out, omega, exp_range=EXP_FULL):
    """u at every particle into out (3, N) float64 and ω at the first ``flagged`` particles of
    ``order`` into omega (3, flagged) — `oseen.velocity_and_vorticity_at_particles` with float32 pair
    terms (inputs: module docstring). Targets two per pass, each pair written by one thread, in a
    fixed source order: thread-count independent. The exponent's range and whether vorticity is
    summed are switched outside the source loop, so every loop vectorises."""
    nu32 = F32(nu)
    inv_two_nu = F32(0.5 / nu) if oseen else _ZERO
    n = xh.shape[1]
    for b in prange((n + 1) // 2):
        p1 = 2 * b
        p2 = min(p1 + 1, n - 1)
        i1 = order[p1]
        i2 = order[p2]
        if p1 < flagged:
            if not oseen:
                r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, False,
                                   EXP_FULL, True)
            elif exp_range == EXP_SHORT:
                r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, True,
                                   EXP_SHORT, True)
            elif exp_range == EXP_MEDIUM:
                r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, True,
                                   EXP_MEDIUM, True)
            else:
                r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, True,
                                   EXP_FULL, True)
            omega[0, p1] = r[6]
            omega[1, p1] = r[7]
            omega[2, p1] = r[8]
            if p2 < flagged:
                omega[0, p2] = r[9]
                omega[1, p2] = r[10]
                omega[2, p2] = r[11]
        elif not oseen:
            r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, False, EXP_FULL,
                               False)
        elif exp_range == EXP_SHORT:
            r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, True, EXP_SHORT,
                               False)
        elif exp_range == EXP_MEDIUM:
            r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, True, EXP_MEDIUM,
                               False)
        else:
            r = _two_targets32(i1, i2, xh, xl, radius, inv_radius, slip, speed, nu32, inv_two_nu, True, EXP_FULL,
                               False)
        out[0, i1] = r[0]
        out[1, i1] = r[1]
        out[2, i1] = r[2]
        out[0, i2] = r[3]
        out[1, i2] = r[4]
        out[2, i2] = r[5]


@jit
def split_positions(x, hi, lo):
    """x (3, N) float64 → hi, lo (3, N) float32 with hi + lo = x to ~2^-48 |x|."""
    for k in range(3):
        for j in range(x.shape[1]):
            h = F32(x[k, j])
            hi[k, j] = h
            lo[k, j] = F32(x[k, j] - np.float64(h))


class MixedPairSumWorkspace(PairSumWorkspace):
    """`oseen.PairSumWorkspace` for the mixed-precision kernel: the same calls, results equal to the
    double sums to ~1e-7 relative. Buffers are made once per set of spheres (radii fixed)."""

    def __init__(self, radius: np.ndarray, nu: float, oseen: bool):
        super().__init__(radius, nu, oseen)
        n = self.radius.shape[0]
        self.radius32 = self.radius.astype(F32)
        self.inv_radius32 = self.inv_radius.astype(F32)
        self.hi = np.empty((3, n), F32)
        self.lo = np.empty((3, n), F32)
        self.slip32 = np.empty((3, n), F32)
        self.speed32 = np.empty(n, F32)

    def load(self, x: np.ndarray, slip: np.ndarray) -> None:
        """Positions and slips (N, 3) into the SoA buffers, and their float32 copies: hi/lo positions,
        slips and |s| (|s| from the double slip, so the exponent's range is bounded exactly as in
        double)."""
        super().load(x, slip)
        split_positions(self.x, self.hi, self.lo)
        self.slip32[...] = self.slip
        self.speed32[...] = self.speed

    def _sum(self, order, flagged, omega):
        velocity_and_vorticity_at_particles_mixed(self.hi, self.lo, self.radius32, self.inv_radius32, self.slip32,
                                                  self.speed32, self.nu, self.oseen, order, flagged, self.out, omega,
                                                  self._exp_range())
