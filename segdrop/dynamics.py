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
lagged by one update) and/or Anderson acceleration of the Jacobi map (matrix-free, robust);
convergence is judged by the relative residual ‖s − b + κ⊙U(s)‖ / ‖b‖, never by the change
between iterates; non-convergence raises SolverError.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SolverError
from .kernels import oseen as kernels

ADDED_MASS_COEFFICIENT = 0.5
GRAVITY = np.array([0.0, -1.0, 0.0])


@dataclass(frozen=True)
class Hydrodynamics:
    """What the pair sum needs: radii (N,) in units of L, ν*, Oseen or Stokes."""

    radius: np.ndarray
    nu: float
    oseen: bool


class PairSum:
    """Evaluates U(s) at positions x with preallocated SoA work arrays; counts evaluations."""

    def __init__(self, hydro: Hydrodynamics):
        self.hydro = hydro
        self.workspace = kernels.PairSumWorkspace(hydro.radius, hydro.nu, hydro.oseen)
        self.evaluations = 0

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) induced by slips (N, 3)."""
        self.evaluations += 1
        return self.workspace.velocity(x, slip, out)

    def gauss_seidel(self, x: np.ndarray, slip: np.ndarray, rhs: np.ndarray, kappa: np.ndarray, sweeps: int = 1) -> np.ndarray:
        """`sweeps` in-place-ordered Gauss–Seidel sweeps of s = rhs − κ⊙U(s); returns the new slip (N, 3)."""
        ws = self.workspace
        ws.load(x, slip)
        rhs_soa = np.ascontiguousarray(rhs.T)
        for _ in range(sweeps):
            kernels.gauss_seidel_sweep(ws.x, ws.radius, ws.inv_radius, ws.slip, ws.speed, ws.nu, ws.oseen, rhs_soa, kappa)
            self.evaluations += 1
        return ws.slip.T.copy()


def gravity_slip(settling_speed: np.ndarray) -> np.ndarray:
    """Overdamped slip −U_n* e_y for every particle: (N,) → (N, 3)."""
    return settling_speed[:, None] * GRAVITY[None, :]


def relaxation_time(St: float, diameter: np.ndarray, density: np.ndarray, chi: float) -> np.ndarray:
    """τ_n = St d*² (ρ* + c_M χ): drag relaxation time of each particle, (N,)."""
    return St * diameter**2 * (density + ADDED_MASS_COEFFICIENT * chi)


@dataclass
class SolveReport:
    iterations: int
    residual: float
    method: str


def solve_slip(pair_sum: PairSum, x: np.ndarray, rhs: np.ndarray, kappa: np.ndarray, guess: np.ndarray,
               method: str = "auto", tol: float = 1e-8, max_iter: int = 1000, depth: int = 8) -> tuple[np.ndarray, SolveReport]:
    """Solve s = rhs − κ⊙U(s) at positions x. rhs, guess: (N, 3); kappa: (N,). Returns (s, report).

    ``auto`` starts with Gauss–Seidel and hands over to Anderson when the residual falls by less
    than a factor 0.8 per sweep over the last 5 sweeps (or grows). Raises SolverError when the
    residual does not reach ``tol`` within ``max_iter`` iterations or stalls (ill-posed system).
    """
    scale = max(math.sqrt(kernels.serial_dot(rhs, rhs)), 1e-300)
    slip = np.array(guess, dtype=float, copy=True)
    work = np.empty_like(slip)
    kappa_col = np.ascontiguousarray(kappa, dtype=float)[:, None]

    def residual_of(s):
        pair_sum(x, s, work)
        res = s - rhs + kappa_col * work
        return res, math.sqrt(kernels.serial_dot(res, res)) / scale

    res, rel = residual_of(slip)
    if not math.isfinite(rel):
        raise SolverError("fluid solve: non-finite residual at the initial guess")
    if rel <= tol:
        # the warm start already satisfies tol: still take the free Jacobi update (U(guess) is
        # computed), so that slowly drifting right-hand sides are tracked rather than frozen
        return slip - res, SolveReport(0, rel, "none")
    iterations = 0
    history = [rel]
    if method in ("auto", "gauss_seidel"):
        kappa_flat = kappa_col.ravel()
        while iterations < max_iter:
            slip = pair_sum.gauss_seidel(x, slip, rhs, kappa_flat)
            iterations += 1
            res, rel = residual_of(slip)
            history.append(rel)
            if not math.isfinite(rel):
                raise SolverError(f"fluid solve: Gauss-Seidel diverged to a non-finite residual after {iterations} sweeps")
            if rel <= tol:
                return slip, SolveReport(iterations, rel, "gauss_seidel")
            stalled = len(history) > 5 and history[-1] > 0.8 ** 5 * history[-6]
            if stalled and method == "auto":
                break
            if method == "gauss_seidel" and len(history) > 20 and history[-1] > history[-21]:
                raise SolverError(f"fluid solve: Gauss-Seidel diverges (residual {rel:.3g} after {iterations} sweeps); "
                                  "use solver: anderson")
        else:
            raise SolverError(f"fluid solve: Gauss-Seidel did not reach tol={tol:g} in {max_iter} sweeps "
                              f"(residual {rel:.3g}); use solver: anderson or raise solver_max_iter")
    slip, report = _anderson(residual_of, slip, res, rel, tol, max_iter - iterations, depth)
    report.iterations += iterations
    if method == "auto" and iterations:
        report.method = "gauss_seidel+anderson"
    return slip, report


def _anderson(residual_of, slip, res, rel, tol, max_iter, depth) -> tuple[np.ndarray, SolveReport]:
    """Anderson acceleration (type II, mixing 1) of the Jacobi map g(s) = s − res(s)."""
    g = slip - res
    f_hist: list[np.ndarray] = []
    g_hist: list[np.ndarray] = []
    best = rel
    since_best = 0
    for iteration in range(1, max_iter + 1):
        if f_hist:
            df = [(-res) - f for f in f_hist]  # f_k − f_i with f = −res (f = g(s) − s)
            dg = [g - gi for gi in g_hist]
            m = len(df)
            gram = np.empty((m, m))
            rhs = np.empty(m)
            for a in range(m):
                rhs[a] = kernels.serial_dot(df[a], -res)
                for b in range(a, m):
                    gram[a, b] = gram[b, a] = kernels.serial_dot(df[a], df[b])
            gram[np.diag_indices(m)] *= 1.0 + 1e-12
            try:
                gamma = np.linalg.solve(gram, rhs)
            except np.linalg.LinAlgError:
                gamma = np.zeros(m)
                f_hist.clear()
                g_hist.clear()
            new_slip = g - sum(c * d for c, d in zip(gamma, dg)) if m else g
        else:
            new_slip = g
        f_hist.append(-res)
        g_hist.append(g)
        if len(f_hist) > depth:
            f_hist.pop(0)
            g_hist.pop(0)
        slip = np.ascontiguousarray(new_slip)
        res, rel = residual_of(slip)
        if not math.isfinite(rel):
            raise SolverError(f"fluid solve: Anderson diverged to a non-finite residual after {iteration} iterations")
        if rel <= tol:
            return slip, SolveReport(iteration, rel, "anderson")
        g = slip - res
        if rel < 0.5 * best:
            best = rel
            since_best = 0
        else:
            since_best += 1
        if since_best > 4 * depth + 10:
            raise SolverError(f"fluid solve: Anderson stalled at residual {rel:.3g} after {iteration} iterations; "
                              "the implicit system (I + W) is likely ill-posed at this concentration")
    raise SolverError(f"fluid solve: Anderson did not reach tol={tol:g} in {max_iter} iterations (residual {rel:.3g})")


def phi1(z: np.ndarray) -> np.ndarray:
    """(1 − e^{−z})/z for z ≥ 0 (→ 1 at 0), without cancellation. (N,) → (N,)."""
    z = np.asarray(z, dtype=float)
    out = np.ones_like(z)
    positive = z > 0
    out[positive] = -np.expm1(-z[positive]) / z[positive]
    return out
