"""The pair fields (SPEC §4) — *what* is summed: the velocity and vorticity one translating sphere
induces at an offset r, for the three fields and any precision. How the fields are summed (direct,
treecode) lives in `kernels.loops`, `kernels.direct` and `kernels.tree`.

Every quantity is dimensionless (lengths in L, velocities in U, ν = ν*).

**Slip Oseen** (``oseen_velocity: slip``, eq. 3.1, radius-based Re_j = a S/ν). The field of sphere j
(radius a, slip s, speed S = |s|) at r = x − x_j, written so that it needs no local frame::

    X   = (S r + r·s) / (2 ν)              (= Re_j (r/a)(1 + cos θ)/2)
    E   = exp(−X)
    u_r = −(a/r)³ (r̂·s)/2 − (3/4)(a/r)(S − r̂·s) E + (3/2) ν (a/r²) (1 − E)
    A   = (a/r) [ (a/r)²/4 + (3/4) E ]
    u   = (u_r − A r̂·s) r̂ + A s
    ω   = (3a / 4r²) (2 + S r/ν) E (s × r̂)

which is eq. 3.1 with the source term S (a/r)² · 3/(2 Re_j) · (1 − E) simplified using Re_j = a S/ν;
1 − E comes without cancellation (`kernels.special`), so S = 0 gives exactly zero and small Re
loses nothing. The curl was derived symbolically and is checked against finite differences.

**Stokes** (``interaction: stokes``; the slip field's ν → ∞ limit, ν(1 − E) → (S + r̂·s) r/2):
Stokeslet + potential doublet, u = (3/4) q (1 − q²)(r̂·s) r̂ + q (3/4 + q²/4) s with q = a/r,
ω = (3a/2r²) s × r̂.

**Particle-convected Oseen** (``oseen_velocity: particle``). Sphere j exerts the point force
f = 6πμ a s and moves with velocity c through liquid at rest at infinity; linearising Navier–Stokes
about that quiescent ambient, its disturbance is steady in the particle's frame and solves
−(c·∇)u = −∇p/ρ + ν∇²u + f δ(r)/ρ, ∇·u = 0, whose solution (Oseen 1910; derivation in
docs/decisions.md) is u = (1/μ)(I ∇² − ∇∇) χ · f with χ = g(X)/(8πk), g(X) = ∫₀^X (1 − e^{−t})/t dt,
k = |c|/(2ν), w = c/|c| and X = k r (1 + r̂·w) (= 0 in the wake, behind the particle's *own*
motion). With ∇²χ = E/(4πr), E = e^{−X}, and the finite-size potential doublet (a³/4)(I − 3r̂r̂)/r³·s::

    h = (1 − E)/X,   m = dh/dX = −(1 − (1 + X)E)/X²,   q = a/r
    u = s [ (3/2) q E − (3/4) q h + q³/4 ] + r̂ (r̂·s) [ (3/4) q h − (3/4) q³ ]
        − (3/4) a k m (r̂ + w) ((r̂ + w)·s)
    ω = (3/2) q (E/r) s × [ r̂ (1 + k r) + k r w ]

m comes from its series for X < 1 and h = E − X m needs no division, so |c| → 0 is exactly the
Stokeslet + doublet and the wake axis is exact. When w ∥ s this is the slip field with speed |c|.

**Close-pair guard** (until contacts keep particles apart): a target inside the source sphere
(r < a) sees the field at distance a along the same direction (where it equals the sphere's own
velocity to O(Re)); a target at the source centre gets u = A s with r̂ = 0 (r² is floored at TINY).

**Far-field (proxy) terms** of the treecode (`kernels.tree`, derivation in docs/decisions.md): a
proxy carries a Stokeslet charge Q = Σ L a s, a doublet d = Σ L a³ s, a strength q = Σ L a and its
parameter w; the slip field adds q × (Oseenlet − Stokeslet)(w), the O(|w| r/ν) part that depends on
the parameter, the particle field is the Oseen tensor per unit radius on Q. No guard (a far cluster
is farther than any of its sources' radii).

**Data layout.** The sources are one C-contiguous array (SOURCE_ROWS, N) of the precision's type,
rows as below, the same rows in every precision so that one loop serves all; float32 positions are
two rows each, x = hi + lo (hi = fl32(x), lo = fl32(x − hi)): the offset (p_hi − x_hi) + (p_lo −
x_lo) is exact in its first difference for close pairs (Sterbenz), so it keeps float32 *relative*
precision wherever the pair sits (plain float32 positions would lose 6e-5 L 1000 L down a tail, a
relative 6e-3 at contact). Float64 leaves the lo rows unused. Proxies likewise (PROXY_ROWS, F).

Each field function is made by `pair_field(field, precision, exp_range)`, an inlined closure with
its constants frozen in the precision's type (Numba types a bare ``0.75`` as float64, which would
promote every float32 term). To add a field: write its four functions in `pair_field` (velocity,
vorticity, far velocity, far vorticity) and, if it reads new source values, rows here; every loop,
summation and precision then has it.
"""
from __future__ import annotations

