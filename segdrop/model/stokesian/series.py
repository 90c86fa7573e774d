"""Jeffrey & Onishi's (1984) two-sphere resistance functions from their recurrences (no table of
another code): the pure numbers P, V, Q of the twin multipole expansions, the far-field series
coefficients f_k(λ), and the near-field singular coefficients g(λ).

Notation (Kim & Karrila §11.3, Townsend 2023, Phys. Fluids 35, 127126): spheres of radii a₁, a₂ at
centre distance r; s' = 2r/(a₁ + a₂), ξ = s' − 2, λ = a₂/a₁, t = 2/s'. A function F = X11A, X12A,
... is the far-field series F = Σ_m a_m(λ) t^m (even or odd m only), with
a_m = ± f_m(λ) / (2(1 + λ))^m. Near contact F ≈ g₁/ξ + g₂ ln(1/ξ) + A + g₃ ξ ln(1/ξ).

Recurrences: Jeffrey & Onishi (1984) eqs. 3.6–3.9 (X^A), 4.6–4.11 (Y^A, Y^B), 6.x (X^C), 7.3–7.5
(Y^C), with the corrections collected by Townsend (2023). Coefficients are computed once, to
order K_MAX, in floating point (the recurrence is stable in double for λ ≤ 1, which is all that is
needed: the larger sphere is always sphere 1).
"""
from __future__ import annotations

import numpy as np
from numba import njit

K_MAX = 200  # series order: the remainder after subtracting the singular part decays ~ m^-3


@njit(cache=True)
def _binomials(n_max):
    c = np.zeros((n_max + 1, n_max + 1))
    for n in range(n_max + 1):
        c[n, 0] = 1.0
        for k in range(1, n + 1):
            c[n, k] = c[n - 1, k - 1] + (c[n - 1, k] if k <= n - 1 else 0.0)
    return c


@njit(cache=True)
def _get(a, n, p, q):
    if p < 0 or q < 0 or n < 1 or n >= a.shape[0] or p >= a.shape[1] or q >= a.shape[2]:
        return 0.0
    return a[n, p, q]


@njit(cache=True)
def _order_k(P, K):
    """(K+1, K+1) [k, q] ← P_{1, k−q, q}: the numbers that make f_k(λ) = 2^k Σ_q P_{1,k−q,q} λ^q."""
    out = np.zeros((K + 1, K + 1))
    for k in range(K + 1):
        for q in range(k + 1):
            out[k, q] = P[1, k - q, q]
    return out


@njit(cache=True)
def _xa_numbers(K):
    """P^{XA}_{1,k−q,q} for k ≤ K, q ≤ k: (K+1, K+1) array [k, q]."""
    C = _binomials(2 * K + 4)
    P = np.zeros((K + 2, K + 1, K + 1))
    V = np.zeros((K + 2, K + 1, K + 1))
    P[1, 0, 0] = 1.0
    V[1, 0, 0] = 1.0
    for level in range(1, K + 1):
        for n in range(1, K + 2):
            for p in range(level + 1):
                q = level - p
                total = 0.0
                vsum = 0.0
                for s in range(1, q + 1):
                    b = C[n + s, n]
                    term = (n * (2 * n + 1) * (2 * n * s - n - s + 2) / (2.0 * (n + 1) * (2 * s - 1) * (n + s))
                            * _get(P, s, q - s, p - n + 1)
                            - n * (2 * n - 1) / (2.0 * (n + 1)) * _get(P, s, q - s, p - n - 1)
                            - n * (4 * n * n - 1) / (2.0 * (n + 1) * (2 * s + 1)) * _get(V, s, q - s - 2, p - n + 1))
                    total += b * term
                    vsum += b * _get(P, s, q - s, p - n - 1)
                P[n, p, q] = total
                V[n, p, q] = total - 2.0 * n / ((n + 1) * (2 * n + 3)) * vsum
    return _order_k(P, K)


