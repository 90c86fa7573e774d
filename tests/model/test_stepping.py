"""Overdamped and inertial dynamics, the fluid solve and the integrators (SPEC §5)."""
import math

import numpy as np
import pytest

from segdrop.inputs.schema import Case, Numerics
from segdrop.model.far_field import PairSum, gravity_slip, relaxation_time
from segdrop.model.slip_solve import solve_slip
from segdrop.inputs.dimensionless import derive
from segdrop.errors import SolverError
from segdrop.model.stepping import INTEGRATOR_ORDER, integrate
from segdrop.model.scene import Scene, build_scene
from segdrop.model.population import make_population

from conftest import resolved


def run_scene(scene):
    frames = []
    integrate(scene, frames.append)
    return frames


def explicit_scene(positions, numerics, **case):
    positions = np.asarray(positions, float)
    c = Case(N0=len(positions), initial={"positions": positions.tolist()}, **case)
    pop = make_population(c, np.random.default_rng(0))
    return Scene(positions=positions, population=pop, case=c, numerics=numerics)


@pytest.mark.parametrize("dynamics", ["overdamped", "inertial"])
@pytest.mark.parametrize("Re_d,density,diameter", [(10.0, 1.0, 1.0), (360.0, 1.7, 0.6), (0.01, 0.4, 1.3)])
def test_single_particle_falls_at_its_settling_speed(dynamics, Re_d, density, diameter):
    c = Case(N0=1, Re_d=Re_d, dynamics=dynamics, initial={"positions": [[0.1, 0.2, 0.3]], "diameter": [diameter],
                                                          "density": [density]})
    pop = make_population(c, np.random.default_rng(0))
    pop_tau = relaxation_time(derive(1, c.eps, c.chi, Re_d).St, pop.diameter, pop.density, c.chi)[0]
    t_end = 1.0 if dynamics == "overdamped" else max(1.0, 60 * pop_tau)  # inertial: starts from rest
    scene = Scene(np.array([[0.1, 0.2, 0.3]]), pop, c, Numerics(t_end=t_end, output_every=t_end / 2, dt=0.01))
    frames = run_scene(scene)
    expected = density * diameter**2
    np.testing.assert_allclose(frames[-1].v[0], [0.0, -expected, 0.0], rtol=1e-12, atol=1e-14)
    if dynamics == "overdamped":
        assert frames[-1].x[0, 1] == pytest.approx(0.2 - expected * 1.0, rel=1e-12)


@pytest.mark.parametrize("dynamics", ["overdamped", "inertial"])
def test_two_spheres_one_above_the_other_fall_together(dynamics):
    eps, gap = 0.04, 0.1
    t_end = 1.0 if dynamics == "overdamped" else 4.0  # inertial starts from rest (tau ~ 0.03 here)
    scene = explicit_scene([[0, 0, 0], [0, gap, 0]], Numerics(t_end=t_end, output_every=0.25, dt=0.01, solver_tol=1e-14),
                           eps=eps, interaction="stokes", dynamics=dynamics)
    frames = run_scene(scene)
    a = eps / 2
    speed = 1 + 1.5 * a / gap - 0.5 * (a / gap) ** 3  # Stokes sphere field on its axis
    final = frames[-1]
    assert final.x[1, 1] - final.x[0, 1] == pytest.approx(gap, rel=1e-12)
    np.testing.assert_allclose(final.v[:, 1], -speed, rtol=1e-10)


def test_initial_mean_fall_velocity_of_uniform_cloud():
    """Stokes limit, t = 0: mean of 1 + sum_j (3a/4)(1/r + y^2/r^3) over i.i.d. points in the sphere
    is 1 + (6/5)(N0 - 1) eps. Tolerance 1.5%: the no-overlap rule removes pairs closer than d
    (a 0.8% bias at eps = 0.04, estimated from the pair-distance density 3 r^2 / R^3), plus 3
    standard errors of the 10-seed mean (0.4%)."""
    n0, eps = 300, 0.04
    means = []
    for seed in range(10):
        scene = build_scene(resolved(N0=n0, eps=eps, interaction="stokes"), seed)
        pair_sum = PairSum(scene.hydrodynamics)
        slip = gravity_slip(scene.population.settling_speed)
        means.append(-(pair_sum(scene.positions, slip) + slip)[:, 1].mean())
    assert np.mean(means) == pytest.approx(1 + 1.2 * (n0 - 1) * eps, rel=0.015)