import functools
import math
from types import SimpleNamespace

import numpy as np

from ._jit import specialise
from .special import EXP_FULL, exponential, oseen_m

STOKES = 0
OSEEN_SLIP = 1
OSEEN_PARTICLE = 2
FIELDS = (STOKES, OSEEN_SLIP, OSEEN_PARTICLE)
FIELD_NAMES = {STOKES: "stokes", OSEEN_SLIP: "oseen_slip", OSEEN_PARTICLE: "oseen_particle"}

# source rows (SOURCE_ROWS, N)
POS = 0  # x (3 rows), float32: its hi part
POS_LO = 3  # float32: the lo part of x (3 rows); unused in float64
RADIUS = 6
INV_RADIUS = 7
SLIP = 8  # s (3 rows)
SPEED = 11  # |s|
DIRECTION = 12  # particle field: the unit convection direction w (3 rows)
WAVENUMBER = 15  # particle field: k = |c|/(2ν)
SOURCE_ROWS = 16

# proxy rows (PROXY_ROWS, F)
PROXY_POS = 0  # 3 rows (float32: hi)
PROXY_POS_LO = 3  # float32: lo (3 rows)
DOUBLET = 6  # Σ L a³ s (3 rows)
CHARGE = 9  # Σ L a s (3 rows)
STRENGTH = 12  # Σ L a
PARAMETER = 13  # the proxy's parameter w (slip) or its unit vector (particle) (3 rows)
SCALAR = 16  # |w| (slip) or k = |w|/2ν (particle)
PROXY_ROWS = 17

TINY_SQUARED_DISTANCE = {"float64": 1e-200, "float32": 1e-30}  # keeps 1/r finite at r = 0 (then r̂ = 0)


def rows_read(field: int) -> int:
    """How many leading source rows the field reads (the copies a summation makes need no more)."""
    return SOURCE_ROWS if field == OSEEN_PARTICLE else SPEED + 1


