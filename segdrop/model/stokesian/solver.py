"""The FT resistance problem of Stokesian dynamics (Durlofsky, Brady & Bossis 1987; Brady & Bossis
1988) for spheres of unequal size, solved densely:

    R = (M∞)⁻¹ + Σ_pairs [R2B_exact − (M2B∞)⁻¹] (+ walls: below),    R [U; Ω] = [F; T] + (M∞)⁻¹ [u'; 0]

M∞ the RPY grand mobility (positive definite for every configuration, overlaps included), the pair
sum over pairs closer than ``cutoff`` (s' = 2r/(a₁ + a₂)), with the gap clamped at ``xi_min`` below.
Each pair's correction acts on the pair's velocity *relative to the flow it sits in*: the right-hand
side gains Σ_pairs Δ_pair [ū; ū; 0; 0], ū the mean over the pair of the far-field velocity that the
other particles' forces induce at its centres, (M∞F)_i − F_i/a_i − M_ij F_j (+ the ambient u'). For an
isolated pair ū = 0 and the two-sphere problem stays exact; relative motion (lubrication) is untouched.
Why: Δ is not only the singular gap forces but also the pair's co-translation correction, O(s'⁻⁴) at the
FT level — per particle a few % of its drag, applied to its absolute velocity. Inside a cloud, where every
particle moves with the cloud's flow, those few % of the isolated drag outweigh the cloud's collective
drag per particle (~1/(1.2 N0 ε) of it): measured, a random φ = 0.1 cloud of 156 then fell at 0.59 U_d,HR
(0.16 at φ = 0.5), slower than the rigid sphere's 5/6 — impossible; with the relative velocity, 1.02
(0.91 at φ = 0.5). docs/decisions.md, "Dense droplets".

With plane walls (`case.walls`) M∞ gains the walls' Faxén-averaged Blake images (Swan & Brady's RPB, FT), and
each sphere's exact sphere–wall resistance, less the far field's, joins R — acting on the sphere's own velocity,
the wall being at rest (`wall_lubrication`).

With the surface method's walls (several walls, a vessel) the walls' far field is an ambient flow (`layer`) and
each sphere near a wall gains its sphere–wall resistance less the free sphere's (`wall_lubrication.
SurfaceWallLubrication`), on its own velocity as for plane walls, at the FT level whatever the far field's.

With ``stresslets`` (`case.stresslets`, the FTS level) M∞ is the rigid spheres' Schur complement
M_FT − M_FS M_SS⁻¹ M_SF of the FTS grand mobility (`fts`; their strain rate E = 0 fixes the stresslets) and
the pair corrections subtract the two-body FTS inverse (`tables`); everything else is as below.

Rigid, torque-free particles: T = 0. u' (optional) is an ambient flow at the particle centres (the
far field's inertial part, `layer`) seen by the many-body far field but not by lubrication: the
singular gap forces depend on the surfaces' own relative velocity only, so a near pair resists being
strained together by u' as it resists any approach (module doc of `layer`). Both factorisations are LAPACK Cholesky (dpotrf; the inverse by
dpotri): R is symmetric positive definite, which the factorisation checks on every call — a failure
is a SolverError naming the configuration, not a wrong answer.

Determinism: LAPACK's blocked Cholesky on OpenBLAS rounds differently with the number of BLAS
threads (measured: 1e-11 relative between 1 and 2 threads at N = 600), so every factorisation runs
on exactly BLAS_THREADS threads (threadpoolctl), whatever the machine or OPENBLAS_NUM_THREADS says:
the same config and seed give the same bits. SEGDROP_BLAS_THREADS changes the count (and the last
bits) for a machine with more cores.
"""
from __future__ import annotations

import time

import numpy as np
from scipy.linalg import blas, lapack
from threadpoolctl import ThreadpoolController

from ...errors import SolverError
from ...kernels.stokesian import add_lubrication, background_drive, near_pairs, rpy_mobility, symmetrise_from_lower
from ...kernels.stresslets import stresslet_rows
from .blas import BLAS_THREADS
from .fts import STRAIN_BASIS
from .tables import RATIO_MAX, S_DASH_MAX_TABLE, correction_table
from .wall_lubrication import SphereWallCorrections

