"""Stokesian dynamics with the surface method's walls (several walls, vessels, stresslets with a wall:
`model.stokesian.layer`, ``stokesian_surface``): the reflected far field as the resistance problem's ambient flow.
One sphere equals the far-field model's `SurfaceWalls` to round-off; dilute spheres to their finite-size terms;
one sphere above a floor against Brenner's exact mobility to the (a/h)³ the method leaves out; a dense droplet in
a corner lands without going through either wall and resumes bitwise; the schema's rules."""
from __future__ import annotations

import numpy as np
import pytest

import segdrop
from segdrop.errors import ConfigError
from segdrop.inputs.schema import Numerics, Vessel, Wall
from segdrop.model.boundaries import SurfaceWalls, boundary_clearance, surface_mesh
from segdrop.model.far_field import Hydrodynamics, PairSum
from segdrop.model.stokesian.layer import StokesianPairSum
from segdrop.model.theory import brenner_normal_mobility

from segdrop.model.scene import build_scene

from conftest import assert_resumes_bitwise, frames_of, resolved

BOX = Vessel(shape="box", size=[3.0, 4.0, 3.0])
CUTOFF, XI_MIN = 8.0, 1e-5


def _layers(x, radius, nu, oseen, walls=(), vessel=None, spacing=0.25, extent=10.0, solver="dense"):
    """(Stokesian dynamics over the surface walls, the far-field model's SurfaceWalls) for the same mesh."""
    hydro = Hydrodynamics(radius=radius, nu=nu, oseen=oseen)
    mesh = surface_mesh(list(walls), vessel, spacing, extent, 0.0)
    clearance = boundary_clearance(list(walls), vessel)
    sd = StokesianPairSum(PairSum(hydro), CUTOFF, XI_MIN, solver, 1e-12, mesh=mesh, clearance=clearance)
    far = SurfaceWalls(PairSum(hydro), mesh, radius, clearance)
    return sd, far


@pytest.mark.parametrize("oseen", [False, True])
def test_one_sphere_in_a_vessel_moves_as_the_far_field_models_surface_walls(oseen):
    """One sphere off the axis of a box: no pairs, so Stokesian dynamics is v = s + W(U_far), the far-field model's
    own surface walls — equal to round-off, and different from the unbounded s by the walls' share."""
    x = np.array([[0.3, -0.2, 0.1]])
    radius = np.array([0.02])
    slip = np.array([[0.2, -1.0, 0.1]])
    sd, far = _layers(x, radius, 0.05, oseen, vessel=BOX)
    v_sd = sd(x, slip) + slip
    v_far = far(x, slip) + slip
    assert np.max(np.abs(v_sd - v_far)) < 1e-12
    assert np.max(np.abs(v_sd - slip)) > 1e-3  # the vessel slows it (its wall factor ~ a / 1.5 L)


def test_dilute_spheres_in_a_vessel_move_as_the_far_field_model_to_their_finite_size_terms():
    """Four spheres 20 radii apart in a box (Oseen, slip convection): Stokesian dynamics and the far-field model
    with the same surface walls agree to the spheres' Faxén/RPY terms, (a/r)² ~ 2.5e-3 of the others' flow; the
    walls' share of the velocity is larger than that difference."""
    radius = np.full(4, 0.01)
    x = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.2, 0.05], [0.2, 0.2, 0.2]])
    rng = np.random.default_rng(3)
    slip = rng.normal(size=(4, 3))
    sd, far = _layers(x, radius, 0.05, True, vessel=BOX)
    v_sd, v_far = sd(x, slip) + slip, far(x, slip) + slip
    free = PairSum(Hydrodynamics(radius=radius, nu=0.05, oseen=True))(x, slip) + slip
    difference = np.max(np.abs(v_sd - v_far))
    assert difference < 2e-3 * np.max(np.abs(v_far))
    assert np.max(np.abs(v_far - free)) > 3 * difference