@njit(cache=True)
def _y_numbers(K, rotation):
    """(P, Q)^{Y}_{1,k−q,q} of the Y^A/Y^B family (rotation False) or of Y^C (rotation True)."""
    C = _binomials(2 * K + 4)
    P = np.zeros((K + 2, K + 1, K + 1))
    V = np.zeros((K + 2, K + 1, K + 1))
    Q = np.zeros((K + 2, K + 1, K + 1))
    if rotation:
        Q[1, 0, 0] = 1.0
    else:
        P[1, 0, 0] = 1.0
        V[1, 0, 0] = 1.0
    for level in range(1, K + 1):
        for n in range(1, K + 2):
            for p in range(level + 1):
                q = level - p
                ptot = 0.0
                qtot = 0.0
                vsum = 0.0
                for s in range(1, q + 1):
                    b = C[n + s, n + 1]
                    ptot += b * ((2 * n + 1) / (2.0 * (n + 1))
                                 * (3.0 * (n + s) - (n * s + 1.0) * (2 * n * s - s - n + 2)) / (s * (n + s) * (2 * s - 1.0))
                                 * _get(P, s, q - s, p - n + 1)
                                 + n * (2 * n - 1) / (2.0 * (n + 1)) * _get(P, s, q - s, p - n - 1)
                                 + n * (4 * n * n - 1) / (2.0 * (n + 1) * (2 * s + 1)) * _get(V, s, q - s - 2, p - n + 1)
                                 - 2.0 * (4 * n * n - 1) / (3.0 * (n + 1)) * _get(Q, s, q - s - 1, p - n + 1))
                    qtot += b * (s / (n + 1.0) * _get(Q, s, q - s - 1, p - n)
                                 - 3.0 / (2.0 * n * s * (n + 1)) * _get(P, s, q - s, p - n))
                    vsum += b * _get(P, s, q - s, p - n - 1)
                P[n, p, q] = ptot
                Q[n, p, q] = qtot
                V[n, p, q] = ptot + 2.0 * n / ((n + 1) * (2 * n + 3)) * vsum
    return _order_k(P, K), _order_k(Q, K)


@njit(cache=True)
def _xc_numbers(K):
    C = _binomials(2 * K + 4)
    Q = np.zeros((K + 2, K + 1, K + 1))
    Q[1, 0, 0] = 1.0
    for level in range(1, K + 1):
        for n in range(1, K + 2):
            for p in range(level + 1):
                q = level - p
                tot = 0.0
                for s in range(1, q + 1):
                    tot += C[n + s, n] * s / (n + 1.0) * _get(Q, s, q - s - 1, p - n)
                Q[n, p, q] = tot
    return _order_k(Q, K)


# ---------------------------------------------------------------------------------------------
# the functions: far-field coefficients a_m(λ) and near-field singular coefficients (g1, g2, g3)

NAMES = ("X11A", "X12A", "Y11A", "Y12A", "Y11B", "Y12B", "X11C", "X12C", "Y11C", "Y12C")
_DATA = {}


def numbers(K: int = K_MAX) -> dict[str, np.ndarray]:
    """The pure numbers of each family, (K+1, K+1) arrays [k, q]; computed once per process (and
    cached by Numba on disk: about 10 s at K = 200 on 2 cores)."""
    if K not in _DATA:
        p_ya, q_ya = _y_numbers(K, False)
        _, q_yc = _y_numbers(K, True)
        _DATA[K] = {"xa": _xa_numbers(K), "ya": p_ya, "yb": q_ya, "yc": q_yc, "xc": _xc_numbers(K)}
    return _DATA[K]


def f_k(family: str, lam: float, K: int = K_MAX) -> np.ndarray:
    """f_k(λ), k = 0..K (Jeffrey & Onishi 1984 eq. 3.15 and its analogues; Townsend 2023 eqs. 9, 21, 29)."""
    table = numbers(K)[family]
    k = np.arange(K + 1)
    powers = lam ** np.arange(K + 2)
    if family in ("yc", "xc"):
        shifted = np.array([table[kk, :kk + 1] @ powers[kk % 2: kk % 2 + kk + 1] for kk in k])
        return 2.0**k * shifted
    values = np.array([table[kk, :kk + 1] @ powers[:kk + 1] for kk in k])
    return (2.0 if family == "yb" else 1.0) * 2.0**k * values


def coefficients(name: str, lam: float, K: int = K_MAX) -> np.ndarray:
    """a_m(λ) of F = Σ_m a_m t^m, t = 2/s', m = 0..K (zero for the other parity)."""
    family = {"A": "xa" if name[0] == "X" else "ya", "B": "yb", "C": "xc" if name[0] == "X" else "yc"}[name[-1]]
    m = np.arange(K + 1)
    a = f_k(family, lam, K) / (2.0 * (1.0 + lam)) ** m
    odd = {"X11A": 0, "X12A": 1, "Y11A": 0, "Y12A": 1, "Y11B": 1, "Y12B": 0, "X11C": 0, "X12C": 1,
           "Y11C": 0, "Y12C": 1}[name]
    sign = -1.0 if name in ("X12A", "Y12A", "Y12B", "X12C") else 1.0
    a = np.where(m % 2 == odd, sign * a, 0.0)
    return a


