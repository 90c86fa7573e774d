"""Cost estimates of jobs before they run (`segdrop plan`): a quick calibration, not a promise.

wall ≈ fluid steps × pair sums per step × seconds per pair sum × overhead, where the seconds per
pair sum are measured here once per (N, kernel) on a random cloud (N capped at 4000, then scaled by
N², the cost of the direct sum), pair sums per step are those of the integrator (rk4: 4; heun: 2;
euler, ab2 and ab3: 1; inertial: 4, counting its solve) — but in an overdamped droplet with contacts a
share f of the steps (`contact_step_fraction`: 1 − e^−E, E the pairs expected within the contact list's
reach of the placed droplet) has a pair near contact, and a contact step costs those of
`numerics.contact_steps` (heun: 2, ab2: 1), and an Adams–Bashforth step after one restarts with Heun —,
the direct pair sum is timed in the case's `numerics.precision` (mixed:
`kernels.direct`), the particle-convected variant costs ≈ 6 pair sums per evaluation (its
fixed point, measured: docs/decisions.md), and the overhead of contacts and I/O is that of the thesis case with
contacts (`segdrop bench contacts`: wall / pair sums 1.78 with heun, 2.16 with ab2) — added, in the contact
steps, as work that grows as N from its share at N0 = 300, since the pair sums grow as N² — and 1.2× in
steps without contacts; every job adds
JOB_SETUP_SECONDS before its first step.
With the treecode (``numerics.pair_sum``: tree, or auto from `dynamics.TREE_CROSSOVER` particles) a
pair sum is one treecode evaluation timed here at the case's tree_tol, ε and ν* on a uniform one-kind
cloud (N capped at TREE_CALIBRATION_CAP, then scaled by N^1.15, the tree's measured growth). Stokesian dynamics
(``case.hydrodynamics: stokesian``): every step is the RK scheme's evaluations, each one factorisation
of the resistance matrix timed here once per N on a φ = 0.3 droplet placed as SD places one (N capped at
STOKESIAN_CALIBRATION_CAP, then scaled by N³, the Cholesky's cost); the iterative solver's at the case's φ,
past 600 particles its RPY products scaled by N² and the rest as the pairs (`seconds_per_stokesian_evaluation`),
plus the far field's Oseen and Stokes sums for the ambient flow, overhead 1.1.
The multi-rate far field (``numerics.far_field_every`` = k, far-field hydrodynamics): a pair sum costs 1/k of a
full one plus (1 − 1/k) carried evaluations (`carried_seconds`: the near list and the near pairs' change, linear
in N); ``auto`` is planned as single-rate (its interval is only known as it runs: an upper bound).
Walls (`case.walls`, `case.vessel`; `inputs.sweep.wall_method`) add to every evaluation what `wall_seconds`
measures on the case's own placed droplet and mesh — the images' sum, or the surface method's field at the panels,
its two triangular solves and the panels' flow (on the walls' clock, `numerics.wall_every`, the panels' flow alone
plus a refresh's solves once an interval: `_clocked_share`) (the same for Stokesian dynamics' surface walls, whose ambient flow
is that reflection; their near spheres' images are not counted: at N0 = 40 beside two walls they cost about as much
again, docs/decisions.md "Walls"), or the exact wall's images in the SD mobility — and to the job its one-time set-up (the
panels' LU factorisation).
"""
from __future__ import annotations

import functools
import time

import numpy as np

from ..inputs.sweep import ResolvedCase
from ..model.far_field import resolve_summation
from ..model.scene import resolve_dynamics
from ..inputs.dimensionless import derive

