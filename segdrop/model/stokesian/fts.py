"""The stresslet part of the far field (FTS): the Rotne–Prager–Yamakawa-level couplings of each rigid
sphere's stresslet with the others' forces, torques and stresslets (Durlofsky, Brady & Bossis 1987), for
spheres of unequal size, in 6πμ = 1 units.

Why: the FT far field lets a particle be strained by the flow of the others; a rigid particle resists that
strain with its stresslet S, whose own flow (∝ r⁻²) slows its neighbours — the mechanism of a suspension's
higher viscosity, and what the FT model lacks (docs/decisions.md, "Dense droplets": its droplets fell too
fast against the thesis's experiments). Rigid particles in a liquid with no imposed strain have zero
strain rate, so the grand mobility

    [U; Ω; −E] = M [F; T; S],   E = 0  ⇒  S = −M_SS⁻¹ M_S,FT [F; T]

reduces to the FT mobility M̃ = M_FT − M_FT,S M_SS⁻¹ M_S,FT: the Schur complement, whose inverse is the FT
block of M⁻¹. The pair corrections keep their form — a rigid pair's exact FT resistance at zero strain is the
X^A … Y^C functions — with the two-body FTS mobility's inverse subtracted instead of the FT one
(`tables`): nothing is counted twice.

The couplings follow from the Faxén laws on both spheres (receiver β, source α, x = x_β − x_α, G the Oseen
tensor δ/r + xx/r³, c = 1/(8πμ) = 3/4):

    U_β  ← S_α :  c (∂_k G_ij + (a_β²/6 + a_α²/10) ∂_k ∇²G_ij) S_jk
    Ω_β  ← S_α :  (c/2) ε_ipq ∂_p ∂_k G_qj S_jk             (∇²G is irrotational)
    −E_β ← F_α :  −c sym ∂_l (G_ik + (a_β²/10 + a_α²/6) ∇²G_ik) F_k
    −E_β ← T_α :  c sym ε_ijk ∂_k ∂_l (1/r) T_j              (the rotlet is harmonic)
    −E_β ← S_α :  −c sym ∂_l (∂_k G_ij + (a_α² + a_β²)/10 ∂_k ∇²G_ij) S_jk
    −E_β ← S_β :  3/(20πμ a_β³) S_β = 0.9/a_β³ S_β

written in an orthonormal basis of symmetric traceless tensors (`STRAIN_BASIS`), so that M is symmetric and
S:E is the dot product of the 5-vectors. Overlapping spheres (≤ a few % of d̄ in a resolved run): the
stresslet couplings are taken at contact distance along the line of centres, continuous there.
"""
from __future__ import annotations

import numpy as np

C_OSEEN = 0.75  # 1/(8πμ) with 6πμ = 1
SELF_STRAIN = 0.9  # 3/(20πμ) with 6πμ = 1: −E = 0.9 S / a³ for an isolated sphere


def _strain_basis() -> np.ndarray:
    """(5, 3, 3): an orthonormal (Frobenius) basis of the symmetric traceless 3 × 3 tensors."""
    b = np.zeros((5, 3, 3))
    b[0, 0, 0], b[0, 1, 1] = 1 / np.sqrt(2), -1 / np.sqrt(2)
    b[1, 0, 0], b[1, 1, 1], b[1, 2, 2] = -1 / np.sqrt(6), -1 / np.sqrt(6), 2 / np.sqrt(6)
    for m, (i, j) in enumerate(((0, 1), (0, 2), (1, 2)), start=2):
        b[m, i, j] = b[m, j, i] = 1 / np.sqrt(2)
    return b


STRAIN_BASIS = _strain_basis()
_DELTA = np.eye(3)
_EPS = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_i, _j, _k], _EPS[_j, _i, _k] = 1.0, -1.0


