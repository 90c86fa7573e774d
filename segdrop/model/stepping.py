"""Time stepping: initial state → frames handed to a writer callback. No I/O here.

Overdamped (default for St below ``numerics.st_threshold``): dx/dt = v(x) = U(x; s) + s with the
force-balance slip s; explicit Runge–Kutta — ``rk4`` (classical, order 4, fixed step),
``heun`` (order 2), ``euler`` (order 1) or ``dp45`` (Dormand–Prince 5(4), adaptive, FSAL, error
per step ≤ ``tol`` in units of L, PI-free standard controller) — or ``ab2`` / ``ab3``, the
Adams–Bashforth rules of order 2 and 3 with variable steps: x' = x + Σ_k w_k v_{n−k}, the weights
w_k the integrals over the step of the Lagrange basis through the last two or three step points
(`adams_bashforth_weights`; ab2: w = h[(1 + r/2), −r/2], r = h/h_prev), one pair sum a step (v(x'),
which the next step and the frame need anyway) against Heun's two and rk4's four. The first step,
and the first after a contact step, is Heun, then the order rises as the history fills. Fixed steps
are shrunk uniformly so that every frame time is hit exactly (no interpolation of output).

Inertial: the "exponential midpoint" scheme, per step h (see `dynamics` for the slip system)::

    x_m = x + (h/2) v                                   predictor to the midpoint
    s'  solves s' = b − κ⊙U(x_m; s'),  v' = U(x_m; s') + s'    backward-Euler drag (L-stable)
    x'  = x + h [ v' + (v − v') φ1(h/τ) ],  φ1(z) = (1 − e^{−z})/z

For h ≫ τ (the thesis regime) v' → the overdamped velocity at x_m and the position update is the
explicit midpoint rule (order 2); for h ≪ τ it is the trapezoidal rule in x with first-order
backward Euler in v. A particle starting from rest travels h v'(1 − φ1(h/τ)), the exact lag of a
relaxation toward v'. The fluid acceleration in the added-mass term is the lagged difference of u
along the particle over the previous step. Stable for any h/τ. Under Stokesian dynamics the lag term
is dropped, x' = x + h v' (lubrication relaxes a near pair's relative velocity far faster than τ;
`_run_inertial`).
"""
from __future__ import annotations

import math
import time

import numpy as np

from .frame import Frame, FrameSink
from .contacts import ContactModel, ContactState, HeldVelocityStep, contact_model
from .far_field import ADDED_MASS_COEFFICIENT, FluidVelocity, PairSum, gravity_slip, phi1, relaxation_time
from ..errors import SegdropError
from ..kernels.geometry import smallest_gap
from .scene import Scene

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
INTEGRATOR_ORDER = {"euler": 1, "heun": 2, "ab2": 2, "ab3": 3, "rk4": 4, "dp45": 5}
ADAMS_BASHFORTH_ORDER = {"ab2": 2, "ab3": 3}



class _Counters:
    """The integrator's own per-frame counters (the contact step keeps its own: `ContactState`)."""

    def __init__(self):
        self.steps = 0
        self.rejected = 0
        self.solver_iterations = 0
        self.solver_residual = 0.0