CALIBRATION_CAP = 4000
PAIR_SUMS_PER_STEP = {"rk4": 4.0, "heun": 2.0, "euler": 1.0, "ab2": 1.0, "ab3": 1.0, "dp45": 6.0}
PAIR_SUMS_PER_CONTACT_STEP = {"heun": 2.0, "ab2": 1.0}
CONTACT_OVERHEAD = {"heun": 1.8, "ab2": 2.2}  # wall / pair sums of the thesis case, bench contacts
CONTACT_REFERENCE_N0 = 300  # the thesis case, where CONTACT_OVERHEAD was measured
# a job's fixed cost before its first step (a worker loading the cached kernels, placing the droplet, opening
# its writer): a t* = 0.01 quickstart job's wall_time, 0.52-0.60 s on the 2-core Zen 3 — most of a short job
JOB_SETUP_SECONDS = 0.5
PARTICLE_CONVECTION_FACTOR = 6.0
FREE_STEP_OVERHEAD = 1.2  # wall / pair sums of a step without contacts
ADAMS_BASHFORTH = ("ab2", "ab3")
# the multi-rate far field's carried evaluation (`model.multirate`), 2-core Zen 3: 2.3 µs a particle (its near
# list) + 0.17 µs a near neighbour (two pair terms), measured at N = 3000 (ε = 0.004: no neighbours, 6.9 ms) and
# N = 10^4 (radius 0.02 in a unit ball: 41 neighbours, 93 ms)
CARRIED_SECONDS_PER_PARTICLE = 2.3e-6
CARRIED_SECONDS_PER_NEIGHBOUR = 1.7e-7


def carried_seconds(n: int, phi: float, near: float) -> float:
    """Seconds of one carried multi-rate evaluation of n particles at phi = Σ (d_n/L)³ (`inputs.dimensionless`):
    in a droplet of radius L each particle's neighbours within the switch's outer radius (near + 1 diameters)
    number ≈ N (near + 1)³ d³/L³ = phi (near + 1)³."""
    neighbours = phi * (near + 1.0) ** 3
    return n * (CARRIED_SECONDS_PER_PARTICLE + CARRIED_SECONDS_PER_NEIGHBOUR * neighbours)


def expected_listed_pairs(resolved: ResolvedCase) -> float:
    """E: the pairs expected within the contact list's reach (r_i + r_j + skin, `ContactState.refresh`) in
    the case's droplet as placed — explicit positions: their count; else centres uniform in the droplet's
    unit-diameter sphere without overlaps: N(N − 1)/2 pairs, each listed with the probability that its
    shell r_i + r_j < r < r_i + r_j + s holds the other centre, (4/3)π((a + s)³ − a³) / (π/6), averaged
    over the pairs' a = r_i + r_j (from the first and second moments of the radii of seed 0's population;
    exact for i ≠ j). Boundary losses (the shells that reach out of the sphere: ~1% here) are neglected."""
    from ..model.population import make_population, particle_count

    case = resolved.case
    population_rng = np.random.Generator(np.random.PCG64(resolved.seed_sequence(0).spawn(2)[0]))  # as initial_state
    population = make_population(case, population_rng, particle_count(case, population_rng))
    radius = 0.5 * case.eps * population.diameter
    skin = case.contact.skin * case.eps
    n = radius.shape[0]
    if n < 2:
        return 0.0
    if case.initial is not None:
        from ..kernels import neighbours

        x = np.ascontiguousarray(np.asarray(case.initial.positions, dtype=float).reshape(-1, 3))
        return float(len(neighbours.neighbour_pairs(x, radius, skin)))
    total, squares = float(radius.sum()), float(np.sum(radius**2))
    ordered = n * (n - 1)
    mean_a = 2.0 * (n - 1) * total / ordered  # Σ_{i≠j} (r_i + r_j) / (n(n − 1))
    mean_a2 = (2.0 * (n - 1) * squares + 2.0 * (total**2 - squares)) / ordered
    shell = 3.0 * mean_a2 * skin + 3.0 * mean_a * skin**2 + skin**3  # ⟨(a + s)³ − a³⟩
    return float(0.5 * ordered * 8.0 * shell)  # (4/3)π / (π/6) = 8


def contact_step_fraction(resolved: ResolvedCase) -> float:
    """The estimated share of an overdamped case's fluid steps that are contact steps: 1 − e^−E (the
    chance that the placed droplet lists a pair, E from `expected_listed_pairs`), as if the listed pairs
    stayed listed and no others came: the thesis case (E ≈ 50) and N0 = 10^4, ε = 0.02 (E ≈ 7600) give 1;
    configs/droplet_1e5.yaml (E = 0.16) gives 0.15, where its measured run (seed 0: none listed at the start)
    took no contact step. Why: counting every step of a case with contacts on as a contact step put that
    droplet's ab3 run at Heun's cost (+54% on the 2-core Zen 3)."""
    if not resolved.case.contact.enabled:
        return 0.0
    return float(-np.expm1(-expected_listed_pairs(resolved)))