DEFAULT_CUTOFF = 8.0  # s': the FT correction is 1e-3 of X11A there (equal spheres), 2e-2 at s' = 4
_BLAS = ThreadpoolController()  # after scipy.linalg is loaded, so that it sees scipy's OpenBLAS
DEFAULT_XI_MIN = 1e-5  # the gap ξ = s' − 2 below which lubrication stops growing (contacts take over)


def checked_settings(radius: np.ndarray, cutoff: float) -> np.ndarray:
    """radius (N,) as a contiguous float array, after checking the cut-off and the size ratio (both solvers)."""
    if not 2.0 < cutoff <= S_DASH_MAX_TABLE:
        raise ValueError(f"cutoff must be in (2, {S_DASH_MAX_TABLE}], not {cutoff}")
    radius = np.ascontiguousarray(radius, dtype=float)
    check_ratio(radius)
    return radius


def check_ratio(radius: np.ndarray) -> None:
    ratio = float(radius.max() / radius.min())
    if ratio > RATIO_MAX * (1 + 1e-12):
        raise SolverError(f"hydrodynamics: stokesian covers size ratios up to {RATIO_MAX:g}, this droplet has {ratio:.3g}")


class StokesianResistance:
    """Factorises R at a configuration and solves for velocities. radius (N,) in units of L."""

    def __init__(self, radius: np.ndarray, cutoff: float = DEFAULT_CUTOFF, xi_min: float = DEFAULT_XI_MIN,
                 stresslets: bool = False, walls=(), surface_walls=None):
        """surface_walls: the surface method's walls' lubrication (`wall_lubrication.SurfaceWallLubrication`), or
        None."""
        self.radius = checked_settings(radius, cutoff)
        self.surface_walls = surface_walls
        # the plane walls' sphere–wall corrections (`wall_lubrication`; none without walls)
        if walls and stresslets:
            raise ValueError("stokesian: plane walls are built at the FT level only (no stresslets)")
        self.walls = SphereWallCorrections(self.radius, walls, xi_min) if walls else None
        self.cutoff = float(cutoff)
        self.xi_min = float(xi_min)
        self.stresslets = bool(stresslets)  # the FTS far field (`fts`): M∞ is the rigid spheres' Schur complement
        self.table = correction_table(self.stresslets)
        n = len(self.radius)
        self._M = np.empty((6 * n, 6 * n), order="F")
        if self.stresslets:
            self._strain_rows = np.empty((5 * n, 6 * n), order="F")  # −E ← [F; T]
            self._strain_self = np.empty((5 * n, 5 * n), order="F")  # −E ← S
        self._x = None
        self._chol = None
        self._chol_mobility = None  # Cholesky factor of M∞ (for the ambient-flow term)
        self.keep_resistance = False  # keep R's lower triangle for `shifted_solver` (the inertial preconditioner)
        self._R = None
        self._shifted = None  # (shift bytes, Cholesky factor of the shifted R) at self._x
        self.pairs = 0
        self.factorisations = 0
        self.seconds = 0.0
        self.part_seconds: dict[str, float] = {}  # wall per part of the solve, summed (`segdrop bench stokesian`)

    def _lap(self, part: str, since: float) -> float:
        now = time.perf_counter()
        self.part_seconds[part] = self.part_seconds.get(part, 0.0) + now - since
        return now

    def resistance(self, x: np.ndarray) -> np.ndarray:
        """R (6N, 6N) at x (N, 3) (a new array; for tests and diagnostics)."""
        with _BLAS.limit(limits=BLAS_THREADS, user_api="blas"):
            R = self._assemble(np.ascontiguousarray(x, dtype=float))
        symmetrise_from_lower(R)
        return R.copy()

    def _assemble(self, x: np.ndarray, keep_mobility: bool = False) -> np.ndarray:
        """The lower triangle of R at x in the one (6N, 6N) Fortran-ordered buffer (M∞, then its
        inverse, then R; the strict upper triangle is scratch); with keep_mobility the Cholesky factor
        of M∞ is kept (a copy) for `solve`'s ambient flow. Only the lower triangle: every LAPACK call
        here reads and writes that one (lower=True), so filling M∞'s upper half, symmetrising the
        inverse and adding the pairs' upper halves was work nothing read — 12 of 87 ms per evaluation
        at N = 156, φ = 0.5 (docs/performance.md); the lower triangle's bits are unchanged."""
        M = self._M
        lap = time.perf_counter()
        rpy_mobility(x, self.radius, M, True)
        lap = self._lap("RPY mobility (lower triangle)", lap)
        if self.walls is not None:  # the walls' images in the far field (`wall_lubrication`)
            self.walls.factor(x)
            self.walls.add_images(x, M)
            lap = self._lap("wall images in M", lap)
        if self.stresslets:
            lap = self._eliminate_stresslets(x, M, lap)
        c, info = lapack.dpotrf(M, lower=True, overwrite_a=True)
        if info != 0:
            raise SolverError(f"stokesian: the RPY mobility is not positive definite (LAPACK info {info})")
        lap = self._lap("LAPACK dpotrf of M", lap)
        if keep_mobility:
            self._chol_mobility = np.array(c, order="F", copy=True)
            lap = self._lap("copy of M's factor", lap)
        inv, info = lapack.dpotri(c, lower=True, overwrite_c=True)
        if info != 0:
            raise SolverError(f"stokesian: inverting the RPY mobility failed (LAPACK info {info})")
        lap = self._lap("LAPACK dpotri (M's inverse)", lap)
        table = self.table
        pairs = near_pairs(x, self.radius, self.cutoff)
        self._blocks = np.empty((len(pairs), 12, 12))
        self._oriented = np.empty((len(pairs), 2), dtype=np.int64)
        self.pairs = add_lubrication(inv, x, self.radius, pairs, table.values, table.v0, table.dv, table.u0,
                                     table.du, self.xi_min, self.cutoff - 2.0, self._blocks, self._oriented, True)
        lap = self._lap("pair corrections (list, blocks, scatter)", lap)
        for walls in (self.walls, self.surface_walls):
            if walls is not None:
                walls.factor(x)
                walls.add_to(inv)
                lap = self._lap("sphere-wall corrections", lap)
        return inv

    def _eliminate_stresslets(self, x: np.ndarray, M: np.ndarray, lap: float) -> float:
        """M's lower triangle ← M_FT − M_FT,S M_SS⁻¹ M_S,FT (rigid spheres: E = 0 fixes their stresslets),
        by the Cholesky factor L of M_SS: Y = L⁻¹ M_S,FT, M ← M − YᵀY (LAPACK dpotrf, BLAS dtrsm, dsyrk)."""
        sft, ss = self._strain_rows, self._strain_self
        stresslet_rows(x, self.radius, STRAIN_BASIS, sft, ss)
        lap = self._lap("stresslet rows (FTS)", lap)
        L, info = lapack.dpotrf(ss, lower=True, overwrite_a=True)
        if info != 0:
            raise SolverError(f"stokesian: the stresslet mobility is not positive definite (LAPACK info {info})")
        Y = blas.dtrsm(1.0, L, sft, lower=1, overwrite_b=1)
        out = blas.dsyrk(-1.0, Y, beta=1.0, c=M, trans=1, lower=1, overwrite_c=1)
        if out is not M:  # not updated in place (never for the Fortran-ordered float64 buffer; defensive)
            M[...] = out
        return self._lap("stresslet elimination (dpotrf, dtrsm, dsyrk)", lap)

    def factor(self, x: np.ndarray) -> None:
        """Cholesky of R at x, kept until x changes."""
        x = np.ascontiguousarray(x, dtype=float)
        if self._x is not None and np.array_equal(self._x, x) and (self._R is not None or not self.keep_resistance):
            return
        started = time.perf_counter()
        self._shifted = None
        with _BLAS.limit(limits=BLAS_THREADS, user_api="blas"):
            R = self._assemble(x, keep_mobility=True)
            self._R = np.array(R, order="F", copy=True) if self.keep_resistance else None
            lap = time.perf_counter()
            chol, info = lapack.dpotrf(R, lower=True, overwrite_a=True)
            self._lap("LAPACK dpotrf of R", lap)
        if info != 0:
            raise SolverError(f"stokesian: the resistance matrix is not positive definite (LAPACK info {info}); "
                              "overlapping particles beyond the contact model's reach?")
        self._chol = chol
        self._x = x.copy()
        self.factorisations += 1
        self.seconds += time.perf_counter() - started

    def shifted_solver(self, x: np.ndarray, shift: np.ndarray):
        """rhs (6N,) ↦ (R + S)⁻¹ rhs at x (N, 3), S = diag(shift (N,) on each sphere's three translations, 0 on
        the rotations): the Cholesky of the shifted resistance (LAPACK dpotrf, BLAS_THREADS threads), kept
        until x or shift changes. For `layer.StokesianPairSum.preconditioner`; shift ≥ 0 keeps it positive
        definite."""
        self.keep_resistance = True
        self.factor(x)
        key = np.ascontiguousarray(shift, dtype=float).tobytes()
        if self._shifted is None or self._shifted[0] != key:
            lap = time.perf_counter()
            n = len(self.radius)
            A = np.array(self._R, order="F", copy=True)
            idx = np.arange(3 * n)
            A[idx, idx] += np.repeat(np.asarray(shift, dtype=float), 3)
            with _BLAS.limit(limits=BLAS_THREADS, user_api="blas"):
                chol, info = lapack.dpotrf(A, lower=True, overwrite_a=True)
            if info != 0:
                raise SolverError(f"stokesian: the shifted resistance is not positive definite (LAPACK info {info})")
            self._shifted = (key, chol)
            self._lap("LAPACK dpotrf of R + mass/h (inertial preconditioner)", lap)
        chol = self._shifted[1]

        def solve(rhs: np.ndarray) -> np.ndarray:
            with _BLAS.limit(limits=BLAS_THREADS, user_api="blas"):
                y, info = lapack.dpotrs(chol, rhs, lower=True)
            if info != 0:
                raise SolverError(f"stokesian: back substitution failed (LAPACK info {info})")
            return y

        return solve

    def solve(self, x: np.ndarray, force: np.ndarray, torque: np.ndarray | None = None,
              ambient: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(U (N, 3), Ω (N, 3)) for forces (N, 3), torques (N, 3; default none) and an ambient velocity
        u' (N, 3; default none) at the centres, at positions x (N, 3)."""
        self.factor(x)
        lap = time.perf_counter()
        n = len(self.radius)
        rhs = np.zeros(6 * n)
        rhs[:3 * n] = np.asarray(force, dtype=float).reshape(-1)
        if torque is not None:
            rhs[3 * n:] = np.asarray(torque, dtype=float).reshape(-1)
        flow = np.zeros((n, 3)) if ambient is None else np.ascontiguousarray(ambient, dtype=float)
        external = np.ascontiguousarray(rhs[:3 * n].reshape(n, 3).copy())
        with _BLAS.limit(limits=BLAS_THREADS, user_api="blas"):
            L = self._chol_mobility
            mobility_force = blas.dtrmv(L, blas.dtrmv(L, rhs, lower=1, trans=1), lower=1)[:3 * n].reshape(n, 3)
            if self.walls is not None:  # the pairs' drive: the others' flow, each sphere's own wall terms out
                mobility_force = self.walls.others_flow(mobility_force, external, rhs[3 * n:].reshape(n, 3))
            if ambient is not None:
                drive = np.zeros(6 * n)
                drive[:3 * n] = flow.reshape(-1)
                drag, info = lapack.dpotrs(L, drive, lower=True)
                if info != 0:
                    raise SolverError(f"stokesian: back substitution failed (LAPACK info {info})")
                rhs += drag
            background_drive(self._x, self.radius, self._oriented, self._blocks, np.ascontiguousarray(mobility_force),
                             external, flow, rhs)
            y, info = lapack.dpotrs(self._chol, rhs, lower=True)
        if info != 0:
            raise SolverError(f"stokesian: back substitution failed (LAPACK info {info})")
        self._lap("right-hand side and solves", lap)
        return y[:3 * n].reshape(n, 3), y[3 * n:].reshape(n, 3)
