"""Stokesian dynamics with the surface method's walls (several walls, vessels, stresslets with a wall:
`model.stokesian.layer`, ``stokesian_surface``): the reflected far field as the resistance problem's ambient flow,
and each sphere near a wall its sphere–wall lubrication (`wall_lubrication.SurfaceWallLubrication`). One sphere
far from the walls equals the far-field model's `SurfaceWalls` to round-off; dilute spheres to their finite-size
terms; one sphere above a floor meets Brenner's exact mobility at every gap up to h = 3a (both solvers), and the
(a/h)³ the reflection leaves out beyond the lubrication's reach; moving in any direction near a floor it equals the
exact one-plane-wall Stokesian dynamics (Goldman, Cox & Brenner's values); beside a cylinder's side its lubrication
holds to the curvature; a φ = 0.5 droplet lands in a corner without going through either wall and resumes
bitwise; the schema's rules."""
from __future__ import annotations

import numpy as np
import pytest

import segdrop
from segdrop.errors import ConfigError
from segdrop.inputs.schema import Numerics, Vessel, Wall
from segdrop.inputs.schema import Case
from segdrop.model.boundaries import SurfaceWalls, boundary_clearance, contact_surfaces, surface_mesh
from segdrop.model.far_field import Hydrodynamics, PairSum
from segdrop.model.stokesian.layer import StokesianPairSum
from segdrop.model.theory import brenner_normal_mobility

from segdrop.model.scene import build_scene

from conftest import assert_resumes_bitwise, frames_of, resolved

BOX = Vessel(shape="box", size=[3.0, 4.0, 3.0])
CUTOFF, XI_MIN = 8.0, 1e-5


def _layers(x, radius, nu, oseen, walls=(), vessel=None, spacing=0.25, extent=10.0, solver="dense"):
    """(Stokesian dynamics over the surface walls with their lubrication, as a run builds it, the far-field model's
    SurfaceWalls) for the same mesh."""
    hydro = Hydrodynamics(radius=radius, nu=nu, oseen=oseen)
    mesh = surface_mesh(list(walls), vessel, spacing, extent, 0.0)
    clearance = boundary_clearance(list(walls), vessel)
    surfaces = contact_surfaces(Case(N0=2, walls=list(walls), vessel=vessel))
    sd = StokesianPairSum(PairSum(hydro), CUTOFF, XI_MIN, solver, 1e-12, mesh=mesh, clearance=clearance,
                          surfaces=surfaces)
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


FLOOR = [Wall(point=[0.0, -1.0, 0.0], normal=[0.0, 1.0, 0.0])]


@pytest.mark.parametrize("solver", ["dense", "iterative"])
@pytest.mark.parametrize("h", [1.01, 1.1, 1.5, 2.0, 3.0])
def test_a_sphere_near_a_floor_moves_at_brenners_mobility(h, solver):
    """Within the lubrication's reach (h ≤ max(3a, 2 panel sizes): `wall_lubrication`) one sphere approaching a floor is
    exact at every gap — its own image in the floor makes the panels see nothing of it there, and the sphere–plane
    resistance replaces the free one: Brenner's series to 1e-6 (to 13× off at h/a = 1.01 without it: the panels,
    0.2 L apart, cannot resolve a sphere 0.003 L from them)."""
    a = 1.0 / 3.0
    x = np.array([[0.0, -1.0 + h * a, 0.0]])
    slip = np.array([[0.0, -1.0, 0.0]])
    sd, _ = _layers(x, np.array([a]), 1.0, False, walls=FLOOR, spacing=0.2, extent=10.0, solver=solver)
    mobility = -(sd(x, slip) + slip)[0, 1]
    assert mobility == pytest.approx(brenner_normal_mobility(h), rel=1e-6)


@pytest.mark.parametrize("h", [5.0, 10.0, 20.0])
def test_a_sphere_above_a_floor_meets_brenner_to_the_terms_the_reflection_leaves_out(h):
    """Beyond the lubrication's reach (h ≥ 5a and 3 panel sizes: the sphere 1 L up, panels 0.2 L) the panels' reflection of the sphere's own far field (its Stokeslet and
    its finite-size term) carries the floor: it leaves out the sphere's rigidity in the reflected flow, an O((a/h)³)
    error against Brenner's exact series — measured 0.08–0.14 (a/h)³ from h/a = 3 to 20 (the panels' own error
    included); bound 0.25."""
    a = 1.0 / h  # the floor 1 L below: the default panels' own scale (Lorentz's k to 0.03%, docs/validation-walls.md)
    x = np.zeros((1, 3))
    slip = np.array([[0.0, -1.0, 0.0]])
    sd, _ = _layers(x, np.array([a]), 1.0, False, walls=FLOOR, spacing=0.2, extent=10.0)
    mobility = -(sd(x, slip) + slip)[0, 1]
    exact = brenner_normal_mobility(h)
    assert abs(mobility - exact) <= 0.25 / h**3