@functools.lru_cache(maxsize=64)
def seconds_per_pair_sum(n: int, kernel: str, precision: str = "double") -> float:
    """Measured wall time of one pair sum of n particles ('oseen', 'stokes' or 'particle') in
    ``numerics.precision`` double or mixed."""
    from ..kernels.direct import PRECISION_OF, PairSumWorkspace
    from ..kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP, STOKES

    m = min(n, CALIBRATION_CAP)
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.5, 0.5, (m, 3))
    radius = np.full(m, 0.02)
    slip = np.tile([0.0, -1.0, 0.0], (m, 1))
    if kernel == "particle":
        ws = PairSumWorkspace(radius, 1.44, OSEEN_PARTICLE, PRECISION_OF[precision])
        run = functools.partial(ws.velocity, x, slip, 10.0 * slip)
    else:
        ws = PairSumWorkspace(radius, 1.44, OSEEN_SLIP if kernel == "oseen" else STOKES, PRECISION_OF[precision])
        run = functools.partial(ws.velocity, x, slip)
    run()
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return float(best * (n / m) ** 2)


STOKESIAN_CALIBRATION_CAP = 400
ITERATIVE_CALIBRATION_SIZE = 600
GMRES_GROWTH = 0.15  # GMRES products ∝ N^0.15 (docs/validation-dense.md: 54 → 62 → 70 at φ = 0.5, N = 600 → 3200)
PAIR_GROWTH = 1.15  # pairs within the cut-off ∝ N^1.15 as the surface's share falls (73 → 95 per sphere, same rows)


def best_solve_seconds(solver, x: np.ndarray, force: np.ndarray, repeats: int) -> float:
    """The shortest of ``repeats`` Stokesian solves at x (N, 3), each at a fresh configuration (x scaled by
    1 + 1e-12 k, so that every solve factorises), for forces (N, 3)."""
    best = np.inf
    for k in range(repeats):  # the first solves may meet OpenMP threads still spinning from the pair-sum calibration
        start = time.perf_counter()
        solver.solve(x * (1.0 + 1e-12 * k), force)
        best = min(best, time.perf_counter() - start)
    return float(best)


