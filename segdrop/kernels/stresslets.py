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
