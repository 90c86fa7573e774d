"""Direct (O(N²)) pair sums — one way of *how* the fields of `kernels.fields` are summed: every
particle's velocity (and vorticity where asked) from all others, the velocity at field points, and
the Gauss–Seidel sweep of the inertial slip system.

Layout: the sources are one SoA array (SOURCE_ROWS, N) (`kernels.fields`; measured 2.5x faster than
AoS (N, 3) for the Oseen sum), built by `PairSumWorkspace.load` from the (N, 3) arrays callers use.

Precision: ``float64`` (the default, every analytic check and the thesis cases) or ``float32`` pair
terms with float64 totals (``numerics.precision: mixed``): the pair terms set the pace of a large
droplet, and a vector holds twice as many float32 lanes — measured on the 2-core Xeon ≈ 2× the pairs
per second. Relative RMS error 1e-7 (largest component 1e-6 of the field's scale) against the
float64 sum in every exponent range, for Stokes and for vorticity (tests/kernels/test_mixed_precision.py).

Each kernel is made per (field, precision, exponent range) by a memoised factory; the workspace picks
the exponent range of each evaluation from the cloud (`exp_range_of`), so each of the three loops
vectorises. Targets two per pass, each pair of outputs written by one thread in a fixed source
order: results do not depend on the thread count.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ._jit import jit, prange, specialise
from .fields import (FIELD_NAMES, INV_RADIUS, OSEEN_PARTICLE, POS, POS_LO, RADIUS, SLIP, SOURCE_ROWS, SPEED, STOKES, DIRECTION, WAVENUMBER)
from .loops import BOTH, VELOCITY, VORTICITY, blocked_near_sum, near_loop
from .special import EXP_FULL, EXP_SHORT, exp_range_for

PRECISION_OF = {"double": "float64", "mixed": "float32"}  # numerics.precision → the pair terms' type


@jit(inline="always")
def _target(sources, i):
    """Source i's position as a target point (6 values: `fields.arithmetic(...).point`)."""
    return (sources[POS, i], sources[POS + 1, i], sources[POS + 2, i], sources[POS_LO, i], sources[POS_LO + 1, i],
            sources[POS_LO + 2, i])