def integrate(scene: Scene, on_frame: FrameSink, frame_times: np.ndarray | None = None,
              resume: dict[str, np.ndarray] | None = None) -> dict[str, float]:
    """Run the scene through every frame time, handing each frame to ``on_frame``.

    Parameters
    ----------
    scene : Scene
        The initial state (`model.scene.build_scene`).
    on_frame : callable
        Called with each `model.frame.Frame` (t*, positions and velocities (N, 3), diagnostics, and the
        state a resume needs) in time order.
    frame_times : (F,) array, optional
        The frame times t* (default: the numerics' ``output_every`` / ``output_times``).
    resume : dict, optional
        The ``state`` of an earlier Frame: the run continues after that frame and produces exactly the frames
        an uninterrupted run would (positions, velocities, spring histories, step controller and counters are
        all restored).

    Returns
    -------
    dict
        Totals: wall_time and pair_sum_time (s), steps, kernel_evaluations, rejected_steps, pair_sum.
    """
    times = scene.numerics.frame_times() if frame_times is None else np.asarray(frame_times, dtype=float)
    hydro = scene.hydrodynamics
    pair_sum = PairSum(hydro, scene.numerics.oseen_skip_tol, scene.summation, scene.numerics.tree_tol,
                       scene.pair_precision, scene.differentiated_pair_sum)
    multirate = None
    if scene.numerics.multirate:  # the far field on its own clock, a layer over the full pair sum
        from .multirate import MultiRatePairSum

        numerics = scene.numerics
        pair_sum = multirate = MultiRatePairSum(pair_sum, numerics.far_field_every, numerics.dt,
                                                numerics.far_field_near, numerics.far_field_tol)
    stokesian = scene.case.hydrodynamics == "stokesian"
    if (scene.case.walls or scene.case.vessel is not None) and not stokesian:  # the boundary over the far field
        from .boundaries import boundary_layer

        pair_sum = boundary_layer(pair_sum, scene)
    if stokesian:  # the near field as a layer over the far field; it carries the walls itself (module doc of the layer)
        from .stokesian.layer import StokesianPairSum, reuses_factorisation

        numerics, case = scene.numerics, scene.case
        from ..inputs.sweep import needs_surface_mesh, wall_method
        from .boundaries import boundary_clearance, case_mesh, contact_surfaces

        exact = wall_method(case, numerics) == "stokesian"  # one plane wall: exact; else the surface reflection
        walls = [(w.point, w.unit_normal()) for w in case.walls] if exact else []
        mesh = case_mesh(case, numerics) if needs_surface_mesh(case, numerics) else None
        clearance = None if exact or mesh is None else boundary_clearance(case.walls, case.vessel)
        surfaces = contact_surfaces(case) if clearance is not None else []  # their sphere–wall lubrication
        pair_sum = StokesianPairSum(pair_sum, numerics.lubrication_cutoff, numerics.lubrication_min_gap,
                                    numerics.stokesian_solver, numerics.solver_tol, case.stresslets,
                                    reuses_factorisation(scene.dynamics, case.interaction, case.oseen_velocity),
                                    walls, case.contact.enabled, mesh, clearance, surfaces, numerics.wall_every,
                                    numerics.dt, numerics.wall_tol)
    wall_clock = getattr(pair_sum, "wall_clock", None)  # the walls on their own clock (`model.wall_clock`)
    fluid = FluidVelocity(pair_sum, scene.convection_tol, scene.numerics.solver_max_iter,
                          scene.numerics.anderson_depth)
    counters = _Counters()
    contact = contact_model(scene, fluid)
    started = time.perf_counter()
    emitted = [0]
    if resume is not None:
        counters.steps = int(resume["steps"])
        counters.rejected = int(resume["rejected"])
        pair_sum.evaluations = int(resume["evaluations"])
        pair_sum.seconds = float(resume.get("pair_sum_time", 0.0))
        contact.restore(resume)
        fluid.restore(resume)
        if multirate is not None:
            multirate.restore(resume)
        if wall_clock is not None:
            wall_clock.restore(resume)
        emitted[0] = int(resume["frame_index"]) + 1

    def emit(t, x, v, extra=None):
        gap = smallest_gap(x, hydro.radius) / scene.case.eps
        in_contact = contact.touching(x)
        counters.solver_iterations += fluid.iterations  # particle convection: fixed-point iterations
        fluid.iterations = 0
        diagnostics = {"steps": counters.steps, "rejected_steps": counters.rejected,
                       "kernel_evaluations": pair_sum.evaluations, "solver_iterations": counters.solver_iterations,
                       "solver_residual": counters.solver_residual, "min_gap": gap, "contacts": in_contact,
                       **contact.take_diagnostics(), "tree_error": pair_sum.take_error(),
                       "far_field_error": 0.0 if multirate is None else multirate.take_diagnostics()["far_field_error"]}
        contact.check_frame(max(diagnostics["max_overlap"], -gap), t)
        counters.solver_iterations = 0
        counters.solver_residual = 0.0
        state = {"frame_index": np.int64(emitted[0]), "t": np.float64(t), "x": x.copy(), "v": v.copy(),
                 "steps": np.int64(counters.steps), "rejected": np.int64(counters.rejected),
                 "evaluations": np.int64(pair_sum.evaluations), "pair_sum_time": np.float64(pair_sum.seconds),
                 **contact.state()}
        state.update({k: np.array(v_, copy=True) for k, v_ in (extra or {}).items()})
        state.update(fluid.state())
        if multirate is not None:
            state.update(multirate.state())
        if wall_clock is not None:
            state.update(wall_clock.state())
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
            "pair_sum_time": pair_sum.seconds, "pair_sum": pair_sum.summation.name,
            **({} if wall_clock is None else wall_clock.totals())}


def _check_finite(x: np.ndarray, t: float):
    if not np.all(np.isfinite(x)):
        raise SegdropError(f"integration: non-finite particle state at t*={t:.6g}; reduce numerics.dt or numerics.tol")