def trajectory_error(integrator, dt, reference):
    scene = build_scene(resolved(N0=50, dynamics="overdamped", contact={"enabled": False}, numerics=Numerics(t_end=0.25, output_every=0.25, dt=dt, integrator=integrator)), 1)
    return np.max(np.abs(run_scene(scene)[-1].x - reference))


@pytest.mark.parametrize("integrator", ["euler", "heun", "ab2", "ab3", "rk4"])
def test_measured_convergence_order_matches_nominal(integrator):
    ref_scene = build_scene(resolved(N0=50, dynamics="overdamped", contact={"enabled": False}, numerics=Numerics(t_end=0.25, output_every=0.25, dt=0.25 / 512,
                                                              integrator="rk4")), 1)
    reference = run_scene(ref_scene)[-1].x
    dts = {"euler": (0.25 / 64, 0.25 / 128), "heun": (0.25 / 16, 0.25 / 32), "ab2": (0.25 / 16, 0.25 / 32),
           "ab3": (0.25 / 32, 0.25 / 64),  # (its Heun start keeps 16 → 32 steps at 2.7, pre-asymptotic)
           "rk4": (0.25 / 8, 0.25 / 16)}[integrator]
    errors = [trajectory_error(integrator, dt, reference) for dt in dts]
    order = math.log2(errors[0] / errors[1])
    assert order == pytest.approx(INTEGRATOR_ORDER[integrator], abs=0.3)


@pytest.mark.parametrize("integrator", ["ab2", "ab3"])
def test_adams_bashforth_takes_one_pair_sum_a_step_and_keeps_its_order_with_uneven_steps(integrator):
    """ab2/ab3 (Adams–Bashforth, variable steps): one pair sum per step after the Heun start (1 for v(x0) +
    2 for the Heun step + 1 per later step), and the nominal order where frames force unequal steps
    (frame times 0.1 and 0.25 at dt = 0.25/16 and 0.25/32 (ab3: /64, /128): steps of two lengths)."""
    ref_scene = build_scene(resolved(N0=50, dynamics="overdamped", contact={"enabled": False},
                                     numerics=Numerics(t_end=0.25, output_every=0.25, dt=0.25 / 512, integrator="rk4")), 1)
    reference = run_scene(ref_scene)[-1].x
    errors = []
    # (ab3's measured orders on this run: 2.99, 2.65, 2.83 from 16 → 32 to 64 → 128 steps — the frame at 0.1
    # gives each dt its own pair of step lengths, so the error constant moves; the finest pair is used)
    for dt in ((0.25 / 16, 0.25 / 32) if integrator == "ab2" else (0.25 / 64, 0.25 / 128)):
        scene = build_scene(resolved(N0=50, dynamics="overdamped", contact={"enabled": False},
                                     numerics=Numerics(t_end=0.25, output_times=[0.1, 0.25], dt=dt, integrator=integrator)), 1)
        frames = run_scene(scene)
        last = frames[-1].diagnostics
        assert last["kernel_evaluations"] == last["steps"] + 2
        errors.append(np.max(np.abs(frames[-1].x - reference)))
    assert math.log2(errors[0] / errors[1]) == pytest.approx(INTEGRATOR_ORDER[integrator], abs=0.3)


def test_adams_bashforth_weights_integrate_polynomials_exactly():
    """The variable-step weights integrate a polynomial of degree < order exactly over the step."""
    from segdrop.model.stepping import adams_bashforth_weights

    h, h1, h2 = 0.3, 0.17, 0.41
    points = np.array([0.0, -h1, -h1 - h2])
    for past, degrees in (([h1], (0, 1)), ([h1, h2], (0, 1, 2))):
        weights = adams_bashforth_weights(h, past)
        for degree in degrees:
            exact = h ** (degree + 1) / (degree + 1)
            assert sum(w * p**degree for w, p in zip(weights, points)) == pytest.approx(exact, rel=1e-13)
    assert adams_bashforth_weights(1.0, [1.0, 1.0]) == pytest.approx([23 / 12, -16 / 12, 5 / 12], rel=1e-15)


