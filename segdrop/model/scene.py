"""The initial state of one run: a resolved case's particles placed for one seed, with everything the
integrator derives from the case (dynamics, summation, precision, the hydrodynamics' radii and ν*).
Config → case expansion → **initial state** → integrator; no I/O here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..inputs.schema import Case, Numerics
from .far_field import MIXED_SOLVER_TOL_FLOOR, Hydrodynamics, resolve_summation
from ..inputs.dimensionless import DerivedParams, derive
from .population import Population, initial_state

# the particle-convection fixed point's default tolerance (`Scene.convection_tol`)
CONVECTION_TOL_MAX = 1e-2
CONVECTION_TOL_PER_TRAVEL2 = 0.02  # × (dt U_d,HR)²: 1e-4 for the thesis case at the default dt (0.07 L per step)
CONVECTION_TOL_PER_DP45_TOL = 100.0


@dataclass(frozen=True)
class Scene:
    """Everything the integrator needs for one run: frozen inputs, no I/O handles."""

    positions: np.ndarray  # (N, 3) initial centres, units of L
    population: Population
    case: Case
    numerics: Numerics

    @property
    def params(self) -> DerivedParams:
        return derive(self.case.N0, self.case.eps, self.case.chi, self.case.Re_d,
                      float(np.sum(self.population.diameter**3)))

    @property
    def dynamics(self) -> str:
        return resolve_dynamics(self.case, self.numerics, self.params.St)

    @property
    def summation(self) -> str:
        """How the pair sums are summed (``numerics.pair_sum`` with ``auto`` resolved for this N)."""
        return resolve_summation(self.numerics.pair_sum, self.population.size)

    @property
    def solver_tol(self) -> float:
        """Tolerance of the implicit fluid solve and of the particle-convection fixed point: the
        configured solver_tol, but not below tree_tol with the treecode — the approximate field is
        only that accurate and changes by that much when the tree changes, so a tighter residual
        could not be reached reliably — and not below MIXED_SOLVER_TOL_FLOOR with ``precision:
        mixed`` where it applies (its float32 pair terms round each evaluation to ~1e-7 relative)."""
        tol = self.numerics.solver_tol
        if self.summation == "tree":
            return max(tol, self.numerics.tree_tol)
        if self.pair_precision == "mixed":
            return max(tol, MIXED_SOLVER_TOL_FLOOR)
        return tol

    @property
    def convection_tol(self) -> float:
        """Tolerance of the particle-convection fixed point: ``numerics.convection_tol``, or by default
        CONVECTION_TOL_PER_TRAVEL2 × h² with h = dt U_d,HR the droplet's travel per step in L (at most
        CONVECTION_TOL_MAX; dp45: CONVECTION_TOL_PER_DP45_TOL × tol), never below `solver_tol`. Why:
        the fixed point's error enters the trajectory like any other error of the velocity, and the
        step's own error grows as h² (contact steps are second order). Measured on the particle model
        (docs/performance.md, "Particle convection"): the thesis case (h = 0.07, tolerance 1e-4) moves
        its particles by 4e-5 d̄ at t* = 0.5 for the fixed point, 0.08 d̄ for halving the step; N0 = 3000
        (h = 0.72, tolerance 1e-2) by 0.08 d̄ at t* = 0.1 against 6.7 d̄."""
        numerics = self.numerics
        if numerics.convection_tol is not None:
            tol = numerics.convection_tol
        elif numerics.integrator == "dp45":
            tol = min(CONVECTION_TOL_MAX, CONVECTION_TOL_PER_DP45_TOL * numerics.tol)
        else:
            travel = numerics.dt * self.params.U_d_HR
            tol = min(CONVECTION_TOL_MAX, CONVECTION_TOL_PER_TRAVEL2 * travel**2)
        return max(tol, self.solver_tol)

    @property
    def differentiated_pair_sum(self) -> bool:
        """Whether the run takes finite differences of the pair sum: the inertial Oseen solve's
        Newton–Krylov products (step 1.5e-8 relative), which float32 rounding would swamp."""
        return self.dynamics == "inertial" and self.case.interaction == "oseen"

    @property
    def pair_precision(self) -> str:
        """The direct sums' arithmetic: ``numerics.precision``, but double where the run
        differentiates the pair sum (`differentiated_pair_sum`)."""
        return "double" if self.differentiated_pair_sum else self.numerics.precision

    @property
    def hydrodynamics(self) -> Hydrodynamics:
        return Hydrodynamics(radius=0.5 * self.case.eps * self.population.diameter, nu=self.params.nu,
                             oseen=self.case.interaction == "oseen", convection=self.case.oseen_velocity)


def resolve_dynamics(case: Case, numerics: Numerics, St: float) -> str:
    """``auto`` → overdamped when St < numerics.st_threshold, else inertial."""
    if case.dynamics != "auto":
        return case.dynamics
    return "overdamped" if St < numerics.st_threshold else "inertial"


def build_scene(case, seed: int) -> Scene:
    """The initial state of one run: a resolved case's particles placed for one seed.

    Parameters
    ----------
    case : ResolvedCase
        A resolved case (`inputs.sweep.expand`).
    seed : int
        The placement seed (with the case's population key it decides every random draw).

    Returns
    -------
    Scene
        ``positions`` (N, 3) in L, the ``population`` (diameters d*, densities ρ*, settling speeds U_n*,
        kinds), the case and numerics, the derived parameters and the far-field choices.
    """
    positions, population = initial_state(case.case, case.seed_sequence(seed))
    return Scene(positions=positions, population=population, case=case.case, numerics=case.numerics)


# -------------------------------------------------------------------- a synthetic cloud
# The treecode benchmark places it and `segdrop plan` calibrates its tree timings on it.

TREE_TAIL_LENGTH = 1000.0  # droplet diameters behind the droplet that its tail reaches
TREE_TAIL_SHARE = 0.1  # fraction of the particles in the tail
TREE_RE_D = 10.0  # thesis Reynolds number: ν* = 1.2 N ε / Re_d


def tree_cloud(n: int, eps: float = 0.005, cloud: str = "compact", sigma: float = 0.0, seed: int = 0):
    """A random droplet for the treecode benchmark: N spheres (mean diameter ε, lognormal with σ)
    uniform in a sphere of diameter 1 (``compact``) or with TREE_TAIL_SHARE of them strung out
    behind it up to TREE_TAIL_LENGTH diameters (``tail``, density falling along it); overdamped
    gravity slips −(d/d̄)² e_y; convection (the particle variant) = slip + the droplet's velocity
    U_d = 1.2 N ε with a Hill's-vortex-like circulation inside. Returns x, radius, slip, convection
    (N, 3 / N,) and ν* (thesis Re_d = 10)."""
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3))
    x *= 0.5 * rng.random((n, 1)) ** (1 / 3) / np.linalg.norm(x, axis=1, keepdims=True)
    if cloud == "tail":
        tail = rng.random(n) < TREE_TAIL_SHARE
        along = TREE_TAIL_LENGTH * rng.random(tail.sum()) ** 2
        x[tail, 1] = 0.5 + along  # behind a droplet falling along −y
        x[tail, 0] *= 0.2 + 0.01 * np.sqrt(along)
        x[tail, 2] *= 0.2 + 0.01 * np.sqrt(along)
    elif cloud != "compact":
        raise ValueError(f"cloud must be compact or tail, not {cloud!r}")
    scale = np.exp(sigma * rng.normal(size=n)) if sigma > 0 else np.ones(n)
    radius = 0.5 * eps * scale
    slip = np.zeros((n, 3))
    slip[:, 1] = -(scale**2)
    u_d = 1.2 * n * eps
    r2 = np.sum(x**2, axis=1)
    inside = r2 < 0.25
    flow = np.zeros((n, 3))
    flow[:, 1] = -u_d
    flow[inside, 1] -= 0.5 * u_d * (1.0 - 8.0 * r2[inside] + 4.0 * (x[inside, 0] ** 2 + x[inside, 2] ** 2))
    flow[inside, 0] += 2.0 * u_d * x[inside, 0] * x[inside, 1]
    flow[inside, 2] += 2.0 * u_d * x[inside, 2] * x[inside, 1]
    return x, radius, slip, slip + flow, 1.2 * n * eps / TREE_RE_D
