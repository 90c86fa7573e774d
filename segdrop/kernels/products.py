"""The matrix-free products of the iterative Stokesian solver (`stokesian.iterative`), which never forms M∞
or R: the RPY grand mobility applied by a direct pair sum (`rpy_apply`) and the pairs' lubrication
corrections from their 12 × 12 blocks (`apply_blocks`, the blocks from `kernels.stokesian.lubrication_blocks`);
the FTS level's stresslet product is `kernels.stresslets.stresslet_apply`. A module of its own because these
are the solver's O(N²) inner loop, written for LLVM's vectoriser (sources as rows, the own term masked, the
branches selected), while `kernels.stokesian` builds the dense matrices and the pairs' blocks. Both products
are parallel over the particles whose velocities they write, each particle's sum serial in a fixed order, so
their bits do not depend on the thread count. Units 6πμ = 1, lengths in L; NumPy references: the dense
matrices (tests/model/test_stokesian.py)."""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange


@jit(inline="always")
def _rpy_scalars_selected(r, ai, aj):
    """`_rpy_scalars` for the matrix-free products: the same formulas, every branch computed and the
    right one selected, with one division (1/r) instead of one per term. Why: LLVM vectorises a loop
    only over straight-line code; `_rpy_scalars`'s nested overlap branches kept `rpy_apply` scalar (no
    vsqrtpd/vdivpd in its machine code, 107 M pairs/s at N = 3200 on the 2-core Zen 3). The dense
    matrix keeps `_rpy_scalars` (the correction tables' fingerprint, `stokesian.tables`); tests hold
    the two equal to rounding, overlaps and one sphere inside the other included."""
    asum = ai + aj
    ir = 1.0 / r
    ir2 = ir * ir
    ir3 = ir2 * ir
    s2 = ai * ai + aj * aj
    diff = ai - aj
    diff2 = diff * diff
    r2 = r * r
    inv_aa = 1.0 / (ai * aj)
    # apart
    far_c_i = 0.75 * ir * (1.0 + s2 * ir2 / 3.0)
    far_c_r = 0.75 * ir * (1.0 - s2 * ir2)
    # overlapping (Zuk et al. 2014), and one sphere inside the other (1/max(ai, aj) = min(ai, aj)/(ai aj))
    lens = diff2 + 3.0 * r2
    near_c_i = (16.0 * r2 * r * asum - lens * lens) * ir3 * inv_aa / 32.0
    near_c_r = 3.0 * (diff2 - r2) * (diff2 - r2) * ir3 * inv_aa / 32.0
    inside = r <= abs(diff)
    near_c_i = min(ai, aj) * inv_aa if inside else near_c_i
    near_c_r = 0.0 if inside else near_c_r
    half = 2.0 / asum  # 1/a at the mean radius a = (ai + aj)/2
    q = r * half
    q3 = q * q * q
    h3 = half * half * half
    apart = r >= asum
    c_i = far_c_i if apart else near_c_i
    c_r = far_c_r if apart else near_c_r
    rr_i = -0.375 * ir3 if apart else 0.75 * h3 * (1.0 - 27.0 * q / 32.0 + 5.0 * q3 / 64.0)
    rr_r = 1.125 * ir3 if apart else 0.75 * h3 * (9.0 * q / 32.0 - 3.0 * q3 / 64.0)
    rt = 0.75 * ir2 if apart else 0.375 * half * half * (q - 3.0 * q * q / 8.0)
    return c_i, c_r, rr_i, rr_r, rt



SELF_MASK_FLOOR = 1e-100  # r² floor: a sphere's own (masked) term stays finite, so 0 × term = 0


@jit(inline="always")
def _rpy_pair(rx, ry, rz, ai, aj, f0, f1, f2, t0, t1, t2):
    """(U_i, Ω_i) (3 + 3) that the RPY mobility gives F_j, T_j at offset r = x_i − x_j (`rpy_apply`)."""
    r = math.sqrt(max(rx * rx + ry * ry + rz * rz, SELF_MASK_FLOOR))
    ir = 1.0 / r
    e0 = rx * ir
    e1 = ry * ir
    e2 = rz * ir
    c_i, c_r, rr_i, rr_r, rt = _rpy_scalars_selected(r, ai, aj)
    ef = c_r * (e0 * f0 + e1 * f1 + e2 * f2)
    et = rr_r * (e0 * t0 + e1 * t1 + e2 * t2)
    return (c_i * f0 + ef * e0 + rt * (t1 * e2 - t2 * e1), c_i * f1 + ef * e1 + rt * (t2 * e0 - t0 * e2),
            c_i * f2 + ef * e2 + rt * (t0 * e1 - t1 * e0), rr_i * t0 + et * e0 + rt * (f1 * e2 - f2 * e1),
            rr_i * t1 + et * e1 + rt * (f2 * e0 - f0 * e2), rr_i * t2 + et * e2 + rt * (f0 * e1 - f1 * e0))


