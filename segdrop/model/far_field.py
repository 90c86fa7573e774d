"""Right-hand sides and the implicit fluid solve (SPEC §4–5). No I/O, no time stepping.

Overdamped (St → 0): force balance gives the slip s_n = −U_n* e_y (+ contact force / d_n* once
contacts exist), the fluid velocity u_i = Σ_{j≠i} u^(j)(x_i; s_j) is an explicit pair sum, and
v = u + s. No inner iteration.

Inertial (thesis eq. 3.3 with drag, added mass c_M = 1/2 and reduced gravity), per particle::

    τ_n dv/dt = (u − v) + f_n,   τ_n = St d*² (ρ* + c_M χ),
    f_n = −U_n* e_y + St c_M χ d*² Du/Dt (+ contact force / d*)

Backward Euler on the drag over a step h makes the new slip s' = v' − u' satisfy

    s' = b − κ ⊙ U(s'),   b = (h f + τ v)/(h + τ),   κ = τ/(h + τ),

where U(s) is the Oseen pair sum driven by the slips s (so u' = U(s')). For h ≪ τ this is the
thesis's implicit system (3.2), u = W(v − u), with κ → 1; for h ≫ τ (the thesis regime) κ → 0,
the system becomes well conditioned and s' → f: the overdamped limit, reached smoothly and
stably for any h/τ (L-stable). `solve_slip` solves it by Gauss–Seidel (the thesis's method, Re
lagged by one update) and/or matrix-free Newton–Krylov (GMRES; or Anderson acceleration);
convergence is judged by the relative residual ‖s − b + κ⊙U(s)‖ / ‖b‖, never by the change
between iterates; non-convergence raises SolverError.

What convects each Oseenlet (``case.oseen_velocity``, SPEC §4) is one seam, `FluidVelocity`, that
both dynamics call: ``slip`` is the explicit pair sum U(x; s); ``particle`` evaluates U(x; s, c) with
c = u + s the particles' own velocities, a fixed point converged per evaluation (Anderson-accelerated,
warm-started from the last converged c, judged by the residual ‖c − s − U(x; s, c)‖ / ‖s‖).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from ..kernels import tree
from ..kernels.direct import PRECISION_OF, PairSumWorkspace, serial_dot
from ..kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP, STOKES
from .slip_solve import SolveReport, anderson, solve_slip

ADDED_MASS_COEFFICIENT = 0.5
GRAVITY = np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True)
class Hydrodynamics:
    """What the pair sum needs: radii (N,) in units of L, ν*, Oseen or Stokes, and what convects each
    Oseenlet: ``slip`` (eq. 3.1) or ``particle`` (the particle's own velocity; full Oseen tensor)."""

    radius: np.ndarray
    nu: float
    oseen: bool
    convection: str = "slip"

    @property
    def particle_convected(self) -> bool:
        return self.oseen and self.convection == "particle"


TREE_CROSSOVER = 20_000  # `pair_sum: auto` sums with the treecode from this many particles: where it beats the
# direct sum at the default tree_tol = 1e-5 for one kind and for σ = 0.4 (`segdrop bench tree`, docs/performance.md)
TREE_CHECK_TARGETS = 64  # particles at which every treecode evaluation is checked against the direct sum
TREE_CHECK_FACTOR = 100.0  # a sampled error above this × tree_tol stops the run (SolverError)


def resolve_summation(pair_sum: str, n: int) -> str:
    """``auto`` → ``tree`` from TREE_CROSSOVER particles on, else ``direct``; others unchanged."""
    if pair_sum != "auto":
        return pair_sum
    return "tree" if n >= TREE_CROSSOVER else "direct"


MIXED_SOLVER_TOL_FLOOR = 1e-6  # `precision: mixed` rounds each evaluation to ~1e-7 relative: residuals judged above it


class DirectSummation:
    """The O(N²) sums of `kernels.direct` (exact; thread-count independent), one workspace per field.

    ``precision``: ``double``, or ``mixed`` — float32 pair terms with float64 totals (~1e-7 relative)
    for every field's velocity (slip-Oseen, Stokes and particle-convected: measured 1.6e-7 to 3.1e-7
    relative RMS on compact clouds, 1.3-2.1x faster, tests/kernels/test_mixed_precision.py); the spin at extra
    targets stays double."""

    name = "direct"

    def __init__(self, hydro: Hydrodynamics, precision: str = "double"):
        if precision not in PRECISION_OF:
            raise ValueError(f"precision must be double or mixed, not {precision!r}")
        self.hydro = hydro
        self.precision = precision
        fields = [STOKES] + ([OSEEN_SLIP] if hydro.oseen else []) + ([OSEEN_PARTICLE] if hydro.particle_convected else [])
        self.workspaces = {field: PairSumWorkspace(hydro.radius, hydro.nu, field, PRECISION_OF[precision])
                           for field in fields}
        self._double = {}  # float64 workspaces for the spin (the same objects when the sums are double)

    def take_error(self) -> float:
        return 0.0

    def velocity(self, kernel: int, x, slip, convection, out):
        return self.workspaces[kernel].velocity(x, slip, convection, out)

    def velocity_and_vorticity(self, kernel: int, x, slip, targets, out):
        """(u (N, 3), ω (M, 3) at targets): one pass for the slip-Oseen and Stokes fields."""
        return self.workspaces[kernel].velocity_and_vorticity(x, slip, targets, out=out)

    def vorticity_at(self, kernel: int, targets, x, slip, convection):
        workspace = self.workspaces[kernel]
        if workspace.precision != "float64":
            if kernel not in self._double:
                self._double[kernel] = PairSumWorkspace(self.hydro.radius, self.hydro.nu, kernel)
            workspace = self._double[kernel]
        return workspace.vorticity_at(targets, x, slip, convection)


class TreeSummation:
    """The barycentric Lagrange treecode (`kernels.tree`) at relative RMS error ``tree_tol``.

    Every evaluation is checked: the direct sum at TREE_CHECK_TARGETS fixed particles gives the
    sampled relative RMS error (``last_error``, ``max_error``); above TREE_CHECK_FACTOR × tree_tol
    the run stops with SolverError instead of continuing on a wrong field.
    """

    name = "tree"

    def __init__(self, hydro: Hydrodynamics, tree_tol: float, float32: bool = True):
        self.hydro = hydro
        self.tree_tol = tree_tol
        self.codes = {kernel: tree.Treecode.for_tolerance(hydro.radius, hydro.nu, kernel, tree_tol)
                      for kernel in (STOKES, OSEEN_SLIP, OSEEN_PARTICLE)}
        for code in self.codes.values():  # float32 terms where the tolerance allows them, unless refused
            code.single = code.single and float32
        n = hydro.radius.shape[0]
        self.check = np.random.default_rng(n).choice(n, size=min(n, TREE_CHECK_TARGETS), replace=False)
        self.last_error = 0.0
        self.max_error = 0.0
        self.interval_error = 0.0  # largest sampled error since the last `take_error`

    def take_error(self) -> float:
        """The largest sampled error since the previous call (a frame interval's diagnostic)."""
        error, self.interval_error = self.interval_error, 0.0
        return error

    def velocity(self, kernel: int, x, slip, convection, out):
        u = self.codes[kernel].velocity(x, slip, convection, out)
        exact = tree.exact_velocity_at(self.check, x, self.hydro.radius, slip, convection, self.hydro.nu, kernel)
        error = float(np.sqrt(np.sum((u[self.check] - exact) ** 2) / max(np.sum(exact**2), 1e-300)))
        self.last_error = error
        self.max_error = max(self.max_error, error)
        self.interval_error = max(self.interval_error, error)
        if not error <= TREE_CHECK_FACTOR * self.tree_tol:
            raise SolverError(f"treecode: sampled relative error {error:.3g} at {self.check.size} particles exceeds "
                              f"{TREE_CHECK_FACTOR:g} x numerics.tree_tol={self.tree_tol:g}; use numerics.pair_sum: direct")
        return u

    def vorticity_at(self, kernel: int, targets, x, slip, convection):
        return self.codes[kernel].vorticity_at(targets, x, slip, convection)


class PairSum:
    """Evaluates U(s) at positions x; counts evaluations and their wall time.

    *What* is summed (Stokes, slip-convected or particle-convected Oseen) is chosen per evaluation
    here; *how* it is summed is the ``summation`` object (`DirectSummation` or `TreeSummation`).

    ``precision`` (direct sums: double or mixed) and ``differentiated`` (every sum in double, the
    treecode's float32 terms off: the caller takes finite differences of U) set the arithmetic.

    Oseen → Stokes skip: the Oseen exponent X = (S + r̂·s) r/(2ν) of every pair is at most
    X_max = S_max D/ν (D the cloud's bounding-box diagonal), and the Oseen field differs from the
    Stokes field by a relative O(X). When X_max ≤ ``oseen_skip_tol`` the cheaper Stokes kernel is
    used for that evaluation (counted in ``stokes_skips``); 0 disables the skip.
    """

    def __init__(self, hydro: Hydrodynamics, oseen_skip_tol: float = 0.0, summation: str = "direct",
                 tree_tol: float = 1e-5, precision: str = "double", differentiated: bool = False):
        self.hydro = hydro
        if differentiated:
            # the caller differentiates U(s) by finite differences (Newton–Krylov's products, step
            # 1.5e-8 relative): float32 rounding (1e-7) would swamp them, so every sum is double
            precision = "double"
        if summation == "tree":
            self.summation = TreeSummation(hydro, tree_tol, float32=not differentiated)
            self.gauss_seidel = None  # Gauss–Seidel sweeps are sequential direct sums: the solver uses Krylov
        elif summation == "direct":
            self.summation = DirectSummation(hydro, precision)
        else:
            raise ValueError(f"summation must be direct or tree, not {summation!r}")
        self.oseen_skip_tol = oseen_skip_tol
        self._sweep_workspace = None  # Gauss–Seidel buffers, made on first use
        self.evaluations = 0
        self.stokes_skips = 0
        self.seconds = 0.0  # wall time spent in pair sums (cost accounting)

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None,
                 convection: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) induced by slips (N, 3); ``convection`` (N, 3) is the
        velocity that convects each Oseenlet (required for the particle variant, ignored otherwise)."""
        self.evaluations += 1
        started = time.perf_counter()
        try:
            kernel = self._kernel(x, slip, convection)
            return self.summation.velocity(kernel, x, slip, convection, out)
        finally:
            self.seconds += time.perf_counter() - started

    def take_error(self) -> float:
        """The treecode's largest sampled relative error since the previous call (0 for direct sums)."""
        return self.summation.take_error()

    def _kernel(self, x, slip, convection) -> int:
        """Which field this evaluation sums (`kernels.fields`: STOKES, OSEEN_SLIP, OSEEN_PARTICLE)."""
        if not self.hydro.oseen:
            return STOKES
        convected = self.hydro.particle_convected
        if convected and convection is None:
            raise ValueError("the particle-convected pair sum needs the convection velocities")
        if self.oseen_skip_tol > 0.0 and len(x) > 1:
            extent = float(np.sqrt(np.sum((x.max(axis=0) - x.min(axis=0)) ** 2)))
            drive = convection if convected else slip
            speed = float(np.sqrt(np.max(np.sum(drive**2, axis=1))))
            if speed * extent / self.hydro.nu <= self.oseen_skip_tol:
                self.stokes_skips += 1
                return STOKES
        return OSEEN_PARTICLE if convected else OSEEN_SLIP

    def velocity_and_vorticity(self, x: np.ndarray, slip: np.ndarray, targets: np.ndarray,
                               out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(`__call__`, `vorticity_at` targets) of the slip field; the direct sum makes both in one pass
        over the sources (counted as one evaluation), other summations and the Oseen → Stokes skip
        make them separately, so the result is always that of the two calls."""
        kernel = self._kernel(x, slip, None)
        full = STOKES if not self.hydro.oseen else OSEEN_SLIP
        if not isinstance(self.summation, DirectSummation) or kernel != full:
            return self(x, slip, out), self.vorticity_at(targets, x, slip)
        self.evaluations += 1
        started = time.perf_counter()
        try:
            return self.summation.velocity_and_vorticity(kernel, x, slip, targets, out)
        finally:
            self.seconds += time.perf_counter() - started

    def vorticity_at(self, targets: np.ndarray, x: np.ndarray, slip: np.ndarray,
                     convection: np.ndarray | None = None) -> np.ndarray:
        """ω (M, 3) at the particles targets (M,) from all others (no Oseen → Stokes skip)."""
        hydro = self.hydro
        kernel = STOKES if not hydro.oseen else (OSEEN_PARTICLE if hydro.particle_convected
                                                      else OSEEN_SLIP)
        return self.summation.vorticity_at(kernel, targets, x, slip, convection)

    @property
    def linear(self) -> bool:
        """Whether U(s) is linear in s (Stokes); the Oseen fields depend on |s| through Re."""
        return not self.hydro.oseen

    def gauss_seidel(self, x: np.ndarray, slip: np.ndarray, rhs: np.ndarray, kappa: np.ndarray, sweeps: int = 1) -> np.ndarray:
        """`sweeps` in-place-ordered Gauss–Seidel sweeps of s = rhs − κ⊙U(s); returns the new slip (N, 3)."""
        if self.hydro.particle_convected:
            raise ValueError("Gauss-Seidel sweeps exist for the slip-convected kernel only")
        if self._sweep_workspace is None:
            self._sweep_workspace = PairSumWorkspace(self.hydro.radius, self.hydro.nu,
                                                     OSEEN_SLIP if self.hydro.oseen else STOKES)
        self.evaluations += sweeps
        return self._sweep_workspace.gauss_seidel(x, slip, rhs, kappa, sweeps)


class _FixedConvection:
    """U(s) = U(x; s, c) with the convection velocities c held: linear in s (no Gauss–Seidel kernel) — affine
    while a walls' layer holds its walls (`model.wall_clock`: their flow does not respond to s then)."""

    gauss_seidel = None

    @property
    def linear(self) -> bool:
        return not getattr(self.pair_sum, "holds_walls", False)

    def __init__(self, pair_sum: PairSum, convection: np.ndarray):
        self.pair_sum = pair_sum
        self.convection = convection

    def __call__(self, x, slip, out=None):
        return self.pair_sum(x, slip, out, convection=self.convection)

    def preconditioner(self, x, kappa):
        make = getattr(self.pair_sum, "preconditioner", None)
        return None if make is None else make(x, kappa)


class PairSumLayerBase:
    """A layer over a far-field pair sum with the pair sum's interface (the walls, `model.boundaries`; the near
    field, `model.stokesian.layer`): it keeps the far sum as ``far`` and shares its counters, which the stepping
    reads and restores on resume, its summation, linearity and error sample. A subclass gives ``__call__``."""

    gauss_seidel = None  # a layer's coupling is not split per particle: the slip solve uses Newton–Krylov

    def __init__(self, far: "PairSum"):
        self.far = far
        self.hydro = far.hydro
        self.summation = far.summation

    @property
    def evaluations(self) -> int:
        return self.far.evaluations

    @evaluations.setter
    def evaluations(self, value: int) -> None:
        self.far.evaluations = value

    @property
    def seconds(self) -> float:
        return self.far.seconds

    @seconds.setter
    def seconds(self, value: float) -> None:
        self.far.seconds = value

    @property
    def linear(self) -> bool:
        return self.far.linear

    def take_error(self) -> float:
        return self.far.take_error()


class Clock:
    """The time (t*) of the evaluation the integrator is about to make: the integrator sets ``t``, a layer that
    keeps time (the multi-rate far field, `model.multirate`) reads it; other pair sums ignore it."""

    def __init__(self):
        self.t = 0.0


class ConvectionPredictor:
    """The particle velocities c at new positions, predicted from the run's own last converged
    evaluations (x_j, c_j), j = 1..m (m ≤ ``depth``, newest last): c ≈ c_m + Σ_j γ_j (c_j − c_m) with γ the
    least-squares coefficients of x − x_m in the span of the x_j − x_m — a multi-secant (first-order
    Taylor) model of c(x) along the trajectory, which the integrator's stages sample densely. It needs no
    knowledge of the stage pattern (RK4, Heun, dp45, contact sub-steps alike); |γ| is capped at
    GAMMA_MAX so that a configuration far from the history falls back towards c_m. Deterministic
    (serial dots), and part of the run's state.
    """

    GAMMA_MAX = 4.0

    def __init__(self, depth: int = 3):
        self.depth = depth
        self.positions: list[np.ndarray] = []
        self.velocities: list[np.ndarray] = []

    def predict(self, x: np.ndarray) -> np.ndarray | None:
        """The predicted c (N, 3) at positions x (N, 3), or None before the first evaluation."""
        if not self.positions:
            return None
        x_m, c_m = self.positions[-1], self.velocities[-1]
        m = len(self.positions) - 1
        if m == 0 or x_m.shape != x.shape:
            return c_m.copy()
        dx = [x_j - x_m for x_j in self.positions[:-1]]
        target = x - x_m
        gram = np.empty((m, m))
        rhs = np.empty(m)
        for a in range(m):
            rhs[a] = serial_dot(dx[a], target)
            for b in range(a, m):
                gram[a, b] = gram[b, a] = serial_dot(dx[a], dx[b])
        scale = max(float(np.max(np.diag(gram))), 1e-300)
        gram[np.diag_indices(m)] += 1e-10 * scale  # the history points are nearly collinear at times
        try:
            gamma = np.linalg.solve(gram, rhs)
        except np.linalg.LinAlgError:
            return c_m.copy()
        gamma = np.clip(gamma, -self.GAMMA_MAX, self.GAMMA_MAX)
        predicted = c_m.copy()
        for g, c_j in zip(gamma, self.velocities[:-1]):
            predicted += g * (c_j - c_m)
        return predicted

    def record(self, x: np.ndarray, c: np.ndarray) -> None:
        self.positions.append(np.array(x, dtype=float))
        self.velocities.append(np.array(c, dtype=float))
        if len(self.positions) > self.depth:
            self.positions.pop(0)
            self.velocities.pop(0)

    def state(self) -> dict[str, np.ndarray]:
        if not self.positions:
            return {}
        return {"predictor_positions": np.stack(self.positions), "predictor_velocities": np.stack(self.velocities)}

    def restore(self, state) -> None:
        if "predictor_positions" in state:
            self.positions = [np.array(p, dtype=float) for p in state["predictor_positions"]]
            self.velocities = [np.array(v, dtype=float) for v in state["predictor_velocities"]]


INNER_FORCING = 0.1  # inertial particle convection: the slip solve's tolerance per outer residual ...
INNER_TOL_MAX = 1e-3  # ... and its loosest value (docs/performance.md, "Particle convection")


class FluidVelocity:
    """The fluid velocity at the particles for given slips — the one call both dynamics make.

    ``slip`` convection: u = U(x; s), one pair sum. ``particle`` convection: u = U(x; s, c) where the
    Oseenlets are convected by the particles' own velocities c = u + s, so each call converges that
    fixed point: Anderson acceleration of c ← s + U(x; s, c), until ‖c − s − U(x; s, c)‖ ≤ tol ‖s‖;
    SolverError otherwise. It starts from c predicted by `ConvectionPredictor` from the run's last
    converged evaluations (the first call from s), which leaves the fixed point a fraction of the
    iterations a start from the last c needs. The history is part of the run's state
    (`state`/`restore`), so a resumed run is bitwise identical.
    """

    def __init__(self, pair_sum: PairSum, tol: float = 1e-10, max_iter: int = 200, depth: int = 8):
        self.pair_sum = pair_sum
        self.hydro = pair_sum.hydro
        self.convected = pair_sum.hydro.particle_convected
        self.clock = getattr(pair_sum, "clock", None) or Clock()  # shared with a layer that keeps time
        self.tol = tol
        self.max_iter = max_iter
        self.depth = depth
        self.convection: np.ndarray | None = None  # last converged particle velocities (N, 3)
        self.predictor = ConvectionPredictor()
        self.iterations = 0  # fixed-point iterations, total
        self._solved: tuple | None = None  # (x, s, u) of the last inertial slip solve

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at positions x (N, 3) for slips (N, 3)."""
        if not self.convected:
            return self.pair_sum(x, slip, out)
        solved = self._solved
        if solved is not None and np.array_equal(solved[0], x) and np.array_equal(solved[1], slip):
            # the inertial step asks for the velocity at the slips it has just solved for: the solve's own
            # U(x; s, c) at its accepted c, which already meets the convection tolerance. Iterating the fixed
            # point again from there stalled Pignatel's micro cloud (seed 2: Anderson at 1.5e-4, docs/numerics.md)
            u = solved[2].copy()
            if out is None:
                return u
            out[...] = u
            return out
        guess = self.predictor.predict(x)
        if guess is None:
            guess = slip if self.convection is None else self.convection
        work = np.empty_like(slip)
        scale = max(math.sqrt(serial_dot(slip, slip)), 1e-300)
        if getattr(getattr(self.pair_sum, "summation", None), "name", "") == "tree":
            # the treecode clusters its sources in (position, convection): its structure follows c, so the map
            # c ↦ s + U(x; s, c) is smooth only between re-clusterings, to the tree's tolerance relative to the
            # velocity. The residual is judged against the velocity then (tol ≥ tree_tol, Scene.solver_tol):
            # measured against ‖s‖, Pignatel's macro cloud (|c| ≈ 200 |s|, tree_tol 1e-3) stalled at 1.5e-3.
            scale = max(scale, math.sqrt(serial_dot(guess, guess)))

        def residual_of(c):
            self.pair_sum(x, slip, work, convection=c)
            res = c - slip - work
            return res, math.sqrt(serial_dot(res, res)) / scale

        convection = np.ascontiguousarray(guess, dtype=float)
        res, rel = residual_of(convection)
        if rel > self.tol:
            try:
                convection, report = anderson(residual_of, convection, res, rel, self.tol, self.max_iter, self.depth)
            except SolverError as exc:
                raise SolverError(f"particle convection: {exc}") from None
            self.iterations += report.iterations
        u = work.copy()  # U(x; s, c) at the accepted c: the velocity that goes with it
        self.convection = u + slip
        self.predictor.record(x, self.convection)
        if out is None:
            return u
        out[...] = u
        return out

    def velocity_and_vorticity(self, x: np.ndarray, slip: np.ndarray, targets: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
        """(u (N, 3) as `__call__`, ω (M, 3) at targets as `vorticity_at` after it): one pass over the
        sources where the pair sum can (slip convection, direct sum)."""
        if self.convected:
            u = self(x, slip)
            return u, self.vorticity_at(targets, x, slip)
        return self.pair_sum.velocity_and_vorticity(x, slip, targets)

    def vorticity_at(self, targets: np.ndarray, x: np.ndarray, slip: np.ndarray) -> np.ndarray:
        """ω (M, 3) at the particles targets (M,), with the convection of the last evaluation."""
        convection = None
        if self.convected:
            convection = slip if self.convection is None else self.convection
        return self.pair_sum.vorticity_at(targets, x, slip, convection)

    def added_mass_velocity(self, x: np.ndarray, slip: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The fluid velocity (N, 3) the added-mass term follows at (x, s): u itself (the velocity just
        evaluated there) for the far-field models; what the top layer says where it says otherwise (Stokesian
        dynamics: the resistance problem's ambient flow, `StokesianPairSum.added_mass_velocity`)."""
        separate = getattr(self.pair_sum, "added_mass_velocity", None)
        if separate is None:
            return u
        return separate(x, slip, self.convection if self.convected else None)

    def solve_slip(self, x: np.ndarray, rhs: np.ndarray, kappa: np.ndarray, guess: np.ndarray, method: str = "auto",
                   tol: float = 1e-8, max_iter: int = 1000, depth: int = 8) -> tuple[np.ndarray, "SolveReport"]:
        """The inertial slip system s = rhs − κ⊙u(s) (see `solve_slip`). Particle convection: the
        system is linear in s for held c, so the outer map is g(c) = s(c) + U(x; s(c), c) with s(c) the
        GMRES solve at fixed c, converged to ‖g(c) − c‖ ≤ ``self.tol`` ‖g(c)‖ from c predicted by
        `ConvectionPredictor`, by Anderson acceleration like the overdamped fixed point. s(c) is solved
        to INNER_FORCING × the last outer residual (within [tol, INNER_TOL_MAX]) while c is far off, and
        to ``tol`` at the accepted c. Plain iteration c ← g(c) diverges where the map expands (N0 = 3000,
        β = 0.5, Re_d = 10: relative change 0.44 after 1000 updates at the second step,
        docs/performance.md); Anderson's least-squares mixing is GMRES on the linearised map and
        converges there."""
        if not self.convected:  # a layer with its own coupled solve (the walls on their own clock) gives it
            solver = getattr(self.pair_sum, "solve_slip", None)
            if solver is not None:
                return solver(x, rhs, kappa, guess, method, tol, max_iter, depth)
            return solve_slip(self.pair_sum, x, rhs, kappa, guess, method, tol, max_iter, depth)
        predicted = self.predictor.predict(x)
        if predicted is None:
            predicted = guess if self.convection is None else self.convection
        # what the last g(c) computed: its s and g(c) belong to the c that Anderson returns
        last = {"slip": guess, "updated": None, "products": 0, "residual": 0.0, "inner_tol": None, "rel": None}

        def residual_of(c, inner_tol=None):
            # inexact inner solves while c is far from converged: GMRES to INNER_FORCING × the outer
            # residual, never looser than INNER_TOL_MAX nor tighter than tol (Eisenstat–Walker style)
            if inner_tol is None:
                inner_tol = tol if last["rel"] is None else \
                    min(max(tol, INNER_FORCING * last["rel"]), INNER_TOL_MAX)
            slip, report = solve_slip(_FixedConvection(self.pair_sum, c), x, rhs, kappa, last["slip"],
                                      "newton_krylov", inner_tol, max_iter, depth)
            velocity = self.pair_sum(x, slip, convection=c)
            updated = velocity + slip
            res = c - updated
            rel = math.sqrt(serial_dot(res, res)) / max(math.sqrt(serial_dot(updated, updated)), 1e-300)
            last.update(slip=slip, updated=updated, velocity=velocity, products=last["products"] + report.iterations + 1,
                        residual=report.residual, inner_tol=inner_tol, rel=rel)
            return res, rel

        convection = np.ascontiguousarray(predicted, dtype=float)
        res, rel = residual_of(convection, tol)
        if rel > self.tol:
            try:
                convection, _ = anderson(residual_of, convection, res, rel, self.tol, self.max_iter, self.depth)
            except SolverError as exc:
                raise SolverError(f"particle convection, inertial: {exc}") from None
            if last["inner_tol"] > tol:  # the accepted c's slip to the slip solver's own tolerance
                residual_of(convection, tol)
        self.convection = last["updated"]
        self.predictor.record(x, self.convection)
        self._solved = (np.array(x, dtype=float), last["slip"].copy(), last["velocity"].copy())
        return last["slip"], SolveReport(last["products"], last["residual"], "newton_krylov+convection")

    def state(self) -> dict[str, np.ndarray]:
        """What a resumed run needs to continue bit for bit."""
        if not self.convected or self.convection is None:
            return {}
        return {"convection": self.convection.copy(), **self.predictor.state()}

    def restore(self, state) -> None:
        if self.convected and "convection" in state:
            self.convection = np.array(state["convection"], dtype=float)
            self.predictor.restore(state)


def gravity_slip(settling_speed: np.ndarray) -> np.ndarray:
    """Overdamped slip −U_n* e_y for every particle: (N,) → (N, 3)."""
    return settling_speed[:, None] * GRAVITY[None, :]


def relaxation_time(St: float, diameter: np.ndarray, density: np.ndarray, chi: float) -> np.ndarray:
    """τ_n = St d*² (ρ* + c_M χ): drag relaxation time of each particle, (N,)."""
    return St * diameter**2 * (density + ADDED_MASS_COEFFICIENT * chi)


def phi1(z: np.ndarray) -> np.ndarray:
    """(1 − e^{−z})/z for z ≥ 0 (→ 1 at 0), without cancellation. (N,) → (N,)."""
    z = np.asarray(z, dtype=float)
    out = np.ones_like(z)
    positive = z > 0
    out[positive] = -np.expm1(-z[positive]) / z[positive]
    return out