@functools.lru_cache(maxsize=16)
def _iterative_solve(n: int, phi: float, stresslets: bool = False) -> tuple[float, float, float]:
    """(seconds per solve, mobility products per solve, seconds per product) of the iterative solver on
    the droplet SD places (`population.dense_droplet`) of n spheres at φ: RPY products (FT), or FTS
    grand-mobility products (RPY + stresslet couplings) with ``stresslets``, GMRES's and the stresslet
    conjugate gradients' together."""
    from ..kernels.products import rpy_apply
    from ..kernels.stresslets import stresslet_apply
    from ..model.population import dense_droplet
    from ..model.stokesian.iterative import StokesianIterative

    x, radius = dense_droplet(n, min(max(phi, 0.01), 0.55), np.random.SeedSequence(n))
    solver = StokesianIterative(radius, stresslets=stresslets)
    seconds = best_solve_seconds(solver, x, radius[:, None] * np.array([0.0, -1.0, 0.0]), 2)
    products = (solver.iterations + solver.stresslet_products) / solver.solves
    f, u, w, s, e = np.ones((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.zeros((n, 6)), np.empty((n, 6))
    product = np.inf
    for _ in range(5):
        start = time.perf_counter()
        rpy_apply(x, radius, f, f, u, w)
        if stresslets:
            stresslet_apply(x, radius, f, f, s, u, w, e)
        product = min(product, time.perf_counter() - start)
    return seconds, products, float(product)


@functools.lru_cache(maxsize=64)
def seconds_per_stokesian_evaluation(n: int, solver: str = "dense", phi: float = 0.3, stresslets: bool = False) -> float:
    """Measured wall time of one Stokesian-dynamics evaluation (assembly, factorisations, solve) of n
    particles. Dense: on a φ = 0.3 droplet placed as SD places one, scaled past the calibration's size by N³ (FT, or FTS with
    ``stresslets``). Iterative (FT or FTS): on
    the droplet SD places at the case's φ — its GMRES products grow with φ (1.6× the time at φ = 0.5 as
    at 0.3, docs/validation-dense.md) — at n itself up to ITERATIVE_CALIBRATION_SIZE; past it the solve at
    that size is split into its RPY products (timed alone: the N² part) and the rest (pair blocks and
    preconditioner: as the pairs), each scaled by its power, times the GMRES count's slow growth."""
    if solver == "iterative":
        if n <= ITERATIVE_CALIBRATION_SIZE:
            return _iterative_solve(n, phi, stresslets)[0]
        seconds, products, product = _iterative_solve(ITERATIVE_CALIBRATION_SIZE, phi, stresslets)
        scale = n / ITERATIVE_CALIBRATION_SIZE
        quadratic = min(products * product, seconds)
        return float(scale**GMRES_GROWTH * (quadratic * scale**2 + (seconds - quadratic) * scale**PAIR_GROWTH))
    from ..model.stokesian.solver import StokesianResistance

    from ..model.population import dense_droplet

    m = min(n, STOKESIAN_CALIBRATION_CAP)
    # placed as SD places a droplet (every gap ≥ 0.01 d̄): uniform random centres overlap deeply, where the FTS
    # mobility (its couplings held at contact distance) need not be positive definite — `plan` of a dense FTS
    # case stopped with "the RPY mobility is not positive definite" on such a calibration
    x, radius = dense_droplet(m, 0.3, np.random.SeedSequence(m))
    force = np.tile([0.0, -1.0, 0.0], (len(x), 1)) * radius[:, None]
    best = best_solve_seconds(StokesianResistance(radius, stresslets=stresslets), x, force, 4)
    return float(best * (n / len(x)) ** 3) if n > len(x) else float(best)


TREE_CALIBRATION_CAP = 100_000
TREE_GROWTH = 1.15  # treecode seconds ∝ N^1.15 (docs/performance.md, treecode: fitted slope 10^4 → 10^6, compact)


@functools.lru_cache(maxsize=16)
def seconds_per_tree_evaluation(n: int, eps: float, nu: float, tol: float, kernel: str) -> float:
    """Measured wall time of one treecode evaluation ('oseen' or 'stokes') at tree_tol of n particles: a
    uniform one-kind cloud of min(n, TREE_CALIBRATION_CAP) spheres of diameter eps in a sphere of diameter
    1 at the case's ν*, slips −e_y, best of 2 after an untimed one; past the cap × (n/cap)^TREE_GROWTH.
    Why measured at the case's ε and ν*, not a constant × the direct sum: the tree's cost per particle
    depends on the exponent range and on how far a cluster's wake reaches — the benchmark cloud's
    constant (ν* = 60) put configs/droplet_1e5.yaml (ν* = 1.44) at 0.88 s an evaluation on the 2-core
    Zen 3 against 2.07 s measured; this calibration measures 1.82 s there."""
    from ..model.scene import tree_cloud
    from ..kernels import tree
    from ..kernels.fields import OSEEN_SLIP, STOKES

    m = min(n, TREE_CALIBRATION_CAP)
    x, radius, slip, _, _ = tree_cloud(m, eps)  # `segdrop bench tree`'s compact one-kind cloud (its ν* not used)
    code = tree.Treecode.for_tolerance(radius, nu, OSEEN_SLIP if kernel == "oseen" else STOKES, tol)
    code.velocity(x, slip)
    best = np.inf
    for _ in range(2):
        start = time.perf_counter()
        code.velocity(x, slip)
        best = min(best, time.perf_counter() - start)
    return float(best * (n / m) ** TREE_GROWTH)


def job_seconds(case: ResolvedCase) -> float:
    """Estimated wall time (s) of one job of a resolved case: JOB_SETUP_SECONDS, its walls' set-up and its steps."""
    c, numerics = case.case, case.numerics
    if c.N0 < 2:
        return 0.0
    return JOB_SETUP_SECONDS + wall_seconds(case)[0] + _steps_seconds(case)


def wall_seconds(case: ResolvedCase) -> tuple[float, float]:
    """(set-up, per evaluation) seconds of the case's walls (module doc); (0, 0) without walls."""
    from ..inputs.sweep import wall_method

    if wall_method(case.case, case.numerics) is None:
        return 0.0, 0.0
    return _wall_calibration(case.case.model_dump_json(), case.numerics.model_dump_json())


def _best_of(call, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return float(best)


# The walls on their own clock: steps between refreshes that `auto` is planned with — measured on the thesis's set 3 in
# its vessel (1305 steps, 204 refreshes at wall_tol 1e-4: the slips' jitter sets it; a calmer droplet refreshes less
# often, so this is an upper bound) — and the walls' solves a refresh makes (overdamped: its first stage; inertial:
# the slip solve's walls' rounds, 476 solves over those 204 refreshes)
PLAN_WALL_INTERVAL = 6.4
WALL_REFRESH_SOLVES = {False: 1.0, True: 2.3}


@functools.lru_cache(maxsize=16)
def _wall_calibration(case_json: str, numerics_json: str) -> tuple[float, float]:
    """`wall_seconds` measured on the case's placed droplet (seed 0): a walled evaluation less a free one (after an
    untimed pair), best of 3; the set-up the walls' layer construction."""
    from ..inputs.schema import Case, Numerics
    from ..inputs.sweep import wall_method
    from ..model.boundaries import boundary_layer
    from ..model.far_field import PairSum, gravity_slip
    from ..model.scene import build_scene

    c, numerics = Case.model_validate_json(case_json), Numerics.model_validate_json(numerics_json)
    scene = build_scene(ResolvedCase(case=c, numerics=numerics, swept=()), 0)
    x, hydro = scene.positions, scene.hydrodynamics
    slip = gravity_slip(scene.population.settling_speed)
    method = wall_method(c, numerics)
    if method == "stokesian":  # the exact wall's images in the SD mobility: a factorisation with them less without
        from ..model.stokesian.solver import StokesianResistance

        walls = [(w.point, w.unit_normal()) for w in c.walls]
        free = StokesianResistance(hydro.radius)
        walled = StokesianResistance(hydro.radius, walls=walls)
        seconds = []
        for solver in (free, walled):
            solver.factor(x)
            seconds.append(_best_of(lambda: (setattr(solver, "_x", None), solver.factor(x)), 2))
        return 0.0, max(seconds[1] - seconds[0], 0.0)
    free = PairSum(hydro)
    kwargs = {"convection": 2.0 * slip} if hydro.particle_convected else {}
    start = time.perf_counter()
    layer = boundary_layer(PairSum(hydro), scene)  # the images' layer, or the surface method's (its LU here)
    setup = time.perf_counter() - start
    clock = getattr(layer, "wall_clock", None)
    if clock is not None:  # a refresh's cost: the walls solved at every call
        from ..model.wall_clock import WallClock

        layer.walls_reflection.clock = WallClock(1, numerics.dt, numerics.wall_tol, layer.clock)
    layer(x, slip, **kwargs), free(x, slip, **kwargs)  # untimed: first calls
    free_seconds = _best_of(lambda: free(x, slip, **kwargs))
    per_evaluation = max(float(_best_of(lambda: layer(x, slip, **kwargs)) - free_seconds), 0.0)
    if clock is None or clock.single_rate:
        return float(setup), per_evaluation
    held = _best_of(lambda: (layer.clearance(x), layer.reflection.velocity(x, layer.traction)))
    return float(setup), _clocked_share(per_evaluation, float(held), clock, c, numerics)


def _clocked_share(refresh: float, held: float, clock, c, numerics) -> float:
    """The walls' mean share of an evaluation on their clock (`model.wall_clock`): held evaluations cost the panels'
    flow at the particles, and every refresh WALL_REFRESH_SOLVES walls' solves (rounds, inertial; one, overdamped)
    over the step's evaluations, once per interval — ``wall_every``, or for auto PLAN_WALL_INTERVAL."""
    params = derive(c.N0, c.eps, c.chi, c.Re_d)
    dynamics = resolve_dynamics(c, numerics, params.St)
    per_step = 4.0 if dynamics == "inertial" else PAIR_SUMS_PER_STEP[numerics.integrator]
    interval = PLAN_WALL_INTERVAL if clock.auto else float(clock.every)
    solves = WALL_REFRESH_SOLVES[dynamics == "inertial"]
    return held + refresh * min(1.0, solves / (per_step * interval))


def _steps_seconds(case: ResolvedCase) -> float:
    """The steps' part of `job_seconds` (the module doc's model)."""
    c, numerics = case.case, case.numerics
    params = derive(c.N0, c.eps, c.chi, c.Re_d)
    dynamics = resolve_dynamics(c, numerics, params.St)
    per_step = 4.0 if dynamics == "inertial" else PAIR_SUMS_PER_STEP[numerics.integrator]
    overhead = 1.9 if c.contact.enabled else FREE_STEP_OVERHEAD
    contact_share = 0.0
    if dynamics == "overdamped" and c.contact.enabled:
        overhead = CONTACT_OVERHEAD[numerics.contact_steps]
        contact_share = contact_step_fraction(case)
    if numerics.fluid_step is not None:
        steps, per_step = numerics.t_end / numerics.fluid_step, 1.0
    else:
        steps = numerics.t_end / numerics.dt
    kernel = "stokes" if c.interaction == "stokes" else "oseen"
    summation = resolve_summation(numerics.pair_sum, c.N0)
    precision = numerics.precision if summation == "direct" else "double"
    seconds = seconds_per_pair_sum(c.N0, kernel, precision)
    if c.interaction == "oseen" and c.oseen_velocity == "particle":
        seconds = seconds_per_pair_sum(c.N0, "particle", precision) * PARTICLE_CONVECTION_FACTOR
    if summation == "tree":
        tree_seconds = seconds_per_tree_evaluation(c.N0, c.eps, params.nu, numerics.tree_tol, kernel)
        seconds = tree_seconds * seconds / seconds_per_pair_sum(c.N0, kernel, precision)  # (particle: its factor)
    if numerics.far_field_every not in (1, "auto") and c.hydrodynamics != "stokesian":
        every = float(numerics.far_field_every)
        seconds = seconds / every + (1.0 - 1.0 / every) * carried_seconds(c.N0, params.phi, numerics.far_field_near)
    walls = wall_seconds(case)[1]  # every evaluation's walls (module doc)
    seconds += walls
    if c.hydrodynamics != "stokesian" and dynamics == "overdamped":
        # the rest of a step (contacts, lists, output) grows as N, the pair sums as N²: the thesis case's overhead
        # is that share at N0 = 300, so the rest of a step is (overhead − 1) × its pair sums there, × N/300 (one
        # overhead factor at every N overestimated N0 = 10^4, 2-core Zen 3: 30.9 min against 18.8 measured; and the
        # 10^5 droplet's contact-free steps, where 1.2 predicted 0.73 s a step beside its pair sums against 0.13 s)
        reference = seconds_per_pair_sum(CONTACT_REFERENCE_N0, kernel, precision) * c.N0 / CONTACT_REFERENCE_N0
        contact = 0.0
        if c.contact.enabled:
            contact_sums = 1.0 if numerics.fluid_step is not None else PAIR_SUMS_PER_CONTACT_STEP[numerics.contact_steps]
            contact = contact_share * contact_sums * (seconds + (overhead - 1.0) * reference)
        free_sums = per_step
        if numerics.integrator in ADAMS_BASHFORTH and numerics.fluid_step is None:
            # a contact-free step after a contact step restarts with Heun's 2: at most f(1 − f) of the steps
            # (the listed pairs change between independent steps; persisting pairs make it rarer)
            free_sums += contact_share * (PAIR_SUMS_PER_STEP["heun"] - per_step)
        free = (1.0 - contact_share) * free_sums * (seconds + (FREE_STEP_OVERHEAD - 1.0) * reference)
        return float(steps * (contact + free))
    if c.hydrodynamics == "stokesian":
        per_step = 4.0 if dynamics == "inertial" else PAIR_SUMS_PER_STEP[numerics.integrator]
        far = 2.0 * seconds if c.interaction == "oseen" else 0.0  # the ambient flow's two far-field sums
        from ..model.stokesian.layer import reuses_factorisation, solver_kind

        from ..inputs.sweep import wall_method

        solver = solver_kind(numerics.stokesian_solver, c.N0, c.stresslets,
                             reuses_factorisation(dynamics, c.interaction, c.oseen_velocity),
                             wall_method(c, numerics) == "stokesian")
        phi = round(params.phi, 2)  # the calibration's φ (rounded: one calibration per case family)
        seconds = seconds_per_stokesian_evaluation(c.N0, solver, phi if solver == "iterative" else 0.3, c.stresslets)
        seconds, overhead = seconds + far + walls, 1.1
    return float(steps * per_step * seconds * overhead)


def human(seconds: float) -> str:
    """'42 s', '3.5 min', '2.1 h'."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"
