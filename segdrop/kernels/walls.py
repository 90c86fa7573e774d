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

from ._jit import jit, prange

__all__ = ["wall_image_velocity"]


@jit(parallel=True)
def wall_image_velocity(x, radius, slip, height, normal, out):
    """The wall's part of every particle's velocity (N, 3) into ``out``. x, slip: (N, 3); radius (N,);
    height (N,) each particle's distance from the plane along ``normal`` (3,), unit, into the liquid."""
    n = x.shape[0]
    e0 = normal[0]
    e1 = normal[1]
    e2 = normal[2]
    for i in prange(n):
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        for j in range(n):
            s0 = slip[j, 0]
            s1 = slip[j, 1]
            s2 = slip[j, 2]
            h = height[j]
            if i == j:
                q = radius[j] / h
                q3 = q * q * q
                q5 = q3 * q * q
                normal_part = s0 * e0 + s1 * e1 + s2 * e2
                par = -0.5625 * q + 0.125 * q3 - 0.0625 * q5
                perp = -1.125 * q + 0.5 * q3 - 0.125 * q5
                u0 += par * (s0 - normal_part * e0) + perp * normal_part * e0
                u1 += par * (s1 - normal_part * e1) + perp * normal_part * e1
                u2 += par * (s2 - normal_part * e2) + perp * normal_part * e2
                continue
            # R = x_i − x_j*, x_j* = x_j − 2 h e
            r0 = x[i, 0] - x[j, 0] + 2.0 * h * e0
            r1 = x[i, 1] - x[j, 1] + 2.0 * h * e1
            r2 = x[i, 2] - x[j, 2] + 2.0 * h * e2
            rr = r0 * r0 + r1 * r1 + r2 * r2
            inv = 1.0 / rr ** 0.5
            inv3 = inv * inv * inv
            inv5 = inv3 * inv * inv
            # M s: the source's slip reflected in the plane
            normal_part = s0 * e0 + s1 * e1 + s2 * e2
            m0 = s0 - 2.0 * normal_part * e0
            m1 = s1 - 2.0 * normal_part * e1
            m2 = s2 - 2.0 * normal_part * e2
            r_s = r0 * s0 + r1 * s1 + r2 * s2
            r_m = r0 * m0 + r1 * m1 + r2 * m2
            r_e = r0 * e0 + r1 * e1 + r2 * e2
            e_m = e0 * m0 + e1 * m1 + e2 * m2
            # 2h Σ_k m_k ∂_k φ_i = 2h [ h (m_i/R³ − 3 R_i (R·m)/R⁵) + e_i (R·m)/R³
            #                          − (m_i (R·e) + R_i (e·m))/R³ + 3 R_i (R·e)(R·m)/R⁵ ]
            common = 2.0 * h * (-3.0 * h * r_m * inv5 - e_m * inv3 + 3.0 * r_e * r_m * inv5)
            along_m = 2.0 * h * (h * inv3 - r_e * inv3)
            along_e = 2.0 * h * r_m * inv3
            stokeslet = r_s * inv3
            scale = 0.75 * radius[j]
            u0 += scale * (-(s0 * inv + r0 * stokeslet) + along_m * m0 + along_e * e0 + common * r0)
            u1 += scale * (-(s1 * inv + r1 * stokeslet) + along_m * m1 + along_e * e1 + common * r1)
            u2 += scale * (-(s2 * inv + r2 * stokeslet) + along_m * m2 + along_e * e2 + common * r2)
        out[i, 0] = u0
        out[i, 1] = u1
        out[i, 2] = u2
