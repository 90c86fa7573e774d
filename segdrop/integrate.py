"""Time stepping: initial state → frames handed to a writer callback. No I/O here.

Overdamped (default for St below ``numerics.st_threshold``): dx/dt = v(x) = U(x; s) + s with the
force-balance slip s; explicit Runge–Kutta — ``rk4`` (classical, order 4, fixed step),
``heun`` (order 2), ``euler`` (order 1) or ``dp45`` (Dormand–Prince 5(4), adaptive, FSAL, error
per step ≤ ``tol`` in units of L, PI-free standard controller). Fixed steps are shrunk
uniformly so that every frame time is hit exactly (no interpolation of output).

Inertial: the "exponential midpoint" scheme, per step h (see `dynamics` for the slip system)::

    x_m = x + (h/2) v                                   predictor to the midpoint
    s'  solves s' = b − κ⊙U(x_m; s'),  v' = U(x_m; s') + s'    backward-Euler drag (L-stable)
    x'  = x + h [ v' + (v − v') φ1(h/τ) ],  φ1(z) = (1 − e^{−z})/z

For h ≫ τ (the thesis regime) v' → the overdamped velocity at x_m and the position update is the
explicit midpoint rule (order 2); for h ≪ τ it is the trapezoidal rule in x with first-order
backward Euler in v. A particle starting from rest travels h v'(1 − φ1(h/τ)), the exact lag of a
relaxation toward v'. The fluid acceleration in the added-mass term is the lagged difference of u
along the particle over the previous step. Stable for any h/τ.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .config import Case, Numerics
from .dynamics import (ADDED_MASS_COEFFICIENT, Hydrodynamics, PairSum, gravity_slip, phi1, relaxation_time,
                       solve_slip)
from .errors import SegdropError
from .kernels.geometry import nearest_gap
from .params import DerivedParams, derive
from .population import Population, initial_state

# Butcher tableaux (c, A, b, b_embedded)
_TABLEAUX = {
    "euler": ([0.0], [[]], [1.0], None),
    "heun": ([0.0, 1.0], [[], [1.0]], [0.5, 0.5], None),
    "rk4": ([0.0, 0.5, 0.5, 1.0], [[], [0.5], [0.0, 0.5], [0.0, 0.0, 1.0]], [1 / 6, 1 / 3, 1 / 3, 1 / 6], None),
    "dp45": (
        [0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0],
        [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
         [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
         [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
         [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]],
        [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0],
        [5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40],
    ),
}
INTEGRATOR_ORDER = {"euler": 1, "heun": 2, "rk4": 4, "dp45": 5}

DIAGNOSTICS = {
    "steps": "time steps taken since t* = 0",
    "rejected_steps": "rejected adaptive steps since t* = 0",
    "kernel_evaluations": "O(N^2) pair-sum evaluations since t* = 0",
    "solver_iterations": "implicit fluid-solve iterations in the last frame interval",
    "solver_residual": "largest relative residual of the fluid solve in the last frame interval",
    "min_gap": "smallest surface gap between two particles / d_bar (negative: overlap)",
}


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
    def hydrodynamics(self) -> Hydrodynamics:
        return Hydrodynamics(radius=0.5 * self.case.eps * self.population.diameter, nu=self.params.nu,
                             oseen=self.case.interaction == "oseen")


def resolve_dynamics(case: Case, numerics: Numerics, St: float) -> str:
    """``auto`` → overdamped when St < numerics.st_threshold, else inertial."""
    if case.dynamics != "auto":
        return case.dynamics
    return "overdamped" if St < numerics.st_threshold else "inertial"


@dataclass
class Frame:
    """One output frame: time, positions (N, 3), velocities (N, 3), diagnostics."""

    t: float
    x: np.ndarray
    v: np.ndarray
    diagnostics: dict[str, float] = field(default_factory=dict)


FrameSink = Callable[[Frame], None]


class _Counters:
    def __init__(self):
        self.steps = 0
        self.rejected = 0
        self.solver_iterations = 0
        self.solver_residual = 0.0


def integrate(scene: Scene, on_frame: FrameSink, frame_times: np.ndarray | None = None) -> dict[str, float]:
    """Run the scene from t* = 0 through every frame time, calling on_frame at each. Returns totals."""
    times = scene.numerics.frame_times() if frame_times is None else np.asarray(frame_times, dtype=float)
    hydro = scene.hydrodynamics
    pair_sum = PairSum(hydro)
    counters = _Counters()
    d_bar_gap = np.empty(scene.population.size)
    started = time.perf_counter()

    def emit(t, x, v):
        if scene.population.size > 1:
            nearest_gap(x, hydro.radius, d_bar_gap)
            gap = float(d_bar_gap.min()) / scene.case.eps
        else:
            gap = math.inf
        diagnostics = {"steps": counters.steps, "rejected_steps": counters.rejected,
                       "kernel_evaluations": pair_sum.evaluations, "solver_iterations": counters.solver_iterations,
                       "solver_residual": counters.solver_residual, "min_gap": gap}
        counters.solver_iterations = 0
        counters.solver_residual = 0.0
        on_frame(Frame(t=float(t), x=x.copy(), v=v.copy(), diagnostics=diagnostics))

    if scene.dynamics == "overdamped":
        _run_overdamped(scene, pair_sum, counters, times, emit)
    else:
        _run_inertial(scene, pair_sum, counters, times, emit)
    return {"wall_time": time.perf_counter() - started, "steps": counters.steps,
            "kernel_evaluations": pair_sum.evaluations, "rejected_steps": counters.rejected}


def _check_finite(x: np.ndarray, t: float):
    if not np.all(np.isfinite(x)):
        raise SegdropError(f"integration: non-finite particle state at t*={t:.6g}; reduce numerics.dt or numerics.tol")


def _run_overdamped(scene: Scene, pair_sum: PairSum, counters: _Counters, times: np.ndarray, emit):
    slip = gravity_slip(scene.population.settling_speed)
    numerics = scene.numerics
    c, a, b, b_low = _TABLEAUX[numerics.integrator]
    work = np.empty_like(slip)

    def velocity(x):
        pair_sum(x, slip, work)
        return work + slip

    x = np.array(scene.positions, dtype=float)
    t = 0.0
    v = velocity(x)
    frame = 0
    if times[0] <= 0.0:
        emit(0.0, x, v)
        frame = 1
    h = numerics.dt
    for t_next in times[frame:]:
        if numerics.integrator == "dp45":
            while t < t_next:
                step = min(h, t_next - t)
                x_new, v_new, err = _rk_step(velocity, x, v, step, c, a, b, b_low, fsal=True)
                ratio = err / numerics.tol
                if ratio <= 1.0 or step <= 1e-12:
                    t = t_next if step == t_next - t else t + step
                    x, v = x_new, v_new
                    counters.steps += 1
                    _check_finite(x, t)
                else:
                    counters.rejected += 1
                factor = 5.0 if ratio == 0 else min(5.0, max(0.2, 0.9 * ratio ** -0.2))
                h = step * factor
        else:
            n_sub = max(1, math.ceil((t_next - t) / numerics.dt - 1e-9))
            step = (t_next - t) / n_sub
            for _ in range(n_sub):
                x, _, _ = _rk_step(velocity, x, v, step, c, a, b, None, fsal=False)
                v = velocity(x).copy()
                counters.steps += 1
            t = t_next
            _check_finite(x, t)
        emit(t, x, v)


def _rk_step(velocity, x, v0, h, c, a, b, b_low, fsal):
    """One explicit RK step from (x, v0 = v(x)). Returns (x_new, v(x_new) if fsal else None, error)."""
    ks = [v0.copy()]
    for stage in range(1, len(c)):
        xs = x.copy()
        for coeff, k in zip(a[stage], ks):
            if coeff:
                xs += (h * coeff) * k
        if fsal and stage == len(c) - 1:
            ks.append(velocity(xs).copy())
            break
        ks.append(velocity(xs).copy())
    x_new = x.copy()
    for coeff, k in zip(b, ks):
        if coeff:
            x_new += (h * coeff) * k
    if b_low is None:
        return x_new, None, 0.0
    err_vec = np.zeros_like(x)
    for hi, lo, k in zip(b, b_low, ks):
        if hi != lo:
            err_vec += (h * (hi - lo)) * k
    err = float(np.sqrt(np.max(np.sum(err_vec**2, axis=1))))
    return x_new, ks[-1], err


def _run_inertial(scene: Scene, pair_sum: PairSum, counters: _Counters, times: np.ndarray, emit):
    pop = scene.population
    case = scene.case
    numerics = scene.numerics
    params = scene.params
    tau = relaxation_time(params.St, pop.diameter, pop.density, case.chi)[:, None]
    added_mass = (params.St * ADDED_MASS_COEFFICIENT * case.chi * pop.diameter**2)[:, None]
    gravity = gravity_slip(pop.settling_speed)
    x = np.array(scene.positions, dtype=float)
    v = np.zeros_like(x)  # released from rest in a quiescent liquid
    u = np.zeros_like(x)
    fluid_acceleration = np.zeros_like(x)
    slip = gravity.copy()  # warm start: the overdamped slip
    t = 0.0
    frame = 0
    if times[0] <= 0.0:
        emit(0.0, x, v)
        frame = 1
    for t_next in times[frame:]:
        n_sub = max(1, math.ceil((t_next - t) / numerics.dt - 1e-9))
        h = (t_next - t) / n_sub
        kappa = (tau / (h + tau)).ravel()
        relax = phi1(h / tau.ravel())[:, None]
        for _ in range(n_sub):
            x_mid = x + 0.5 * h * v
            forcing = gravity + added_mass * fluid_acceleration
            rhs = (h * forcing + tau * v) / (h + tau)
            slip, report = solve_slip(pair_sum, x_mid, rhs, kappa, slip, numerics.solver, numerics.solver_tol,
                                      numerics.solver_max_iter, numerics.anderson_depth)
            counters.solver_iterations += report.iterations
            counters.solver_residual = max(counters.solver_residual, report.residual)
            u_new = pair_sum(x_mid, slip)
            v_new = u_new + slip
            x = x + h * (v_new + (v - v_new) * relax)
            fluid_acceleration = (u_new - u) / h
            u, v = u_new, v_new
            counters.steps += 1
        t = t_next
        _check_finite(x, t)
        emit(t, x, v)


def build_scene(case, seed: int) -> Scene:
    """Initial state of a resolved case (`cases.ResolvedCase`) for one seed: placement + population."""
    positions, population = initial_state(case.case, case.seed_sequence(seed))
    return Scene(positions=positions, population=population, case=case.case, numerics=case.numerics)