@jit(parallel=True)
def rpy_apply(x, a, force, torque, u, w):
    """(u, w) (N, 3) ← M∞ [force; torque]: the translational and angular velocities the RPY grand mobility
    gives forces and torques (N, 3) on spheres at x (N, 3) with radii a (N,) — the product with the matrix
    `rpy_mobility` fills, summed over j = 0..N−1 in order for each i:
    U_i = F_i/a_i + Σ_j c_i F_j + c_r (ê·F_j) ê + rt T_j × ê,  Ω_i = (3/4a_i³) T_i + Σ_j rr_i T_j + rr_r (ê·T_j) ê
    + rt F_j × ê, ê = (x_i − x_j)/r (`_rpy_scalars_selected`). Vectorised over j: the sources in rows
    (structure of arrays), the own term multiplied by 0 instead of skipped, the overlap branches selected
    (one branch in the loop keeps LLVM from vectorising it). Curated fast-math (it vectorises the sum over
    j); its bits differ from the dense matrix's in the last places, and stay the same for any thread count
    (each i's sum is serial)."""
    n = x.shape[0]
    rows = np.empty((9, n))
    for j in range(n):
        for k in range(3):
            rows[k, j] = x[j, k]
            rows[3 + k, j] = force[j, k]
            rows[6 + k, j] = torque[j, k]
    x0, x1, x2, f0, f1, f2, t0, t1, t2 = rows[0], rows[1], rows[2], rows[3], rows[4], rows[5], rows[6], rows[7], rows[8]
    for i in prange(n):
        ai = a[i]
        u0 = f0[i] / ai
        u1 = f1[i] / ai
        u2 = f2[i] / ai
        rot = 0.75 / ai**3
        w0 = rot * t0[i]
        w1 = rot * t1[i]
        w2 = rot * t2[i]
        xi0 = x0[i]
        xi1 = x1[i]
        xi2 = x2[i]
        for j in range(n):
            m = 0.0 if j == i else 1.0
            d0, d1, d2, d3, d4, d5 = _rpy_pair(xi0 - x0[j], xi1 - x1[j], xi2 - x2[j], ai, a[j], f0[j], f1[j], f2[j],
                                               t0[j], t1[j], t2[j])
            u0 += m * d0
            u1 += m * d1
            u2 += m * d2
            w0 += m * d3
            w1 += m * d4
            w2 += m * d5
        u[i, 0] = u0
        u[i, 1] = u1
        u[i, 2] = u2
        w[i, 0] = w0
        w[i, 1] = w1
        w[i, 2] = w2


def pair_incidence(oriented: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For `apply_blocks`: each particle's kept pairs, as (start (N+1,), pair (E,), side (E,)) with the
    particle's pairs pair[start[i]:start[i+1]] in pair order, side 0 where it is the pair's frame-1
    sphere and 1 where it is the frame-2 one."""
    kept = np.flatnonzero(oriented[:, 0] >= 0)
    who = np.concatenate([oriented[kept, 0], oriented[kept, 1]])
    pair = np.concatenate([kept, kept])
    side = np.concatenate([np.zeros(len(kept), np.int64), np.ones(len(kept), np.int64)])
    order = np.lexsort((pair, who))  # by particle, then by pair: a fixed order for each particle's sum
    start = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(who, minlength=n), out=start[1:])
    return start, np.ascontiguousarray(pair[order]), np.ascontiguousarray(side[order])


@jit(parallel=True)
def apply_blocks(blocks, oriented, start, pair, side, z, out, pair_out):
    """out (6N,) ← Σ_pairs Δ_pair z: the pairs' corrections (blocks (P, 12, 12) over [U₁ U₂ Ω₁ Ω₂] of
    the particles oriented (P, 2)) applied to z (6N,), the product with what `scatter_blocks` adds to R.
    start, pair, side from `pair_incidence`; pair_out (P, 12) scratch. Two passes: each pair's block times
    its 12 unknowns (parallel over pairs, each block read once, front to back), then each particle's sum
    of its pairs' rows in pair order (parallel over particles). Why not one pass per particle: each
    particle then read its half of every block of its pairs, the two halves' cache lines shared, so the
    blocks (1152 bytes a pair; 350 MB at N = 3200, φ = 0.5) crossed the memory bus twice — 50 ms a
    product there, more than the RPY sum's 35 ms (2-core Zen 3)."""
    n = out.shape[0] // 6
    n_pairs = blocks.shape[0]
    for p in prange(n_pairs):
        if oriented[p, 0] < 0:
            continue
        i = oriented[p, 0]
        j = oriented[p, 1]
        zp = (z[3 * i], z[3 * i + 1], z[3 * i + 2], z[3 * j], z[3 * j + 1], z[3 * j + 2],
              z[3 * n + 3 * i], z[3 * n + 3 * i + 1], z[3 * n + 3 * i + 2],
              z[3 * n + 3 * j], z[3 * n + 3 * j + 1], z[3 * n + 3 * j + 2])
        blk = blocks[p]
        for m in range(12):
            row = 0.0
            for k in range(12):
                row += blk[m, k] * zp[k]
            pair_out[p, m] = row
    for i in prange(n):
        acc = np.zeros(6)
        for e in range(start[i], start[i + 1]):
            p = pair[e]
            s = 3 * side[e]
            for m in range(3):
                acc[m] += pair_out[p, s + m]
                acc[3 + m] += pair_out[p, 6 + s + m]
        for m in range(3):
            out[3 * i + m] = acc[m]
            out[3 * n + 3 * i + m] = acc[3 + m]
