"""The stresslet rows of the FTS grand mobility (`stokesian.fts`, whose NumPy tensors are the reference the
tests compare with): a kernel of its own because the FT kernels' module (`kernels.stokesian`) holds the FT
level, and the FTS level is a separate, optional layer over it. Units 6πμ = 1, lengths in L."""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange


@jit(fastmath=False, parallel=True)
def stresslet_rows(x, a, basis, sft, ss):
    """sft (5N, 6N) ← the −E ← [F; T] rows, ss (5N, 5N) ← the −E ← S rows of the FTS grand mobility of
    spheres at x (N, 3), radii a (N,), strains in the orthonormal ``basis`` (5, 3, 3) (`stokesian.fts`,
    whose NumPy tensors this kernel reproduces; the module doc there has the Faxén-law couplings). With
    q_m = B_m x and w_m = x·B_m·x (x = x_i − x_j) the contractions of the Oseen tensor's derivatives close:

        −E_i ← F_j : −c (−3 w_m x /r⁵ + A_ef (−12 q_m /r⁵ + 30 w_m x /r⁷)),   A_ef = a_i²/10 + a_j²/6
        −E_i ← T_j :  3c (x × q_m) / r⁵
        −E_i ← S_j : −c (−6 q_n·q_m /r⁵ + 15 w_n w_m /r⁷ + A_es (−12 δ_nm /r⁵ + 120 q_n·q_m /r⁷ − 210 w_n w_m /r⁹))

    with A_es = (a_i² + a_j²)/10, c = 3/4; the diagonal 0.9/a_i³. Overlapping pairs at contact distance.
    Parallel over the receiving sphere i (each row written by one thread; no sums across threads)."""
    n = x.shape[0]
    c = 0.75
    for i in prange(n):
        q = np.empty((5, 3))
        w = np.empty(5)
        for m in range(5):
            for col in range(6 * n):
                sft[5 * i + m, col] = 0.0
            for col in range(5 * n):
                ss[5 * i + m, col] = 0.0
            ss[5 * i + m, 5 * i + m] = 0.9 / a[i] ** 3
        for j in range(n):
            if j == i:
                continue
            rx, ry, rz = x[i, 0] - x[j, 0], x[i, 1] - x[j, 1], x[i, 2] - x[j, 2]
            r = math.sqrt(rx * rx + ry * ry + rz * rz)
            contact = a[i] + a[j]
            if r < contact:
                scale = contact / r
                rx, ry, rz, r = rx * scale, ry * scale, rz * scale, contact
            r2 = r * r
            r5 = r2 * r2 * r
            r7 = r5 * r2
            r9 = r7 * r2
            for m in range(5):
                for k in range(3):
                    q[m, k] = basis[m, k, 0] * rx + basis[m, k, 1] * ry + basis[m, k, 2] * rz
                w[m] = rx * q[m, 0] + ry * q[m, 1] + rz * q[m, 2]
            a_ef = a[i] * a[i] / 10.0 + a[j] * a[j] / 6.0
            a_es = (a[i] * a[i] + a[j] * a[j]) / 10.0
            for m in range(5):
                row = 5 * i + m
                xs = (rx, ry, rz)
                for k in range(3):
                    sft[row, 3 * j + k] = -c * (-3.0 * w[m] * xs[k] / r5
                                                + a_ef * (-12.0 * q[m, k] / r5 + 30.0 * w[m] * xs[k] / r7))
                sft[row, 3 * n + 3 * j + 0] = 3.0 * c * (ry * q[m, 2] - rz * q[m, 1]) / r5
                sft[row, 3 * n + 3 * j + 1] = 3.0 * c * (rz * q[m, 0] - rx * q[m, 2]) / r5
                sft[row, 3 * n + 3 * j + 2] = 3.0 * c * (rx * q[m, 1] - ry * q[m, 0]) / r5
                for mm in range(5):
                    qq = q[m, 0] * q[mm, 0] + q[m, 1] * q[mm, 1] + q[m, 2] * q[mm, 2]
                    ww = w[m] * w[mm]
                    delta = 1.0 if m == mm else 0.0
                    ss[row, 5 * j + mm] = -c * (-6.0 * qq / r5 + 15.0 * ww / r7
                                                + a_es * (-12.0 * delta / r5 + 120.0 * qq / r7 - 210.0 * ww / r9))


