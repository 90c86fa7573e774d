"""Stokeslet panels: the walls' surface method's kernels (a first-kind boundary-element single layer with
constant traction on flat rectangular panels, collocated at the panels' centres). Positions in L; a panel's
traction q (3,) is its force per area over 8πμ (the units of `kernels.fields`' Stokes field, where a sphere of
radius a and slip s is the point Stokeslet g = (3/4) a s, u = g/r + (g·r) r/r³), so the panel's flow is

    u(x) = ∫_panel [ q/r + (q·r) r/r³ ] dA,   r = x − y.

The integral is taken by quadrature at the distance it needs (the panel's size p = its larger half-width):
its own centre exactly (the closed forms below); elsewhere by Gauss–Legendre product rules on sub-panels, finer
as the point nears the panel's rectangle (BANDS), and beyond CENTRE_ONLY p at its centre alone (weight its area). Own centre,
half-widths A (along t1) and B (along t2), D = √(A² + B²):

    ∫ 1/r dA = 4 [A ln((B + D)/A) + B ln((A + D)/B)],   ∫ ξ²/r³ dA = 4 B ln((A + D)/B) (ξ along t1),

and ∫ η²/r³ likewise, the cross and normal terms zero. A NumPy reference is
`kernels.reference.stokeslet_panels_reference` (tests/model/test_surface_walls.py).
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange

__all__ = ["gauss_points", "panel_matrix", "panel_velocity"]

# the quadrature by the distance from the point to the panel's rectangle, in its half-widths: (band, sub-panels
# per side, Gauss points per side). Beyond the first band the 2 × 2 rule (error ≈ (p/r)⁴: 1e-4 at 6 half-widths,
# tests/model/test_surface_walls.py); the centre point alone would be ≈ (p/r)²/2, 1.5% there, and a graded
# mesh's panels are all within a few of their own half-widths of the droplet (GRADING in model.boundaries)
BANDS = ((4.0, 1, 2), (1.5, 1, 4), (0.5, 2, 4), (0.12, 4, 4), (0.0, 8, 4))
NEAR_BAND = BANDS[0][0]
_G2 = np.array([-0.5773502691896258, 0.5773502691896258, 0.0, 0.0])
_W2 = np.array([1.0, 1.0, 0.0, 0.0])
_G4 = np.array([-0.8611363115940526, -0.3399810435848563, 0.3399810435848563, 0.8611363115940526])
_W4 = np.array([0.3478548451374539, 0.6521451548625461, 0.6521451548625461, 0.3478548451374539])


@jit(inline="always")
def _stokeslet(r0, r1, r2, weight, q0, q1, q2):
    """weight × (q/r + (q·r) r/r³) at r."""
    inv = 1.0 / math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    a = weight * inv
    b = a * inv * inv * (q0 * r0 + q1 * r1 + q2 * r2)
    return a * q0 + b * r0, a * q1 + b * r1, a * q2 + b * r2


@jit(forceinline=True)  # LLVM-inlined into its callers: a separately compiled callee linked in a fresh process rounded
# differently (last bits of the walls' matrix and flow) from the cached callers of a later one; inlined, both are the same code
def _panel_flow(x, c, t1, t2, h1, h2, q, out):
    """out (3,) = the flow at x (3,) of the panel centred at c with unit axes t1, t2, half-widths h1, h2 and
    traction q (3,); x never at the centre itself (the self term is the caller's)."""
    r0, r1, r2 = x[0] - c[0], x[1] - c[1], x[2] - c[2]
    size = max(h1, h2)
    # the distance from x to the rectangle itself (not its centre) sets the quadrature
    xi = r0 * t1[0] + r1 * t1[1] + r2 * t1[2]
    eta = r0 * t2[0] + r1 * t2[1] + r2 * t2[2]
    off = r0 * r0 + r1 * r1 + r2 * r2 - xi * xi - eta * eta
    d1 = max(abs(xi) - h1, 0.0)
    d2 = max(abs(eta) - h2, 0.0)
    gap = math.sqrt(max(off, 0.0) + d1 * d1 + d2 * d2)
    u0 = u1 = u2 = 0.0
    split, points = 1, 2  # beyond NEAR_BAND: the 2 × 2 rule
    if gap <= NEAR_BAND * size:
        split, points = 8, 4
        for band in BANDS[1:]:
            if gap > band[0] * size:
                split, points = band[1], band[2]
                break
    s1, s2 = h1 / split, h2 / split
    for i in range(split):
        for j in range(split):
            o1 = -h1 + (2 * i + 1) * s1
            o2 = -h2 + (2 * j + 1) * s2
            for a in range(points):
                for b in range(points):
                    if points == 2:
                        e1, e2, w = o1 + s1 * _G2[a], o2 + s2 * _G2[b], _W2[a] * _W2[b] * s1 * s2
                    else:
                        e1, e2, w = o1 + s1 * _G4[a], o2 + s2 * _G4[b], _W4[a] * _W4[b] * s1 * s2
                    v0, v1, v2 = _stokeslet(r0 - e1 * t1[0] - e2 * t2[0], r1 - e1 * t1[1] - e2 * t2[1],
                                            r2 - e1 * t1[2] - e2 * t2[2], w, q[0], q[1], q[2])
                    u0 += v0
                    u1 += v1
                    u2 += v2
    out[0] = u0
    out[1] = u1
    out[2] = u2


@jit(parallel=True)
def _matrix(centres, t1, t2, h1, h2, out):
    m_count = centres.shape[0]
    for m in prange(m_count):
        q = np.zeros(3)
        u = np.zeros(3)
        for n in range(m_count):
            if n == m:
                a, b = h1[n], h2[n]
                d = math.sqrt(a * a + b * b)
                i_aa = 4.0 * b * math.log((a + d) / b)
                i_bb = 4.0 * a * math.log((b + d) / a)
                i_1 = i_aa + i_bb
                for i in range(3):
                    for j in range(3):
                        value = i_aa * t1[n, i] * t1[n, j] + i_bb * t2[n, i] * t2[n, j]
                        out[3 * m + i, 3 * n + j] = value + (i_1 if i == j else 0.0)
                continue
            for j in range(3):
                q[:] = 0.0
                q[j] = 1.0
                _panel_flow(centres[m], centres[n], t1[n], t2[n], h1[n], h2[n], q, u)
                out[3 * m, 3 * n + j] = u[0]
                out[3 * m + 1, 3 * n + j] = u[1]
                out[3 * m + 2, 3 * n + j] = u[2]


def panel_matrix(centres: np.ndarray, t1: np.ndarray, t2: np.ndarray, h1: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """The (3M, 3M) collocation matrix: entry (3m + i, 3n + j) the i-th velocity component at panel m's centre of
    unit traction along j on panel n. centres, t1, t2 (M, 3); half-widths h1, h2 (M,), L."""
    out = np.empty((3 * len(centres), 3 * len(centres)))
    _matrix(*(np.ascontiguousarray(a, dtype=np.float64) for a in (centres, t1, t2, h1, h2)), out)
    return out


def gauss_points(centres, t1, t2, h1, h2) -> tuple[np.ndarray, np.ndarray]:
    """The 2 × 2 rule's points (3, 4M) (rows x, y, z) and weights (4M,) of every panel, panel by panel
    (`panel_velocity`)."""
    centres, t1, t2, h1, h2 = (np.asarray(a, dtype=np.float64) for a in (centres, t1, t2, h1, h2))
    a, b = np.meshgrid(_G2[:2], _G2[:2], indexing="ij")
    a, b = a.ravel(), b.ravel()
    points = (centres[:, None, :] + (h1[:, None] * a[None, :])[..., None] * t1[:, None, :]
              + (h2[:, None] * b[None, :])[..., None] * t2[:, None, :])
    weights = np.repeat(h1 * h2, 4)
    return np.ascontiguousarray(points.reshape(-1, 3).T), weights


@jit(parallel=True)
def _velocity(points, centres, t1, t2, h1, h2, traction, rule_points, rule_forces, out):
    for p in prange(points.shape[0]):
        x0, x1, x2 = points[p, 0], points[p, 1], points[p, 2]
        u0 = u1 = u2 = 0.0
        px, py, pz = rule_points[0], rule_points[1], rule_points[2]
        fx, fy, fz = rule_forces[0], rule_forces[1], rule_forces[2]
        for k in range(px.shape[0]):  # the 2 × 2 rule on every panel: branch-free rows, vectorised
            r0 = x0 - px[k]
            r1 = x1 - py[k]
            r2 = x2 - pz[k]
            inv = 1.0 / math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            b = inv * inv * inv * (fx[k] * r0 + fy[k] * r1 + fz[k] * r2)
            u0 += inv * fx[k] + b * r0
            u1 += inv * fy[k] + b * r1
            u2 += inv * fz[k] + b * r2
        fine = np.zeros(3)
        for n in range(centres.shape[0]):  # the panels too near for it: their finer rule instead
            r0 = x0 - centres[n, 0]
            r1 = x1 - centres[n, 1]
            r2 = x2 - centres[n, 2]
            size = max(h1[n], h2[n])
            reach = (NEAR_BAND + 1.5) * size  # beyond: farther than NEAR_BAND from the rectangle for sure
            if r0 * r0 + r1 * r1 + r2 * r2 > reach * reach:
                continue
            xi = r0 * t1[n, 0] + r1 * t1[n, 1] + r2 * t1[n, 2]
            eta = r0 * t2[n, 0] + r1 * t2[n, 1] + r2 * t2[n, 2]
            off = r0 * r0 + r1 * r1 + r2 * r2 - xi * xi - eta * eta
            d1 = max(abs(xi) - h1[n], 0.0)
            d2 = max(abs(eta) - h2[n], 0.0)
            if max(off, 0.0) + d1 * d1 + d2 * d2 > NEAR_BAND * NEAR_BAND * size * size:
                continue
            _panel_flow(points[p], centres[n], t1[n], t2[n], h1[n], h2[n], traction[n], fine)
            u0 += fine[0]
            u1 += fine[1]
            u2 += fine[2]
            for k in range(4 * n, 4 * n + 4):
                v0, v1, v2 = _stokeslet(x0 - px[k], x1 - py[k], x2 - pz[k], 1.0, fx[k], fy[k], fz[k])
                u0 -= v0
                u1 -= v1
                u2 -= v2
        out[p, 0] = u0
        out[p, 1] = u1
        out[p, 2] = u2


def panel_velocity(points: np.ndarray, centres: np.ndarray, t1: np.ndarray, t2: np.ndarray, h1: np.ndarray,
                   h2: np.ndarray, traction: np.ndarray, out: np.ndarray | None = None,
                   rule: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """u (P, 3) at points (P, 3), none at a panel's centre, of the panels (`panel_matrix`'s arrays) carrying
    tractions (M, 3): the 2 × 2 rule over every panel, then the panels within NEAR_BAND half-widths of a point
    by their finer rule (`_panel_flow`). ``rule``: `gauss_points` of the panels, made once by a caller that
    evaluates often. Each point's sum runs over the panels in order: the bits do not depend on the thread count."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    panels = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in (centres, t1, t2, h1, h2))
    rule_points, rule_weights = gauss_points(*panels) if rule is None else rule
    traction = np.ascontiguousarray(traction, dtype=np.float64)
    forces = np.ascontiguousarray((np.repeat(traction, 4, axis=0) * rule_weights[:, None]).T)
    out = np.empty((len(points), 3)) if out is None else out
    _velocity(points, *panels, traction, rule_points, forces, out)
    return out