def _run_overdamped(scene: Scene, fluid: FluidVelocity, contact: ContactModel, counters: _Counters,
                    times: np.ndarray, emit, resume=None):
    """Overdamped stepping. Steps with no pair near contact use the configured RK scheme and do no
    contact work; steps with listed pairs use Heun on the hydrodynamics with contact sub-steps
    (fluid velocity held within each Heun pass; `ContactState.substeps`). A contact model acting inside
    the evaluations (Stokesian dynamics' `NormalRepulsion`) lists no pairs: every step is the RK scheme,
    the contact force part of each evaluation (`ContactModel.evaluation_slip`)."""
    gravity = gravity_slip(scene.population.settling_speed)
    diameter = scene.population.diameter[:, None]
    numerics = scene.numerics
    order = ADAMS_BASHFORTH_ORDER.get(numerics.integrator, 0)
    c, a, b, b_low = _TABLEAUX["heun" if order else numerics.integrator]  # Adams–Bashforth starts with a Heun step
    previous: list = []  # ab2/ab3: (v, h) at the start of the last contact-free steps, latest first; empty: afresh
    work = np.empty_like(gravity)

    clock = fluid.clock

    def velocity(x, at):
        clock.t = at
        slip = contact.evaluation_slip(x, gravity)
        fluid(x, slip, work)
        return work + slip

    contact_step = HeldVelocityStep(contact, fluid, gravity, scene.population.diameter, numerics.contact_steps)
    h = numerics.dt
    if resume is None:
        x = np.array(scene.positions, dtype=float)
        t = 0.0
        if contact.refresh(x):
            contact.evaluate(x, np.zeros_like(x), np.zeros(len(x)))
        slip = contact.evaluation_slip(x, gravity + contact.force / diameter)
        clock.t = t
        v = fluid(x, slip) + slip
        frame = 0
        if times[0] <= 0.0:
            emit(0.0, x, v, {"h": h})
            frame = 1
    else:
        x, v, t = np.array(resume["x"]), np.array(resume["v"]), float(resume["t"])
        h = float(resume["h"])
        frame = int(resume["frame_index"]) + 1
        contact_step.restore(resume)
        previous = [(np.array(resume[f"ab_v{k}"]), float(resume[f"ab_h{k}"])) for k in (1, 2) if f"ab_v{k}" in resume]
    v_exact = True  # v is the velocity at x (not a contact step's mean motion)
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
                v = velocity(x, t).copy()
                v_exact = True
                listed = contact.refresh(x, v, step)
            if listed:
                previous = []
                x, v = contact_step(x, step, t, last, v)
                v_exact = last
                t = t_next if last else t + step
                counters.steps += 1
            elif numerics.integrator == "dp45":
                contact_step.forget()
                x_new, v_new, err = _rk_step(velocity, x, v, t, step, c, a, b, b_low, fsal=True)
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
                contact_step.forget()
                if previous:  # Adams–Bashforth (v is v(x), exact: a contact-free step follows one or a fresh v)
                    weights = adams_bashforth_weights(step, [h_k for _, h_k in previous])
                    increment = weights[0] * v
                    for w_k, (v_k, _) in zip(weights[1:], previous):
                        increment += w_k * v_k
                    x = x + increment
                else:
                    x, _, _ = _rk_step(velocity, x, v, t, step, c, a, b, None, fsal=False)
                if order:
                    previous = [(v, step)] + previous[:order - 2]
                t = t_next if last else t + step
                v = velocity(x, t).copy()
                counters.steps += 1
            _check_finite(x, t)
        history = {}
        for k, (v_k, h_k) in enumerate(previous, start=1):
            history.update({f"ab_v{k}": v_k, f"ab_h{k}": np.float64(h_k)})
        emit(t, x, v, {"h": h, **contact_step.state(), **history})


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
                contact.record(n_steps, worst)
            else:
                contact.force[:] = 0.0
                x = x + step * held
            v = u_held + gravity + contact.force / diameter
            t = end if n_sub == 1 else t + step
            counters.steps += 1
            _check_finite(x, t)
        t = t_next
        emit(t, x, v, {"u_held": u_held, "u_next": u_next, "boundary": boundary})


def adams_bashforth_weights(h: float, past: list[float]) -> list[float]:
    """Weights (w_0, w_1, …) of x' = x + Σ_k w_k v_{n−k} for a step h after the steps ``past`` (latest
    first; one → order 2, two → order 3): w_k = ∫_0^h L_k(τ) dτ, L_k the Lagrange basis through the step
    points τ = 0, −h_1, −(h_1 + h_2). Equal steps give h(3/2, −1/2) and h(23/12, −16/12, 5/12)."""
    if len(past) == 1:
        r = h / past[0]
        return [h * (1.0 + 0.5 * r), -h * 0.5 * r]
    h1, h2 = past
    cube, square = h**3 / 3.0, h**2 / 2.0
    return [(cube + (2.0 * h1 + h2) * square + h1 * (h1 + h2) * h) / (h1 * (h1 + h2)),
            -(cube + (h1 + h2) * square) / (h1 * h2),
            (cube + h1 * square) / (h2 * (h1 + h2))]