@jit(parallel=True)
def stresslet_apply(x, a, force, torque, stress, u, w, strain):
    """The stresslet part of the FTS grand mobility's product, matrix-free (`stokesian.iterative`): for spheres
    at x (N, 3) with radii a (N,), forces and torques (N, 3) and stresslets given as symmetric traceless
    tensors ``stress`` (N, 6: xx, yy, zz, xy, xz, yz), adds to u and w (N, 3) the velocities and spins the
    stresslets induce (U ← S, Ω ← S) and writes ``strain`` (N, 6, the same components) ← the tensor whose
    projection on the strain basis is the −E ← [F; T; S] rows of `stresslet_rows` without the self term —
    the same couplings contracted with the sources first, so that no (5N × 11N) rows are formed:

        U_i ← S_j :  c [(−3/r⁵ + 30 A_us/r⁷) W x − 12 A_us Q /r⁵],      A_us = a_i²/6 + a_j²/10
        Ω_i ← S_j :  3c (x × Q) / r⁵
        −E_i     :  α xx + sym(x ⊗ V) + 12 c A_es S_j /r⁵,  with
                    α = −c [(−3/r⁵ + 30 A_ef/r⁷)(x·F) + (15/r⁷ − 210 A_es/r⁹) W]
                    V = −c [−12 A_ef F /r⁵ + (−6/r⁵ + 120 A_es/r⁷) Q] + 3c (T × x)/r⁵

    x = x_i − x_j (at contact distance for overlapping pairs, as `stresslet_rows`), Q = S_j x, W = x·S_j x;
    A_ef, A_es and c as there. Units 6πμ = 1. Curated fast-math like `rpy_apply` (it vectorises the sum over
    j); parallel over the receiving sphere, each one's sum serial in j order, so its bits do not depend on
    the thread count."""
    n = x.shape[0]
    rows = np.empty((15, n))  # the sources as rows (structure of arrays: the sum over j vectorises)
    for j in range(n):
        for k in range(3):
            rows[k, j] = x[j, k]
            rows[3 + k, j] = force[j, k]
            rows[6 + k, j] = torque[j, k]
        for k in range(6):
            rows[9 + k, j] = stress[j, k]
    for i in prange(n):
        acc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for j in range(n):
            m = 0.0 if j == i else 1.0  # the own term multiplied by 0, not skipped (the loop stays vectorisable)
            d = _stresslet_pair(rows[0, i] - rows[0, j], rows[1, i] - rows[1, j], rows[2, i] - rows[2, j], a[i], a[j],
                                rows[3, j], rows[4, j], rows[5, j], rows[6, j], rows[7, j], rows[8, j], rows[9, j],
                                rows[10, j], rows[11, j], rows[12, j], rows[13, j], rows[14, j])
            acc = (acc[0] + m * d[0], acc[1] + m * d[1], acc[2] + m * d[2], acc[3] + m * d[3], acc[4] + m * d[4],
                   acc[5] + m * d[5], acc[6] + m * d[6], acc[7] + m * d[7], acc[8] + m * d[8], acc[9] + m * d[9],
                   acc[10] + m * d[10], acc[11] + m * d[11])
        for k in range(3):
            u[i, k] += acc[k]
            w[i, k] += acc[3 + k]
        for k in range(6):
            strain[i, k] = acc[6 + k]


@jit(inline="always")
def _stresslet_pair(rx, ry, rz, ai, aj, f0, f1, f2, t0, t1, t2, sxx, syy, szz, sxy, sxz, syz):
    """The 12 terms of one pair in `stresslet_apply` (U_i, Ω_i ← S_j; −E_i's tensor ← F_j, T_j, S_j), offset
    x = x_i − x_j, at contact distance for overlapping spheres (and for a sphere's own, masked, term)."""
    c = 0.75
    r = math.sqrt(rx * rx + ry * ry + rz * rz)
    contact = ai + aj
    rc = max(r, contact)
    scale = rc / max(r, 1e-300 * contact)
    rx *= scale
    ry *= scale
    rz *= scale
    ai2 = ai * ai
    aj2 = aj * aj
    ir = 1.0 / rc
    ir2 = ir * ir
    ir5 = ir2 * ir2 * ir
    ir7 = ir5 * ir2
    ir9 = ir7 * ir2
    q0 = sxx * rx + sxy * ry + sxz * rz
    q1 = sxy * rx + syy * ry + syz * rz
    q2 = sxz * rx + syz * ry + szz * rz
    ww = rx * q0 + ry * q1 + rz * q2
    a_us = ai2 / 6.0 + aj2 / 10.0
    a_ef = ai2 / 10.0 + aj2 / 6.0
    a_es = (ai2 + aj2) / 10.0
    cw = c * (-3.0 * ir5 + 30.0 * a_us * ir7) * ww
    cq = -12.0 * c * a_us * ir5
    cr = 3.0 * c * ir5
    alpha = -c * ((-3.0 * ir5 + 30.0 * a_ef * ir7) * (rx * f0 + ry * f1 + rz * f2) + (15.0 * ir7 - 210.0 * a_es * ir9) * ww)
    cf = 12.0 * c * a_ef * ir5
    cs = -c * (-6.0 * ir5 + 120.0 * a_es * ir7)
    v0 = cf * f0 + cs * q0 + cr * (t1 * rz - t2 * ry)
    v1 = cf * f1 + cs * q1 + cr * (t2 * rx - t0 * rz)
    v2 = cf * f2 + cs * q2 + cr * (t0 * ry - t1 * rx)
    beta = 12.0 * c * a_es * ir5
    return (cw * rx + cq * q0, cw * ry + cq * q1, cw * rz + cq * q2,
            cr * (ry * q2 - rz * q1), cr * (rz * q0 - rx * q2), cr * (rx * q1 - ry * q0),
            alpha * rx * rx + rx * v0 + beta * sxx, alpha * ry * ry + ry * v1 + beta * syy,
            alpha * rz * rz + rz * v2 + beta * szz, alpha * rx * ry + 0.5 * (rx * v1 + ry * v0) + beta * sxy,
            alpha * rx * rz + 0.5 * (rx * v2 + rz * v0) + beta * sxz, alpha * ry * rz + 0.5 * (ry * v2 + rz * v1) + beta * syz)