@pytest.mark.parametrize("h", [1.05, 1.5, 2.5])
def test_a_sphere_moving_obliquely_near_a_floor_equals_the_exact_plane_wall(h):
    """A torque-free sphere pushed along and toward a floor (surface method, two walls' worth of mesh: a floor and a
    far side wall) moves as under the exact one-plane-wall Stokesian dynamics (`case.walls` alone: the images in M
    and the sphere–plane resistance, which meets Goldman, Cox & Brenner's and O'Neill's values —
    tests/model/test_wall_lubrication.py) to the far side wall's share: measured 0.8–4.9e-5 of the velocity, bound 2e-4."""
    a = 0.05
    x = np.array([[0.0, -1.0 + h * a, 0.0]])
    slip = np.array([[0.6, -0.5, 0.3]])
    side = Wall(point=[-4.0, 0.0, 0.0], normal=[1.0, 0.0, 0.0])  # 80 radii away
    sd, _ = _layers(x, np.array([a]), 1.0, False, walls=FLOOR + [side], spacing=0.2, extent=10.0)
    exact = StokesianPairSum(PairSum(Hydrodynamics(radius=np.array([a]), nu=1.0, oseen=False)), CUTOFF, XI_MIN,
                             "dense", 1e-12, walls=[(np.array(FLOOR[0].point), np.array(FLOOR[0].normal))])
    v_surface, v_exact = sd(x, slip) + slip, exact(x, slip) + slip
    assert np.max(np.abs(v_surface - v_exact)) <= 2e-4 * np.max(np.abs(v_exact))
    assert abs(v_exact[0, 1]) < 0.6 * abs(slip[0, 1])  # the wall matters here


def test_a_small_sphere_near_coarse_panels_is_exact_as_far_as_they_cannot_resolve_it():
    """A sphere much smaller than the panels (a = 0.01 L, panels 0.2 L): the reflection alone errs by +9.8% at h = 5a
    (a quarter panel) and 1.4% at 10a; the lubrication's reach grows with the panel size (to two panels in full), so
    the sphere's own image keeps it exact there: Brenner to 1e-5 at h/a = 5, 10, 30."""
    a = 0.01
    for h in (5.0, 10.0, 30.0):
        x = np.array([[0.03, -1.0 + h * a, 0.07]])
        slip = np.array([[0.0, -1.0, 0.0]])
        sd, _ = _layers(x, np.array([a]), 1.0, False, walls=FLOOR, spacing=0.2, extent=10.0)
        assert -(sd(x, slip) + slip)[0, 1] == pytest.approx(brenner_normal_mobility(h), rel=1e-5)


def test_a_sphere_beside_a_cylinders_side_feels_its_lubrication_to_the_curvature():
    """One sphere (a = 0.02 L) 0.05 a from the curved wall of a cylinder vessel (radius 1.5 L), pushed toward it: its
    mobility is Brenner's for that gap to the wall's curvature (measured 4e-4 off, a/R = 1.3%; bound 1%) — the tangent
    plane at its foot point carries the lubrication — where the reflection alone gives 19 times it."""
    from segdrop.inputs.schema import Vessel as V

    cylinder = V(shape="cylinder", radius=1.5, height=4.0)
    a = 0.02
    x = np.array([[1.5 - 1.05 * a, 0.0, 0.0]])
    slip = np.array([[1.0, 0.0, 0.0]])
    sd, _ = _layers(x, np.array([a]), 1.0, False, vessel=cylinder, spacing=0.25, extent=10.0)
    mobility = (sd(x, slip) + slip)[0, 0]
    exact = brenner_normal_mobility(1.05)
    assert mobility == pytest.approx(exact, rel=0.01)


def test_a_dense_droplet_lands_in_a_corner_and_resumes_bitwise():
    """A φ ≈ 0.3 droplet (Oseen, slip convection, overdamped, contacts) released beside a side wall above a floor:
    two plane walls, which the exact images cannot take (two planes' images lost positive definiteness), so the
    surface method's reflection carries both, with each sphere's lubrication at its near wall. It falls, drifts
    toward neither wall through it (every centre stays farther than half its radius from each), closes on the floor
    (its smallest gap from 2.3 to 0.6 radii) while the floor's lubrication slows it (mean fall speed 3.0 → 1.1; the
    reflection alone let it meet the floor at 0.3 radii by then), and a resumed run gives the same bits. The φ = 0.5
    droplet that went through the floor without the lubrication is the stress suite's `stokesian_corner`."""
    walls = [Wall(point=[0.0, -0.8, 0.0], normal=[0.0, 1.0, 0.0]), Wall(point=[-0.7, 0.0, 0.0], normal=[1.0, 0.0, 0.0])]
    case = resolved(N0=40, eps=0.2, Re_d=1.0, hydrodynamics="stokesian", walls=walls,
                    numerics=Numerics(t_end=0.16, output_every=0.04, dt=0.005, wall_spacing=0.2, wall_extent=4.0))
    scene = build_scene(case, 0)
    full = frames_of(scene)
    radius = scene.hydrodynamics.radius
    floor = [((f.x[:, 1] + 0.8) / radius - 1.0).min() for f in full]
    side = [((f.x[:, 0] + 0.7) / radius - 1.0).min() for f in full]
    assert min(floor) > -0.5 and min(side) > -0.5
    assert floor[0] > 1.0 and floor[-1] < floor[0] / 3
    fall = [-f.v[:, 1].mean() for f in full]
    assert all(v > 0 for v in fall[1:]) and fall[-1] < 0.5 * fall[0]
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