@functools.cache
def velocity_and_vorticity_kernel(field: int, precision: str, exp_range: int):
    """Parallel ``(sources, nu, order, flagged, out, omega)``: u at every particle into out (3, N)
    float64 and, in the same pass over the sources, ω at the first ``flagged`` particles of ``order``
    (N,: a permutation of the targets, those needing ω first) into omega (3, flagged), in order."""
    fused = blocked_near_sum(field, precision, exp_range, BOTH)
    plain = blocked_near_sum(field, precision, exp_range, VELOCITY)
    key = ("velocity_and_vorticity", FIELD_NAMES[field], precision, exp_range)

    @specialise(key, parallel=True)
    def kernel(sources, nu, order, flagged, out, omega):
        inv_two_nu = 0.5 / nu
        n = order.shape[0]
        for b in prange((n + 1) // 2):
            p1 = 2 * b
            p2 = min(p1 + 1, n - 1)
            i1 = order[p1]
            i2 = order[p2]
            if p1 < flagged:
                r = fused(_target(sources, i1), i1, _target(sources, i2), i2, sources, n, nu, inv_two_nu)
                omega[0, p1] = r[6]
                omega[1, p1] = r[7]
                omega[2, p1] = r[8]
                if p2 < flagged:
                    omega[0, p2] = r[9]
                    omega[1, p2] = r[10]
                    omega[2, p2] = r[11]
            else:
                r = plain(_target(sources, i1), i1, _target(sources, i2), i2, sources, n, nu, inv_two_nu)
            out[0, i1] = r[0]
            out[1, i1] = r[1]
            out[2, i1] = r[2]
            out[0, i2] = r[3]
            out[1, i2] = r[4]
            out[2, i2] = r[5]

    return kernel


@functools.cache
def vorticity_kernel(field: int, precision: str, exp_range: int):
    """Parallel ``(targets, sources, nu, out)``: ω at the particles targets (M,) from all others
    (self excluded) into out (3, M), targets two per pass."""
    loop = blocked_near_sum(field, precision, exp_range, VORTICITY)
    key = ("vorticity", FIELD_NAMES[field], precision, exp_range)

    @specialise(key, parallel=True)
    def kernel(targets, sources, nu, out):
        inv_two_nu = 0.5 / nu
        n = sources.shape[1]
        m_total = targets.shape[0]
        for b in prange((m_total + 1) // 2):
            m1 = 2 * b
            m2 = min(m1 + 1, m_total - 1)
            i1 = targets[m1]
            i2 = targets[m2]
            r = loop(_target(sources, i1), i1, _target(sources, i2), i2, sources, n, nu, inv_two_nu)
            out[0, m1] = r[6]
            out[1, m1] = r[7]
            out[2, m1] = r[8]
            out[0, m2] = r[9]
            out[1, m2] = r[10]
            out[2, m2] = r[11]

    return kernel


@functools.cache
def field_points_kernel(field: int, precision: str):
    """Parallel ``(points, sources, nu, out)``: u at field points (3, M) from all N sources (no
    exclusion) into out (3, M)."""
    loop = near_loop(field, precision, EXP_FULL, False, False)
    key = ("field_points", FIELD_NAMES[field], precision)

    @specialise(key, parallel=True)
    def kernel(points, sources, nu, out):
        inv_two_nu = 0.5 / nu
        n = sources.shape[1]
        for m in prange(points.shape[1]):
            u0, u1, u2 = loop((0.0, 0.0, 0.0), (points[0, m], points[1, m], points[2, m], 0.0, 0.0, 0.0), -1,
                              sources, 0, n, nu, inv_two_nu)
            out[0, m] = u0
            out[1, m] = u1
            out[2, m] = u2

    return kernel


@functools.cache
def gauss_seidel_kernel(field: int):
    """``(sources, nu, rhs, kappa)``: one in-place Gauss–Seidel sweep of s_i = rhs_i − κ_i Σ_{j≠i}
    u^(j)(x_i; s_j) over the float64 sources (rhs (3, N), kappa (N,)); slips and speeds updated in
    place. Each particle's field uses its *current* slip (Re lagged by one update, as in the
    thesis). Sequential by nature; two loops around i instead of a mask."""
    loop = near_loop(field, "float64", EXP_FULL, False, False)
    key = ("gauss_seidel", FIELD_NAMES[field])

    @specialise(key)
    def kernel(sources, nu, rhs, kappa):
        inv_two_nu = 0.5 / nu
        n = sources.shape[1]
        for i in range(n):
            p = _target(sources, i)
            a0, a1, a2 = loop((0.0, 0.0, 0.0), p, -1, sources, 0, i, nu, inv_two_nu)
            b0, b1, b2 = loop((0.0, 0.0, 0.0), p, -1, sources, i + 1, n, nu, inv_two_nu)
            sources[SLIP, i] = rhs[0, i] - kappa[i] * (a0 + b0)
            sources[SLIP + 1, i] = rhs[1, i] - kappa[i] * (a1 + b1)
            sources[SLIP + 2, i] = rhs[2, i] - kappa[i] * (a2 + b2)
            sources[SPEED, i] = math.sqrt(sources[SLIP, i] ** 2 + sources[SLIP + 1, i] ** 2 + sources[SLIP + 2, i] ** 2)

    return kernel


@jit
def _speed_times_size(sources, row):
    """max|row| · max(D, a_max) over the float64 sources (D: the positions' bounding-box diagonal) in
    one compiled pass — the NumPy reductions cost ~20 µs per evaluation, which a small droplet's spin
    evaluations felt. ``row``: SPEED (the slip field's |s|) or WAVENUMBER (the particle field's k)."""
    n = sources.shape[1]
    lo0 = hi0 = sources[POS, 0]
    lo1 = hi1 = sources[POS + 1, 0]
    lo2 = hi2 = sources[POS + 2, 0]
    top_speed = 0.0
    top_radius = 0.0
    for j in range(n):
        lo0 = min(lo0, sources[POS, j])
        hi0 = max(hi0, sources[POS, j])
        lo1 = min(lo1, sources[POS + 1, j])
        hi1 = max(hi1, sources[POS + 1, j])
        lo2 = min(lo2, sources[POS + 2, j])
        hi2 = max(hi2, sources[POS + 2, j])
        top_speed = max(top_speed, sources[row, j])
        top_radius = max(top_radius, sources[RADIUS, j])
    diagonal = math.sqrt((hi0 - lo0) ** 2 + (hi1 - lo1) ** 2 + (hi2 - lo2) ** 2)
    return top_speed * max(diagonal, top_radius)


def exp_range_of(field: int, sources: np.ndarray, nu: float) -> int:
    """The exponent range of one evaluation over the float64 sources: slip field, every pair's
    (S + r̂·s) r_eval/2ν ≤ S_max max(D, a_max)/ν; particle field, X = k r_eval (1 + r̂·ŵ) ≤
    2 k_max max(D, a_max); Stokes has none."""
    if field == STOKES:
        return EXP_FULL
    if sources.shape[1] == 0:
        return EXP_SHORT
    if field == OSEEN_PARTICLE:
        return exp_range_for(2.0 * _speed_times_size(sources, WAVENUMBER))
    return exp_range_for(_speed_times_size(sources, SPEED) / nu)


@jit
def fill_sources(x, radius, slip, convection, nu, particle, out):
    """The float64 source rows of `kernels.fields` into out (SOURCE_ROWS, N) from positions x, slips
    s and convection velocities c (N, 3), radii (N,): x, a, 1/a, s, |s| and, if ``particle``, the
    unit convection direction w = c/|c| (0 where c = 0) and k = |c|/(2ν)."""
    inv_two_nu = 0.5 / nu
    for j in range(x.shape[0]):
        for d in range(3):
            out[POS + d, j] = x[j, d]
            out[SLIP + d, j] = slip[j, d]
        out[RADIUS, j] = radius[j]
        out[INV_RADIUS, j] = 1.0 / radius[j]
        out[SPEED, j] = math.sqrt(slip[j, 0] ** 2 + slip[j, 1] ** 2 + slip[j, 2] ** 2)
        if particle:
            speed = math.sqrt(convection[j, 0] ** 2 + convection[j, 1] ** 2 + convection[j, 2] ** 2)
            scale = 1.0 / speed if speed > 0.0 else 0.0
            for d in range(3):
                out[DIRECTION + d, j] = convection[j, d] * scale
            out[WAVENUMBER, j] = speed * inv_two_nu


@jit
def split_positions(x, hi, lo):
    """x (3, N) float64 → hi, lo (3, N) float32 with hi + lo = x to ~2^-48 |x|."""
    for k in range(3):
        for j in range(x.shape[1]):
            h = np.float32(x[k, j])
            hi[k, j] = h
            lo[k, j] = np.float32(x[k, j] - np.float64(h))


def to_float32(sources: np.ndarray, out: np.ndarray, rows: int = SOURCE_ROWS) -> np.ndarray:
    """The float32 copy (SOURCE_ROWS, N) of float64 sources: positions as hi + lo, the other rows
    rounded (|s| rounded from the float64 slip, so the exponent's range is bounded exactly as in
    float64); ``rows``: the leading rows a field reads (`fields.rows_read`), the rest left as they are."""
    n = sources.shape[1]
    split_positions(sources[POS:POS + 3], out[POS:POS + 3, :n], out[POS_LO:POS_LO + 3, :n])
    out[RADIUS:rows, :n] = sources[RADIUS:rows]
    return out


_NO_VORTICITY = np.empty((3, 0))


class PairSumWorkspace:
    """Direct pair sums of one field over one set of spheres (radii fixed), with reusable buffers.

    radius (N,) in L; nu = ν* (ignored by Stokes); field STOKES, OSEEN_SLIP or OSEEN_PARTICLE;
    precision ``float64`` or ``float32`` (pair terms; totals always float64). Every method takes and
    returns (N, 3) arrays; ``convection`` (N, 3) — the velocity that convects each Oseenlet — only
    for the particle field."""

    def __init__(self, radius: np.ndarray, nu: float, field: int, precision: str = "float64"):
        if precision not in ("float64", "float32"):
            raise ValueError(f"precision must be float64 or float32, not {precision!r}")
        self.radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
        self.field = int(field)
        self.nu = float(nu) if self.field != STOKES else 1.0
        self.precision = precision
        n = self.radius.shape[0]
        self.sources = np.zeros((SOURCE_ROWS, n))
        self.sources32 = np.zeros((SOURCE_ROWS, n), np.float32) if precision == "float32" else None
        self.out = np.empty((3, n))

    @property
    def particle(self) -> bool:
        return self.field == OSEEN_PARTICLE

    def load(self, x: np.ndarray, slip: np.ndarray, convection: np.ndarray | None = None) -> None:
        """Positions, slips (and for the particle field convection velocities) (N, 3) into the source
        rows (and their float32 copy)."""
        if self.particle and convection is None:
            raise ValueError("the particle-convected pair sum needs the convection velocities")
        x = np.asarray(x, dtype=np.float64)
        slip = np.asarray(slip, dtype=np.float64)
        fill_sources(x, self.radius, slip, x if convection is None else np.asarray(convection, dtype=np.float64),
                     self.nu, self.particle, self.sources)
        if self.sources32 is not None:
            to_float32(self.sources, self.sources32)

    def exp_range(self) -> int:
        """The loaded evaluation's exponent range (`exp_range_of`)."""
        return exp_range_of(self.field, self.sources, self.nu)

    def _terms(self) -> np.ndarray:
        return self.sources if self.sources32 is None else self.sources32

    def _sum(self, order: np.ndarray, flagged: int, omega: np.ndarray) -> None:
        """u at every loaded particle into self.out, ω at the first ``flagged`` of ``order`` into omega."""
        kernel = velocity_and_vorticity_kernel(self.field, self.precision, self.exp_range())
        kernel(self._terms(), self.nu, order, flagged, self.out, omega)

    def velocity(self, x: np.ndarray, slip: np.ndarray, convection: np.ndarray | None = None,
                 out: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) from all others driven by slip (N, 3)."""
        self.load(x, slip, convection)
        self._sum(np.arange(self.radius.shape[0]), 0, _NO_VORTICITY)
        if out is None:
            return self.out.T.copy()
        out[...] = self.out.T
        return out

    def velocity_and_vorticity(self, x: np.ndarray, slip: np.ndarray, targets: np.ndarray,
                               convection: np.ndarray | None = None,
                               out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(u (N, 3) at every particle, ω (M, 3) at the particles targets (M,)) in one pass over the
        sources; equal to `velocity` and `vorticity_at` to rounding."""
        self.load(x, slip, convection)
        targets, order = vorticity_targets_first(targets, self.radius.shape[0])
        omega = np.empty((3, targets.shape[0]))
        self._sum(order, targets.shape[0], omega)
        if out is None:
            out = self.out.T.copy()
        else:
            out[...] = self.out.T
        return out, omega.T.copy()

    def vorticity_at(self, targets: np.ndarray, x: np.ndarray, slip: np.ndarray,
                     convection: np.ndarray | None = None) -> np.ndarray:
        """ω (M, 3) at the particles with indices targets (M,) from all other particles."""
        self.load(x, slip, convection)
        targets = np.ascontiguousarray(targets, dtype=np.int64)
        out = np.empty((3, targets.shape[0]))
        if targets.shape[0]:
            vorticity_kernel(self.field, self.precision, self.exp_range())(targets, self._terms(), self.nu, out)
        return out.T.copy()

    def field_velocity(self, points: np.ndarray, x: np.ndarray, slip: np.ndarray,
                       convection: np.ndarray | None = None) -> np.ndarray:
        """u at arbitrary points (M, 3) from all N spheres (no exclusion); returns (M, 3)."""
        self.load(x, slip, convection)
        points_soa = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3).T)
        out = np.empty_like(points_soa)
        field_points_kernel(self.field, "float64")(points_soa, self.sources, self.nu, out)
        return out.T.copy()

    def gauss_seidel(self, x: np.ndarray, slip: np.ndarray, rhs: np.ndarray, kappa: np.ndarray,
                     sweeps: int = 1) -> np.ndarray:
        """`sweeps` Gauss–Seidel sweeps (`gauss_seidel_kernel`) of s = rhs − κ⊙U(s) from slip; returns the
        new slip (N, 3). Slip and Stokes fields only."""
        if self.particle:
            raise ValueError("Gauss-Seidel sweeps exist for the slip-convected kernel only")
        self.load(x, slip)
        rhs_soa = np.ascontiguousarray(np.asarray(rhs, dtype=np.float64).T)
        kappa = np.ascontiguousarray(kappa, dtype=np.float64)
        kernel = gauss_seidel_kernel(self.field)
        for _ in range(sweeps):
            kernel(self.sources, self.nu, rhs_soa, kappa)
        return self.sources[SLIP:SLIP + 3].T.copy()


