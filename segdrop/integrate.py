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
from .dynamics import (ADDED_MASS_COEFFICIENT, MIXED_SOLVER_TOL_FLOOR, FluidVelocity, Hydrodynamics, PairSum,
                       gravity_slip, phi1, relaxation_time, resolve_summation)
from .errors import SegdropError
from .kernels import contact_clusters as cluster_kernels
from .kernels import contacts as contact_kernels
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
    "kernel_evaluations": "pair-sum evaluations since t* = 0",
    "solver_iterations": "implicit fluid-solve and particle-convection iterations in the last frame interval",
    "solver_residual": "largest relative residual of the fluid solve in the last frame interval",
    "min_gap": "smallest surface gap between two particles / d_bar (negative: overlap)",
    "contacts": "pairs in contact at the frame",
    "max_overlap": "largest contact overlap / d_bar in the last frame interval",
    "substeps": "contact sub-steps in the last frame interval (clustered: of the busiest cluster per pass)",
    "cluster_substeps": "contact sub-steps summed over clusters in the last frame interval (the clustered integrator's work)",
    "contact_steps": "fluid steps in the last frame interval that had pairs near contact",
    "tree_error": "treecode: largest sampled relative RMS error of the velocity in the last frame interval (0: direct)",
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


@dataclass
class Frame:
    """One output frame: time, positions (N, 3), velocities (N, 3), diagnostics."""

    t: float
    x: np.ndarray
    v: np.ndarray
    diagnostics: dict[str, float] = field(default_factory=dict)
    state: dict[str, np.ndarray] | None = None  # everything needed to resume after this frame, bit for bit


FrameSink = Callable[[Frame], None]


class _Counters:
    def __init__(self):
        self.steps = 0
        self.rejected = 0
        self.solver_iterations = 0
        self.solver_residual = 0.0
        self.substeps = 0
        self.contact_steps = 0
        self.max_overlap = 0.0


def _reindexed(array: np.ndarray, index: np.ndarray, size: int) -> np.ndarray:
    """Per-pair history (P_old, ...) moved to a new list of ``size`` pairs (index: old → new, −1 dropped)."""
    out = np.zeros((size,) + array.shape[1:])
    kept = index >= 0
    out[index[kept]] = array[kept]
    return out