def singular(name: str, lam: float) -> tuple[float, float, float]:
    """(g₁, g₂, g₃): F = g₁/ξ + g₂ ln(1/ξ) + A + g₃ ξ ln(1/ξ) + O(ξ) near contact (Jeffrey & Onishi
    1984 eqs. 3.19, 4.16, 5.6, 7.10; Townsend 2023 eqs. 10–12, 30, with his corrections). The kernels'
    `singular_coefficients` is the same formulas in Numba; this Python form builds the shipped table
    (its rounding is the table's), and tests/model/test_stokesian.py checks that the two agree."""
    l = lam
    if name[-1] == "A" and name[0] == "X":
        g = (2 * l**2 / (1 + l) ** 3, l * (1 + 7 * l + l**2) / (5 * (1 + l) ** 3),
             (1 + 18 * l - 29 * l**2 + 18 * l**3 + l**4) / (42 * (1 + l) ** 3))
    elif name[-1] == "A":
        g = (0.0, 4 * l * (2 + l + 2 * l**2) / (15 * (1 + l) ** 3),
             2 * (16 - 45 * l + 58 * l**2 - 45 * l**3 + 16 * l**4) / (375 * (1 + l) ** 3))
    elif name[-1] == "B":
        g = (0.0, -l * (4 + l) / (5 * (1 + l) ** 2), -(32 - 33 * l + 83 * l**2 + 43 * l**3) / (250 * (1 + l) ** 2))
    elif name[0] == "X":
        g = (0.0, 0.0, -l**2 / (4 * (1 + l)))
    elif name == "Y11C":
        g = (0.0, 2 * l / (5 * (1 + l)), (8 + 6 * l + 33 * l**2) / (125 * (1 + l)))
    else:  # Y12C
        g = (0.0, l**2 / (10 * (1 + l)), l * (43 - 24 * l + 43 * l**2) / (500 * (1 + l)))
    if name in ("X12A", "Y12A", "Y12B", "X12C"):
        g = tuple(-v for v in g)
    return g


def _singular_series(m: np.ndarray, odd: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Taylor coefficients in t of the three singular functions H₁ ≈ 1/ξ, H₂ ≈ ln(1/ξ), H₃ ≈ ξ ln(1/ξ)."""
    mm = np.maximum(m, 1)
    h1 = np.ones(m.shape)
    h2 = np.where(m >= 1, 2.0 / mm, 0.0)
    h3 = np.where(m >= 1, -4.0 / (mm * (mm + 2.0)), 1.0 if not odd else 0.0)
    parity = (m % 2 == 1) if odd else (m % 2 == 0)
    return h1 * parity, h2 * parity, h3 * parity


def _singular_functions(xi: np.ndarray, odd: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H₁, H₂, H₃ in closed form, in terms of ξ so that nothing cancels near contact:
    1 − t = ξ/(2 + ξ), 1 + t = (4 + ξ)/(2 + ξ), 1 − t² = ξ(4 + ξ)/(2 + ξ)²."""
    t = 2.0 / (2.0 + xi)
    one_minus_t2 = xi * (4.0 + xi) / (2.0 + xi) ** 2
    log_inv = -np.log(one_minus_t2)  # ln 1/(1 − t²)
    if not odd:
        return 1.0 / one_minus_t2, log_inv, one_minus_t2 / t**2 * log_inv
    atanh = 0.5 * np.log((4.0 + xi) / xi)  # atanh t = ½ ln((1 + t)/(1 − t))
    return t / one_minus_t2, 2.0 * atanh, 2.0 * atanh * one_minus_t2 / t**2 - 2.0 / t


FAR_SERIES_T = 0.75  # below this t (s' > 2.67) the plain series is summed: 0.75^200 ~ 1e-25


def evaluate(name: str, lam: float, s_dash, K: int = K_MAX) -> np.ndarray:
    """F(s', λ) for λ ≤ 1 at every separation s' > 2 (array): Jeffrey & Onishi's 'arbitrary s'
    form — the singular functions in closed form plus the series of the remainder, whose
    coefficients decay like m⁻³ — near contact, the plain far-field series elsewhere."""
    s_dash = np.atleast_1d(np.asarray(s_dash, dtype=float))
    a = coefficients(name, lam, K)
    m = np.arange(K + 1)
    odd = bool(np.any(a[1::2] != 0.0)) or name in ("X12A", "Y12A", "Y11B", "X12C", "Y12C")
    g1, g2, g3 = singular(name, lam)
    h1, h2, h3 = _singular_series(m, odd)
    remainder = a - g1 * h1 - g2 * h2 - g3 * h3
    t = 2.0 / s_dash
    xi = s_dash - 2.0
    out = np.empty_like(s_dash)
    near = t > FAR_SERIES_T
    powers = t[:, None] ** m[None, :]
    out[~near] = powers[~near] @ a
    if np.any(near):
        H1, H2, H3 = _singular_functions(xi[near], odd)
        out[near] = powers[near] @ remainder + g1 * H1 + g2 * H2 + g3 * H3
    return out