def test_adaptive_dp45_meets_its_tolerance():
    ref_scene = build_scene(resolved(N0=50, dynamics="overdamped", contact={"enabled": False}, numerics=Numerics(t_end=0.25, output_every=0.25, dt=0.25 / 512)), 1)
    reference = run_scene(ref_scene)[-1].x
    scene = build_scene(resolved(N0=50, dynamics="overdamped", contact={"enabled": False}, numerics=Numerics(t_end=0.25, output_every=0.25, integrator="dp45", tol=1e-7)), 1)
    frames = run_scene(scene)
    assert np.max(np.abs(frames[-1].x - reference)) < 1e-5
    assert frames[-1].diagnostics["steps"] > 1


def test_inertial_approaches_overdamped_as_stokes_number_shrinks():
    """Difference between inertial and overdamped trajectories shrinks proportionally to St (via Re_d)."""
    diffs = []
    for Re_d in (1.0, 0.1, 0.01):  # St = Re_p eps / (18 chi) is proportional to Re_d
        base = dict(N0=30, Re_d=Re_d, interaction="stokes", contact={"enabled": False})
        numerics = Numerics(t_end=0.2, output_every=0.2, dt=0.002, solver_tol=1e-12)
        over = run_scene(build_scene(resolved(numerics=numerics, dynamics="overdamped", **base), 2))[-1]
        iner = run_scene(build_scene(resolved(numerics=numerics, dynamics="inertial", **base), 2))[-1]
        diffs.append(np.max(np.abs(over.x - iner.x)))
    assert diffs[1] / diffs[0] == pytest.approx(0.1, rel=0.25)
    assert diffs[2] / diffs[1] == pytest.approx(0.1, rel=0.25)


def test_inertial_scheme_is_stable_far_beyond_relaxation_time():
    """St ~ 1e-8 (Re_d = 1e-4), dt = 0.01 >> tau: no blow-up, and the result matches overdamped."""
    base = dict(N0=40, Re_d=1e-4, contact={"enabled": False})
    numerics = Numerics(t_end=0.5, output_every=0.25, dt=0.01)
    iner = run_scene(build_scene(resolved(numerics=numerics, dynamics="inertial", **base), 0))[-1]
    over = run_scene(build_scene(resolved(numerics=Numerics(t_end=0.5, output_every=0.25, dt=0.001),
                                          dynamics="overdamped", **base), 0))[-1]
    assert np.all(np.isfinite(iner.x))
    assert np.max(np.abs(iner.x - over.x)) < 1e-3


def thesis_system(n, eps, seed):
    scene = build_scene(resolved(N0=n, eps=eps, interaction="stokes"), seed)
    pair_sum = PairSum(scene.hydrodynamics)
    v = gravity_slip(scene.population.settling_speed)
    return scene, pair_sum, v


@pytest.mark.parametrize("method", ["gauss_seidel", "anderson", "newton_krylov", "auto"])
def test_solvers_reach_the_same_solution_of_the_thesis_system(method):
    """u = W(v - u) (kappa = 1): all methods satisfy the residual and agree."""
    scene, pair_sum, v = thesis_system(100, 0.04, 0)
    kappa = np.ones(100)
    slip, report = solve_slip(pair_sum, scene.positions, v, kappa, v, method=method, tol=1e-10, max_iter=2000)
    u = pair_sum(scene.positions, slip)
    assert np.max(np.abs(slip - (v - u))) < 1e-8 * np.abs(v).max()
    ref, _ = solve_slip(pair_sum, scene.positions, v, kappa, v, method="anderson", tol=1e-13, max_iter=2000)
    np.testing.assert_allclose(slip, ref, atol=1e-8)


def test_anderson_needs_far_fewer_iterations_than_gauss_seidel():
    scene, pair_sum, v = thesis_system(300, 0.04, 1)
    kappa = np.ones(300)
    _, gs = solve_slip(pair_sum, scene.positions, v, kappa, v, method="gauss_seidel", tol=1e-5, max_iter=5000)
    _, aa = solve_slip(pair_sum, scene.positions, v, kappa, v, method="anderson", tol=1e-5, max_iter=5000)
    assert aa.iterations < gs.iterations / 2


