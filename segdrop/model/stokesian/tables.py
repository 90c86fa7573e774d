"""The lubrication-correction table: the ten FT scalars of R2B_exact − (M2B_RPY)⁻¹ over size ratio
and gap, built once per process from Jeffrey & Onishi's series (`series`) and the RPY two-body
mobility (`kernels.stokesian`), read by `kernels.stokesian.correction_scalars`.

Stored: the *regular* part, i.e. the correction minus g₁/ξ + g₂ ln(1/ξ) + g₃ ξ ln(1/ξ), on a grid
uniform in v = ln λ and u = ln ξ — smooth in both, so cubic interpolation is accurate to ~1e-7 of the
scalars (tests/model/test_stokesian.py checks it against `series` between the nodes).

The table ships with the package (correction_table.npz, 0.6 MB; `python -m segdrop.model.stokesian.tables`
writes it) because building it takes ~12 s; it carries a digest of the sources it was built from, and
a table whose digest does not match them is rebuilt in the process instead of being used.
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...kernels.stokesian import SCALARS, rpy_mobility, singular_coefficients
from . import series

RATIO_MAX = 8.0  # largest size ratio a_big / a_small the table covers (error past it: `check_ratio`)
XI_MIN_TABLE = 1e-6  # ξ of the table's first node: below it the regular part is flat (O(ξ) terms < 1e-6)
S_DASH_MAX_TABLE = 8.0  # s' of the last node; the run's cut-off (`lubrication_cutoff`) is at most this
N_V = 49
N_U = 161


@dataclass(frozen=True)
class CorrectionTable:
    values: np.ndarray  # (10, N_V, N_U)
    v0: float
    dv: float
    u0: float
    du: float


def scalars_of_pair(R: np.ndarray, a1: float) -> np.ndarray:
    """The ten frame-1 scalars of a 12 × 12 pair resistance with d = e_z (inverse of
    `kernels.stokesian.pair_resistance`)."""
    b = 2.0 / 3.0 * a1**2
    c = 4.0 / 3.0 * a1**3
    return np.array([R[2, 2] / a1, R[2, 5] / a1, R[0, 0] / a1, R[0, 3] / a1, R[6, 1] / b, R[6, 4] / b,
                     R[8, 8] / c, R[8, 11] / c, R[6, 6] / c, R[6, 9] / c])


def rpy_inverse_scalars(lam: float, s_dash: np.ndarray, stresslets: bool = False) -> np.ndarray:
    """(len(s_dash), 10): the scalars of (M2B_RPY)⁻¹ for spheres 1 and λ at separations s' — with
    ``stresslets`` the FT block of the inverse of the two-body FTS mobility (`fts`): a rigid pair's FT
    resistance under the FTS far field."""
    from .fts import fts_mobility

    out = np.empty((len(s_dash), 10))
    M = np.empty((12, 12))
    a = np.array([1.0, lam])
    for k, s in enumerate(s_dash):
        x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5 * (1.0 + lam) * s]])
        if stresslets:
            out[k] = scalars_of_pair(np.linalg.inv(fts_mobility(x, a))[:12, :12], 1.0)
            continue
        rpy_mobility(x, a, M)
        out[k] = scalars_of_pair(np.linalg.inv(M), 1.0)
    return out


def singular_part(lam: float, xi: np.ndarray) -> np.ndarray:
    """(len(xi), 10): g₁/ξ + g₂ ln(1/ξ) + g₃ ξ ln(1/ξ) of each scalar."""
    g = np.empty((10, 3))
    singular_coefficients(lam, g)
    log_inv = -np.log(xi)
    return (g[:, 0][None, :] / xi[:, None] + g[:, 1][None, :] * log_inv[:, None]
            + g[:, 2][None, :] * (xi * log_inv)[:, None])


def exact_scalars(lam: float, s_dash: np.ndarray) -> np.ndarray:
    """(len(s_dash), 10): the exact two-sphere scalars (`series.evaluate`)."""
    return np.stack([series.evaluate(name, lam, s_dash) for name in SCALARS], axis=1)


TABLE_FILES = {False: Path(__file__).with_name("correction_table.npz"),
               True: Path(__file__).with_name("correction_table_fts.npz")}  # by `stresslets`
TABLE_FILE = TABLE_FILES[False]


def source_digest(stresslets: bool = False) -> str:
    """SHA-256 (16 hex) of the sources the table depends on: `series`, this module, and the RPY block
    (scalars and tensors) and singular coefficients of `kernels.stokesian` (not the rest of that module);
    for the FTS table also `fts`."""
    import inspect

    from ...kernels import stokesian as kernels

    digest = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for path in (here / "series.py", here / "tables.py") + ((here / "fts.py",) if stresslets else ()):
        digest.update(path.read_bytes())
    for function in (kernels._rpy_scalars, kernels._rpy_block, kernels.singular_coefficients):
        digest.update(inspect.getsource(function.py_func).encode())
    return digest.hexdigest()[:16]


def build_correction_table(stresslets: bool = False) -> CorrectionTable:
    v = np.linspace(-np.log(RATIO_MAX), np.log(RATIO_MAX), N_V)
    u = np.linspace(np.log(XI_MIN_TABLE), np.log(S_DASH_MAX_TABLE - 2.0), N_U)
    xi = np.exp(u)
    s_dash = 2.0 + xi
    values = np.empty((10, N_V, N_U))
    for i, lam in enumerate(np.exp(v)):
        values[:, i, :] = (exact_scalars(lam, s_dash) - rpy_inverse_scalars(lam, s_dash, stresslets)
                           - singular_part(lam, xi)).T
    return CorrectionTable(values, float(v[0]), float(v[1] - v[0]), float(u[0]), float(u[1] - u[0]))


@functools.cache
def correction_table(stresslets: bool = False) -> CorrectionTable:
    """The shipped table (FT, or with ``stresslets`` FTS) when it was built from the current sources,
    else a fresh one."""
    path = TABLE_FILES[stresslets]
    if path.exists():
        with np.load(path) as data:
            if str(data["digest"]) == source_digest(stresslets):
                return CorrectionTable(np.array(data["values"]), float(data["v0"]), float(data["dv"]),
                                       float(data["u0"]), float(data["du"]))
    return build_correction_table(stresslets)


def write_table(path: Path | None = None, stresslets: bool = False) -> CorrectionTable:
    table = build_correction_table(stresslets)
    np.savez_compressed(path or TABLE_FILES[stresslets], values=table.values, v0=table.v0, dv=table.dv,
                        u0=table.u0, du=table.du, digest=np.array(source_digest(stresslets)))
    return table


if __name__ == "__main__":
    for stresslets in (False, True):
        write_table(stresslets=stresslets)
        print(f"wrote {TABLE_FILES[stresslets]}")
