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


def _landing(text):
    """(case, scene, frames, radii) of the run of the sweep ``text``'s one case, seed 0."""
    case = segdrop.expand(segdrop.parse_sweep(text))[0]
    scene = build_scene(case, 0)
    frames = []
    integrate(scene, frames.append)
    return case, scene, frames, 0.5 * case.case.eps * scene.population.diameter


def test_a_droplet_lands_on_a_floor_and_resumes_bit_for_bit():
    case, scene, frames, radius = _landing(
        "name: w\ncase: {N0: 60, interaction: stokes, walls: [{point: [0, -1.5, 0], normal: [0, 1, 0]}]}\n"
        "numerics: {t_end: 1.0, output_every: 0.2}\n")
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


def _in_a_cylinder():
    text = ("name: c\ncase: {N0: 1, eps: 0.04, interaction: stokes, dynamics: overdamped, "
            "initial: {positions: [[0.0, 0.0, 0.0]]}, vessel: {shape: cylinder, radius: 1.0, height: 4.0}}\n"
            "numerics: {t_end: 0.1, output_every: 0.1, dt: 0.001}\n")
    return segdrop.expand(segdrop.parse_sweep(text))[0]


@pytest.mark.parametrize("azimuth", [0.0, 0.7, 2.5, 4.0])
def test_a_sphere_pressed_on_a_cylinders_wall_feels_hertz_along_the_inward_normal(azimuth):
    """The curved wall as the tangent plane at the sphere's foot point: the force is Hertz's sphere–plane law
    (reduced radius a; the wall's curvature, a force 1 + a/4R = 1 + 5e-3, left out) along −ρ̂, for the far-field contact model and for
    Stokesian dynamics' repulsion; the floor and lid are planes."""
    from segdrop.model.boundaries import contact_surfaces
    from segdrop.model.contacts import NormalRepulsion

    case = _in_a_cylinder()
    scene = build_scene(case, 0)
    state = ContactState(scene, None)
    radius = state.radius[0]
    overlap = 1e-3 * radius
    outward = np.array([np.cos(azimuth), 0.0, np.sin(azimuth)])
    x = ((1.0 - radius + overlap) * outward + np.array([0.0, 0.3, 0.0]))[None, :]
    assert state.refresh(x) and state.touching(x) == 1
    state.evaluate(x, np.zeros_like(x), np.zeros(1))
    eps = case.case.eps
    expected = HERTZ_PREFACTOR * case.case.contact.elasticity * np.sqrt(radius / eps * overlap / eps) * (overlap / eps)
    np.testing.assert_allclose(state.force[0], -expected * outward, rtol=1e-5, atol=1e-12 * expected)
    repulsion = NormalRepulsion(state.radius, scene.population.diameter, eps, case.case.contact.elasticity, True, x,
                                0.001, 1.0, contact_surfaces(case.case))
    np.testing.assert_allclose(repulsion.slip(x)[0] * scene.population.diameter[0], -expected * outward,
                               rtol=1e-9)  # the overlap, 1e-5 L, is a difference of numbers ~1 L
    assert [type(s).__name__ for s in contact_surfaces(case.case)] == ["PlaneSurface", "PlaneSurface", "CylinderSide"]


def test_the_lowest_height_on_a_path_inside_a_cylinder_is_at_an_end():
    """`CylinderSide.lowest` against the path sampled finely: the distance from the axis is convex along a line."""
    from segdrop.model.boundaries import CylinderSide

    rng = np.random.default_rng(4)
    side = CylinderSide([0.1, 0.0, -0.2], 1.5)
    x = rng.uniform(-1.0, 1.0, (200, 3))
    v = rng.normal(size=(200, 3))
    t = np.linspace(0.0, 0.3, 601)
    sampled = np.min([side.heights(x + s * v) for s in t], axis=0)
    np.testing.assert_allclose(side.lowest(x, v, 0.3), sampled, atol=1e-12)


def test_a_droplet_lands_in_a_cylinder_with_contacts_and_resumes_bit_for_bit():
    """Contacts with a cylinder vessel (refused before they were built): a droplet falls onto its floor inside it;
    no particle goes more than 1% d̄ into the floor or the curved wall, a layer forms, and the run resumes bitwise."""
    case, scene, frames, radius = _landing(
        "name: c\ncase: {N0: 40, interaction: stokes, vessel: {shape: cylinder, radius: 1.0, height: 3.0, "
        "centre: [0, 0.6, 0]}}\nnumerics: {t_end: 0.6, output_every: 0.15}\n")
    last = frames[-1].x
    floor = last[:, 1] + 0.9
    side = 1.0 - np.hypot(last[:, 0], last[:, 2])
    assert np.min(floor - radius) > -0.01 * case.case.eps and np.min(side - radius) > -0.01 * case.case.eps
    assert np.sum(floor < radius + 0.1 * case.case.eps) >= 5
    assert_resumes_bitwise(scene, frames, 2)
