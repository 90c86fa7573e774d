"""Stokesian-dynamics kernels (FT level, spheres of unequal size): the Rotne–Prager–Yamakawa grand
mobility with its overlap regularisation, the list of near pairs, and the pairwise lubrication
correction R2B_exact − (M2B_RPY)⁻¹ added to the resistance matrix (the FTS level's stresslet rows:
`kernels.stresslets`; the iterative solver's matrix-free products: `kernels.products`). No I/O; NumPy references in
`segdrop.model.stokesian.reference` (tests compare the two on random inputs).

Units: 6πμ = 1 (forces in 6πμ L U, torques in 6πμ L² U), lengths in L, so a sphere's self mobility is
1/a and its drag a (SPEC §4's slip s = F/(6πμa)). Ordering of the 6N unknowns: U₁..U_N (3N) then
Ω₁..Ω_N (3N).

Scalars (Kim & Karrila 1991 §11.3): for a pair with d the unit vector from sphere 1 to sphere 2,
λ = a₂/a₁, ξ = 2r/(a₁ + a₂) − 2, the '1' rows of the 12 × 12 two-sphere resistance are

    A₁β = a₁ (X₁βA dd + Y₁βA (I − dd)),  B₁β = (2/3) a₁² Y₁βB ε·d,  C₁β = (4/3) a₁³ (X₁βC dd + Y₁βC (I − dd))

(T₁ = B₁β U_β + C₁β Ω_β, F₁ = A₁β U_β + B_β₁ᵀ Ω_β) and the '2' rows the same with λ → 1/λ, a₁ → a₂,
d → −d. The ten scalars per frame are read, in the order of `SCALARS`, from a table of their regular
parts over (ln λ, ln ξ) plus the singular parts g₁/ξ + g₂ ln(1/ξ) + g₃ ξ ln(1/ξ) in closed form.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange

SCALARS = ("X11A", "X12A", "Y11A", "Y12A", "Y11B", "Y12B", "X11C", "X12C", "Y11C", "Y12C")


@jit(fastmath=False)
def singular_coefficients(lam, g):
    """g (10, 3): (g₁, g₂, g₃) of each scalar in `SCALARS` at size ratio λ (Jeffrey & Onishi 1984
    eqs. 3.19, 4.16, 5.6, 7.10; Townsend 2023 eqs. 10–12, 30)."""
    l = lam
    l2 = l * l
    p3 = (1.0 + l) ** 3
    p2 = (1.0 + l) ** 2
    xa = (2.0 * l2 / p3, l * (1.0 + 7.0 * l + l2) / (5.0 * p3),
          (1.0 + 18.0 * l - 29.0 * l2 + 18.0 * l2 * l + l2 * l2) / (42.0 * p3))
    ya = (0.0, 4.0 * l * (2.0 + l + 2.0 * l2) / (15.0 * p3),
          2.0 * (16.0 - 45.0 * l + 58.0 * l2 - 45.0 * l2 * l + 16.0 * l2 * l2) / (375.0 * p3))
    yb = (0.0, -l * (4.0 + l) / (5.0 * p2), -(32.0 - 33.0 * l + 83.0 * l2 + 43.0 * l2 * l) / (250.0 * p2))
    xc = (0.0, 0.0, -l2 / (4.0 * (1.0 + l)))
    y11c = (0.0, 2.0 * l / (5.0 * (1.0 + l)), (8.0 + 6.0 * l + 33.0 * l2) / (125.0 * (1.0 + l)))
    y12c = (0.0, l2 / (10.0 * (1.0 + l)), l * (43.0 - 24.0 * l + 43.0 * l2) / (500.0 * (1.0 + l)))
    for k in range(3):
        g[0, k] = xa[k]
        g[1, k] = -xa[k]
        g[2, k] = ya[k]
        g[3, k] = -ya[k]
        g[4, k] = yb[k]
        g[5, k] = -yb[k]
        g[6, k] = xc[k]
        g[7, k] = -xc[k]
        g[8, k] = y11c[k]
        g[9, k] = y12c[k]


@jit(fastmath=False)
def _lagrange4(t, w):
    """Cubic Lagrange weights for nodes −1, 0, 1, 2 at offset t ∈ [0, 1]."""
    w[0] = -t * (t - 1.0) * (t - 2.0) / 6.0
    w[1] = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0
    w[2] = -(t + 1.0) * t * (t - 2.0) / 2.0
    w[3] = (t + 1.0) * t * (t - 1.0) / 6.0


@jit(fastmath=False)
def correction_scalars(lam, xi, table, v0, dv, u0, du, out, g, wv, wu):
    """The ten lubrication-correction scalars (exact − RPY two-body) at (λ, ξ) into out (10,).

    table (10, n_v, n_u): regular parts on v = ln λ = v0 + i dv, u = ln ξ = u0 + k du (cubic
    interpolation in both); below the table ξ is the table's first node (the regular part is flat
    there) while the singular part is evaluated at the given ξ."""
    n_v = table.shape[1]
    n_u = table.shape[2]
    fv = (math.log(lam) - v0) / dv
    iv = min(max(int(math.floor(fv)), 1), n_v - 3)
    _lagrange4(min(max(fv - iv, -1.0), 2.0), wv)
    fu = (math.log(xi) - u0) / du
    if fu < 0.0:
        fu = 0.0
    iu = min(max(int(math.floor(fu)), 1), n_u - 3)
    _lagrange4(min(max(fu - iu, -1.0), 2.0), wu)
    singular_coefficients(lam, g)
    inv = 1.0 / xi
    log_inv = math.log(inv)
    for f in range(10):
        acc = 0.0
        for a in range(4):
            row = 0.0
            for b in range(4):
                row += wu[b] * table[f, iv - 1 + a, iu - 1 + b]
            acc += wv[a] * row
        out[f] = acc + g[f, 0] * inv + g[f, 1] * log_inv + g[f, 2] * xi * log_inv


@jit(fastmath=False)
def _rpy_scalars(r, ai, aj):
    """(c_i, c_r, rr_i, rr_r, rt): the RPY pair mobility's scalars at centre distance r for radii ai, aj
    (`_rpy_block` gives the tensors). Overlapping spheres: the Rotne–Prager–Yamakawa regularisation
    (translation: Zuk, Wajnryb, Mizerski & Szymczak 2014 for unequal radii; rotation and coupling:
    Wajnryb et al. 2013's equal-sphere forms at the mean radius, which join the non-overlapping forms
    continuously at contact)."""
    asum = ai + aj
    if r >= asum:
        s2 = ai * ai + aj * aj
        c_i = 0.75 / r * (1.0 + s2 / (3.0 * r * r))
        c_r = 0.75 / r * (1.0 - s2 / (r * r))
        rr_i = -0.375 / r**3
        rr_r = 1.125 / r**3
        rt = 0.75 / (r * r)
    else:
        big = max(ai, aj)
        diff = ai - aj
        if r <= abs(diff):
            c_i = 1.0 / big
            c_r = 0.0
        else:
            c_i = (16.0 * r**3 * asum - (diff * diff + 3.0 * r * r) ** 2) / (32.0 * r**3) / (ai * aj)
            c_r = 3.0 * (diff * diff - r * r) ** 2 / (32.0 * r**3) / (ai * aj)
        a = 0.5 * asum
        q = r / a
        rr_i = 0.75 / a**3 * (1.0 - 27.0 * q / 32.0 + 5.0 * q**3 / 64.0)
        rr_r = 0.75 / a**3 * (9.0 * q / 32.0 - 3.0 * q**3 / 64.0)
        rt = 0.375 / (a * a) * (q - 3.0 * q * q / 8.0)
    return c_i, c_r, rr_i, rr_r, rt


@jit(fastmath=False)
def _rpy_block(rx, ry, rz, ai, aj, blk):
    """blk (4, 3, 3): tt, rr, rt (Ω_i from F_j), tr (U_i from T_j) of the RPY mobility for the pair
    (i, j), r = x_i − x_j, in 6πμ = 1 units (the scalars: `_rpy_scalars`)."""
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    e = (rx / r, ry / r, rz / r)
    c_i, c_r, rr_i, rr_r, rt = _rpy_scalars(r, ai, aj)
    for m in range(3):
        for n in range(3):
            ee = e[m] * e[n]
            delta = 1.0 if m == n else 0.0
            blk[0, m, n] = c_i * delta + c_r * ee
            blk[1, m, n] = rr_i * delta + rr_r * ee
    # Ω_i = rt F_j × ê = −rt [ê]× F_j ; U_i = rt T_j × ê likewise
    blk[2, 0, 0] = 0.0
    blk[2, 0, 1] = rt * e[2]
    blk[2, 0, 2] = -rt * e[1]
    blk[2, 1, 0] = -rt * e[2]
    blk[2, 1, 1] = 0.0
    blk[2, 1, 2] = rt * e[0]
    blk[2, 2, 0] = rt * e[1]
    blk[2, 2, 1] = -rt * e[0]
    blk[2, 2, 2] = 0.0
    for m in range(3):
        for n in range(3):
            blk[3, m, n] = blk[2, m, n]


@jit(fastmath=False)
def rpy_mobility(x, a, M, lower_only=False):
    """M (6N, 6N) ← the FT grand mobility of spheres at x (N, 3) with radii a (N,); with ``lower_only``
    only its lower triangle (what LAPACK's lower Cholesky reads: the tt and rr blocks with i ≥ j and
    every rt block; about half the work), the strict upper triangle left as it was. Column by column
    (M is Fortran-ordered). Serial, on purpose: 2 ms at N = 156, and a parallel region here left
    Numba's OpenMP threads spin-waiting into the LAPACK factorisation that follows, which then took
    15 instead of 8–10 ms on the 2-core machine (docs/performance.md)."""
    blk = np.empty((4, 3, 3))
    for j in range(x.shape[0]):
        _rpy_column(x, a, M, j, blk, lower_only)


@jit(fastmath=False)
def _rpy_column(x, a, M, j, blk, lower_only):
    """The columns of particle j of the grand mobility (`rpy_mobility`)."""
    n = x.shape[0]
    for i in range(n):
        if i == j:
            for k in range(3):
                for m in range(3):
                    M[3 * n + 3 * i + m, 3 * j + k] = 0.0
                    if lower_only and m < k:
                        continue
                    M[3 * i + m, 3 * j + k] = (1.0 / a[i]) if m == k else 0.0
                    M[3 * n + 3 * i + m, 3 * n + 3 * j + k] = (0.75 / a[i] ** 3) if m == k else 0.0
                    if not lower_only:
                        M[3 * i + m, 3 * n + 3 * j + k] = 0.0
            continue
        _rpy_block(x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2], a[i], a[j], blk)
        upper = i < j
        for k in range(3):
            for m in range(3):
                M[3 * n + 3 * i + m, 3 * j + k] = blk[2, m, k]
                if lower_only and upper:
                    continue
                M[3 * i + m, 3 * j + k] = blk[0, m, k]
                M[3 * n + 3 * i + m, 3 * n + 3 * j + k] = blk[1, m, k]
                if not lower_only:
                    M[3 * i + m, 3 * n + 3 * j + k] = blk[3, m, k]


@jit(fastmath=False)
def _is_near(x, a, i, j, s_cut):
    """Whether 2r/(a_i + a_j) < s_cut for the pair (i, j)."""
    d2 = (x[j, 0] - x[i, 0]) ** 2 + (x[j, 1] - x[i, 1]) ** 2 + (x[j, 2] - x[i, 2]) ** 2
    lim = 0.5 * s_cut * (a[i] + a[j])
    return d2 < lim * lim


@jit(fastmath=False)
def near_pairs(x, a, s_cut):
    """(P, 2) int64: pairs i < j with 2r/(a_i + a_j) < s_cut, in lexicographic order (one pass counts,
    one fills)."""
    n = x.shape[0]
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            if _is_near(x, a, i, j, s_cut):
                count += 1
    out = np.empty((count, 2), dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            if _is_near(x, a, i, j, s_cut):
                out[k, 0] = i
                out[k, 1] = j
                k += 1
    return out


@jit(fastmath=False)
def _frame_blocks(sc, a1, d, sign, A, B, C):
    """One frame's rows: A, B, C (2, 3, 3) [self, other] from the scalars sc (10,), radius a1 and the
    direction sign·d towards the other sphere."""
    e = (sign * d[0], sign * d[1], sign * d[2])
    for beta in range(2):
        xa = sc[0 + beta]
        ya = sc[2 + beta]
        yb = sc[4 + beta]
        xc = sc[6 + beta]
        yc = sc[8 + beta]
        for m in range(3):
            for n in range(3):
                ee = e[m] * e[n]
                delta = 1.0 if m == n else 0.0
                A[beta, m, n] = a1 * (xa * ee + ya * (delta - ee))
                C[beta, m, n] = (4.0 / 3.0) * a1**3 * (xc * ee + yc * (delta - ee))
        b = (2.0 / 3.0) * a1 * a1 * yb
        # (ε·e)_mn = ε_mnk e_k
        B[beta, 0, 0] = 0.0
        B[beta, 0, 1] = b * e[2]
        B[beta, 0, 2] = -b * e[1]
        B[beta, 1, 0] = -b * e[2]
        B[beta, 1, 1] = 0.0
        B[beta, 1, 2] = b * e[0]
        B[beta, 2, 0] = b * e[1]
        B[beta, 2, 1] = -b * e[0]
        B[beta, 2, 2] = 0.0


@jit(fastmath=False)
def pair_resistance(sc1, sc2, a1, a2, d, R):
    """R (12, 12) ← the two-sphere FT resistance [U₁ U₂ Ω₁ Ω₂] → [F₁ F₂ T₁ T₂] from the scalars of
    frame 1 (sc1, at λ = a₂/a₁) and frame 2 (sc2, at 1/λ; its '12' A and C scalars unused); d (3,) the
    unit vector from 1 to 2."""
    _pair_resistance(sc1, sc2, a1, a2, d, R, np.empty((6, 2, 3, 3)))


@jit(fastmath=False)
def _pair_resistance(sc1, sc2, a1, a2, d, R, frames):
    """`pair_resistance` with the frames' blocks in the scratch frames (6, 2, 3, 3): the pair loop
    allocates it once per chunk (six small allocations per pair were a third of the loop's time)."""
    A1 = frames[0]
    B1 = frames[1]
    C1 = frames[2]
    A2 = frames[3]
    B2 = frames[4]
    C2 = frames[5]
    _frame_blocks(sc1, a1, d, 1.0, A1, B1, C1)
    _frame_blocks(sc2, a2, d, -1.0, A2, B2, C2)
    # the 2 → 1 couplings A₂₁, C₂₁ are the transposes of frame 1's A₁₂, C₁₂ (reciprocity, a₁X₁₂(λ) =
    # a₂X₁₂(1/λ)): exactly symmetric whatever the table's interpolation error in the two frames
    for m in range(3):
        for n in range(3):
            R[m, n] = A1[0, m, n]
            R[m, 3 + n] = A1[1, m, n]
            R[3 + m, 3 + n] = A2[0, m, n]
            R[3 + m, n] = A1[1, n, m]
            R[6 + m, n] = B1[0, m, n]
            R[6 + m, 3 + n] = B1[1, m, n]
            R[9 + m, 3 + n] = B2[0, m, n]
            R[9 + m, n] = B2[1, m, n]
            R[6 + m, 6 + n] = C1[0, m, n]
            R[6 + m, 9 + n] = C1[1, m, n]
            R[9 + m, 9 + n] = C2[0, m, n]
            R[9 + m, 6 + n] = C1[1, n, m]
    for m in range(3):
        for n in range(3):
            R[m, 6 + n] = R[6 + n, m]
            R[m, 9 + n] = R[9 + n, m]
            R[3 + m, 6 + n] = R[6 + n, 3 + m]
            R[3 + m, 9 + n] = R[9 + n, 3 + m]


LUBRICATION_CHUNKS = 64  # pairs in this many chunks (scratch per chunk; the loop is serial, see below)


@jit(fastmath=False)
def lubrication_blocks(x, a, pairs, table, v0, dv, u0, du, xi_min, xi_max, blocks, oriented):
    """Each pair's correction R2B_exact − (M2B_RPY)⁻¹ (12 × 12, [U₁ U₂ Ω₁ Ω₂] of frame 1 = the larger
    sphere) into blocks (P, 12, 12) and its (frame 1, frame 2) particles into oriented (P, 2); −1 for a
    pair past xi_max. The gap is clamped at xi_min below. Serial: in a whole run a parallel version was
    no faster (88 ms per evaluation at N = 156 either way: Numba's threads then compete with OpenBLAS's
    for the 2 cores). Returns the pairs kept."""
    n_pairs = pairs.shape[0]
    chunk = (n_pairs + LUBRICATION_CHUNKS - 1) // LUBRICATION_CHUNKS
    for c in prange(LUBRICATION_CHUNKS):
        sc1 = np.empty(10)
        sc2 = np.empty(10)
        g = np.empty((10, 3))
        wv = np.empty(4)
        wu = np.empty(4)
        d = np.empty(3)
        frames = np.empty((6, 2, 3, 3))
        for p in range(c * chunk, min((c + 1) * chunk, n_pairs)):
            i = pairs[p, 0]
            j = pairs[p, 1]
            if a[j] > a[i]:  # frame 1 is the larger sphere: the pair's blocks do not depend on the ordering
                i, j = j, i
            oriented[p, 0] = -1
            oriented[p, 1] = -1
            dx = x[j, 0] - x[i, 0]
            dy = x[j, 1] - x[i, 1]
            dz = x[j, 2] - x[i, 2]
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            xi = 2.0 * r / (a[i] + a[j]) - 2.0
            if xi >= xi_max:
                continue
            xi = max(xi, xi_min)
            d[0] = dx / r
            d[1] = dy / r
            d[2] = dz / r
            lam = a[j] / a[i]
            correction_scalars(lam, xi, table, v0, dv, u0, du, sc1, g, wv, wu)
            correction_scalars(1.0 / lam, xi, table, v0, dv, u0, du, sc2, g, wv, wu)
            _pair_resistance(sc1, sc2, a[i], a[j], d, blocks[p], frames)
            oriented[p, 0] = i
            oriented[p, 1] = j
    kept = 0
    for p in range(n_pairs):
        if oriented[p, 0] >= 0:
            kept += 1
    return kept


@jit(fastmath=False)
def _pair_indices(i, j, n, idx):
    """idx (12,) ← the rows of [U_i U_j Ω_i Ω_j] among the 6N unknowns."""
    for m in range(3):
        idx[m] = 3 * i + m
        idx[3 + m] = 3 * j + m
        idx[6 + m] = 3 * n + 3 * i + m
        idx[9 + m] = 3 * n + 3 * j + m


@jit(fastmath=False)
def scatter_blocks(R, blocks, oriented, lower_only=False):
    """R (6N, 6N) += every kept pair's block, in pair order (serial: pairs share rows); with
    ``lower_only`` into the lower triangle only (the blocks are exactly symmetric, so its entries are
    the same as in the full sum)."""
    n = R.shape[0] // 6
    idx = np.empty(12, dtype=np.int64)
    for p in range(oriented.shape[0]):
        i = oriented[p, 0]
        j = oriented[p, 1]
        if i < 0:
            continue
        _pair_indices(i, j, n, idx)
        blk = blocks[p]
        for k in range(12):
            col = idx[k]
            for m in range(12):
                if lower_only and idx[m] < col:
                    continue
                R[idx[m], col] += blk[m, k]


def add_lubrication(R, x, a, pairs, table, v0, dv, u0, du, xi_min, xi_max, blocks, oriented, lower_only=False):
    """R (6N, 6N) += Σ over pairs (P, 2) of the correction R2B_exact − (M2B_RPY)⁻¹ (`lubrication_blocks`,
    then `scatter_blocks`, into the lower triangle only with ``lower_only``); blocks and oriented as
    there. Returns the number of pairs added."""
    kept = lubrication_blocks(x, a, pairs, table, v0, dv, u0, du, xi_min, xi_max, blocks, oriented)
    scatter_blocks(R, blocks, oriented, lower_only)
    return kept


@jit(fastmath=False)
def background_drive(x, a, oriented, blocks, mobility_force, force, ambient, rhs):
    """rhs (6N,) += Σ_pairs Δ_pair [ū; ū; 0; 0]: each pair's correction acts on its velocity relative to
    the flow ū it sits in — the mean over the pair of the far-field velocity the *other* particles
    induce at its two centres, (M∞F)_i − F_i/a_i − M_ij F_j, plus the ambient flow. mobility_force
    (N, 3) = M∞F (translations, T = 0), force and ambient (N, 3). See `stokesian.solver`."""
    n = x.shape[0]
    blk3 = np.empty((4, 3, 3))
    v = np.zeros(12)
    idx = np.empty(12, dtype=np.int64)
    for p in range(oriented.shape[0]):
        i = oriented[p, 0]
        j = oriented[p, 1]
        if i < 0:
            continue
        _rpy_block(x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2], a[i], a[j], blk3)
        for m in range(3):
            by_j = 0.0
            by_i = 0.0
            for k in range(3):
                by_j += blk3[0, m, k] * force[j, k]
                by_i += blk3[0, k, m] * force[i, k]
            ui = mobility_force[i, m] - force[i, m] / a[i] - by_j + ambient[i, m]
            uj = mobility_force[j, m] - force[j, m] / a[j] - by_i + ambient[j, m]
            v[m] = 0.5 * (ui + uj)
            v[3 + m] = v[m]
        _pair_indices(i, j, n, idx)
        blk = blocks[p]
        for m in range(12):
            acc = 0.0
            for k in range(6):
                acc += blk[m, k] * v[k]
            rhs[idx[m]] += acc


@jit(fastmath=False, parallel=True)
def symmetrise_from_lower(A):
    """A[j, i] ← A[i, j] for i > j (LAPACK's dpotri leaves the inverse in the lower triangle)."""
    n = A.shape[0]
    for j in prange(n):
        for i in range(j + 1, n):
            A[j, i] = A[i, j]
