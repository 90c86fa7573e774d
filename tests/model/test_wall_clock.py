"""The walls on their own clock (`model.wall_clock`, ``numerics.wall_every``): the clock carries the tractions as
its module doc says, a held evaluation is the panels' flow of the carried tractions at the current positions, a
refresh's walls' rounds solve the same slip system as the fully coupled solve, the clock's error in a droplet's
motion stays far below the time step's own (positions against a dt/2 run), and a run resumes bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

import segdrop
from segdrop.inputs.schema import Vessel
from segdrop.model.boundaries import SurfaceWalls, boundary_clearance, surface_mesh
from segdrop.model.far_field import Clock, Hydrodynamics, PairSum
from segdrop.model.scene import build_scene
from segdrop.model.wall_clock import MAX_WALL_EVERY, WallClock

from conftest import assert_resumes_bitwise, frames_of


def test_single_rate_is_every_evaluation_and_keeps_no_state():
    clock = WallClock(1, 0.01, 1e-5, Clock())
    assert clock.is_refresh(0.0) and clock.is_refresh(0.0)
    clock.commit(0.0, np.ones((4, 3)), lambda dq: 1.0)
    assert clock.is_refresh(0.005) and clock.state() == {} and clock.totals() == {}


def test_the_clock_carries_tractions_linearly_and_sets_its_interval_from_the_measured_error():
    dt = 0.01
    clock = WallClock("auto", dt, 1e-4, Clock())
    q = lambda t: np.array([[1.0 + 2.0 * t + 30.0 * t * t, -t, 0.5]])  # noqa: E731
    error_of = lambda dq: float(np.max(np.abs(dq)))  # noqa: E731
    clock.commit(0.0, q(0.0), error_of)
    assert not clock.is_refresh(0.5 * dt) and np.array_equal(clock.held(0.5 * dt), q(0.0))  # the first interval holds
    assert clock.is_refresh(dt)
    clock.commit(dt, q(dt), error_of)
    assert clock.last_error == pytest.approx(error_of(q(0.0) - q(dt)))  # what holding q(0) missed by at dt
    slope = (q(dt) - q(0.0)) / dt
    t = 1.5 * dt
    assert np.allclose(clock.held(t), q(dt) + slope * (t - dt), rtol=0, atol=1e-15)  # carried at the last rate
    # the error of the interval just ended (2e-3 ≫ tol) keeps the next one at a single step
    assert clock.interval == pytest.approx(dt)
    # a refresh again at the same time replaces the reference, and the next time is judged from the one before
    clock.commit(dt, q(dt), error_of)
    assert clock.refreshes == 2
    t2 = clock.due
    predicted = q(dt) + slope * (t2 - dt)
    clock.commit(t2, q(t2), error_of)
    assert clock.last_error == pytest.approx(error_of(predicted - q(t2)))
    # an exactly linear q is carried without error: the interval doubles, up to the ceiling
    linear = WallClock("auto", dt, 1e-4, Clock())
    t = 0.0
    for _ in range(40):
        linear.commit(t, np.array([[1.0 + 3.0 * t]]), lambda dq: 0.0)
        t = linear.due
    assert linear.interval == pytest.approx(MAX_WALL_EVERY * dt)
    # state round trip
    other = WallClock("auto", dt, 1e-4, Clock())
    other.restore(clock.state())
    assert other.due == clock.due and other.interval == clock.interval
    assert np.array_equal(other.held(t2 + 0.3 * dt), clock.held(t2 + 0.3 * dt))


def _boxed_walls(every, rng, n=12, oseen=True):
    vessel = Vessel(shape="box", size=[3.0, 3.0, 3.0])
    mesh = surface_mesh([], vessel, 0.2, 10.0, 0.0)
    radius = np.full(n, 0.04)
    hydro = Hydrodynamics(radius=radius, nu=0.5, oseen=oseen)
    x = rng.uniform(-0.5, 0.5, (n, 3))
    layer = SurfaceWalls(PairSum(hydro), mesh, radius, boundary_clearance([], vessel), every=every, dt=0.01, tol=1e-4)
    return layer, x


def test_a_held_evaluation_is_the_panels_flow_of_the_carried_tractions(rng):
    layer, x = _boxed_walls(4, rng)
    free = PairSum(layer.hydro)
    slip = np.zeros_like(x)
    slip[:, 1] = -1.0
    layer.clock.t = 0.0
    layer(x, slip)
    q0 = layer.traction.copy()
    layer.clock.t = 0.04  # due: a refresh
    x1 = x + 0.01
    layer(x1, slip)
    q1 = layer.traction.copy()
    assert np.allclose(q1, layer.wall_tractions(x1, slip), rtol=0, atol=1e-14)
    layer.clock.t = 0.05  # held: q1 carried at (q1 − q0)/0.04, its flow at the new positions, any slips
    x2 = x1 + 0.002 * rng.normal(size=x.shape)
    other_slip = slip + 0.1 * rng.normal(size=x.shape)
    u = layer(x2, other_slip)
    carried = q1 + (q1 - q0) / 0.04 * 0.01
    expected = free(x2, other_slip) + layer.reflection.velocity(x2, carried)
    assert np.allclose(u, expected, rtol=1e-12, atol=1e-14)
    assert layer.gauss_seidel is not None and not layer.linear  # held: the walls are an ambient flow
    from segdrop.model.far_field import _FixedConvection

    assert not _FixedConvection(layer, slip).linear  # the particle-convected solve's inner map is affine then too
    layer.clock.t = 0.2  # due again: the walls respond to the slips
    layer(x2, slip)
    assert layer.gauss_seidel is None and _FixedConvection(layer, slip).linear


@pytest.mark.parametrize("oseen", [True, False])
def test_a_refresh_solves_the_same_slip_system_as_the_coupled_solve(rng, oseen):
    from segdrop.model.slip_solve import solve_slip

    layer, x = _boxed_walls("auto", rng, oseen=oseen)
    single, _ = _boxed_walls(1, np.random.default_rng(0), oseen=oseen)
    rhs = np.zeros_like(x)
    rhs[:, 1] = -1.0
    rhs += 0.05 * rng.normal(size=x.shape)
    kappa = np.full(len(x), 0.7)
    layer.clock.t = single.clock.t = 0.0
    coupled, _ = solve_slip(single, x, rhs, kappa, rhs, tol=1e-10)
    # the rounds stop once a round changes the walls' flow by less than wall_tol (1e-4) of the largest velocity
    rounds, report = layer.solve_slip(x, rhs, kappa, rhs, tol=1e-10)
    assert "walls' rounds" in report.method
    assert np.max(np.abs(rounds - coupled)) < 1e-4 * np.max(np.abs(coupled))
    # and the layer's velocity there (the step's evaluation after its solve) is the coupled one's
    assert np.allclose(layer(x, rounds), single(x, rounds), rtol=0, atol=1e-12)
    # with a tolerance at the solve's own, the rounds go on to the coupled solution itself
    layer.wall_clock.tol = 1e-12
    layer.clock.t = 0.5
    tight, report = layer.solve_slip(x, rhs, kappa, rhs, tol=1e-10)
    assert "walls' rounds" in report.method and not report.method.endswith(", 1 walls' rounds")
    assert np.max(np.abs(tight - coupled)) < 1e-8 * np.max(np.abs(coupled))


INERTIAL_BOX = ("name: clock\ncase: {{N0: 24, Re_d: 3, dynamics: inertial, vessel: {{shape: box, size: [3, 4, 3], "
                "centre: [0, -0.8, 0]}}}}\nnumerics: {{t_end: 0.24, output_every: 0.08, dt: {dt}, wall_every: {every}, "
                "wall_spacing: 0.3}}\n")


def _final_positions(every, dt):
    scene = build_scene(segdrop.expand(segdrop.parse_sweep(INERTIAL_BOX.format(dt=dt, every=every)))[0], 0)
    frames = frames_of(scene)
    return scene, frames, frames[-1].x


def test_the_walls_clock_errs_far_below_the_time_step():
    """Positions at t* = 0.24 of an inertial droplet in a box: wall_every auto (wall_tol 1e-4) against single-rate
    walls differ by less than a tenth of what halving the step changes; and the clock did hold the walls."""
    _, _, exact = _final_positions(1, 0.004)
    _, _, halved = _final_positions(1, 0.002)
    scene, frames, clocked = _final_positions("auto", 0.004)
    step_error = np.max(np.abs(halved - exact))
    clock_error = np.max(np.abs(clocked - exact))
    print(clock_error, step_error, int(frames[-1].state["wall_clock_refreshes"]), frames[-1].diagnostics["steps"])
    assert step_error > 0 and clock_error < 0.1 * step_error, (clock_error, step_error)
    assert int(frames[-1].state["wall_clock_refreshes"]) < 0.5 * frames[-1].diagnostics["steps"]
    assert_resumes_bitwise(scene, frames, 1)
