"""Soft-sphere contacts (SPEC §6): contact forces/torques and the contact sub-steps, over the pairs that
`kernels.neighbours` lists. Pure Numba.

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


def wall_normal_forces(x, radius, heights, normals, eps, elasticity, force):
    """force (N, 3) += the frictionless Hertz repulsion of the spheres overlapping a wall (each centre ``heights``
    (N,) from it, ``normals`` (N, 3) the unit normal into the liquid at its foot point): `normal_contact_forces`'
    law against an immovable sphere of infinite radius (the reduced radius a_i). NumPy (a few spheres per step).
    Returns (spheres in contact, largest overlap / d̄)."""
    overlap = radius - heights
    touching = np.flatnonzero(overlap > 0.0)
    if not len(touching):
        return 0, 0.0
    overlap_hat = overlap[touching] / eps
    strength = HERTZ_PREFACTOR * elasticity * np.sqrt(radius[touching] / eps * overlap_hat) * overlap_hat
    force[touching] += strength[:, None] * normals[touching]
    return len(touching), float(overlap_hat.max())


@jit(fastmath=False)
def normal_contact_forces(x, radius, pairs, eps, elasticity, force):
    """Frictionless Hertz repulsion of overlapping pairs (the normal law of `contact_forces`,
    F* = (4Ê/9π) √R̂ δ̂^{3/2} in units of 3πμd̄U) into force (N, 3); a function of the positions only.
    Returns (pairs in contact, largest overlap / d̄)."""
    force[:, :] = 0.0
    contacts = 0
    worst = 0.0
    prefactor = HERTZ_PREFACTOR * elasticity  # the normal law of `contact_forces`
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        dz = x[j, 2] - x[i, 2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        overlap = radius[i] + radius[j] - dist
        if overlap <= 0.0 or dist == 0.0:
            continue
        contacts += 1
        overlap_hat = overlap / eps
        worst = max(worst, overlap_hat)
        reduced = radius[i] * radius[j] / (radius[i] + radius[j]) / eps
        f = prefactor * math.sqrt(reduced * overlap_hat) * overlap_hat / dist
        force[i, 0] -= f * dx
        force[i, 1] -= f * dy
        force[i, 2] -= f * dz
        force[j, 0] += f * dx
        force[j, 1] += f * dy
        force[j, 2] += f * dz
    return contacts, worst
