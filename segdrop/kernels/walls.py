"""A plane no-slip wall's image field (Blake 1971) for the Stokes far field, and the wall-corrected self
mobility (Swan & Brady 2007). Positions in L, slips in U, radii in L; sphere j exerts the point force
f = 6πμ a_j s_j, so f/(8πμ) = (3/4) a_j s_j (the units of `kernels.fields`' Stokes field).

For a source at height h above the wall (unit normal e into the liquid), its image point x* = x_j − 2h e,
R = x − x*, M = I − 2 e e (the reflection), the wall's part of the Blake tensor is

    u = (3/4) a s-terms:  −(I + R̂R̂)/R · s  +  2h Σ_k (M s)_k ∂_k φ(R),
    φ(R) = h R/R³ − (e/R + R (R·e)/R³),

the Stokeslet image, the Stokes doublet and the source dipole; with the free-space Stokeslet it makes the
velocity vanish on the plane (tests). At the source itself (i = j) the point image gives the leading
wall corrections −(9/16) a/h (parallel) and −(9/8) a/h (normal); the sphere's own self term is instead the
Rotne–Prager–Blake closed form of Swan & Brady (2007), finite-size to O((a/h)⁵):

    μ∥ − 1 = −(9/16) q + (1/8) q³ − (1/16) q⁵,   μ⊥ − 1 = −(9/8) q + (1/2) q³ − (1/8) q⁵,   q = a/h.

Pairs carry the point-force image (the RPB finite-size corrections of a pair's image, relative O(a²/R²), are
not in yet). Output ``out`` (N, 3) is overwritten with the wall's part of each particle's velocity.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange
from .wall_image_flow import image_uf

__all__ = ["FAXEN_REACH", "finite_image_flow", "point_image_local", "wall_image_velocity"]


# the image sources' rows (IMAGE_ROWS, N): the image point x* = x − 2 h e, the reflected slip M s, e·(M s), the
# height h, the slip s and (3/4) a — computed once per evaluation, so the pair loop reads contiguous rows and vectorises
IMAGE, REFLECTED, E_DOT_M, HEIGHT, SLIP, SCALE, IMAGE_ROWS = 0, 3, 6, 7, 8, 11, 12


def wall_image_velocity(x, radius, slip, height, normal, out):
    """The wall's part of every particle's velocity (N, 3) into ``out``. x, slip: (N, 3); radius (N,);
    height (N,) each particle's distance from the plane along ``normal`` (3,), unit, into the liquid.

    A Python function over two compiled parts (the per-source rows, then the parallel pair sum with each
    sphere's own RPB self term): a cached jit function calling a parallel one segfaulted when loaded from
    Numba's cache (see `kernels.neighbours.swept_neighbour_pairs`)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    slip = np.ascontiguousarray(slip, dtype=np.float64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    height = np.ascontiguousarray(height, dtype=np.float64)
    normal = np.ascontiguousarray(normal, dtype=np.float64)
    sources = np.empty((IMAGE_ROWS, x.shape[0]))
    _image_sources(x, radius, slip, height, normal, sources)
    _image_sum(np.ascontiguousarray(x.T), sources, radius, normal, out)
    return out


@jit
def _image_sources(x, radius, slip, height, normal, sources):
    """The rows of `IMAGE_ROWS` for every source j."""
    e0, e1, e2 = normal[0], normal[1], normal[2]
    for j in range(x.shape[0]):
        h = height[j]
        s0, s1, s2 = slip[j, 0], slip[j, 1], slip[j, 2]
        normal_part = s0 * e0 + s1 * e1 + s2 * e2
        m0 = s0 - 2.0 * normal_part * e0
        m1 = s1 - 2.0 * normal_part * e1
        m2 = s2 - 2.0 * normal_part * e2
        sources[IMAGE, j] = x[j, 0] - 2.0 * h * e0
        sources[IMAGE + 1, j] = x[j, 1] - 2.0 * h * e1
        sources[IMAGE + 2, j] = x[j, 2] - 2.0 * h * e2
        sources[REFLECTED, j] = m0
        sources[REFLECTED + 1, j] = m1
        sources[REFLECTED + 2, j] = m2
        sources[E_DOT_M, j] = e0 * m0 + e1 * m1 + e2 * m2
        sources[HEIGHT, j] = h
        sources[SLIP, j] = s0
        sources[SLIP + 1, j] = s1
        sources[SLIP + 2, j] = s2
        sources[SCALE, j] = 0.75 * radius[j]


@jit(parallel=True)
def _image_sum(points, sources, radius, normal, out):
    """out[i] = Σ_{j≠i} the image field of source j at particle i, plus sphere i's RPB self term; points (3, N)."""
    n = points.shape[1]
    e0, e1, e2 = normal[0], normal[1], normal[2]
    xs0, xs1, xs2 = sources[IMAGE, 0:n], sources[IMAGE + 1, 0:n], sources[IMAGE + 2, 0:n]
    ms0, ms1, ms2 = sources[REFLECTED, 0:n], sources[REFLECTED + 1, 0:n], sources[REFLECTED + 2, 0:n]
    ems, hs = sources[E_DOT_M, 0:n], sources[HEIGHT, 0:n]
    ss0, ss1, ss2 = sources[SLIP, 0:n], sources[SLIP + 1, 0:n], sources[SLIP + 2, 0:n]
    scales = sources[SCALE, 0:n]
    for i in prange(n):
        p0, p1, p2 = points[0, i], points[1, i], points[2, i]
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        for j in range(n):
            # R = x_i − x_j*, x_j* = x_j − 2 h e
            r0 = p0 - xs0[j]
            r1 = p1 - xs1[j]
            r2 = p2 - xs2[j]
            rr = r0 * r0 + r1 * r1 + r2 * r2
            inv = 1.0 / math.sqrt(rr)
            inv3 = inv * inv * inv
            inv5 = inv3 * inv * inv
            s0, s1, s2 = ss0[j], ss1[j], ss2[j]
            m0, m1, m2 = ms0[j], ms1[j], ms2[j]
            h = hs[j]
            r_s = r0 * s0 + r1 * s1 + r2 * s2
            r_m = r0 * m0 + r1 * m1 + r2 * m2
            r_e = r0 * e0 + r1 * e1 + r2 * e2
            # 2h Σ_k m_k ∂_k φ_i = 2h [ h (m_i/R³ − 3 R_i (R·m)/R⁵) + e_i (R·m)/R³
            #                          − (m_i (R·e) + R_i (e·m))/R³ + 3 R_i (R·e)(R·m)/R⁵ ]
            common = 2.0 * h * (-3.0 * h * r_m * inv5 - ems[j] * inv3 + 3.0 * r_e * r_m * inv5)
            along_m = 2.0 * h * (h * inv3 - r_e * inv3)
            along_e = 2.0 * h * r_m * inv3
            stokeslet = r_s * inv3
            scale = 0.0 if j == i else scales[j]  # the sphere's own image is its self mobility, below
            u0 += scale * (-(s0 * inv + r0 * stokeslet) + along_m * m0 + along_e * e0 + common * r0)
            u1 += scale * (-(s1 * inv + r1 * stokeslet) + along_m * m1 + along_e * e1 + common * r1)
            u2 += scale * (-(s2 * inv + r2 * stokeslet) + along_m * m2 + along_e * e2 + common * r2)
        # the Rotne–Prager–Blake self mobility (module doc)
        q = radius[i] / hs[i]
        q3 = q * q * q
        q5 = q3 * q * q
        s0, s1, s2 = ss0[i], ss1[i], ss2[i]
        normal_part = s0 * e0 + s1 * e1 + s2 * e2
        par = -0.5625 * q + 0.125 * q3 - 0.0625 * q5
        perp = -1.125 * q + 0.5 * q3 - 0.125 * q5
        out[i, 0] = u0 + par * (s0 - normal_part * e0) + perp * normal_part * e0
        out[i, 1] = u1 + par * (s1 - normal_part * e1) + perp * normal_part * e1
        out[i, 2] = u2 + par * (s2 - normal_part * e2) + perp * normal_part * e2


# finite_image_flow: receivers closer than this many source radii to a source get the Faxén-averaged image
# (`wall_image_flow.image_uf`); farther ones its point-force image, whose finite-size terms are (a²/3R²) of it
# (< 1e-3 there: the two meet to that at the switch)
FAXEN_REACH = 20.0


@jit(fastmath=False)
def point_image_local(p0, p1, p2, q0, q1, q2, f0, f1, f2):
    """The point-force image's flow (3 floats) at p of a force f (units of 6πμ) at q, all in the wall's frame (the
    wall z = 0, the liquid at z > 0): `_image_sum`'s pair term with e = ẑ and f = a s."""
    h = q2
    r0 = p0 - q0
    r1 = p1 - q1
    r2 = p2 + q2  # R = p − q*, q* = (q0, q1, −h)
    inv = 1.0 / math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    inv3 = inv * inv * inv
    inv5 = inv3 * inv * inv
    m0, m1, m2 = f0, f1, -f2  # the reflected force
    r_s = r0 * f0 + r1 * f1 + r2 * f2
    r_m = r0 * m0 + r1 * m1 + r2 * m2
    common = 2.0 * h * (-3.0 * h * r_m * inv5 - m2 * inv3 + 3.0 * r2 * r_m * inv5)
    along_m = 2.0 * h * (h * inv3 - r2 * inv3)
    along_e = 2.0 * h * r_m * inv3
    stokeslet = r_s * inv3
    u0 = 0.75 * (-(f0 * inv + r0 * stokeslet) + along_m * m0 + common * r0)
    u1 = 0.75 * (-(f1 * inv + r1 * stokeslet) + along_m * m1 + common * r1)
    u2 = 0.75 * (-(f2 * inv + r2 * stokeslet) + along_m * m2 + along_e + common * r2)
    return u0, u1, u2


@jit(parallel=True, fastmath=False)
def finite_image_flow(points, point_radius, skip, sources, source_radius, source_id, force, plane_point, frame,
                      out):
    """out (M, 3) += the flow at points (M, 3) of each source's own image in its own plane wall: source k (centre
    sources[k], radius source_radius[k], force (K, 3) in units of 6πμ) is reflected in the plane through
    plane_point[k] with frame[k] (3, 3; rows two axes along it and its normal into the liquid) — the image part of
    the Faxén-averaged Blake tensor (Swan & Brady's Rotne–Prager–Blake for the source's size and the receiver's,
    point_radius (M,), 0 for a bare point; `wall_image_flow.image_uf`) within FAXEN_REACH source radii, the
    point-force image beyond. Point m skips the sources whose source_id (K,) is skip[m] (its own images; −1 for
    none). Parallel over the points, each summing its sources in order: thread-count independent. With the
    source's free Faxén-averaged Stokeslet it vanishes on that plane (a receiver of zero size on it)."""
    m_points = points.shape[0]
    for m in prange(m_points):
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        for k in range(sources.shape[0]):
            if skip[m] == source_id[k]:
                continue
            fr = frame[k]
            # both centres and the force in the source's wall frame (local z: the height)
            p0 = points[m, 0] - plane_point[k, 0]
            p1 = points[m, 1] - plane_point[k, 1]
            p2 = points[m, 2] - plane_point[k, 2]
            q0 = sources[k, 0] - plane_point[k, 0]
            q1 = sources[k, 1] - plane_point[k, 1]
            q2 = sources[k, 2] - plane_point[k, 2]
            px = fr[0, 0] * p0 + fr[0, 1] * p1 + fr[0, 2] * p2
            py = fr[1, 0] * p0 + fr[1, 1] * p1 + fr[1, 2] * p2
            pz = fr[2, 0] * p0 + fr[2, 1] * p1 + fr[2, 2] * p2
            qx = fr[0, 0] * q0 + fr[0, 1] * q1 + fr[0, 2] * q2
            qy = fr[1, 0] * q0 + fr[1, 1] * q1 + fr[1, 2] * q2
            qz = fr[2, 0] * q0 + fr[2, 1] * q1 + fr[2, 2] * q2
            f0 = fr[0, 0] * force[k, 0] + fr[0, 1] * force[k, 1] + fr[0, 2] * force[k, 2]
            f1 = fr[1, 0] * force[k, 0] + fr[1, 1] * force[k, 1] + fr[1, 2] * force[k, 2]
            f2 = fr[2, 0] * force[k, 0] + fr[2, 1] * force[k, 1] + fr[2, 2] * force[k, 2]
            reach = FAXEN_REACH * source_radius[k]
            if (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2 < reach * reach:
                b = image_uf(px, py, pz, qx, qy, qz, point_radius[m], source_radius[k])
                u0 = b[0] * f0 + b[1] * f1 + b[2] * f2
                u1 = b[3] * f0 + b[4] * f1 + b[5] * f2
                u2 = b[6] * f0 + b[7] * f1 + b[8] * f2
            else:
                u0, u1, u2 = point_image_local(px, py, pz, qx, qy, qz, f0, f1, f2)
            acc0 += fr[0, 0] * u0 + fr[1, 0] * u1 + fr[2, 0] * u2
            acc1 += fr[0, 1] * u0 + fr[1, 1] * u1 + fr[2, 1] * u2
            acc2 += fr[0, 2] * u0 + fr[1, 2] * u1 + fr[2, 2] * u2
        out[m, 0] += acc0
        out[m, 1] += acc1
        out[m, 2] += acc2