def _sym3(d: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(P, 3, 3, 3): δ_ij x_k + δ_ik x_j + δ_jk x_i."""
    return (np.einsum("ij,pk->pijk", d, x) + np.einsum("ik,pj->pijk", d, x) + np.einsum("jk,pi->pijk", d, x))


def _sym4_dd(d: np.ndarray) -> np.ndarray:
    """(3, 3, 3, 3): δ_ij δ_kl + δ_ik δ_jl + δ_il δ_jk."""
    return np.einsum("ij,kl->ijkl", d, d) + np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)


def _sym4_dxx(d: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(P, 3, 3, 3, 3): the six δ x x terms, δ_ij x_k x_l + … + δ_kl x_i x_j."""
    xx = np.einsum("pi,pj->pij", x, x)
    return (np.einsum("ij,pkl->pijkl", d, xx) + np.einsum("ik,pjl->pijkl", d, xx) + np.einsum("il,pjk->pijkl", d, xx)
            + np.einsum("jk,pil->pijkl", d, xx) + np.einsum("jl,pik->pijkl", d, xx) + np.einsum("kl,pij->pijkl", d, xx))


def oseen_derivatives(x: np.ndarray) -> dict[str, np.ndarray]:
    """The derivative tensors of the Oseen tensor G and of 1/r at separations x (P, 3), from G = 2δ/r − ∂∂r
    and ∇²G = −2 ∂∂(1/r): dG[p,i,j,k] = ∂_k G_ij, ddG[p,i,j,k,l] = ∂_l ∂_k G_ij, dLG = ∂_k ∇²G_ij,
    ddLG = ∂_l ∂_k ∇²G_ij, d2inv[p,k,l] = ∂_k ∂_l (1/r)."""
    d = _DELTA
    r = np.sqrt(np.einsum("pi,pi->p", x, x))
    r3, r5, r7, r9 = (r**k for k in (3, 5, 7, 9))
    xxx = np.einsum("pi,pj,pk->pijk", x, x, x)
    xxxx = np.einsum("pijk,pl->pijkl", xxx, x)
    s3 = _sym3(d, x)
    dd = _sym4_dd(d)[None]
    dxx = _sym4_dxx(d, x)
    d1inv = -x / r3[:, None]
    d2inv = -d[None] / r3[:, None, None] + 3.0 * np.einsum("pi,pj->pij", x, x) / r5[:, None, None]
    d3inv = 3.0 * s3 / r5[:, None, None, None] - 15.0 * xxx / r7[:, None, None, None]
    d4inv = (3.0 * dd / r5[:, None, None, None, None] - 15.0 * dxx / r7[:, None, None, None, None]
             + 105.0 * xxxx / r9[:, None, None, None, None])
    p3 = -s3 / r3[:, None, None, None] + 3.0 * xxx / r5[:, None, None, None]
    p4 = (-dd / r3[:, None, None, None, None] + 3.0 * dxx / r5[:, None, None, None, None]
          - 15.0 * xxxx / r7[:, None, None, None, None])
    dG = 2.0 * np.einsum("ij,pk->pijk", d, d1inv) - p3
    ddG = 2.0 * np.einsum("ij,pkl->pijkl", d, d2inv) - p4
    return {"dG": dG, "ddG": ddG, "dLG": -2.0 * d3inv, "ddLG": -2.0 * d4inv, "d2inv": d2inv}


def stresslet_couplings(x: np.ndarray, a_receiver: np.ndarray, a_source: np.ndarray) -> dict[str, np.ndarray]:
    """The stresslet couplings of P ordered pairs (module doc), x (P, 3) = x_receiver − x_source, radii (P,):
    US (P, 3, 5), WS (P, 3, 5) (Ω ← S), EF (P, 5, 3) (−E ← F), ET (P, 5, 3) (−E ← T), ES (P, 5, 5)."""
    x = np.asarray(x, dtype=float)
    r = np.sqrt(np.einsum("pi,pi->p", x, x))
    contact = a_receiver + a_source
    x = x * (np.maximum(r, contact) / r)[:, None]  # overlapping spheres: the couplings at contact
    t = oseen_derivatives(x)
    B = STRAIN_BASIS
    c = C_OSEEN
    a_r2, a_s2 = (a_receiver**2)[:, None, None, None], (a_source**2)[:, None, None, None]
    us = c * np.einsum("pijk,mjk->pim", t["dG"] + (a_r2 / 6.0 + a_s2 / 10.0) * t["dLG"], B)
    ws = 0.5 * c * np.einsum("ipq,zqjkp,mjk->zim", _EPS, t["ddG"], B)  # z: the pair; p: the curl's derivative
    ef = -c * np.einsum("mil,pikl->pmk", B, t["dG"] + (a_r2 / 10.0 + a_s2 / 6.0) * t["dLG"])
    et = c * np.einsum("mil,ijk,pkl->pmj", B, _EPS, t["d2inv"])
    a_sum = ((a_receiver**2 + a_source**2) / 10.0)[:, None, None, None, None]
    es = -c * np.einsum("nil,pijkl,mjk->pnm", B, t["ddG"] + a_sum * t["ddLG"], B)
    return {"US": us, "WS": ws, "EF": ef, "ET": et, "ES": es}


PAIR_CHUNK = 4096  # ordered pairs per einsum batch (the (P, 3, 3, 3, 3) tensors: 2.6 MB per 4096)


def stresslet_blocks(x: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M_S,FT (5N, 6N), M_SS (5N, 5N)): the stresslet rows of the grand mobility of spheres at x (N, 3) with
    radii a (N,) — rows −E of each sphere (5 per sphere, in STRAIN_BASIS), columns [F (3N); T (3N)] and S (5N).
    The U ← S and Ω ← S columns are their transpose (M is symmetric)."""
    x = np.ascontiguousarray(x, dtype=float)
    n = len(a)
    sft = np.zeros((5 * n, 6 * n))
    ss = np.zeros((5 * n, 5 * n))
    idx = np.arange(5 * n).reshape(n, 5)
    ss[idx.ravel(), idx.ravel()] = np.repeat(SELF_STRAIN / a**3, 5)
    receiver, source = np.nonzero(~np.eye(n, dtype=bool))
    for lo in range(0, len(receiver), PAIR_CHUNK):
        i, j = receiver[lo:lo + PAIR_CHUNK], source[lo:lo + PAIR_CHUNK]
        blocks = stresslet_couplings(x[i] - x[j], a[i], a[j])
        rows = (5 * i[:, None] + np.arange(5)[None])[:, :, None]
        force_cols = (3 * j[:, None] + np.arange(3)[None])[:, None, :]
        sft[rows, force_cols] = blocks["EF"]
        sft[rows, 3 * n + force_cols] = blocks["ET"]
        ss[rows, (5 * j[:, None] + np.arange(5)[None])[:, None, :]] = blocks["ES"]
    return sft, ss


def fts_mobility(x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(11N, 11N): the full FTS grand mobility [U; Ω; −E] = M [F; T; S] (for tests and the two-body table)."""
    from ...kernels.stokesian import rpy_mobility

    n = len(a)
    M = np.zeros((11 * n, 11 * n))
    ft = np.zeros((6 * n, 6 * n), order="F")
    rpy_mobility(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(a, dtype=float), ft)
    sft, ss = stresslet_blocks(x, a)
    M[:6 * n, :6 * n] = ft
    M[6 * n:, :6 * n] = sft
    M[:6 * n, 6 * n:] = sft.T
    M[6 * n:, 6 * n:] = ss
    return M


def schur_mobility(x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(6N, 6N): M̃ = M_FT − M_FT,S M_SS⁻¹ M_S,FT, the FT mobility of rigid spheres under the FTS far field."""
    n = len(a)
    M = fts_mobility(x, a)
    return M[:6 * n, :6 * n] - M[:6 * n, 6 * n:] @ np.linalg.solve(M[6 * n:, 6 * n:], M[6 * n:, :6 * n])
