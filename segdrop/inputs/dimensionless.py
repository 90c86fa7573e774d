"""Derived dimensionless groups of a case (SPEC §2). Pure functions of the case parameters.

Scales: length L (droplet diameter), velocity U (isolated settling speed of the nominal
particle), time L/U.

**Correction to the thesis/SPEC (eq. 4.3).** The thesis defines St = ρ̄ d̄² U / (18 μ L) and then
writes St = Re_p (d̄/L)² / (18 χ). Substituting Re_p = d̄U/ν and χ = ρ_f/ρ̄ into the definition
gives St = Re_p (d̄/L) / (18 χ): the printed square is an algebra slip (the same follows from
Fr² = U²/(g_R L) with U = d̄² g_R/(18 ν χ)). segdrop uses the definition, i.e. ε to the first
power; ``tests/inputs/test_dimensionless.py`` checks it against the definition in dimensional form. For the
thesis case (ε = 0.04, χ = 1/3, Re_d = 10, N0 = 300) this gives St ≈ 1.9e-4, not 7e-6 — still
deeply overdamped.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

DROPLET_SPEEDUP = 6.0 / 5.0  # Hadamard–Rybczynski-like droplet speed U_d,HR = (6/5) N0 ε U


@dataclass(frozen=True)
class DerivedParams:
    """Dimensionless groups of one case (all floats, starred units)."""

    Re_p: float  # d̄ U / ν
    nu: float  # ν* = ν / (U L)
    St: float  # Stokes number ρ̄ d̄² U / (18 μ L)
    Fr2: float  # Froude number squared, equal to St
    phi: float  # volume fraction Σ (d_n / L)³
    screening_length: float  # ℓ / L = ε / (2 Re_p)
    U_d_HR: float  # (6/5) N0 ε, droplet speed scale in units of U

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


THESIS_DT = 0.005  # the default fluid step, which resolves the thesis case's droplet time L/U_d
THESIS_U_D_HR = 14.4  # the thesis case's U_d,HR = (6/5) × 300 × 0.04


def resolving_dt(N0: int, eps: float) -> float:
    """The fluid step that resolves a droplet as the default resolves the thesis case:
    0.005 × 14.4 / U_d,HR, at most 0.005 (U_d,HR = (6/5) N0 ε)."""
    return droplet_resolving_dt(DROPLET_SPEEDUP * N0 * eps)


def droplet_resolving_dt(U_d: float) -> float:
    """`resolving_dt` for a droplet speed U_d (units of U)."""
    return min(THESIS_DT, THESIS_DT * THESIS_U_D_HR / U_d)


def particle_reynolds(N0: int, Re_d: float) -> float:
    """Re_p = 5 Re_d / (6 N0), from Re_d = L U_d,HR / ν with U_d,HR = (6/5) N0 ε U."""
    return Re_d / (DROPLET_SPEEDUP * N0)


def derive(N0: int, eps: float, chi: float, Re_d: float, sum_d3: float | None = None) -> DerivedParams:
    """Derived groups; ``sum_d3`` = Σ d_n*³ of the actual population (defaults to N0, equal spheres)."""
    re_p = particle_reynolds(N0, Re_d)
    stokes = re_p * eps / (18.0 * chi)
    phi = (N0 if sum_d3 is None else sum_d3) * eps**3
    return DerivedParams(
        Re_p=re_p,
        nu=eps / re_p,
        St=stokes,
        Fr2=stokes,
        phi=phi,
        screening_length=eps / (2.0 * re_p),
        U_d_HR=DROPLET_SPEEDUP * N0 * eps,
    )
