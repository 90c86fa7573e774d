"""Contacts with a wall (`model.contacts`): the DEM laws against the wall as against an immovable sphere of
infinite radius. The ghost-sphere reduction gives Hertz's sphere–plane force exactly (reduced radius a, not
the a/2 of two equal spheres); a sphere settling onto a floor comes to rest at the overlap its weight asks for;
a droplet lands on a floor and stays above it; runs with wall contacts resume bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

import segdrop
from segdrop.kernels.contacts import HERTZ_PREFACTOR
from segdrop.model.contacts import ContactState
from segdrop.model.scene import build_scene
from segdrop.model.stepping import integrate

from conftest import assert_resumes_bitwise


def one_sphere(normal, height, elasticity=1e5):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    text = ("name: w\ncase: {N0: 1, eps: 0.04, interaction: stokes, dynamics: overdamped, "
            f"contact: {{elasticity: {elasticity}}}, initial: {{positions: [[0.0, 0.0, 0.0]]}}, "
            f"walls: [{{point: {(-0.05 * normal).tolist()}, normal: {normal.tolist()}}}]}}\n"
            "numerics: {t_end: 0.4, output_every: 0.1, dt: 0.001}\n")
    return segdrop.expand(segdrop.parse_sweep(text))[0], normal


@pytest.mark.parametrize("normal", [[0, 1, 0], [0.3, 0.9, -0.2]])
def test_the_ghost_sphere_gives_hertz_sphere_plane_force(normal):
    case, unit = one_sphere(normal, 0.05)
    scene = build_scene(case, 0)
    state = ContactState(scene, None)
    radius = state.radius[0]
    overlap = 1e-3 * radius
    x = (-0.05 * unit + (radius - overlap) * unit)[None, :]  # the centre (radius − δ) above the plane
    assert state.refresh(x)
    assert state.touching(x) == 1
    state.evaluate(x, np.zeros_like(x), np.zeros(1))
    eps = case.case.eps
    reduced, depth = radius / eps, overlap / eps  # the plane's reduced radius is the sphere's own
    expected = HERTZ_PREFACTOR * case.case.contact.elasticity * np.sqrt(reduced * depth) * depth
    np.testing.assert_allclose(state.force[0], expected * unit, rtol=1e-5, atol=1e-12 * expected)
    far = x + 2.0 * state.skin * unit
    assert not state.refresh(far)  # out of reach: nothing listed


def test_a_sphere_settling_onto_a_floor_rests_at_the_overlap_of_its_weight():
    case, unit = one_sphere([0, 1, 0], 0.05)
    frames = []
    integrate(build_scene(case, 0), frames.append)
    eps, radius = case.case.eps, 0.02
    weight = 1.0  # the settling speed U_n* = 1 of the one-kind droplet's particle, d* = 1: F = U_n* d*
    depth = (weight / (HERTZ_PREFACTOR * case.case.contact.elasticity * np.sqrt(radius / eps))) ** (2 / 3)
    last = frames[-1]
    height = last.x[0, 1] + 0.05
    np.testing.assert_allclose(radius - height, depth * eps, rtol=1e-3)
    assert abs(last.v[0, 1]) < 1e-6  # at rest
    assert all(f.x[0, 1] + 0.05 > 0.99 * radius for f in frames)


def test_a_droplet_lands_on_a_floor_and_resumes_bit_for_bit():
    text = ("name: w\ncase: {N0: 60, interaction: stokes, walls: [{point: [0, -1.5, 0], normal: [0, 1, 0]}]}\n"
            "numerics: {t_end: 1.0, output_every: 0.2}\n")
    case = segdrop.expand(segdrop.parse_sweep(text))[0]
    scene = build_scene(case, 0)
    frames = []
    integrate(scene, frames.append)
    radius = 0.5 * case.case.eps * scene.population.diameter
    heights = frames[-1].x[:, 1] + 1.5
    assert np.min(heights - radius) > -0.01 * case.case.eps  # no particle more than 1% d̄ into the floor
    assert np.sum(heights < radius + 0.1 * case.case.eps) >= 10  # the droplet has landed: a layer on the floor
    assert frames[-1].diagnostics["contacts"] >= 10
    assert_resumes_bitwise(scene, frames, 2)


def test_the_fused_velocity_and_vorticity_call_keeps_the_walls_images():
    """The contact steps ask for the velocity and the spin in one call when friction can spin particles: with a
    wall the velocity must be the walled one (the far field's own fused pass would drop the images)."""
    from segdrop.inputs.schema import Wall
    from segdrop.model.boundaries import WalledPairSum
    from segdrop.model.far_field import Hydrodynamics, PairSum

    rng = np.random.default_rng(3)
    x = rng.normal(size=(30, 3))
    radius = np.full(30, 0.02)
    slip = rng.normal(size=(30, 3))
    walled = WalledPairSum(PairSum(Hydrodynamics(radius=radius, nu=1.0, oseen=False)),
                           [Wall(point=[0.0, -4.0, 0.0], normal=[0.0, 1.0, 0.0])], radius)
    u, omega = walled.velocity_and_vorticity(x, slip, np.array([0, 5, 7]))
    np.testing.assert_array_equal(u, walled(x, slip))
    assert np.max(np.abs(u - walled.far(x, slip))) > 1e-4  # the images are there
    np.testing.assert_allclose(omega, walled.far.vorticity_at(np.array([0, 5, 7]), x, slip))