@functools.cache
def arithmetic(precision: str) -> SimpleNamespace:
    """The precision's part of every loop: target points, offsets and row views (inlined closures).

    point(px, py, pz) -> 6 values: the float64 target as hi, lo (float64: (p, 0));
    offset(point, views, t) -> (rx, ry, rz): target minus source t of the views;
    views(sources, a, b) / proxy_views(proxies, a, b) -> a tuple of the rows' 1-D views of columns
    [a, b), indexed from 0 (with range(a, b) on the whole arrays LLVM cannot prove an index
    non-negative, keeps Numba's wraparound of negative indices and gathers every load — measured
    1.9x slower)."""
    dtype = np.dtype(precision).type
    two_part = precision == "float32"
    zero = dtype(0.0)
    key = ("arithmetic", precision)

    # point and offset are compiled without fast-math: LLVM's flags are per instruction and survive its
    # inlining, so `reassoc` in the callers cannot turn (p_hi − x_hi) + (p_lo − x_lo) into
    # (p_hi + p_lo) − (x_hi + x_lo), which would lose the float32 offsets' relative accuracy
    # (measured: 4e-4 instead of 3e-7 relative 1000 L from the origin).
    @specialise(key, inline="always", fastmath=False)
    def point(px, py, pz):
        if not two_part:
            return px, py, pz, zero, zero, zero
        hx = dtype(px)
        hy = dtype(py)
        hz = dtype(pz)
        return hx, hy, hz, dtype(px - np.float64(hx)), dtype(py - np.float64(hy)), dtype(pz - np.float64(hz))

    @specialise(key, inline="always", fastmath=False)
    def offset(p, v, t):
        if not two_part:
            return p[0] - v[0][t], p[1] - v[1][t], p[2] - v[2][t]
        return (p[0] - v[0][t]) + (p[3] - v[3][t]), (p[1] - v[1][t]) + (p[4] - v[4][t]), \
            (p[2] - v[2][t]) + (p[5] - v[5][t])

    @specialise(key, inline="always")
    def views(s, a, b):
        return (s[0, a:b], s[1, a:b], s[2, a:b], s[3, a:b], s[4, a:b], s[5, a:b], s[6, a:b], s[7, a:b],
                s[8, a:b], s[9, a:b], s[10, a:b], s[11, a:b], s[12, a:b], s[13, a:b], s[14, a:b], s[15, a:b])

    @specialise(key, inline="always")
    def proxy_views(p, a, b):
        return (p[0, a:b], p[1, a:b], p[2, a:b], p[3, a:b], p[4, a:b], p[5, a:b], p[6, a:b], p[7, a:b],
                p[8, a:b], p[9, a:b], p[10, a:b], p[11, a:b], p[12, a:b], p[13, a:b], p[14, a:b], p[15, a:b],
                p[16, a:b])

    return SimpleNamespace(dtype=dtype, zero=zero, one=dtype(1.0), point=point, offset=offset, views=views,
                           proxy_views=proxy_views)


