"""Plain NumPy references for the Stokesian-dynamics kernels (`kernels.stokesian`), written from the
formulas rather than from the kernels: the tests compare the two on random inputs."""
from __future__ import annotations

import numpy as np

LEVI_CIVITA = np.zeros((3, 3, 3))
LEVI_CIVITA[0, 1, 2] = LEVI_CIVITA[1, 2, 0] = LEVI_CIVITA[2, 0, 1] = 1.0
LEVI_CIVITA[0, 2, 1] = LEVI_CIVITA[2, 1, 0] = LEVI_CIVITA[1, 0, 2] = -1.0


def rpy_mobility(x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(6N, 6N) FT RPY mobility (6πμ = 1) of non-overlapping spheres: Rotne & Prager (1969),
    Yamakawa (1970); μ_tt = (1/8πμr)[(1 + (a_i²+a_j²)/3r²) I + (1 − (a_i²+a_j²)/r²) r̂r̂],
    μ_rr = (1/16πμr³)(3r̂r̂ − I), Ω_i = (1/8πμr²) F_j × r̂, U_i = (1/8πμr²) T_j × r̂, r = x_i − x_j."""
    n = len(a)
    M = np.zeros((6 * n, 6 * n))
    eye = np.eye(3)
    for i in range(n):
        M[3 * i:3 * i + 3, 3 * i:3 * i + 3] = eye / a[i]
        M[3 * n + 3 * i:3 * n + 3 * i + 3, 3 * n + 3 * i:3 * n + 3 * i + 3] = 0.75 / a[i] ** 3 * eye
        for j in range(n):
            if i == j:
                continue
            rv = x[i] - x[j]
            r = np.linalg.norm(rv)
            e = rv / r
            ee = np.outer(e, e)
            s2 = a[i] ** 2 + a[j] ** 2
            tt = 6 * np.pi / (8 * np.pi * r) * ((1 + s2 / (3 * r**2)) * eye + (1 - s2 / r**2) * ee)
            rr = 6 * np.pi / (16 * np.pi * r**3) * (3 * ee - eye)
            cross = -np.einsum("ikj,k->ij", LEVI_CIVITA, e)  # F × ê as a matrix acting on F
            rt = 6 * np.pi / (8 * np.pi * r**2) * cross
            M[3 * i:3 * i + 3, 3 * j:3 * j + 3] = tt
            M[3 * n + 3 * i:3 * n + 3 * i + 3, 3 * n + 3 * j:3 * n + 3 * j + 3] = rr
            M[3 * n + 3 * i:3 * n + 3 * i + 3, 3 * j:3 * j + 3] = rt
            M[3 * i:3 * i + 3, 3 * n + 3 * j:3 * n + 3 * j + 3] = rt
    return M


def pair_resistance(sc1: np.ndarray, sc2: np.ndarray, a1: float, a2: float, d: np.ndarray) -> np.ndarray:
    """(12, 12) two-sphere FT resistance from the frame scalars (Kim & Karrila 1991 eq. 11.?: A, B̃, B,
    C blocks with B_αβ = Y^B_αβ ε·d), [U₁ U₂ Ω₁ Ω₂] → [F₁ F₂ T₁ T₂], 6πμ = 1."""
    eye = np.eye(3)
    R = np.zeros((12, 12))

    def rows(sc, a, e):
        ee = np.outer(e, e)
        eps_d = np.einsum("ijk,k->ij", LEVI_CIVITA, e)
        A = [a * (sc[k] * ee + sc[2 + k] * (eye - ee)) for k in (0, 1)]
        B = [2 / 3 * a**2 * sc[4 + k] * eps_d for k in (0, 1)]
        C = [4 / 3 * a**3 * (sc[6 + k] * ee + sc[8 + k] * (eye - ee)) for k in (0, 1)]
        return A, B, C

    A1, B1, C1 = rows(sc1, a1, d)
    A2, B2, C2 = rows(sc2, a2, -d)
    U = [slice(0, 3), slice(3, 6)]
    W = [slice(6, 9), slice(9, 12)]
    for alpha, (A, B, C) in enumerate(((A1, B1, C1), (A2, B2, C2))):
        for k in (0, 1):  # k = 0: self, 1: the other sphere
            beta = alpha if k == 0 else 1 - alpha
            R[U[alpha], U[beta]] = A[k]
            R[W[alpha], U[beta]] = B[k]
            R[U[beta], W[alpha]] = B[k].T
            R[W[alpha], W[beta]] = C[k]
    # 2 → 1 couplings by reciprocity from frame 1 (as the kernel does)
    R[U[1], U[0]] = A1[1].T
    R[W[1], W[0]] = C1[1].T
    return R
