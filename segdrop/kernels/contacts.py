"""Soft-sphere contacts (SPEC §6): neighbour search and contact forces/torques. Pure Numba.

Units: positions and radii in L (AoS ``(N, 3)``), velocities in U, angular velocities in U/L.
Forces are F* = F / (3π μ d̄ U); torques M* = M / (3π μ d̄² U); overlaps, contact radii and
lever arms inside the force law are in units of d̄ (hence the ``eps`` = d̄/L arguments).

With the elasticity number Ê = E* d̄/(μU) (E* the effective modulus of the pair), Poisson ratio ν:

* normal (Hertz, thesis eq. 3.9): F_ne* = (4 Ê / 9π) √R̂ δ̂^{3/2}, R̂ = r_i r_j/(r_i + r_j) / d̄,
  δ̂ = (r_i + r_j − |x_i − x_j|)/d̄; plus, for inertial particles only, a Tsuji-type dashpot
  −c_n v_n with c_n = 2 ζ √(m_eff k_n) (ζ = ``damping_ratio``; ζ ≥ 1: restitution 0);
* sliding (Cundall–Strack spring–slider): the tangential spring ξ integrates the sliding velocity
  v_S = v_R − (v_R·n)n + (r_i Ω_i + r_j Ω_j) × n, is kept in the tangent plane, F_t = −k_t ξ with
  the Mindlin ratio k_t/k_n = 2(1 − ν)/(2 − ν), capped at μ_f F_n (the spring is then reset to
  the cap: slip);
* twisting (Marshall 2009 rotational spring–slider): φ integrates Ω_T = (Ω_i − Ω_j)·n,
  M_t = −k_T φ with k_T* = (16/9π) Ĝ â³ (Ĝ = Ê (1 − ν)/(2(2 − ν)), â = √(R̂ δ̂) the contact radius),
  capped at M_crit = (3π/16) μ_f F_n â (full slip under the Hertz pressure);
* a pair that separates (δ ≤ 0) drops its spring history.

Force on i is −F_n n + F_t, on j the exact negative (momentum is conserved to rounding); torque on
i is r_i n × F_t + M_t n, on j r_j n × F_t − M_t n.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit

HERTZ_PREFACTOR = 4.0 / (9.0 * math.pi)
TWIST_PREFACTOR = 16.0 / (9.0 * math.pi)
TWIST_CRITICAL = 3.0 * math.pi / 16.0


@jit
def neighbour_pairs(x, radius, skin):
    """Pairs (P, 2) int64, i < j, sorted, with |x_i − x_j| < r_i + r_j + skin (cell list, O(N log N)).

    Cells have edge 2 max(r) + skin; the cell key is linearised over the occupied bounding box,
    so a tail stretched over hundreds of L costs nothing extra.
    """
    n = x.shape[0]
    if n < 2:
        return np.empty((0, 2), np.int64)
    cell = 2.0 * radius.max() + skin
    lo0 = x[:, 0].min()
    lo1 = x[:, 1].min()
    lo2 = x[:, 2].min()
    c0 = np.empty(n, np.int64)
    c1 = np.empty(n, np.int64)
    c2 = np.empty(n, np.int64)
    for i in range(n):
        c0[i] = int((x[i, 0] - lo0) / cell)
        c1[i] = int((x[i, 1] - lo1) / cell)
        c2[i] = int((x[i, 2] - lo2) / cell)
    n0 = c0.max() + 3
    n1 = c1.max() + 3
    keys = np.empty(n, np.int64)
    for i in range(n):
        keys[i] = (c0[i] + 1) + n0 * ((c1[i] + 1) + n1 * (c2[i] + 1))
    order = np.argsort(keys, kind="mergesort")
    sorted_keys = keys[order]
    count = 0
    out_i = np.empty(16 * n, np.int64)
    out_j = np.empty(16 * n, np.int64)
    for i in range(n):
        for d2 in range(-1, 2):
            for d1 in range(-1, 2):
                for d0 in range(-1, 2):
                    key = (c0[i] + 1 + d0) + n0 * ((c1[i] + 1 + d1) + n1 * (c2[i] + 1 + d2))
                    start = np.searchsorted(sorted_keys, key, side="left")
                    stop = np.searchsorted(sorted_keys, key, side="right")
                    for k in range(start, stop):
                        j = order[k]
                        if j <= i:
                            continue
                        dx = x[j, 0] - x[i, 0]
                        dy = x[j, 1] - x[i, 1]
                        dz = x[j, 2] - x[i, 2]
                        reach = radius[i] + radius[j] + skin
                        if dx * dx + dy * dy + dz * dz < reach * reach:
                            out_i, out_j = _room_for_one(out_i, out_j, count)
                            out_i[count] = i
                            out_j[count] = j
                            count += 1
    return _sorted_pairs(out_i, out_j, count, n)


@jit(inline="always")
def _sorted_pairs(out_i, out_j, count, n):
    """The first ``count`` (i, j) of the buffers as a (count, 2) int64 array sorted by (i, j)."""
    pairs = np.empty((count, 2), np.int64)
    pair_order = np.argsort(out_i[:count] * n + out_j[:count], kind="mergesort")
    for p in range(count):
        pairs[p, 0] = out_i[pair_order[p]]
        pairs[p, 1] = out_j[pair_order[p]]
    return pairs


@jit(inline="always")
def _room_for_one(out_i, out_j, count):
    """The pair buffers (int64), doubled when full so that index ``count`` can be written."""
    if count < out_i.shape[0]:
        return out_i, out_j
    grown_i = np.empty(2 * out_i.shape[0], np.int64)
    grown_j = np.empty(2 * out_j.shape[0], np.int64)
    grown_i[:count] = out_i[:count]
    grown_j[:count] = out_j[:count]
    return grown_i, grown_j


@jit(inline="always")
def closest_approach_squared(x, v, i, j, h):
    """Smallest |x_j − x_i + t (v_j − v_i)|² for t ∈ [0, h] (straight relative motion); x, v (N, 3)."""
    r0 = x[j, 0] - x[i, 0]
    r1 = x[j, 1] - x[i, 1]
    r2 = x[j, 2] - x[i, 2]
    d0 = v[j, 0] - v[i, 0]
    d1 = v[j, 1] - v[i, 1]
    d2 = v[j, 2] - v[i, 2]
    dd = d0 * d0 + d1 * d1 + d2 * d2
    s = 0.0
    if dd > 0.0:
        s = min(max(-(r0 * d0 + r1 * d1 + r2 * d2) / dd, 0.0), h)
    c0 = r0 + s * d0
    c1 = r1 + s * d1
    c2 = r2 + s * d2
    return c0 * c0 + c1 * c1 + c2 * c2


# A swept box spanning more cells than this is tested against every box instead of being binned (a
# particle crossing the droplet in one step would otherwise fill a slab of cells).
SWEPT_BIN_MAX_CELLS = 64
# Sweep and prune while it scans at most this many candidates per particle, else the grid.
SWEEP_MAX_CANDIDATES = 32
SWEPT_AUTO, SWEPT_SWEEP, SWEPT_GRID = 0, 1, 2


@jit
def swept_neighbour_pairs(x, v, radius, h, skin, method=SWEPT_AUTO):
    """Pairs (P, 2) int64, i < j, sorted, whose distance comes below r_i + r_j + skin at some time in
    [0, h] when every particle moves on x + t v (v (N, 3), any common frame: only differences count).

    Continuous-collision broad phase on swept boxes — each particle's segment grown by r + skin/2 —
    in the frame of the mean velocity (a falling droplet's common motion would stretch every box along
    the fall), then the exact test (closest approach of the linear relative motion, original v).
    Two broad phases, the same pairs (``method``; auto picks by the sweep's measured cost):

    * sweep and prune: boxes sorted by their lower end on the axis of largest spread, each scanned
      against the boxes that start before it ends — O(N log N) and cheapest while that scan is short
      (small droplets, tails); it grows as N^{5/3} in a compact droplet (every particle scans a slab);
    * grid (when the sweep would scan more than SWEEP_MAX_CANDIDATES per particle): boxes binned
      into the uniform cells they overlap, tested per cell, a pair only in the cell of the low corner
      of the two boxes' intersection — O(N); boxes over SWEPT_BIN_MAX_CELLS cells are tested against all.
    """
    n = x.shape[0]
    if n < 2:
        return np.empty((0, 2), np.int64)
    mean = np.zeros(3)
    for i in range(n):
        for k in range(3):
            mean[k] += v[i, k]
    for k in range(3):
        mean[k] /= n
    lo = np.empty((n, 3))
    hi = np.empty((n, 3))
    travel = 0.0
    for i in range(n):
        # the guard keeps the boxes conservative against the rounding of the frame change
        grow = (radius[i] + 0.5 * skin) * (1.0 + 1e-9)
        longest = 0.0
        for k in range(3):
            a = x[i, k]
            b = x[i, k] + h * (v[i, k] - mean[k])
            longest = max(longest, abs(b - a))
            lo[i, k] = min(a, b) - grow
            hi[i, k] = max(a, b) + grow
        travel += longest
    axis = 0
    widest = -1.0
    for k in range(3):
        spread = hi[:, k].max() - lo[:, k].min()
        if spread > widest:
            widest = spread
            axis = k
    order = np.argsort(lo[:, axis], kind="mergesort")
    if method == SWEPT_AUTO:
        starts = lo[order, axis]
        scanned = 0
        for a in range(n):
            scanned += np.searchsorted(starts, hi[order[a], axis], side="right") - a - 1
        method = SWEPT_SWEEP if scanned <= SWEEP_MAX_CANDIDATES * n else SWEPT_GRID
    if method == SWEPT_SWEEP:
        out_i, out_j, count = _sweep_and_prune(x, v, radius, h, skin, lo, hi, order, axis)
    else:
        out_i, out_j, count = _grid_pairs(x, v, radius, h, skin, lo, hi, travel / n)
    return _sorted_pairs(out_i, out_j, count, n)


@jit
def _sweep_and_prune(x, v, radius, h, skin, lo, hi, order, axis):
    """Candidate pairs of `swept_neighbour_pairs` by sweep and prune on ``axis`` (order: boxes by
    lower end); returns the pair buffers and their count."""
    n = x.shape[0]
    count = 0
    out_i = np.empty(16 * n, np.int64)
    out_j = np.empty(16 * n, np.int64)
    for a in range(n):
        i = order[a]
        for b in range(a + 1, n):
            j = order[b]
            if lo[j, axis] > hi[i, axis]:
                break
            # the box and reach tests are written out in each loop: as inlined boolean helpers the
            # loops measured ~10x slower (Numba 0.68)
            if (lo[j, 0] > hi[i, 0] or lo[i, 0] > hi[j, 0] or lo[j, 1] > hi[i, 1] or lo[i, 1] > hi[j, 1]
                    or lo[j, 2] > hi[i, 2] or lo[i, 2] > hi[j, 2]):
                continue
            reach = radius[i] + radius[j] + skin
            if closest_approach_squared(x, v, i, j, h) < reach * reach:
                out_i, out_j = _room_for_one(out_i, out_j, count)
                out_i[count] = min(i, j)
                out_j[count] = max(i, j)
                count += 1
    return out_i, out_j, count


@jit
def _grid_pairs(x, v, radius, h, skin, lo, hi, mean_travel):
    """Candidate pairs of `swept_neighbour_pairs` on a uniform grid; returns the pair buffers and
    their count."""
    n = x.shape[0]
    widest_grow = 0.0
    for i in range(n):
        widest_grow = max(widest_grow, radius[i] + 0.5 * skin)
    # cells as wide as a resting box plus the mean travel: most boxes span 1–2 cells per axis
    cell = 2.0 * widest_grow + mean_travel
    if not cell > 0.0:  # points that do not move: any cell size is right
        cell = 1.0
    origin = np.empty(3)
    cells = np.empty(3, np.int64)
    for k in range(3):
        origin[k] = lo[:, k].min()
        cell = max(cell, (hi[:, k].max() - origin[k]) / 2.0**20)  # ≤ 2^20 cells per axis: the key fits 63 bits
    for k in range(3):
        cells[k] = int((hi[:, k].max() - origin[k]) / cell) + 1
    first = np.empty((n, 3), np.int64)
    last = np.empty((n, 3), np.int64)
    binned = np.zeros(n, np.bool_)
    entries = 0
    for i in range(n):
        span = 1
        for k in range(3):
            first[i, k] = int((lo[i, k] - origin[k]) / cell)
            last[i, k] = min(int((hi[i, k] - origin[k]) / cell), cells[k] - 1)
            span *= last[i, k] - first[i, k] + 1
        if span <= SWEPT_BIN_MAX_CELLS:
            binned[i] = True
            entries += span
    keys = np.empty(entries, np.int64)
    owner = np.empty(entries, np.int64)
    e = 0
    for i in range(n):
        if not binned[i]:
            continue
        for c2 in range(first[i, 2], last[i, 2] + 1):
            for c1 in range(first[i, 1], last[i, 1] + 1):
                for c0 in range(first[i, 0], last[i, 0] + 1):
                    keys[e] = c0 + cells[0] * (c1 + cells[1] * c2)
                    owner[e] = i
                    e += 1
    order = _argsort_keys(keys, cells[0] * cells[1] * cells[2])
    count = 0
    out_i = np.empty(16 * n, np.int64)
    out_j = np.empty(16 * n, np.int64)
    start = 0
    while start < entries:
        key = keys[order[start]]
        stop = start + 1
        while stop < entries and keys[order[stop]] == key:
            stop += 1
        c0 = key % cells[0]
        c1 = (key // cells[0]) % cells[1]
        c2 = key // (cells[0] * cells[1])
        for a in range(start, stop):
            i = owner[order[a]]
            for b in range(a + 1, stop):
                j = owner[order[b]]
                if (lo[j, 0] > hi[i, 0] or lo[i, 0] > hi[j, 0] or lo[j, 1] > hi[i, 1] or lo[i, 1] > hi[j, 1]
                        or lo[j, 2] > hi[i, 2] or lo[i, 2] > hi[j, 2]):
                    continue
                # report the pair only in the cell of the intersection's low corner
                if (int((max(lo[i, 0], lo[j, 0]) - origin[0]) / cell) != c0
                        or int((max(lo[i, 1], lo[j, 1]) - origin[1]) / cell) != c1
                        or int((max(lo[i, 2], lo[j, 2]) - origin[2]) / cell) != c2):
                    continue
                reach = radius[i] + radius[j] + skin
                if closest_approach_squared(x, v, i, j, h) < reach * reach:
                    out_i, out_j = _room_for_one(out_i, out_j, count)
                    out_i[count] = min(i, j)
                    out_j[count] = max(i, j)
                    count += 1
        start = stop
    for i in range(n):
        if binned[i]:
            continue
        for j in range(n):
            if j == i or (not binned[j] and j < i):
                continue
            if (lo[j, 0] > hi[i, 0] or lo[i, 0] > hi[j, 0] or lo[j, 1] > hi[i, 1] or lo[i, 1] > hi[j, 1]
                    or lo[j, 2] > hi[i, 2] or lo[i, 2] > hi[j, 2]):
                continue
            reach = radius[i] + radius[j] + skin
            if closest_approach_squared(x, v, i, j, h) < reach * reach:
                out_i, out_j = _room_for_one(out_i, out_j, count)
                out_i[count] = min(i, j)
                out_j[count] = max(i, j)
                count += 1
    return out_i, out_j, count


@jit
def _argsort_keys(keys, bound):
    """Stable argsort of non-negative int64 keys < bound: LSD radix sort, 8 bits per pass, as many
    passes as bound has bytes (Numba's argsort costs ~45 ns per key at a few thousand keys)."""
    m = keys.shape[0]
    order = np.arange(m)
    scratch = np.empty(m, np.int64)
    counts = np.empty(257, np.int64)
    shift = 0
    while shift < 63 and (bound - 1) >> shift > 0:
        counts[:] = 0
        for e in range(m):
            counts[((keys[order[e]] >> shift) & 255) + 1] += 1
        for d in range(256):
            counts[d + 1] += counts[d]
        for e in range(m):
            digit = (keys[order[e]] >> shift) & 255
            scratch[counts[digit]] = order[e]
            counts[digit] += 1
        order, scratch = scratch, order
        shift += 8
    return order


@jit(inline="always")
def _separation(x, i, j):
    """x_j − x_i (3 floats) and its length, for positions x (N, 3)."""
    dx = x[j, 0] - x[i, 0]
    dy = x[j, 1] - x[i, 1]
    dz = x[j, 2] - x[i, 2]
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)


@jit(inline="always")
def _sliding_velocity(v, omega, radius, i, j, nx, ny, nz):
    """Normal approach speed v_n = v_R·n and sliding velocity v_S = v_R − v_n n + (r_i Ω_i + r_j Ω_j) × n."""
    rvx = v[i, 0] - v[j, 0]
    rvy = v[i, 1] - v[j, 1]
    rvz = v[i, 2] - v[j, 2]
    vn = rvx * nx + rvy * ny + rvz * nz
    ax = radius[i] * omega[i, 0] + radius[j] * omega[j, 0]
    ay = radius[i] * omega[i, 1] + radius[j] * omega[j, 1]
    az = radius[i] * omega[i, 2] + radius[j] * omega[j, 2]
    return vn, rvx - vn * nx + (ay * nz - az * ny), rvy - vn * ny + (az * nx - ax * nz), rvz - vn * nz + (ax * ny - ay * nx)


@jit
def contact_forces(x, v, omega, radius, mass, pairs, spring, twist, eps, elasticity, poisson, friction,
                   twisting, damping_ratio, dt, force, torque):
    """Contact forces (N, 3) and torques (N, 3) for the listed pairs; advances spring histories by dt.

    x, v, omega: (N, 3); radius, mass: (N,) (mass in units of 3πμd̄ L/U·..., only used for damping;
    pass zeros for overdamped particles, which disables the dashpot); pairs: (P, 2);
    spring: (P, 3) tangential spring ξ in units of L; twist: (P,) twist angle.
    Returns (contacts, max overlap / d̄, max linear stiffness per unit drag-free mass k_n*).
    """
    force[:, :] = 0.0
    torque[:, :] = 0.0
    contacts = 0
    max_overlap = 0.0
    max_stiffness = 0.0
    tangent_ratio = 2.0 * (1.0 - poisson) / (2.0 - poisson)
    shear = elasticity * (1.0 - poisson) / (2.0 * (2.0 - poisson))
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dx, dy, dz, dist = _separation(x, i, j)
        overlap = radius[i] + radius[j] - dist
        if overlap <= 0.0 or dist == 0.0:
            spring[p, 0] = 0.0
            spring[p, 1] = 0.0
            spring[p, 2] = 0.0
            twist[p] = 0.0
            continue
        contacts += 1
        nx = dx / dist
        ny = dy / dist
        nz = dz / dist
        overlap_hat = overlap / eps
        reduced_radius = radius[i] * radius[j] / (radius[i] + radius[j]) / eps
        root = math.sqrt(reduced_radius * overlap_hat)  # contact radius â = √(R̂ δ̂)
        f_normal = HERTZ_PREFACTOR * elasticity * root * overlap_hat
        k_normal = 1.5 * HERTZ_PREFACTOR * elasticity * root  # dF/dδ̂
        max_overlap = max(max_overlap, overlap_hat)
        max_stiffness = max(max_stiffness, k_normal)
        vn, sx, sy, sz = _sliding_velocity(v, omega, radius, i, j, nx, ny, nz)
        if damping_ratio > 0.0 and mass[i] > 0.0 and mass[j] > 0.0:
            m_eff = mass[i] * mass[j] / (mass[i] + mass[j])
            # dashpot on the approach velocity (v_n > 0 approaching, since n points from i to j)
            f_normal += 2.0 * damping_ratio * math.sqrt(m_eff * k_normal / eps) * vn
        f_normal = max(f_normal, 0.0)  # no attraction
        fx = -f_normal * nx
        fy = -f_normal * ny
        fz = -f_normal * nz
        if friction > 0.0:
            xi0 = spring[p, 0] + sx * dt
            xi1 = spring[p, 1] + sy * dt
            xi2 = spring[p, 2] + sz * dt
            along = xi0 * nx + xi1 * ny + xi2 * nz  # keep the spring in the current tangent plane
            xi0 -= along * nx
            xi1 -= along * ny
            xi2 -= along * nz
            k_t = tangent_ratio * k_normal
            tx = -k_t * xi0 / eps
            ty = -k_t * xi1 / eps
            tz = -k_t * xi2 / eps
            magnitude = math.sqrt(tx * tx + ty * ty + tz * tz)
            cap = friction * f_normal
            if magnitude > cap:
                scale = cap / magnitude
                tx *= scale
                ty *= scale
                tz *= scale
                xi0 = -tx * eps / k_t if k_t > 0 else 0.0
                xi1 = -ty * eps / k_t if k_t > 0 else 0.0
                xi2 = -tz * eps / k_t if k_t > 0 else 0.0
            spring[p, 0] = xi0
            spring[p, 1] = xi1
            spring[p, 2] = xi2
            fx += tx
            fy += ty
            fz += tz
            arm_i = radius[i] / eps
            arm_j = radius[j] / eps
            # torque r n × F_t on both (i: contact at +r_i n with +F_t; j: at −r_j n with −F_t)
            cx = ny * tz - nz * ty
            cy = nz * tx - nx * tz
            cz = nx * ty - ny * tx
            torque[i, 0] += arm_i * cx
            torque[i, 1] += arm_i * cy
            torque[i, 2] += arm_i * cz
            torque[j, 0] += arm_j * cx
            torque[j, 1] += arm_j * cy
            torque[j, 2] += arm_j * cz
            if twisting:
                rate = (omega[i, 0] - omega[j, 0]) * nx + (omega[i, 1] - omega[j, 1]) * ny + (omega[i, 2] - omega[j, 2]) * nz
                angle = twist[p] + rate * dt
                k_twist = TWIST_PREFACTOR * shear * root * root * root
                m_twist = -k_twist * angle
                m_cap = TWIST_CRITICAL * friction * f_normal * root
                if abs(m_twist) > m_cap:
                    m_twist = math.copysign(m_cap, m_twist)
                    angle = -m_twist / k_twist if k_twist > 0 else 0.0
                twist[p] = angle
                torque[i, 0] += m_twist * nx
                torque[i, 1] += m_twist * ny
                torque[i, 2] += m_twist * nz
                torque[j, 0] -= m_twist * nx
                torque[j, 1] -= m_twist * ny
                torque[j, 2] -= m_twist * nz
        force[i, 0] += fx
        force[i, 1] += fy
        force[i, 2] += fz
        force[j, 0] -= fx
        force[j, 1] -= fy
        force[j, 2] -= fz
    return contacts, max_overlap, max_stiffness


@jit
def overdamped_substeps(x, held, diameter, radius, fluid_spin, pairs, spring, twist, eps, elasticity, poisson,
                        friction, twisting, h, safety, max_substeps, force, torque, omega, deviation=None):
    """Advance x (N, 3) in place over h with v = held + F/d*, contact forces re-evaluated each sub-step.

    held: (N, 3) velocity with the fluid part frozen (u + gravity slip); fluid_spin: (N, 3) = ω/2.
    Particles outside ``pairs`` move in one straight step. Torque balance gives
    Ω = ω/2 + 3 M*/(ε d*³). The sub-step is the smaller of ``safety`` × the forward-Euler stability limit
    (Gershgorin bound over each particle's contacts) and, for every approaching listed pair, the time to close its gap plus 0.2% of d̄
    at the current approach speed (so touching pairs cannot jump deep into overlap).
    ``deviation`` (N,), if given, receives each particle's largest distance from its held straight path
    x0 + t·held over the step (what contact forces moved it aside).
    Returns (sub-steps taken, contacts at the end, max overlap / d̄ seen).
    """
    n = x.shape[0]
    start = x.copy() if deviation is not None else x[:0]
    if deviation is not None:
        deviation[:] = 0.0
    active = np.zeros(n, np.bool_)
    for p in range(pairs.shape[0]):
        active[pairs[p, 0]] = True
        active[pairs[p, 1]] = True
    members = np.nonzero(active)[0]
    mass = np.zeros(n)
    load = np.zeros(n)
    v = np.empty((n, 3))
    elapsed = 0.0
    steps = 0
    worst = 0.0
    contacts = 0
    omega[:, :] = fluid_spin
    while elapsed < h:
        # forces at the current positions; springs already hold the sliding of earlier sub-steps
        contacts, overlap, stiffness = contact_forces(x, v if steps > 0 else held, omega, radius, mass, pairs, spring,
                                                      twist, eps, elasticity, poisson, friction, twisting, 0.0, 0.0,
                                                      force, torque)
        worst = max(worst, overlap)
        for i in members:
            for k in range(3):
                v[i, k] = held[i, k] + force[i, k] / diameter[i]
                omega[i, k] = fluid_spin[i, k] + 3.0 * torque[i, k] / (eps * diameter[i] ** 3)
        dt = h - elapsed
        dt = _approach_limit(x, v, radius, pairs, eps, dt)
        if stiffness > 0.0:
            # Gershgorin bound on the contact stiffness matrix: rate ≤ max_i 2 Σ_j k_ij/(ε d_i)
            for i in members:
                load[i] = 0.0
            for p in range(pairs.shape[0]):
                i = pairs[p, 0]
                j = pairs[p, 1]
                dist = _separation(x, i, j)[3]
                overlap = radius[i] + radius[j] - dist
                if overlap > 0.0:
                    r_hat = radius[i] * radius[j] / (radius[i] + radius[j]) / eps
                    k = 1.5 * HERTZ_PREFACTOR * elasticity * math.sqrt(r_hat * overlap / eps)
                    load[i] += k
                    load[j] += k
            rate = 0.0
            for i in members:
                rate = max(rate, 2.0 * load[i] / (eps * diameter[i]))
            if rate > 0.0:
                dt = min(dt, safety * 2.0 / rate)
        if steps + 1 >= max_substeps and elapsed + dt < h:
            return -1, contacts, worst
        if dt >= h - elapsed:
            dt = h - elapsed
        for i in members:
            for k in range(3):
                x[i, k] += dt * v[i, k]
        _advance_springs(x, v, omega, radius, pairs, spring, twist, friction, twisting, dt)
        elapsed += dt
        steps += 1
        if deviation is not None:
            for i in members:
                e0 = x[i, 0] - start[i, 0] - elapsed * held[i, 0]
                e1 = x[i, 1] - start[i, 1] - elapsed * held[i, 1]
                e2 = x[i, 2] - start[i, 2] - elapsed * held[i, 2]
                deviation[i] = max(deviation[i], math.sqrt(e0 * e0 + e1 * e1 + e2 * e2))
    # forces and spins at the final positions (the caller's slips for the next fluid evaluation)
    contacts, overlap, _ = contact_forces(x, v, omega, radius, mass, pairs, spring, twist, eps, elasticity,
                                          poisson, friction, twisting, 0.0, 0.0, force, torque)
    worst = max(worst, overlap)
    for i in range(n):
        if active[i]:
            for k in range(3):
                omega[i, k] = fluid_spin[i, k] + 3.0 * torque[i, k] / (eps * diameter[i] ** 3)
    for i in range(n):
        if not active[i]:
            for k in range(3):
                x[i, k] += h * held[i, k]
    return steps, contacts, worst


@jit
def _approach_limit(x, v, radius, pairs, eps, dt):
    """dt limited so that no approaching listed pair closes more than its gap plus 0.2% of d̄:
    free flight until touching, then small steps into contact."""
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dx, dy, dz, dist = _separation(x, i, j)
        if dist == 0.0:
            continue
        closing = ((v[i, 0] - v[j, 0]) * dx + (v[i, 1] - v[j, 1]) * dy + (v[i, 2] - v[j, 2]) * dz) / dist
        if closing > 0.0:
            gap = max(dist - radius[i] - radius[j], 0.0)
            dt = min(dt, (gap + 0.002 * eps) / closing)
    return dt


@jit
def _advance_springs(x, v, omega, radius, pairs, spring, twist, friction, twisting, dt):
    """ξ += v_S dt and φ += Ω_T dt for pairs in contact (caps are applied when forces are evaluated)."""
    if friction <= 0.0:
        return
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dx, dy, dz, dist = _separation(x, i, j)
        if dist == 0.0 or radius[i] + radius[j] - dist <= 0.0:
            continue
        nx = dx / dist
        ny = dy / dist
        nz = dz / dist
        _, sx, sy, sz = _sliding_velocity(v, omega, radius, i, j, nx, ny, nz)
        spring[p, 0] += sx * dt
        spring[p, 1] += sy * dt
        spring[p, 2] += sz * dt
        if twisting:
            twist[p] += ((omega[i, 0] - omega[j, 0]) * nx + (omega[i, 1] - omega[j, 1]) * ny
                         + (omega[i, 2] - omega[j, 2]) * nz) * dt


@jit
def inertial_substeps(x, v, held, tau, diameter, radius, mass, fluid_spin, pairs, spring, twist, eps, elasticity,
                      poisson, friction, twisting, damping_ratio, h, safety, max_substeps, force, torque, omega):
    """Inertial particles in the listed pairs advanced in place over h with the fluid part held:
    τ dv/dt = (held − v) + F/d*, v updated by the exact exponential drag relaxation over each
    sub-step with the contact force (Hertz + dashpot + friction + twisting) frozen, then x += dt v.

    held: (N, 3) = fluid velocity + gravity and added-mass forcing; tau, mass: (N,). Spin is
    quasi-static (torque balance; the rotational relaxation time is 0.3 τ). The sub-step is
    ``safety`` × the linear stability limit of that scheme (h²κ + 2h(γ − 1) < 4τ, h(γ − 1) < 2τ) and
    at most the time for an approaching pair to close its gap plus 0.2% of d̄. Only particles in
    ``pairs`` move here. Returns (sub-steps, contacts at the end, max overlap / d̄); −1 sub-steps
    when ``max_substeps`` would be exceeded.
    """
    n = x.shape[0]
    active = np.zeros(n, np.bool_)
    for p in range(pairs.shape[0]):
        active[pairs[p, 0]] = True
        active[pairs[p, 1]] = True
    members = np.nonzero(active)[0]
    tau_min = math.inf
    d_min = math.inf
    m_min = math.inf
    for i in members:
        tau_min = min(tau_min, tau[i])
        d_min = min(d_min, diameter[i])
        m_min = min(m_min, mass[i])
    elapsed = 0.0
    steps = 0
    worst = 0.0
    contacts = 0
    while elapsed < h:
        contacts, overlap, stiffness = contact_forces(x, v, omega, radius, mass, pairs, spring, twist, eps, elasticity,
                                                      poisson, friction, twisting, damping_ratio, 0.0, force, torque)
        worst = max(worst, overlap)
        for i in members:
            for k in range(3):
                omega[i, k] = fluid_spin[i, k] + 3.0 * torque[i, k] / (eps * diameter[i] ** 3)
        dt = h - elapsed
        dt = _approach_limit(x, v, radius, pairs, eps, dt)
        if stiffness > 0.0:
            rate = 4.0 * stiffness / (eps * d_min)  # 2 partners, Gershgorin margin for 2 contacts
            c_n = 2.0 * damping_ratio * math.sqrt(0.5 * m_min * stiffness / eps)
            gamma = 4.0 * c_n / d_min
            limit = (-(gamma - 1.0) + math.sqrt((gamma - 1.0) ** 2 + 4.0 * rate * tau_min)) / rate
            if gamma > 1.0:
                limit = min(limit, 2.0 * tau_min / (gamma - 1.0))
            dt = min(dt, safety * limit)
        if steps + 1 >= max_substeps and elapsed + dt < h:
            return -1, contacts, worst
        for i in members:
            decay = math.exp(-dt / tau[i])
            for k in range(3):
                target = held[i, k] + force[i, k] / diameter[i]
                v[i, k] = target + (v[i, k] - target) * decay
                x[i, k] += dt * v[i, k]
        _advance_springs(x, v, omega, radius, pairs, spring, twist, friction, twisting, dt)
        elapsed += dt
        steps += 1
    return steps, contacts, worst