@pytest.mark.parametrize("h", [3.0, 5.0, 10.0, 20.0])
def test_a_sphere_above_a_floor_meets_brenner_to_the_terms_the_reflection_leaves_out(h):
    """numerics.wall_method: surface for one floor: the reflection of the sphere's own far field (its Stokeslet and
    its finite-size term) leaves out the sphere's rigidity in the reflected flow, an O((a/h)³) error against Brenner's
    exact series — measured 0.08–0.14 (a/h)³ from h/a = 3 to 20 (the panels' own error included); bound 0.25."""
    a = 1.0 / h  # the floor 1 L below: the default panels' own scale (Lorentz's k to 0.03%, docs/validation-walls.md)
    floor = [Wall(point=[0.0, -1.0, 0.0], normal=[0.0, 1.0, 0.0])]
    x = np.zeros((1, 3))
    slip = np.array([[0.0, -1.0, 0.0]])
    sd, _ = _layers(x, np.array([a]), 1.0, False, walls=floor, spacing=0.2, extent=10.0)
    mobility = -(sd(x, slip) + slip)[0, 1]
    exact = brenner_normal_mobility(h)
    assert abs(mobility - exact) <= 0.25 / h**3


def test_a_dense_droplet_lands_in_a_corner_and_resumes_bitwise():
    """A φ ≈ 0.3 droplet (Oseen, slip convection, overdamped, contacts) released beside a side wall above a floor:
    two plane walls, which the exact images cannot take (two planes' images lost positive definiteness), so the
    surface method's reflection carries both. It falls, drifts toward neither wall through it (every centre stays
    farther than half its radius from each), reaches the floor, and a resumed run gives the same bits."""
    walls = [Wall(point=[0.0, -0.8, 0.0], normal=[0.0, 1.0, 0.0]), Wall(point=[-0.7, 0.0, 0.0], normal=[1.0, 0.0, 0.0])]
    case = resolved(N0=40, eps=0.2, Re_d=1.0, hydrodynamics="stokesian", walls=walls,
                    numerics=Numerics(t_end=0.16, output_every=0.04, dt=0.005, wall_spacing=0.2, wall_extent=4.0))
    scene = build_scene(case, 0)
    full = frames_of(scene)
    radius = scene.hydrodynamics.radius
    floor = [((f.x[:, 1] + 0.8) / radius - 1.0).min() for f in full]
    side = [((f.x[:, 0] + 0.7) / radius - 1.0).min() for f in full]
    assert min(floor) > -0.5 and min(side) > -0.5
    assert floor[0] > 1.0 and floor[-1] < 0.3
    assert all(-f.v[:, 1].mean() > 0 for f in full[1:])
    assert_resumes_bitwise(scene, full, 2)


@pytest.mark.parametrize("extra,ok", [
    ("vessel: {shape: box, size: [3, 8, 3]}", True),
    ("walls: [{point: [0, -2, 0], normal: [0, 1, 0]}, {point: [-2, 0, 0], normal: [1, 0, 0]}]", True),
    ("stresslets: true, walls: [{point: [0, -2, 0], normal: [0, 1, 0]}]", True),
])
def test_stokesian_takes_every_boundary(extra, ok):
    sweep = segdrop.parse_sweep(f"name: w\ncase: {{N0: 20, hydrodynamics: stokesian, {extra}}}\n")
    from segdrop.inputs.sweep import expand, wall_method

    (case,) = expand(sweep)
    assert wall_method(case.case, case.numerics) == "stokesian_surface"


def test_stokesian_rules_for_the_walls_name_their_field():
    from segdrop.inputs.sweep import expand

    images = "name: w\ncase: {N0: 20, hydrodynamics: stokesian, walls: [{point: [0, -2, 0], normal: [0, 1, 0]}]}\n" \
             "numerics: {wall_method: images}\n"
    with pytest.raises(ConfigError, match="numerics.wall_method: hydrodynamics: stokesian has no point-force images"):
        expand(segdrop.parse_sweep(images))
    exact_iterative = images.replace("wall_method: images", "stokesian_solver: iterative")
    with pytest.raises(ConfigError, match="numerics.stokesian_solver: a plane wall under hydrodynamics: stokesian"):
        expand(segdrop.parse_sweep(exact_iterative))
    surface_iterative = images.replace("wall_method: images", "stokesian_solver: iterative, wall_method: surface")
    (case,) = expand(segdrop.parse_sweep(surface_iterative))  # the surface reflection takes either solver
    assert case.numerics.stokesian_solver == "iterative"