@pytest.mark.parametrize("phi,max_products", [(0.02, 60), (0.1, 80), (0.2, 110)])
def test_newton_krylov_solves_dense_clouds_in_few_products(phi, max_products):
    """SPEC §5: GMRES needs a few tens of products where Gauss-Seidel needs hundreds to thousands."""
    n0 = 300
    scene, pair_sum, v = thesis_system(n0, (phi / n0) ** (1 / 3), 0)
    _, report = solve_slip(pair_sum, scene.positions, v, np.ones(n0), v, method="newton_krylov", tol=1e-8, max_iter=500)
    assert report.iterations <= max_products


def test_non_convergence_raises():
    scene, pair_sum, v = thesis_system(100, 0.04, 0)
    with pytest.raises(SolverError, match="did not reach"):
        solve_slip(pair_sum, scene.positions, v, np.ones(100), v, method="gauss_seidel", tol=1e-12, max_iter=3)
    with pytest.raises(SolverError):
        solve_slip(pair_sum, scene.positions, v, np.ones(100), v, method="anderson", tol=1e-14, max_iter=3)
    with pytest.raises(SolverError, match="did not reach"):
        solve_slip(pair_sum, scene.positions, v, np.ones(100), v, method="newton_krylov", tol=1e-14, max_iter=3)


def test_ill_posed_system_is_detected_not_iterated_forever():
    """I + kappa W made exactly singular (kappa = -1/lambda for W's largest real eigenvalue lambda, the
    loss of definiteness of dense clouds): every method stops with SolverError within its budget."""
    n = 30
    scene, pair_sum, v = thesis_system(n, 0.04, 0)
    columns = []
    for k in range(3 * n):
        e = np.zeros(3 * n)
        e[k] = 1.0
        columns.append(pair_sum(scene.positions, e.reshape(n, 3)).ravel())
    w = np.array(columns).T
    eigenvalues = np.linalg.eigvals(w)
    lam = max(eigenvalues[np.abs(eigenvalues.imag) < 1e-12].real)
    kappa = np.full(n, -1.0 / lam)
    rhs = np.random.default_rng(0).normal(size=(n, 3))
    for method in ("auto", "newton_krylov", "anderson", "gauss_seidel"):
        with pytest.raises(SolverError):
            solve_slip(pair_sum, scene.positions, rhs, kappa, rhs, method=method, tol=1e-10, max_iter=400)


def test_oseen_to_stokes_skip_only_below_tolerance():
    """At Re_d = 1e-6 the Oseen exponent is < 1e-6 everywhere: the Stokes kernel is used and the
    trajectory matches a run that never skips to ~1e-6 relative; at Re_d = 10 it never skips."""
    def run(Re_d, tol):
        numerics = Numerics(t_end=0.1, output_every=0.1, dt=0.01, oseen_skip_tol=tol)
        scene = build_scene(resolved(N0=40, Re_d=Re_d, dynamics="overdamped", numerics=numerics), 0)
        frames = []
        totals = integrate(scene, frames.append)
        return frames[-1].x, totals

    x_skip, _ = run(1e-6, 1e-6)
    x_exact, _ = run(1e-6, 0.0)
    assert 0 < np.max(np.abs(x_skip - x_exact)) < 1e-6 * np.max(np.abs(x_exact))
    x_thesis, _ = run(10.0, 1e-6)
    x_thesis_exact, _ = run(10.0, 0.0)
    assert np.array_equal(x_thesis, x_thesis_exact)


def test_particle_convection_converges_its_fixed_point():
    """v = s + U(x; s, c = v) holds to the solver tolerance for the velocities the integrator uses."""
    from segdrop.model.far_field import FluidVelocity
    from segdrop.kernels.direct import induced_velocity
    from segdrop.kernels.fields import OSEEN_PARTICLE

    scene = build_scene(resolved(N0=200, Re_d=50.0, oseen_velocity="particle", contact={"enabled": False}), 1)
    fluid = FluidVelocity(PairSum(scene.hydrodynamics), tol=1e-10)
    slip = gravity_slip(scene.population.settling_speed)
    v = fluid(scene.positions, slip) + slip
    hydro = scene.hydrodynamics
    again = induced_velocity(scene.positions, hydro.radius, slip, hydro.nu, OSEEN_PARTICLE, v) + slip
    assert np.linalg.norm(again - v) <= 1e-9 * np.linalg.norm(slip)
    assert fluid.iterations > 1  # it really iterated: c enters the kernel
    slip_model = PairSum(Scene(**{**scene.__dict__, "case": scene.case.model_copy(update={"oseen_velocity": "slip"})}).hydrodynamics)
    assert np.linalg.norm(slip_model(scene.positions, slip) + slip - v) > 0.1 * np.linalg.norm(v)