def _rk_step(velocity, x, v0, t, h, c, a, b, b_low, fsal):
    """One explicit RK step from (x, v0 = v(x)) at time t; ``velocity(x, t)``. Returns (x_new, v(x_new) if fsal
    else None, error)."""
    ks = [v0.copy()]
    for stage in range(1, len(c)):
        xs = x.copy()
        for coeff, k in zip(a[stage], ks):
            if coeff:
                xs += (h * coeff) * k
        if fsal and stage == len(c) - 1:
            ks.append(velocity(xs, t + c[stage] * h).copy())
            break
        ks.append(velocity(xs, t + c[stage] * h).copy())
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


def _inertial_state(u, fluid_acceleration, slip, followed) -> dict[str, np.ndarray]:
    """The inertial stepping's own resume state; the added-mass velocity only where it is not u (SD), so the
    far-field models' checkpoints are as before."""
    state = {"u": u, "fluid_acceleration": fluid_acceleration, "slip": slip}
    if followed is not u:
        state["added_mass_velocity"] = followed
    return state


def _run_inertial(scene: Scene, fluid: FluidVelocity, contact: ContactModel, counters: _Counters,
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
        followed = u  # the velocity the added-mass term follows (`FluidVelocity.added_mass_velocity`): at rest
        t = 0.0
        frame = 0
        if times[0] <= 0.0:
            emit(0.0, x, v, _inertial_state(u, fluid_acceleration, slip, followed))
            frame = 1
    else:
        x, v, t = np.array(resume["x"]), np.array(resume["v"]), float(resume["t"])
        u, fluid_acceleration = np.array(resume["u"]), np.array(resume["fluid_acceleration"])
        followed = np.array(resume["added_mass_velocity"]) if "added_mass_velocity" in resume else u
        slip = np.array(resume["slip"])
        frame = int(resume["frame_index"]) + 1
    for t_next in times[frame:]:
        n_sub = max(1, math.ceil((t_next - t) / numerics.dt - 1e-9))
        h = (t_next - t) / n_sub
        kappa = (tau / (h + tau)).ravel()
        # Under Stokesian dynamics the old velocity's lag term is dropped (x' = x + h v', the scheme's own
        # h ≫ τ limit): φ1 relaxes v toward v' on the isolated particle's τ, but lubrication relaxes a near
        # pair's relative velocity on τ × (lubricated / isolated mobility) ≪ h, so carrying (v − v')φ1 over
        # the step drove such pairs into each other — measured in thesis set 3 (St = 0.004, h/τ ≈ 0.5):
        # overlaps of 0.06 d̄ after 13 steps, 0.9 d̄ after 24, with the contact force at 10³ weights;
        # without it, no contact in the first 33 steps (docs/decisions.md, "Dense droplets").
        relax = 0.0 if case.hydrodynamics == "stokesian" else phi1(h / tau.ravel())[:, None]
        for sub in range(n_sub):
            fluid.clock.t = t + (sub + 0.5) * h  # the step's solve and velocity are at its midpoint
            near = contact.refresh(x, v, h)
            contact_force = 0.0
            if near:
                contact.evaluate(x, v, mass)
                contact_force = contact.force / diameter
            x_mid = x + 0.5 * h * v
            # a contact model acting inside the evaluations (Stokesian dynamics): its force at the midpoint, in the solve
            forcing = contact.evaluation_slip(x_mid, gravity + added_mass * fluid_acceleration + contact_force)
            rhs = (h * forcing + tau * v) / (h + tau)
            slip, report = fluid.solve_slip(x_mid, rhs, kappa, slip, numerics.solver, scene.solver_tol,
                                            numerics.solver_max_iter, numerics.anderson_depth)
            counters.solver_iterations += report.iterations
            counters.solver_residual = max(counters.solver_residual, report.residual)
            u_new = fluid(x_mid, slip)
            v_new = u_new + slip
            x_new = x + h * (v_new + (v - v_new) * relax)
            if near:
                held = u_new + gravity + added_mass * fluid_acceleration
                x_sub, v_sub, members = contact.inertial_substeps(x, v, held, tau[:, 0], mass,
                                                                  contact.fluid_spin(x_mid, slip), h, t)
                x_new[members] = x_sub[members]
                v_new[members] = v_sub[members]
            x = x_new
            followed_new = fluid.added_mass_velocity(x_mid, slip, u_new)
            fluid_acceleration = (followed_new - followed) / h
            u, v, followed = u_new, v_new, followed_new
            counters.steps += 1
        t = t_next
        _check_finite(x, t)
        emit(t, x, v, _inertial_state(u, fluid_acceleration, slip, followed))
