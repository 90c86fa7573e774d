"""The FT resistance problem of `solver` solved without forming a matrix: for droplets past a few
hundred particles, where the dense solver's (6N)² matrices and N³ factorisations stop fitting.

Same equations as `solver` (its module doc), multiplied by M∞ so that only products with M∞ are needed:

    R y = b,  R = (M∞)⁻¹ + Δ,  b = [F; T] + (M∞)⁻¹ [u'; 0] + b_ū
    ⇔  (I + M∞ Δ) y = M∞ ([F; T] + b_ū) + [u'; 0]

Δ = Σ_pairs [R2B_exact − (M2B∞)⁻¹] the pairs' corrections (`kernels.stokesian.lubrication_blocks`),
b_ū their drive by the flow each pair sits in (`background_drive`). M∞ is applied by a direct RPY pair
sum (`rpy_apply`, O(N²) work, O(N) memory), Δ from the pairs' 12 × 12 blocks (`apply_blocks`).

I + M∞Δ is similar to the symmetric positive-definite M∞^½ R M∞^½, but the lubrication of the
nearly touching pairs (X11A ~ 1/ξ, up to 1/ξ_min = 10⁵) spreads its spectrum over as many decades, so
GMRES is preconditioned on the right by P = I + M_self Δ_near: M_self the spheres' self-mobilities,
Δ_near the corrections of the pairs with gaps ξ < PRECONDITIONER_GAP, where the singular forces sit. P =
M_self (M_self⁻¹ + Δ_near) is sparse (each sphere has a handful of such neighbours) and is factorised
once per configuration by SuperLU (scipy); what is left for GMRES, (I + M∞Δ) P⁻¹, is the many-body far
field and the regular rest of Δ — bounded: 50–100 products at φ = 0.3–0.5, N = 600–1600 (`segdrop bench
stokesian --solver iterative`; docs/validation-dense.md).

Why GMRES and not conjugate gradients on R itself: R's far-field part (M∞)⁻¹ has no matrix-free
product; the mobility form has one, at the price of a non-symmetric operator.

With ``stresslets`` (`case.stresslets`, the FTS far field of `fts`) M∞ is the Schur complement
M̃ = M_FT − M_FS M_SS⁻¹ M_SF, which has no matrix-free product of its own; GMRES solves instead the joint
system for y and the far-field stresslets σ of the rigid spheres (E = 0),

    [ I + M_FT Δ   −M_FS ] [y]   [M_FT b + u']
    [ A M_SF Δ   −A M_SS ] [σ] = [A M_SF b   ],      b = [F; T] + b_ū,

whose elimination of σ is the FT system above with M̃ (so it is the dense FTS solver's problem). Each
product is one FTS grand-mobility product (`rpy_apply` + `kernels.stresslets.stresslet_apply`, O(N²), no
(11N)² matrix); A = diag(a_i) scales the strain rows to velocities so that the residual weighs both
blocks alike, and the right preconditioner is diag(P, −A D_SS) with D_SS the spheres' self couplings
0.9/a³. The drive b_ū needs M̃ [F; T] itself: σ for the loads alone by conjugate gradients on the
symmetric positive-definite M_SS (Jacobi-preconditioned, to tol: the drive is a few % of the answer, and CG to
10 tol changed a φ = 0.5, N = 300 solve by 1e-9 of U), whose answer also starts GMRES.

Tolerance: the relative residual of the mobility-form system, ``tol`` (`StokesianPairSum` passes
numerics.solver_tol, 1e-8 by default). Not tighter: with pairs at the gap floor the residual stagnates
near 1e-9 (measured at N = 600, φ = 0.5 squeezed by 1%: 1.2e-9 after 1026 products), while 1e-8 is reached
in 60–100. Determinism: the initial guess is a function of this call's inputs only
(P⁻¹ of the right-hand side, never the previous solution — a resumed run has no previous solution),
GMRES's vector operations run on one BLAS thread and the pair products are serial per particle, so
the same state gives the same bits whatever the thread count.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from threadpoolctl import ThreadpoolController

from ...errors import SolverError
from ...kernels.products import apply_blocks, pair_incidence, rpy_apply
from ...kernels.stokesian import background_drive, lubrication_blocks, near_pairs
from ...kernels.stresslets import stresslet_apply
from .fts import SELF_STRAIN, STRAIN_BASIS
from .solver import DEFAULT_CUTOFF, DEFAULT_XI_MIN, checked_settings
from .tables import correction_table

PRECONDITIONER_GAP = 0.05  # ξ below which a pair goes into the sparse preconditioner (bench: 0.01-0.5)
GMRES_RESTART = 200
GMRES_MAX_ITER = 2000  # inner iterations in all, before a SolverError
STRESSLET_CG_FACTOR = 1.0  # the loads' stresslets (FTS) by CG to this × tol (the drive is insensitive: 10 × gave the same error)
STRESSLET_CG_MAX_ITER = 500
_BLAS = ThreadpoolController()

# STRAIN_BASIS in the components (xx, yy, zz, xy, xz, yz) of a symmetric tensor, for the matrix-free product
# (`kernels.stresslets.stresslet_apply`): a 5-vector s is the tensor s @ TO_TENSOR, and a symmetric tensor t
# (6 components) has the projections t @ FROM_TENSOR on the basis (its off-diagonal components count twice).
# Here, not in `fts`, whose source is part of the FTS table's fingerprint (`tables.source_digest`).
_COMPONENTS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
TO_TENSOR = np.array([[STRAIN_BASIS[m, i, j] for i, j in _COMPONENTS] for m in range(5)])
FROM_TENSOR = (TO_TENSOR * np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0])).T.copy()


class StokesianIterative:
    """Solves the FT resistance problem (FTS with ``stresslets``) by preconditioned GMRES (module doc). radius
    (N,) in units of L; the interface of `solver.StokesianResistance` (``solve``, ``pairs``, ``factorisations``,
    ``part_seconds``)."""

    def __init__(self, radius: np.ndarray, cutoff: float = DEFAULT_CUTOFF, xi_min: float = DEFAULT_XI_MIN,
                 tol: float = 1e-8, preconditioner_gap: float = PRECONDITIONER_GAP, stresslets: bool = False,
                 surface_walls=None):
        """surface_walls: the surface method's walls' lubrication (`wall_lubrication.SurfaceWallLubrication`), or
        None: its per-sphere blocks join Δ, and all of them the preconditioner (they hold the wall's 1/ξ)."""
        self.radius = checked_settings(radius, cutoff)
        self.surface_walls = surface_walls
        self.stresslets = bool(stresslets)
        self.cutoff = float(cutoff)
        self.xi_min = float(xi_min)
        self.tol = float(tol)
        self.preconditioner_gap = float(preconditioner_gap)
        self.table = correction_table(self.stresslets)
        n = len(self.radius)
        # the spheres' self-resistances: drag a per translation, (4/3) a³ per rotation (6πμ = 1)
        self._self_drag = np.concatenate([np.repeat(self.radius, 3), np.repeat(4.0 / 3.0 * self.radius**3, 3)])
        self._x = None
        self.pairs = 0
        self.preconditioner_pairs = 0
        self.factorisations = 0
        self.iterations = 0  # GMRES iterations, summed over the solves
        self.solves = 0
        self.seconds = 0.0
        self.part_seconds: dict[str, float] = {}
        self._u = np.empty((n, 3))
        self._w = np.empty((n, 3))
        self._strain = np.empty((n, 6))
        self._zero = np.zeros((n, 3))
        self.stresslet_products = 0  # FTS: the conjugate-gradient products for the loads' stresslets, summed

    def _lap(self, part: str, since: float) -> float:
        now = time.perf_counter()
        self.part_seconds[part] = self.part_seconds.get(part, 0.0) + now - since
        return now

    def factor(self, x: np.ndarray) -> None:
        """The pairs' blocks and the preconditioner's factorisation at x (N, 3), kept until x changes."""
        x = np.ascontiguousarray(x, dtype=float)
        if self._x is not None and np.array_equal(self._x, x):
            return
        started = lap = time.perf_counter()
        n = len(self.radius)
        t = self.table
        pairs = near_pairs(x, self.radius, self.cutoff)
        blocks = np.empty((len(pairs), 12, 12))
        oriented = np.empty((len(pairs), 2), dtype=np.int64)
        self.pairs = lubrication_blocks(x, self.radius, pairs, t.values, t.v0, t.dv, t.u0, t.du, self.xi_min,
                                        self.cutoff - 2.0, blocks, oriented)
        self._blocks, self._oriented = blocks, oriented
        self._pair_out = np.empty((len(pairs), 12))  # `apply_blocks`'s scratch
        self._incidence = pair_incidence(oriented, n)
        if self.surface_walls is not None:
            self.surface_walls.factor(x)
        lap = self._lap("pair list and corrections", lap)
        self._lu = self._preconditioner(x, blocks, oriented, n)
        self._lap("preconditioner (SuperLU)", lap)
        self._x = x.copy()
        self.factorisations += 1
        self.seconds += time.perf_counter() - started

    def _preconditioner(self, x, blocks, oriented, n):
        """SuperLU of M_self⁻¹ + Δ_near (6N × 6N, sparse)."""
        kept = np.flatnonzero(oriented[:, 0] >= 0)
        i, j = oriented[kept, 0], oriented[kept, 1]
        r = np.linalg.norm(x[j] - x[i], axis=1)
        xi = 2.0 * r / (self.radius[i] + self.radius[j]) - 2.0
        near = kept[xi < self.preconditioner_gap]
        self.preconditioner_pairs = len(near)
        i, j = oriented[near, 0], oriented[near, 1]
        idx = np.empty((len(near), 12), dtype=np.int64)
        for m in range(3):
            idx[:, m], idx[:, 3 + m] = 3 * i + m, 3 * j + m
            idx[:, 6 + m], idx[:, 9 + m] = 3 * n + 3 * i + m, 3 * n + 3 * j + m
        rows = np.concatenate([np.broadcast_to(idx[:, :, None], (len(near), 12, 12)).ravel(), np.arange(6 * n)])
        cols = np.concatenate([np.broadcast_to(idx[:, None, :], (len(near), 12, 12)).ravel(), np.arange(6 * n)])
        values = np.concatenate([blocks[near].ravel(), self._self_drag])
        if self.surface_walls is not None:
            wall_rows, wall_cols, wall_values = self.surface_walls.sparse_entries()
            rows, cols = np.concatenate([rows, wall_rows]), np.concatenate([cols, wall_cols])
            values = np.concatenate([values, wall_values])
        K = scipy.sparse.csc_matrix((values, (rows, cols)), shape=(6 * n, 6 * n))
        try:
            # K is symmetric with a dominant diagonal: a symmetric ordering without pivoting keeps its
            # sparsity (measured at N = 1600, φ = 0.5: 2.0e6 non-zeros in L + U and 0.25 s, against 2.7e7
            # and 14.6 s with SuperLU's default partial pivoting)
            return scipy.sparse.linalg.splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                            options={"SymmetricMode": True})
        except RuntimeError:  # a zero pivot: factorise again with partial pivoting
            pass
        try:
            return scipy.sparse.linalg.splu(K, permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SolverError(f"stokesian (iterative): the lubrication preconditioner is singular ({exc})") from None

    def _mobility(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """M∞ v for v (6N,) → (6N,)."""
        n = len(self.radius)
        rpy_apply(x, self.radius, v[:3 * n].reshape(n, 3), v[3 * n:].reshape(n, 3), self._u, self._w)
        return np.concatenate([self._u.reshape(-1), self._w.reshape(-1)])

    def _grand(self, x: np.ndarray, v: np.ndarray | None, stress: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The FTS grand mobility's product: ([U; Ω] (6N,), −E (N, 5)) for [F; T] = v (6N,) and stresslets
        (N, 5) in `fts.STRAIN_BASIS` (self couplings included). v None: no forces or torques, and no RPY
        sum (the stresslets' couplings alone, what the conjugate gradients need)."""
        n = len(self.radius)
        if v is None:
            force = torque = self._zero
            self._u[...] = 0.0
            self._w[...] = 0.0
        else:
            force, torque = v[:3 * n].reshape(n, 3), v[3 * n:].reshape(n, 3)
            rpy_apply(x, self.radius, force, torque, self._u, self._w)
        stresslet_apply(x, self.radius, force, torque, np.ascontiguousarray(stress @ TO_TENSOR), self._u, self._w,
                        self._strain)
        strain = self._strain @ FROM_TENSOR + (SELF_STRAIN / self.radius**3)[:, None] * stress
        return np.concatenate([self._u.reshape(-1), self._w.reshape(-1)]), strain

    def _schur(self, x: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M̃ v (6N,), σ (N, 5)): the rigid spheres' FTS mobility applied to v = [F; T] (6N,) and the
        stresslets σ = −M_SS⁻¹ M_SF v that hold their strain rate at zero (conjugate gradients, module doc)."""
        n = len(self.radius)
        moved, strain = self._grand(x, v, np.zeros((n, 5)))
        rhs = -strain.reshape(-1)
        if not np.any(rhs):
            return moved, np.zeros((n, 5))
        diagonal = np.repeat(SELF_STRAIN / self.radius**3, 5)
        count = [0]

        def strain_of(s):  # M_SS s
            count[0] += 1
            return self._grand(x, None, s.reshape(n, 5))[1].reshape(-1)

        A = scipy.sparse.linalg.LinearOperator((5 * n, 5 * n), matvec=strain_of, dtype=float)
        Minv = scipy.sparse.linalg.LinearOperator((5 * n, 5 * n), matvec=lambda r: r / diagonal, dtype=float)
        sigma, info = scipy.sparse.linalg.cg(A, rhs, x0=rhs / diagonal, rtol=STRESSLET_CG_FACTOR * self.tol, atol=0.0,
                                             maxiter=STRESSLET_CG_MAX_ITER, M=Minv)
        self.stresslet_products += count[0]
        if info != 0:
            raise SolverError(f"stokesian (iterative, stresslets): conjugate gradients on the stresslet mobility did "
                              f"not converge in {count[0]} products")
        sigma = sigma.reshape(n, 5)
        return self._grand(x, v, sigma)[0], sigma

    def solve(self, x: np.ndarray, force: np.ndarray, torque: np.ndarray | None = None,
              ambient: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(U (N, 3), Ω (N, 3)) for forces (N, 3), torques (N, 3; default none) and an ambient velocity
        u' (N, 3; default none) at the centres, at positions x (N, 3) — `StokesianResistance.solve`'s
        answer to the relative residual ``tol``."""
        self.factor(x)
        x = self._x
        n = len(self.radius)
        lap = time.perf_counter()
        force = np.ascontiguousarray(force, dtype=float).reshape(n, 3)
        loads = np.zeros(6 * n)
        loads[:3 * n] = force.reshape(-1)
        if torque is not None:
            loads[3 * n:] = np.asarray(torque, dtype=float).reshape(-1)
        flow = np.zeros((n, 3)) if ambient is None else np.ascontiguousarray(ambient, dtype=float).reshape(n, 3)
        blocks, oriented = self._blocks, self._oriented
        start, pair, side = self._incidence
        with _BLAS.limit(limits=1, user_api="blas"):
            if self.stresslets:
                y = self._solve_fts(x, loads, force, flow)
                self.solves += 1
                self._lap("GMRES, FTS (grand-mobility products, pair blocks, preconditioner)", lap)
                return y[:3 * n].reshape(n, 3), y[3 * n:].reshape(n, 3)
            mobility_loads = self._mobility(x, loads)
            drive = np.zeros(6 * n)
            background_drive(x, self.radius, oriented, blocks, np.ascontiguousarray(mobility_loads[:3 * n].reshape(n, 3)),
                             force, flow, drive)
            rhs = mobility_loads + self._mobility(x, drive)
            rhs[:3 * n] += flow.reshape(-1)
            lap = self._lap("right-hand side (2 RPY products)", lap)
            lu, self_drag, walls = self._lu, self._self_drag, self.surface_walls
            scratch = np.empty(6 * n)
            products = [0]

            def precondition(v):  # P⁻¹ v = (M_self⁻¹ + Δ_near)⁻¹ M_self⁻¹ v
                return lu.solve(self_drag * v)

            def operator(v):  # (I + M∞Δ) P⁻¹ v
                products[0] += 1
                z = precondition(v)
                apply_blocks(blocks, oriented, start, pair, side, z, scratch, self._pair_out)
                if walls is not None:
                    walls.apply(z, scratch)
                return z + self._mobility(x, scratch)

            y = precondition(self._gmres(operator, rhs, rhs.copy(), products, "stokesian (iterative)"))
        self.iterations += products[0]
        self.solves += 1
        self._lap("GMRES (RPY products, pair blocks, preconditioner)", lap)
        return y[:3 * n].reshape(n, 3), y[3 * n:].reshape(n, 3)

    def _solve_fts(self, x: np.ndarray, loads: np.ndarray, force: np.ndarray, flow: np.ndarray) -> np.ndarray:
        """y = [U; Ω] (6N,) of the FTS problem by GMRES on the joint (y, σ) system (module doc)."""
        n = len(self.radius)
        blocks, oriented = self._blocks, self._oriented
        start, pair, side = self._incidence
        mobility_loads, sigma_loads = self._schur(x, loads)
        drive = np.zeros(6 * n)
        background_drive(x, self.radius, oriented, blocks, np.ascontiguousarray(mobility_loads[:3 * n].reshape(n, 3)),
                         force, flow, drive)
        top, strain = self._grand(x, loads + drive, np.zeros((n, 5)))
        top[:3 * n] += flow.reshape(-1)
        scale = np.repeat(self.radius, 5)  # A: the strain rows in velocity units
        rhs = np.concatenate([top, scale * strain.reshape(-1)])
        self_strain = scale * np.repeat(SELF_STRAIN / self.radius**3, 5)  # A D_SS
        lu, self_drag, walls = self._lu, self._self_drag, self.surface_walls
        scratch = np.empty(6 * n)
        products = [0]

        def unknowns(v):  # Q⁻¹ v = (y, σ)
            return lu.solve(self_drag * v[:6 * n]), -v[6 * n:] / self_strain

        def operator(v):
            products[0] += 1
            y, sigma = unknowns(v)
            apply_blocks(blocks, oriented, start, pair, side, y, scratch, self._pair_out)
            if walls is not None:
                walls.apply(y, scratch)
            moved, strain = self._grand(x, scratch, -sigma.reshape(n, 5))
            return np.concatenate([y + moved, scale * strain.reshape(-1)])

        guess = np.concatenate([top, -self_strain * sigma_loads.reshape(-1)])
        solution = self._gmres(operator, rhs, guess, products, "stokesian (iterative, stresslets)")
        self.iterations += products[0]
        return unknowns(solution)[0]

    def _gmres(self, operator, rhs: np.ndarray, guess: np.ndarray, products: list, what: str) -> np.ndarray:
        """scipy's restarted GMRES on ``operator`` (counting its calls in products[0]) to the relative residual
        tol from ``guess``; a SolverError naming ``what`` and the residual reached when it does not get there."""
        A = scipy.sparse.linalg.LinearOperator((len(rhs), len(rhs)), matvec=operator, dtype=float)
        solution, info = scipy.sparse.linalg.gmres(A, rhs, x0=guess, rtol=self.tol, atol=0.0, restart=GMRES_RESTART,
                                                   maxiter=max(1, GMRES_MAX_ITER // GMRES_RESTART))
        if info != 0:
            residual = np.linalg.norm(rhs - operator(solution)) / np.linalg.norm(rhs)
            raise SolverError(f"{what}: GMRES did not reach {self.tol:g} in {products[0]} products "
                              f"(relative residual {residual:.3g})")
        return solution