def vorticity_targets_first(targets: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(targets as int64 (M,), order (n,): the targets first, then every other particle) for the fused
    velocity-and-vorticity passes; the targets must be distinct."""
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    if np.unique(targets).shape[0] != targets.shape[0]:
        raise ValueError("velocity_and_vorticity: targets must be distinct")
    rest = np.ones(n, np.bool_)
    rest[targets] = False
    return targets, np.concatenate([targets, np.flatnonzero(rest)])


@jit
def serial_dot(a, b):
    """Σ a_k b_k over flattened float64 arrays, in a fixed order (bitwise reproducible)."""
    fa = a.ravel()
    fb = b.ravel()
    acc = 0.0
    for k in range(fa.shape[0]):
        acc += fa[k] * fb[k]
    return acc


# ----------------------------------------------------------------------------------------------
# one-call conveniences (tests, figures): x, slip, convection (N, 3); radius (N,); nu = ν*


def induced_velocity(x, radius, slip, nu: float, field: int, convection=None, precision: str = "float64"):
    """u (N, 3) at every particle from all others."""
    return PairSumWorkspace(radius, nu, field, precision).velocity(x, slip, convection)


def induced_vorticity_at(targets, x, radius, slip, nu: float, field: int, convection=None,
                         precision: str = "float64"):
    """ω (M, 3) at the particles targets (M,) from all others."""
    return PairSumWorkspace(radius, nu, field, precision).vorticity_at(targets, x, slip, convection)


def induced_vorticity(x, radius, slip, nu: float, field: int, convection=None):
    """ω (N, 3) at every particle from all others."""
    n = np.asarray(radius).reshape(-1).shape[0]
    return induced_vorticity_at(np.arange(n), x, radius, slip, nu, field, convection)


def field_velocity(points, x, radius, slip, nu: float, field: int, convection=None):
    """u (M, 3) at arbitrary points (M, 3) from all N spheres (no exclusion)."""
    return PairSumWorkspace(radius, nu, field).field_velocity(points, x, slip, convection)