@functools.cache
def pair_field(field: int, precision: str, exp_range: int = EXP_FULL) -> SimpleNamespace:
    """The four inlined functions of one field in one precision (module docstring for the formulas):

    velocity(rx, ry, rz, v, t, nu, inv_two_nu) / vorticity(...) -> 3 values: at offset r from source
    t of the source views v (`arithmetic(precision).views`), with the close-pair guard;
    far_velocity(rx, ry, rz, pv, f, nu, inv_two_nu) / far_vorticity(...) -> 3 values: at offset r from
    proxy f of the proxy views pv;
    velocity_exponent(rx, ry, rz, v, t, inv_two_nu) -> (1/r, y), velocity_special(y) -> (e, f) and
    velocity_terms(rx, ry, rz, 1/r, y, e, f, v, t, nu) -> 3 values: the velocity's three stages
    (velocity is their composition; `kernels.loops.staged_pair_loop` runs them as separate loops).

    ``exp_range`` bounds the Oseen exponent of every pair (`kernels.special`); the particle field's
    vorticity and every far vorticity take the full range whatever it is (the few targets that need
    them are not worth a range each). inv_two_nu = 1/(2ν); both are ignored by the Stokes field."""
    c = np.dtype(precision).type
    half, quarter, three_quarters, three_halves, one, two, three = (c(0.5), c(0.25), c(0.75), c(1.5), c(1.0),
                                                                   c(2.0), c(3.0))
    zero = c(0.0)
    tiny = c(TINY_SQUARED_DISTANCE[precision])
    exp_pair = exponential(precision, exp_range)
    exp_full = exponential(precision, EXP_FULL)
    m_of = oseen_m(precision, exp_range)
    oseen = field == OSEEN_SLIP
    convected = field == OSEEN_PARTICLE
    key = ("pair_field", FIELD_NAMES[field], precision, exp_range)

    @specialise(key, inline="always")
    def near_geometry(rx, ry, rz, v, t):
        """Source t's radius and slip, and r², 1/r, r̂ of the offset r (r² floored at TINY)."""
        r2 = max(rx * rx + ry * ry + rz * rz, tiny)
        inv_r = one / math.sqrt(r2)
        return (v[RADIUS][t], v[SLIP][t], v[SLIP + 1][t], v[SLIP + 2][t], r2, inv_r, rx * inv_r, ry * inv_r,
                rz * inv_r)

    # The velocity in three stages, so that a loop can run each stage over a block of sources on its
    # own (`kernels.loops.staged_pair_loop`: loop fission, for CPUs whose reorder window holds less
    # than one fused iteration) and `velocity`, their composition, stays the one formula:
    # velocity_exponent (1/r and the Oseen exponent y), velocity_special (the exponential's pair
    # (e^{−y}, 1 − e^{−y}) for the slip field, (e^{−X}, m(X)) for the particle field; nothing for
    # Stokes) and velocity_terms.
    @specialise(key, inline="always")
    def velocity_exponent(rx, ry, rz, v, t, inv_two_nu):
        """(1/r with r² floored, the pair's Oseen exponent: y = (S + r̂·s) r_eval/2ν or X = k r_eval (1 + r̂·w);
        0 for Stokes)."""
        a, s0, s1, s2, r2, inv_r, hx, hy, hz = near_geometry(rx, ry, rz, v, t)
        if convected:
            r_eval = max(r2 * inv_r, a)
            return inv_r, v[WAVENUMBER][t] * r_eval * (one + hx * v[DIRECTION][t] + hy * v[DIRECTION + 1][t]
                                                       + hz * v[DIRECTION + 2][t])
        if oseen:
            rs = hx * s0 + hy * s1 + hz * s2
            return inv_r, (v[SPEED][t] + rs) * max(r2 * inv_r, a) * inv_two_nu
        return inv_r, zero

    @specialise(key, inline="always")
    def velocity_special(y):
        """(e^{−y}, 1 − e^{−y}) (slip), (e^{−X}, m(X)) (particle), (0, 0) (Stokes)."""
        if convected:
            e, one_minus_e = exp_pair(y)
            return e, m_of(y, e, one_minus_e)
        if oseen:
            return exp_pair(y)
        return zero, zero

    @specialise(key, inline="always")
    def velocity_terms(rx, ry, rz, inv_r, y, e, f, v, t, nu):
        """u at offset r from source t given its stages: 1/r, the exponent y and (e, f) = velocity_special(y)."""
        a = v[RADIUS][t]
        s0 = v[SLIP][t]
        s1 = v[SLIP + 1][t]
        s2 = v[SLIP + 2][t]
        hx = rx * inv_r
        hy = ry * inv_r
        hz = rz * inv_r
        inv_r_eval = min(inv_r, v[INV_RADIUS][t])  # r_eval = max(r, a): the close-pair guard
        q = a * inv_r_eval
        if convected:
            w0 = v[DIRECTION][t]
            w1 = v[DIRECTION + 1][t]
            w2 = v[DIRECTION + 2][t]
            k = v[WAVENUMBER][t]
            m = f
            h = e - y * m
            rs = hx * s0 + hy * s1 + hz * s2
            px = hx + w0
            py = hy + w1
            pz = hz + w2
            wake = -three_quarters * a * k * m * (px * s0 + py * s1 + pz * s2)
            iso = q * (three_halves * e - three_quarters * h + quarter * q * q)
            radial = three_quarters * q * (h - q * q) * rs
            return (iso * s0 + radial * hx + wake * px, iso * s1 + radial * hy + wake * py,
                    iso * s2 + radial * hz + wake * pz)
        rs = hx * s0 + hy * s1 + hz * s2
        if oseen:
            speed = v[SPEED][t]
            one_minus_e = f
            u_r = (-half * q * q * q * rs - three_quarters * q * (speed - rs) * e
                   + three_halves * nu * q * inv_r_eval * one_minus_e)
            big_a = q * (quarter * q * q + three_quarters * e)
            radial = u_r - big_a * rs
        else:
            q2 = q * q
            radial = three_quarters * q * (one - q2) * rs
            big_a = q * (three_quarters + quarter * q2)
        return radial * hx + big_a * s0, radial * hy + big_a * s1, radial * hz + big_a * s2

    @specialise(key, inline="always")
    def velocity(rx, ry, rz, v, t, nu, inv_two_nu):
        inv_r, y = velocity_exponent(rx, ry, rz, v, t, inv_two_nu)
        e, f = velocity_special(y)
        return velocity_terms(rx, ry, rz, inv_r, y, e, f, v, t, nu)

    @specialise(key, inline="always")
    def vorticity(rx, ry, rz, v, t, nu, inv_two_nu):
        a, s0, s1, s2, r2, inv_r, hx, hy, hz = near_geometry(rx, ry, rz, v, t)
        inv_r_eval = min(inv_r, v[INV_RADIUS][t])
        if convected:
            w0 = v[DIRECTION][t]
            w1 = v[DIRECTION + 1][t]
            w2 = v[DIRECTION + 2][t]
            kr = v[WAVENUMBER][t] * max(r2 * inv_r, a)
            e, _ = exp_full(kr * (one + hx * w0 + hy * w1 + hz * w2))
            coef = three_halves * a * inv_r_eval * inv_r_eval * e
            bx = hx * (one + kr) + kr * w0
            by = hy * (one + kr) + kr * w1
            bz = hz * (one + kr) + kr * w2
            return coef * (s1 * bz - s2 * by), coef * (s2 * bx - s0 * bz), coef * (s0 * by - s1 * bx)
        if oseen:
            speed = v[SPEED][t]
            r_eval = max(r2 * inv_r, a)
            rs = hx * s0 + hy * s1 + hz * s2
            e, _ = exp_pair((speed + rs) * r_eval * inv_two_nu)
            coef = three_quarters * a * inv_r_eval * inv_r_eval * (two + two * speed * r_eval * inv_two_nu) * e
        else:
            coef = three_halves * a * inv_r_eval * inv_r_eval
        return coef * (s1 * hz - s2 * hy), coef * (s2 * hx - s0 * hz), coef * (s0 * hy - s1 * hx)

    @specialise(key, inline="always")
    def far_geometry(rx, ry, rz):
        """r, 1/r and r̂ of the offset r to a proxy (no guard: far clusters are farther than any radius)."""
        r2 = max(rx * rx + ry * ry + rz * rz, tiny)
        inv_r = one / math.sqrt(r2)
        return r2 * inv_r, inv_r, rx * inv_r, ry * inv_r, rz * inv_r

    @specialise(key, inline="always")
    def far_velocity(rx, ry, rz, pv, f, nu, inv_two_nu):
        dx = pv[DOUBLET][f]
        dy = pv[DOUBLET + 1][f]
        dz = pv[DOUBLET + 2][f]
        qx = pv[CHARGE][f]
        qy = pv[CHARGE + 1][f]
        qz = pv[CHARGE + 2][f]
        r, inv_r, hx, hy, hz = far_geometry(rx, ry, rz)
        inv_r3 = inv_r * inv_r * inv_r
        rd = three * (hx * dx + hy * dy + hz * dz)
        ux = quarter * inv_r3 * (dx - rd * hx)
        uy = quarter * inv_r3 * (dy - rd * hy)
        uz = quarter * inv_r3 * (dz - rd * hz)
        rq = hx * qx + hy * qy + hz * qz
        iso = three_quarters * inv_r
        wx = pv[PARAMETER][f]
        wy = pv[PARAMETER + 1][f]
        wz = pv[PARAMETER + 2][f]
        if oseen:  # the Stokeslet of Q plus q × (Oseenlet − Stokeslet)(w)
            q = pv[STRENGTH][f]
            speed = pv[SCALAR][f]
            rw = rx * wx + ry * wy + rz * wz
            e, one_minus_e = exp_pair((speed * r + rw) * inv_two_nu)
            radial = (q * inv_r * (three_halves * nu * one_minus_e * inv_r - three_quarters * (speed * e + rw * inv_r))
                      + iso * rq)
            wq = q * one_minus_e
            return (ux + radial * hx + iso * (qx - wq * wx), uy + radial * hy + iso * (qy - wq * wy),
                    uz + radial * hz + iso * (qz - wq * wz))
        if convected:
            k = pv[SCALAR][f]
            x = k * (r + rx * wx + ry * wy + rz * wz)
            e, one_minus_e = exp_pair(x)
            m = m_of(x, e, one_minus_e)
            h = e - x * m
            px = hx + wx
            py = hy + wy
            pz = hz + wz
            wake = -three_quarters * k * m * (px * qx + py * qy + pz * qz)
            iso_oseen = inv_r * (three_halves * e - three_quarters * h)
            radial = three_quarters * inv_r * h * rq
            return (ux + iso_oseen * qx + radial * hx + wake * px, uy + iso_oseen * qy + radial * hy + wake * py,
                    uz + iso_oseen * qz + radial * hz + wake * pz)
        return ux + iso * (qx + rq * hx), uy + iso * (qy + rq * hy), uz + iso * (qz + rq * hz)

    @specialise(key, inline="always")
    def far_vorticity(rx, ry, rz, pv, f, nu, inv_two_nu):
        # the doublet is irrotational: Stokes (3/2r²) Q × r̂; slip: that plus q (3/4r²)[(2 + S r/ν) E − 2]
        # (w × r̂); particle: (3/2)(E/r²) Q × [r̂(1 + kr) + kr ŵ]
        qx = pv[CHARGE][f]
        qy = pv[CHARGE + 1][f]
        qz = pv[CHARGE + 2][f]
        r, inv_r, hx, hy, hz = far_geometry(rx, ry, rz)
        wx = pv[PARAMETER][f]
        wy = pv[PARAMETER + 1][f]
        wz = pv[PARAMETER + 2][f]
        if oseen:
            speed = pv[SCALAR][f]
            e, one_minus_e = exp_full((speed * r + rx * wx + ry * wy + rz * wz) * inv_two_nu)
            coef = pv[STRENGTH][f] * three_quarters * inv_r * inv_r * (two * speed * r * inv_two_nu * e - two * one_minus_e)
            stokes = three_halves * inv_r * inv_r
            return (coef * (wy * hz - wz * hy) + stokes * (qy * hz - qz * hy),
                    coef * (wz * hx - wx * hz) + stokes * (qz * hx - qx * hz),
                    coef * (wx * hy - wy * hx) + stokes * (qx * hy - qy * hx))
        if convected:
            kr = pv[SCALAR][f] * r
            e, _ = exp_full(kr * (one + hx * wx + hy * wy + hz * wz))
            coef = three_halves * inv_r * inv_r * e
            bx = hx * (one + kr) + kr * wx
            by = hy * (one + kr) + kr * wy
            bz = hz * (one + kr) + kr * wz
            return coef * (qy * bz - qz * by), coef * (qz * bx - qx * bz), coef * (qx * by - qy * bx)
        coef = three_halves * inv_r * inv_r
        return coef * (qy * hz - qz * hy), coef * (qz * hx - qx * hz), coef * (qx * hy - qy * hx)

    return SimpleNamespace(velocity=velocity, vorticity=vorticity, far_velocity=far_velocity,
                           far_vorticity=far_vorticity, velocity_exponent=velocity_exponent,
                           velocity_special=velocity_special, velocity_terms=velocity_terms,
                           precision=precision, field=field, exp_range=exp_range)