def test_particle_convection_inertial_matches_overdamped_at_the_thesis_stokes_number():
    """Both dynamics carry the particle variant; at small St (here 9e-4) their trajectories differ by
    the O(St) release lag, as much as the slip variant's do."""
    numerics = Numerics(t_end=0.2, output_every=0.2, dt=0.005)
    gaps = {}
    for variant in ("slip", "particle"):
        base = dict(N0=60, Re_d=10.0, oseen_velocity=variant, contact={"enabled": False})
        over = run_scene(build_scene(resolved(numerics=numerics, dynamics="overdamped", **base), 3))[-1]
        iner = run_scene(build_scene(resolved(numerics=numerics, dynamics="inertial", **base), 3))[-1]
        start = build_scene(resolved(numerics=numerics, **base), 3).positions
        travelled = np.max(np.linalg.norm(over.x - start, axis=1))
        gaps[variant] = np.max(np.linalg.norm(over.x - iner.x, axis=1)) / travelled
    assert gaps["particle"] < 0.02
    assert 0.3 < gaps["particle"] / gaps["slip"] < 3.0


def test_lagged_coarse_fluid_step_reproduction_option():
    """numerics.fluid_step (thesis reproduction, not physics): zero fluid velocity during the first
    fluid step, then the field of the configuration one fluid step earlier, held."""
    from segdrop.model.far_field import FluidVelocity

    numerics = Numerics(t_end=0.25, output_times=[0.05, 0.1, 0.15, 0.25], dt=0.025, fluid_step=0.1)
    scene = build_scene(resolved(N0=40, numerics=numerics, dynamics="overdamped", contact={"enabled": False}), 0)
    frames = run_scene(scene)
    gravity = gravity_slip(scene.population.settling_speed)
    first = {round(f.t, 6): f for f in frames}
    np.testing.assert_array_equal(first[0.05].v, gravity)  # released into a quiescent liquid
    np.testing.assert_allclose(first[0.05].x, scene.positions + 0.05 * gravity, atol=1e-15)
    u0 = FluidVelocity(PairSum(scene.hydrodynamics))(scene.positions, gravity)
    np.testing.assert_allclose(first[0.15].v, u0 + gravity, rtol=1e-12)  # the field of t = 0, one step late
    resumed = []
    integrate(scene, resumed.append, resume=frames[2].state)
    for a, b in zip(frames[3:], resumed):
        assert np.array_equal(a.x, b.x) and np.array_equal(a.v, b.v)


def test_ab2_contact_steps_converge_and_beat_heun_at_equal_pair_sums():
    """A 60-particle overdamped droplet whose every step has pairs in contact, against Heun at
    dt = 0.000625: ab2 (one pair sum per step) at dt/2 errs less than heun (two) at dt, and its error
    falls with dt (more than first order would give from dt = 0.02 to 0.005)."""
    def final(scheme, dt):
        case = resolved(N0=60, eps=0.06, dynamics="overdamped",
                        numerics=Numerics(t_end=0.2, output_every=0.2, dt=dt, contact_steps=scheme))
        frames = run_scene(build_scene(case, 0))
        assert sum(f.diagnostics["contact_steps"] for f in frames) == round(0.2 / dt)
        return frames[-1].x, frames[-1].diagnostics["kernel_evaluations"]

    reference, _ = final("heun", 0.000625)
    error = {}
    for scheme, dt in (("heun", 0.02), ("heun", 0.01), ("ab2", 0.02), ("ab2", 0.01), ("ab2", 0.005)):
        x, evaluations = final(scheme, dt)
        error[scheme, dt] = np.abs(x - reference).max()
        # heun: 2 per step + the end; ab2: a Heun start, then 1 per step + the end
        assert evaluations == (2 * round(0.2 / dt) + 2 if scheme == "heun" else round(0.2 / dt) + 3)
    assert error["ab2", 0.01] < error["heun", 0.02]
    assert error["ab2", 0.005] < error["heun", 0.01]
    assert error["ab2", 0.005] < error["ab2", 0.02] / 4.0