class ContactState:
    """Neighbour pairs and per-pair spring histories carried across fluid steps; forces at a state.

    Pairs within r_i + r_j + skin are listed each fluid step (cell list); springs of pairs that
    persist are carried over, new pairs start at zero, vanished pairs are dropped.
    """

    def __init__(self, scene: "Scene", fluid: FluidVelocity):
        case = scene.case
        self.params = case.contact
        self.enabled = case.contact.enabled and scene.population.size > 1
        self.eps = case.eps
        self.diameter = scene.population.diameter
        self.radius = 0.5 * case.eps * scene.population.diameter
        self.skin = case.contact.skin * case.eps
        self.fluid = fluid
        n = scene.population.size
        self.pairs = np.empty((0, 2), np.int64)
        self.spring = np.zeros((0, 3))
        self.twist = np.zeros(0)
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self.omega = np.zeros((n, 3))
        self.spins = case.contact.friction > 0.0  # nothing can spin a particle without friction
        self.vorticity_targets = 0
        self.cluster_substeps = 0  # clustered integrator: sub-steps summed over clusters since the last frame

    def refresh(self, x: np.ndarray, v: np.ndarray | None = None, h: float = 0.0) -> bool:
        """Rebuild the pair list: pairs within r_i + r_j + skin at x, or — given velocities v (N, 3)
        and a step h — at any time of the straight motion x + t v, t ∈ [0, h] (swept, per pair).
        Springs of pairs that persist are carried over. True when any pair is listed."""
        if not self.enabled:
            return False
        if v is None or h == 0.0:
            pairs = contact_kernels.neighbour_pairs(x, self.radius, self.skin)
        else:
            pairs = contact_kernels.swept_neighbour_pairs(x, np.ascontiguousarray(v), self.radius, h, self.skin)
        self._adopt(pairs)
        if not len(pairs):
            self.force[:] = 0.0
            self.torque[:] = 0.0
        return bool(len(pairs))

    def cover(self, x: np.ndarray, held: np.ndarray, h: float, *histories: np.ndarray) -> tuple[np.ndarray, ...]:
        """Add to the list every pair that comes within reach on the straight motion x + t·held over h
        (a later pass of the same step may move particles differently from the velocities the list was
        built with; no pair may pass through another unseen). Returns the spring/twist arrays given in
        ``histories`` re-indexed to the extended list (new pairs start at zero)."""
        extra = contact_kernels.swept_neighbour_pairs(x, np.ascontiguousarray(held), self.radius, h, self.skin)
        n = x.shape[0]
        keys = np.union1d(self.pairs[:, 0] * n + self.pairs[:, 1], extra[:, 0] * n + extra[:, 1])
        if len(keys) == len(self.pairs):
            return histories
        union = np.stack([keys // n, keys % n], axis=1).astype(np.int64)
        index = self._adopt(union)
        return tuple(_reindexed(array, index, len(union)) for array in histories)

    def _adopt(self, pairs: np.ndarray) -> np.ndarray:
        """Make ``pairs`` (sorted) the list, carrying springs of persisting pairs. Returns, per old pair,
        its index in the new list (−1: dropped)."""
        n = len(self.force)
        spring = np.zeros((len(pairs), 3))
        twist = np.zeros(len(pairs))
        index = -np.ones(len(self.pairs), np.int64)
        if len(self.pairs) and len(pairs):
            old = self.pairs[:, 0] * n + self.pairs[:, 1]
            new = pairs[:, 0] * n + pairs[:, 1]
            where = np.minimum(np.searchsorted(new, old), len(new) - 1)
            kept = new[where] == old
            index[kept] = where[kept]
            spring[where[kept]] = self.spring[kept]
            twist[where[kept]] = self.twist[kept]
        self.pairs, self.spring, self.twist = pairs, spring, twist
        return index

    def spin_targets(self, x: np.ndarray, held: np.ndarray, h: float) -> np.ndarray:
        """Particles whose spin can matter in this step: those of listed pairs (explicit integrator),
        or of pairs that come within contact.cluster_margin during h at the held velocities (clustered:
        no other pair can touch, `kernels.contact_clusters`)."""
        if self.params.integrator != "clustered":
            return np.unique(self.pairs)
        active = np.zeros(len(self.pairs), np.bool_)
        cluster_kernels.active_pairs(x, np.ascontiguousarray(held), self.radius, self.pairs, h,
                                     self.params.cluster_margin * self.eps, active)
        return np.unique(self.pairs[active])

    def fluid_spin(self, x: np.ndarray, slip: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
        """ω/2 at the particles (N, 3): only at targets (default: every listed particle) and only when
        friction can spin them."""
        spin = np.zeros_like(x)
        if not self.spins or not len(self.pairs):
            return spin
        targets = np.unique(self.pairs) if targets is None else targets  # only particles that can touch
        if not len(targets):
            return spin
        spin[targets] = 0.5 * self.fluid.vorticity_at(targets, x, slip)
        self.vorticity_targets += len(targets)
        return spin

    def fluid_spin_from(self, x: np.ndarray, slip: np.ndarray, spin: np.ndarray, done: np.ndarray,
                        targets: np.ndarray) -> np.ndarray:
        """`fluid_spin` at targets, given ``spin`` (N, 3) already evaluated at the same state at the
        particles ``done``: only targets not in done are summed (each target's sum is its own, so the
        result equals a full evaluation)."""
        known = np.isin(targets, done)
        out = self.fluid_spin(x, slip, targets[~known])
        out[targets[known]] = spin[targets[known]]
        return out

    def evaluate(self, x: np.ndarray, v: np.ndarray, mass: np.ndarray) -> tuple[int, float, float]:
        """Forces/torques at (x, v) with the current springs (no history update)."""
        return contact_kernels.contact_forces(x, v, self.omega, self.radius, mass, self.pairs, self.spring, self.twist,
                                              self.eps, self.params.elasticity, self.params.poisson,
                                              self.params.friction, self.params.twisting, self.params.damping_ratio,
                                              0.0, self.force, self.torque)

    def substeps(self, x: np.ndarray, held: np.ndarray, spin: np.ndarray, h: float, spring: np.ndarray,
                 twist: np.ndarray, t: float) -> tuple[np.ndarray, int, float]:
        """Overdamped contact sub-steps over h from x with the fluid velocity held; springs updated in
        place. ``contact.integrator``: ``explicit`` (one global sub-step, `kernels.contacts`) or
        ``clustered`` (per contact cluster, `kernels.contact_clusters`). Returns (x_new, sub-steps, overlap)."""
        held = np.ascontiguousarray(held)
        spin = np.ascontiguousarray(spin)
        p = self.params
        if p.integrator == "clustered":
            return self._clustered_substeps(x, held, spin, h, spring, twist, t)
        x_new = np.array(x, dtype=float, copy=True)
        steps, _, worst = contact_kernels.overdamped_substeps(
            x_new, held, self.diameter, self.radius, spin, self.pairs,
            spring, twist, self.eps, p.elasticity, p.poisson, p.friction, p.twisting, h, p.substep_safety,
            p.max_substeps, self.force, self.torque, self.omega)
        self._check_substeps(steps, worst, t)
        return x_new, steps, worst

    def _clustered_substeps(self, x, held, spin, h, spring, twist, t):
        p = self.params
        x_new, most, total, overlap, _ = cluster_kernels.clustered_substeps(
            x, held, self.diameter, self.radius, spin, self.pairs, spring, twist, self.eps, p.elasticity, p.poisson,
            p.friction, p.twisting, h, p.substep_safety, p.max_substeps, p.cluster_margin * self.eps, self.force,
            self.torque, self.omega)
        self._check_substeps(most, overlap, t)
        self.cluster_substeps += total
        return x_new, most, overlap

    def _check_substeps(self, steps, worst, t):
        p = self.params
        if steps < 0:
            raise SegdropError(f"contacts: more than contact.max_substeps={p.max_substeps} sub-steps in one fluid step "
                               f"at t*={t:.6g} (overlap {worst:.3g} d_bar); lower contact.elasticity or numerics.dt")


def integrate(scene: Scene, on_frame: FrameSink, frame_times: np.ndarray | None = None,
              resume: dict[str, np.ndarray] | None = None) -> dict[str, float]:
    """Run the scene through every frame time, calling on_frame at each. Returns totals.

    ``resume`` is the ``state`` of an earlier Frame: the run continues after that frame and
    produces exactly the frames an uninterrupted run would (positions, velocities, spring
    histories, step controller and counters are all restored).
    """
    times = scene.numerics.frame_times() if frame_times is None else np.asarray(frame_times, dtype=float)
    hydro = scene.hydrodynamics
    pair_sum = PairSum(hydro, scene.numerics.oseen_skip_tol, scene.summation, scene.numerics.tree_tol,
                       scene.pair_precision, scene.differentiated_pair_sum)
    fluid = FluidVelocity(pair_sum, scene.solver_tol, scene.numerics.solver_max_iter,
                          scene.numerics.anderson_depth)
    counters = _Counters()
    contact = ContactState(scene, fluid)
    d_bar_gap = np.empty(scene.population.size)
    started = time.perf_counter()
    emitted = [0]
    if resume is not None:
        counters.steps = int(resume["steps"])
        counters.rejected = int(resume["rejected"])
        pair_sum.evaluations = int(resume["evaluations"])
        pair_sum.seconds = float(resume.get("pair_sum_time", 0.0))
        contact.pairs = np.asarray(resume["pairs"], dtype=np.int64).reshape(-1, 2)
        contact.spring = np.array(resume["spring"], dtype=float).reshape(-1, 3)
        contact.twist = np.array(resume["twist"], dtype=float).reshape(-1)
        contact.omega[...] = resume["omega"]
        fluid.restore(resume)
        emitted[0] = int(resume["frame_index"]) + 1

    def emit(t, x, v, extra=None):
        if scene.population.size > 1:
            nearest_gap(x, hydro.radius, d_bar_gap)
            gap = float(d_bar_gap.min()) / scene.case.eps
        else:
            gap = math.inf
        in_contact = int(np.sum(contact.radius[contact.pairs[:, 0]] + contact.radius[contact.pairs[:, 1]]
                                > np.linalg.norm(x[contact.pairs[:, 1]] - x[contact.pairs[:, 0]], axis=1))) \
            if len(contact.pairs) else 0
        counters.solver_iterations += fluid.iterations  # particle convection: fixed-point iterations
        fluid.iterations = 0
        diagnostics = {"steps": counters.steps, "rejected_steps": counters.rejected,
                       "kernel_evaluations": pair_sum.evaluations, "solver_iterations": counters.solver_iterations,
                       "solver_residual": counters.solver_residual, "min_gap": gap, "contacts": in_contact,
                       "max_overlap": counters.max_overlap, "substeps": counters.substeps,
                       "cluster_substeps": contact.cluster_substeps,
                       "contact_steps": counters.contact_steps, "tree_error": pair_sum.take_error()}
        counters.solver_iterations = 0
        counters.solver_residual = 0.0
        counters.substeps = 0
        contact.cluster_substeps = 0
        counters.contact_steps = 0
        counters.max_overlap = 0.0
        state = {"frame_index": np.int64(emitted[0]), "t": np.float64(t), "x": x.copy(), "v": v.copy(),
                 "steps": np.int64(counters.steps), "rejected": np.int64(counters.rejected),
                 "evaluations": np.int64(pair_sum.evaluations), "pair_sum_time": np.float64(pair_sum.seconds),
                 "pairs": contact.pairs.copy(),
                 "spring": contact.spring.copy(), "twist": contact.twist.copy(), "omega": contact.omega.copy()}
        state.update({k: np.array(v_, copy=True) for k, v_ in (extra or {}).items()})
        state.update(fluid.state())
        emitted[0] += 1
        on_frame(Frame(t=float(t), x=x.copy(), v=v.copy(), diagnostics=diagnostics, state=state))

    if scene.numerics.fluid_step is not None:
        if scene.dynamics != "overdamped":
            raise SegdropError("numerics.fluid_step: the coarse-fluid-step reproduction exists for overdamped dynamics only")
        _run_lagged_fluid(scene, fluid, contact, counters, times, emit, resume)
    elif scene.dynamics == "overdamped":
        _run_overdamped(scene, fluid, contact, counters, times, emit, resume)
    else:
        _run_inertial(scene, fluid, contact, counters, times, emit, resume)
    return {"wall_time": time.perf_counter() - started, "steps": counters.steps,
            "kernel_evaluations": pair_sum.evaluations, "rejected_steps": counters.rejected,
            "pair_sum_time": pair_sum.seconds, "pair_sum": pair_sum.summation.name}


def _check_finite(x: np.ndarray, t: float):
    if not np.all(np.isfinite(x)):
        raise SegdropError(f"integration: non-finite particle state at t*={t:.6g}; reduce numerics.dt or numerics.tol")


def _run_overdamped(scene: Scene, fluid: FluidVelocity, contact: ContactState, counters: _Counters,
                    times: np.ndarray, emit, resume=None):
    """Overdamped stepping. Steps with no pair near contact use the configured RK scheme and do no
    contact work; steps with listed pairs use Heun on the hydrodynamics with contact sub-steps
    (fluid velocity held within each Heun pass; `ContactState.substeps`)."""
    gravity = gravity_slip(scene.population.settling_speed)
    diameter = scene.population.diameter[:, None]
    numerics = scene.numerics
    c, a, b, b_low = _TABLEAUX[numerics.integrator]
    work = np.empty_like(gravity)

    def velocity(x):
        fluid(x, gravity, work)
        return work + gravity

    def heun_held(x, h, t, slip0, u0, start_spin):
        """Heun's held velocity: a predictor pass of sub-steps at u0, then the mean of both ends (one
        more pair sum). ``start_spin(targets)``: the spin at x (N, 3) at those targets. Returns (held
        (N, 3), spin, spin at x, spin targets, springs, twists), the springs/twists re-indexed to the
        list that covers the held motion."""
        spring0, twist0 = contact.cover(x, u0 + gravity, h, contact.spring, contact.twist)
        targets0 = contact.spin_targets(x, u0 + gravity, h) if contact.spins else None
        spin0 = start_spin(targets0)
        x_pred, n1, worst1 = contact.substeps(x, u0 + gravity, spin0, h, spring0.copy(), twist0.copy(), t)
        counters.substeps += n1
        counters.max_overlap = max(counters.max_overlap, worst1)
        slip1 = gravity + contact.force / diameter
        u1 = fluid(x_pred, slip1)
        held = 0.5 * (u0 + u1) + gravity
        spring0, twist0 = contact.cover(x, held, h, spring0, twist0)
        targets = contact.spin_targets(x, held, h) if contact.spins else None
        spin1 = contact.fluid_spin(x_pred, slip1, targets)
        if contact.spins and not np.array_equal(targets, targets0):  # the corrector touches other particles
            spin0 = contact.fluid_spin_from(x, slip0, spin0, targets0, targets)
        return held, 0.5 * (spin0 + spin1), spin0, targets, spring0, twist0

    def ab2_held(x, h, t, slip0, u0, start_spin):
        """Adams–Bashforth's held velocity u0 + (h/2h_prev)(u0 − u_prev) from the previous contact
        step (no further pair sum), the spin likewise at particles that were targets then too.
        Returns as `heun_held`."""
        u_prev, h_prev, spin_prev, targets_prev = history
        extrapolate = 0.5 * h / h_prev
        held = u0 + extrapolate * (u0 - u_prev) + gravity
        spring0, twist0 = contact.cover(x, held, h, contact.spring, contact.twist)
        targets = contact.spin_targets(x, held, h) if contact.spins else None
        spin0 = start_spin(targets)
        spin = spin0.copy()
        if contact.spins and targets_prev is not None:
            known = targets[np.isin(targets, targets_prev)]
            spin[known] += extrapolate * (spin0[known] - spin_prev[known])
        return held, spin, spin0, targets, spring0, twist0

    def contact_step(x, h, t, exact_end, v_hint):
        """One overdamped step with sub-cycled contacts over h from x: the fluid velocity (and the fluid
        spin ω/2) is held during the contact sub-steps at a second-order estimate of its mean over the
        step — ``numerics.contact_steps``: heun (predictor pass with sub-steps, then the mean of both
        ends: two pair sums) or ab2 (Adams–Bashforth extrapolation from this and the previous contact
        step: one pair sum; the first step, and one after a contact-free step, is Heun).

        Returns (x_new, v): v at x_new when ``exact_end`` (a frame, or the first stage of a contact-free
        step, needs it), else the step's mean motion (x_new − x)/h — only the next step's swept contact
        list uses it, and its later passes are covered by `ContactState.cover`.

        The spin at x is summed in the pass that sums u0, at the targets predicted from ``v_hint``
        (the velocity or last motion, (N, 3)); targets the held motion adds are summed after."""
        contact.evaluate(x, np.zeros_like(x), np.zeros(len(x)))
        slip0 = gravity + contact.force / diameter
        if contact.spins:
            predicted = contact.spin_targets(x, v_hint, h)
            u0, omega = fluid.velocity_and_vorticity(x, slip0, predicted)
            known = np.zeros_like(x)
            known[predicted] = 0.5 * omega

            def start_spin(targets):
                return contact.fluid_spin_from(x, slip0, known, predicted, targets)
        else:
            u0 = fluid(x, slip0)

            def start_spin(targets):
                return contact.fluid_spin(x, slip0, targets)
        held, spin, spin0, targets, spring0, twist0 = (ab2_held if history else heun_held)(x, h, t, slip0, u0,
                                                                                        start_spin)
        if numerics.contact_steps == "ab2":
            history[:] = [u0, h, spin0, targets]
        spring, twist = spring0.copy(), twist0.copy()
        x_new, n2, worst2 = contact.substeps(x, held, spin, h, spring, twist, t)
        contact.spring, contact.twist = spring, twist
        counters.substeps += n2
        counters.contact_steps += 1
        counters.max_overlap = max(counters.max_overlap, worst2)
        if not exact_end:
            return x_new, (x_new - x) / h
        slip = gravity + contact.force / diameter
        return x_new, fluid(x_new, slip) + slip

    h = numerics.dt
    if resume is None:
        x = np.array(scene.positions, dtype=float)
        t = 0.0
        if contact.refresh(x):
            contact.evaluate(x, np.zeros_like(x), np.zeros(len(x)))
        slip = gravity + contact.force / diameter
        v = fluid(x, slip) + slip
        frame = 0
        if times[0] <= 0.0:
            emit(0.0, x, v, {"h": h})
            frame = 1
    else:
        x, v, t = np.array(resume["x"]), np.array(resume["v"]), float(resume["t"])
        h = float(resume["h"])
        frame = int(resume["frame_index"]) + 1
    v_exact = True  # v is the velocity at x (not a contact step's mean motion)
    history = [] if resume is None else _history_from(resume, contact.spins)  # ab2: (u, h, spin, targets) of the last contact step
    for t_next in times[frame:]:
        while t < t_next:
            if numerics.integrator == "dp45":
                step = min(h, t_next - t)
            else:
                n_sub = max(1, math.ceil((t_next - t) / numerics.dt - 1e-9))
                step = (t_next - t) / n_sub
            last = step >= t_next - t - 1e-12 * max(1.0, abs(t_next))
            listed = contact.refresh(x, v, step)
            if not listed and not v_exact:  # a contact-free step is decided on, and starts from, v(x)
                v = velocity(x).copy()
                v_exact = True
                listed = contact.refresh(x, v, step)
            if listed:
                x, v = contact_step(x, step, t, last, v)
                v_exact = last
                t = t_next if last else t + step
                counters.steps += 1
            elif numerics.integrator == "dp45":
                history.clear()
                x_new, v_new, err = _rk_step(velocity, x, v, step, c, a, b, b_low, fsal=True)
                ratio = err / numerics.tol
                if ratio <= 1.0 or step <= 1e-12:
                    t = t_next if last else t + step
                    x, v = x_new, v_new
                    counters.steps += 1
                else:
                    counters.rejected += 1
                factor = 5.0 if ratio == 0 else min(5.0, max(0.2, 0.9 * ratio ** -0.2))
                h = step * factor
            else:
                history.clear()
                x, _, _ = _rk_step(velocity, x, v, step, c, a, b, None, fsal=False)
                v = velocity(x).copy()
                t = t_next if last else t + step
                counters.steps += 1
            _check_finite(x, t)
        emit(t, x, v, {"h": h, **_history_state(history)})


def _history_state(history: list) -> dict:
    """The ab2 contact steps' memory of the previous step as checkpoint arrays (empty: none)."""
    if not history:
        return {}
    u_prev, h_prev, spin_prev, targets_prev = history
    return {"ab2_u": u_prev, "ab2_h": np.float64(h_prev), "ab2_spin": spin_prev,
            "ab2_targets": np.empty(0, np.int64) if targets_prev is None else targets_prev}


def _history_from(resume: dict, spins: bool) -> list:
    if "ab2_u" not in resume:
        return []
    return [np.array(resume["ab2_u"]), float(resume["ab2_h"]), np.array(resume["ab2_spin"]),
            np.array(resume["ab2_targets"], dtype=np.int64) if spins else None]


def _run_lagged_fluid(scene: Scene, fluid: FluidVelocity, contact: ContactState, counters: _Counters,
                      times: np.ndarray, emit, resume=None):
    """Thesis-reproduction hypothesis (``numerics.fluid_step`` = Δt_f; not physics): the thesis's
    multiple-time-step algorithm with a coarse fluid step, particles released with the fluid at rest.
    During fluid step k (t ∈ [kΔt_f, (k+1)Δt_f)) every particle feels the fluid velocity of the
    configuration at the start of step k − 1 (zero during the first step), held; the particles
    themselves move on the fine steps ``dt`` with v = u_held + slip and contact sub-steps (fluid
    rotation is not lagged: no spin). Overdamped only."""
    gravity = gravity_slip(scene.population.settling_speed)
    diameter = scene.population.diameter[:, None]
    numerics = scene.numerics
    interval = numerics.fluid_step
    no_spin = np.zeros_like(gravity)
    if resume is None:
        x = np.array(scene.positions, dtype=float)
        t = 0.0
        if contact.refresh(x):
            contact.evaluate(x, np.zeros_like(x), np.zeros(len(x)))
        slip = gravity + contact.force / diameter
        u_held = np.zeros_like(x)  # released into a quiescent liquid
        u_next = fluid(x, slip).copy()  # what the first fluid step computes, felt from the second on
        boundary = interval
        v = u_held + slip
        frame = 0
        if times[0] <= 0.0:
            emit(0.0, x, v, {"u_held": u_held, "u_next": u_next, "boundary": boundary})
            frame = 1
    else:
        x, v, t = np.array(resume["x"]), np.array(resume["v"]), float(resume["t"])
        u_held, u_next = np.array(resume["u_held"]), np.array(resume["u_next"])
        boundary = float(resume["boundary"])
        frame = int(resume["frame_index"]) + 1
    for t_next in times[frame:]:
        while t < t_next - 1e-12 * max(1.0, abs(t_next)):
            if t >= boundary - 1e-12 * max(1.0, boundary):  # a new fluid step: the lagged field takes over
                slip = gravity + contact.force / diameter
                u_held, u_next = u_next, fluid(x, slip).copy()
                boundary += interval
            end = min(t_next, boundary)
            n_sub = max(1, math.ceil((end - t) / numerics.dt - 1e-9))
            step = (end - t) / n_sub
            held = u_held + gravity
            if contact.refresh(x, v, step):
                contact.evaluate(x, np.zeros_like(x), np.zeros(len(x)))
                spring, twist = contact.spring.copy(), contact.twist.copy()
                x, n_steps, worst = contact.substeps(x, held, no_spin, step, spring, twist, t)
                contact.spring, contact.twist = spring, twist
                counters.substeps += n_steps
                counters.contact_steps += 1
                counters.max_overlap = max(counters.max_overlap, worst)
            else:
                contact.force[:] = 0.0
                x = x + step * held
            v = u_held + gravity + contact.force / diameter
            t = end if n_sub == 1 else t + step
            counters.steps += 1
            _check_finite(x, t)
        t = t_next
        emit(t, x, v, {"u_held": u_held, "u_next": u_next, "boundary": boundary})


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


def _run_inertial(scene: Scene, fluid: FluidVelocity, contact: ContactState, counters: _Counters,
                  times: np.ndarray, emit, resume=None):
    """Exponential-midpoint stepping (module doc). Particles in near-contact pairs are instead
    sub-cycled over the fluid step with the fluid velocity from the step's solve held
    (`kernels.contacts.inertial_substeps`): the thesis's multiple time steps Δt > Δt_c."""
    pop = scene.population
    case = scene.case
    numerics = scene.numerics
    params = scene.params
    tau = relaxation_time(params.St, pop.diameter, pop.density, case.chi)[:, None]
    # m̂ with m̂ dv/dt = d*(u − v) + F*: the dashpot's mass scale
    mass = (tau[:, 0] * pop.diameter).copy()
    added_mass = (params.St * ADDED_MASS_COEFFICIENT * case.chi * pop.diameter**2)[:, None]
    gravity = gravity_slip(pop.settling_speed)
    diameter = pop.diameter[:, None]
    if resume is None:
        x = np.array(scene.positions, dtype=float)
        v = np.zeros_like(x)  # released from rest in a quiescent liquid
        u = np.zeros_like(x)
        fluid_acceleration = np.zeros_like(x)
        slip = gravity.copy()  # warm start: the overdamped slip
        t = 0.0
        frame = 0
        if times[0] <= 0.0:
            emit(0.0, x, v, {"u": u, "fluid_acceleration": fluid_acceleration, "slip": slip})
            frame = 1
    else:
        x, v, t = np.array(resume["x"]), np.array(resume["v"]), float(resume["t"])
        u, fluid_acceleration = np.array(resume["u"]), np.array(resume["fluid_acceleration"])
        slip = np.array(resume["slip"])
        frame = int(resume["frame_index"]) + 1
    for t_next in times[frame:]:
        n_sub = max(1, math.ceil((t_next - t) / numerics.dt - 1e-9))
        h = (t_next - t) / n_sub
        kappa = (tau / (h + tau)).ravel()
        relax = phi1(h / tau.ravel())[:, None]
        for _ in range(n_sub):
            near = contact.refresh(x, v, h)
            contact_force = 0.0
            if near:
                contact.evaluate(x, v, mass)
                contact_force = contact.force / diameter
            x_mid = x + 0.5 * h * v
            forcing = gravity + added_mass * fluid_acceleration + contact_force
            rhs = (h * forcing + tau * v) / (h + tau)
            slip, report = fluid.solve_slip(x_mid, rhs, kappa, slip, numerics.solver, scene.solver_tol,
                                            numerics.solver_max_iter, numerics.anderson_depth)
            counters.solver_iterations += report.iterations
            counters.solver_residual = max(counters.solver_residual, report.residual)
            u_new = fluid(x_mid, slip)
            v_new = u_new + slip
            x_new = x + h * (v_new + (v - v_new) * relax)
            if near:
                members = np.unique(contact.pairs)
                x_sub, v_sub = x.copy(), v.copy()
                held = u_new + gravity + added_mass * fluid_acceleration
                spin = contact.fluid_spin(x_mid, slip)
                p = contact.params
                steps, _, worst = contact_kernels.inertial_substeps(
                    x_sub, v_sub, held, tau[:, 0], pop.diameter, contact.radius, mass, spin, contact.pairs,
                    contact.spring, contact.twist, case.eps, p.elasticity, p.poisson, p.friction, p.twisting,
                    p.damping_ratio, h, p.substep_safety, p.max_substeps, contact.force, contact.torque, contact.omega)
                if steps < 0:
                    raise SegdropError(f"contacts: more than contact.max_substeps={p.max_substeps} sub-steps in one "
                                       f"fluid step at t*={t:.6g}; lower contact.elasticity or numerics.dt")
                x_new[members] = x_sub[members]
                v_new[members] = v_sub[members]
                counters.substeps += steps
                counters.contact_steps += 1
                counters.max_overlap = max(counters.max_overlap, worst)
            x = x_new
            fluid_acceleration = (u_new - u) / h
            u, v = u_new, v_new
            counters.steps += 1
        t = t_next
        _check_finite(x, t)
        emit(t, x, v, {"u": u, "fluid_acceleration": fluid_acceleration, "slip": slip})


def build_scene(case, seed: int) -> Scene:
    """Initial state of a resolved case (`cases.ResolvedCase`) for one seed: placement + population."""
    positions, population = initial_state(case.case, case.seed_sequence(seed))
    return Scene(positions=positions, population=population, case=case.case, numerics=case.numerics)
