"""The surface method's walls (`model.boundaries.SurfaceWalls`, `kernels.surfaces`): its kernels against plain
NumPy, and a point force's wall factor against the published values — beside one plane (Lorentz), midway
between two (Faxén), on the axis of a circular cylinder (Haberman & Sayre / Bohlin) and of a square duct
(Happel & Brenner's table 7-4.1) — then the chain config → run → resume with a vessel."""
from __future__ import annotations

import math

import numpy as np
import pytest

from segdrop.inputs.schema import Vessel, Wall
from segdrop.kernels.reference import panel_self_reference, stokeslet_panels_reference
from segdrop.kernels.surfaces import panel_matrix, panel_velocity
from segdrop.model.boundaries import SurfaceWalls, boundary_clearance, surface_mesh
from segdrop.model.far_field import Hydrodynamics, PairSum
from segdrop.studies import validation_walls as vw

from conftest import assert_resumes_bitwise, assert_validate_fails_in_one_line

A = 1e-3  # the probe sphere's radius: a point force (its finite-size terms are O(a³))


def random_panels(rng, m):
    normal = rng.normal(size=(m, 3))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    t1 = np.cross(normal, rng.normal(size=(m, 3)))
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(normal, t1)
    return rng.uniform(-2, 2, (m, 3)), t1, t2, rng.uniform(0.05, 0.3, m), rng.uniform(0.05, 0.3, m)


@pytest.mark.parametrize("seed", [0, 1])
def test_panel_flow_equals_the_numpy_quadrature(seed):
    """Off the panels, at every distance band of the adaptive rule (0.05 to 20 half-widths), the kernel's flow
    equals a 24 × 24 Gauss rule on each of 16 × 16 sub-panels: within 0.05% from 0.3 half-widths out, 0.5% at
    0.05; far out (the centre point alone) within its own error."""
    rng = np.random.default_rng(seed)
    panels = random_panels(rng, 6)
    q = rng.normal(size=(6, 3))
    centres, t1, t2, h1, h2 = panels
    for k in range(6):
        normal = np.cross(t1[k], t2[k])
        for lift in (0.05, 0.3, 1.0, 3.0):  # above the panel, in its half-widths
            x = centres[k] + lift * max(h1[k], h2[k]) * normal + 0.3 * h1[k] * t1[k]
            mine = panel_velocity(x[None], *(a[k:k + 1] for a in panels), q[k:k + 1])
            ref = stokeslet_panels_reference(x[None], *(a[k:k + 1] for a in panels), q[k:k + 1], order=24, split=16)
            error = np.max(np.abs(mine - ref)) / np.max(np.abs(ref))
            assert error < (5e-3 if lift < 0.1 else 5e-4), (lift, mine, ref)
    points = rng.uniform(-10, 10, (5, 3)) * 4
    ref = stokeslet_panels_reference(points, *panels, q)
    assert np.max(np.abs(panel_velocity(points, *panels, q) - ref)) < 2e-3 * np.max(np.abs(ref))


def test_panel_self_terms_equal_the_polar_integrals():
    for h1, h2 in ((0.1, 0.1), (0.05, 0.2), (0.3, 0.12)):
        t1, t2 = np.array([[1.0, 0, 0]]), np.array([[0, 0, 1.0]])
        block = panel_matrix(np.zeros((1, 3)), t1, t2, np.array([h1]), np.array([h2]))
        one_over_r, along = panel_self_reference(h1, h2, order=8000)
        across = panel_self_reference(h2, h1, order=8000)[1]
        assert np.allclose(np.diag(block), [one_over_r + along, one_over_r, one_over_r + across], rtol=1e-6)
        assert np.allclose(block - np.diag(np.diag(block)), 0.0)


@pytest.mark.parametrize("geometry,motion,k,source", vw.PUBLISHED_FACTORS, ids=lambda v: str(v)[:24])
def test_the_wall_factors_match_the_published_ones(geometry, motion, k, source):
    """A point force's wall factor k (u = s (1 − k a/ℓ)) on the default panels (`validation_walls.surface_factor`,
    the page's own function): beside one plane at ℓ = 1 L (Lorentz 1907: 9/8 normal, 9/16 parallel) within 0.2%;
    midway between two planes 2 L apart (Faxén's 1.004, Happel & Brenner table 7-4.1; two 40 L squares, their
    edges most of the rest) within 1% — no image system composes for two walls —; on the axis of a circular
    cylinder of radius 1 L (Haberman & Sayre 1958 / Bohlin: 2.10444) and of a square duct of half-width 1 L
    (Happel & Brenner: 1.903), both closed 2 L above and below, within 0.5% (measured 0.1%, 0.14%)."""
    found, _ = vw.surface_factor(geometry, motion)
    tolerance = 2e-3 if geometry.startswith("one plane") else 1e-2 if geometry.startswith("midway") else 5e-3
    assert found == pytest.approx(k, rel=tolerance)


def test_the_surface_method_in_the_stokes_limit_equals_the_image_system(rng):
    """One plane wall under the Stokes far field: the surface method's wall field equals the Blake images'
    (`kernels.walls`, point forces; the images' own-sphere term is the same point image to O(a³)) within 1%
    of the wall field, on a random cloud 1.5 L above the floor."""
    from segdrop.kernels.reference import wall_image_velocity_reference

    n = 30
    x = rng.uniform(-0.5, 0.5, (n, 3))
    radius = np.full(n, A)
    slip = rng.normal(size=(n, 3))
    floor = [Wall(point=[0, -2.0, 0], normal=[0, 1, 0])]
    mesh = surface_mesh(floor, None, 0.2, 10.0, 0.0)
    far = PairSum(Hydrodynamics(radius=radius, nu=1.0, oseen=False))
    layer = SurfaceWalls(far, mesh, radius, boundary_clearance(floor, None))
    mine = layer(x, slip) - far(x, slip)
    images = wall_image_velocity_reference(x, radius, slip, np.array([0, -2.0, 0]), np.array([0, 1.0, 0]))
    assert np.linalg.norm(mine - images) < 1e-2 * np.linalg.norm(images)


def test_a_wall_far_away_leaves_the_unbounded_oseen_field(rng):
    """A floor 10³ L below an Oseen cloud changes its velocities by ≤ 1e-4 of them (the wall's own field there
    is O(a/10³))."""
    n = 40
    x = rng.uniform(-0.5, 0.5, (n, 3))
    radius = np.full(n, 0.02)
    slip = np.tile([0.0, -1.0, 0.0], (n, 1)) + 0.1 * rng.normal(size=(n, 3))
    floor = [Wall(point=[0, -1000.0, 0], normal=[0, 1, 0])]
    far = PairSum(Hydrodynamics(radius=radius, nu=0.05, oseen=True))
    layer = SurfaceWalls(far, surface_mesh(floor, None, 5.0, 200.0, 0.0), radius, boundary_clearance(floor, None))
    free = far(x, slip)
    assert np.max(np.abs(layer(x, slip) - free)) <= 1e-4 * np.max(np.abs(free))


def test_the_walls_cancel_the_oseenlets_at_the_walls(rng):
    """Slip-convected Oseenlets in a box: the particles' flow plus the walls' is zero at every panel centre
    (the collocation's own condition, to the LU's rounding) but for the closed box's uniform normal mode (the
    deflated direction, a pressure that moves no liquid: its share is the discrete flux of the Oseenlets through
    the box, 4e-5 of the flow), and small between them (midway between two panel centres: a hundredth)."""
    n = 20
    x = rng.uniform(-0.4, 0.4, (n, 3))
    radius = np.full(n, 0.02)
    slip = np.tile([0.0, -1.0, 0.0], (n, 1))
    vessel = Vessel(shape="box", size=[2.0, 2.0, 2.0])
    mesh = surface_mesh([], vessel, 0.2, 10.0, 0.0)
    far = PairSum(Hydrodynamics(radius=radius, nu=0.02, oseen=True))
    layer = SurfaceWalls(far, mesh, radius, boundary_clearance([], vessel))
    q = layer.wall_tractions(x, slip)
    onto = layer._workspace.field_velocity(mesh.centres, x, slip)
    total = (onto + (panel_matrix(*mesh.panels) @ q.ravel()).reshape(-1, 3)).ravel()
    mode = (mesh.normals * mesh.area[:, None]).ravel()
    mode /= np.linalg.norm(mode)
    assert np.max(np.abs(total - mode * (mode @ total))) < 1e-9 * np.max(np.abs(onto))
    assert np.max(np.abs(total)) < 1e-4 * np.max(np.abs(onto))
    floor_panels = np.flatnonzero(mesh.normals[:, 1] > 0.5)
    between = 0.5 * (mesh.centres[floor_panels[0]] + mesh.centres[floor_panels[1]]) + np.array([0, 1e-9, 0])
    leak = layer._workspace.field_velocity(between[None], x, slip) + panel_velocity(between[None], *mesh.panels, q)
    assert np.max(np.abs(leak)) < 1e-2 * np.max(np.abs(onto))


def test_bits_do_not_depend_on_the_thread_count(rng):
    from segdrop.kernels._jit import numba_threads

    panels = random_panels(rng, 50)
    q = rng.normal(size=(50, 3))
    points = rng.uniform(-3, 3, (64, 3))
    with numba_threads(1):
        one = panel_velocity(points, *panels, q), panel_matrix(*panels)
    with numba_threads(2):
        two = panel_velocity(points, *panels, q), panel_matrix(*panels)
    assert all(np.array_equal(a, b) for a, b in zip(one, two))


PANEL_BITS = """
import sys, numpy as np
from segdrop.inputs.schema import Vessel
from segdrop.kernels.surfaces import gauss_points, panel_matrix, panel_velocity
from segdrop.model.boundaries import surface_mesh
rng = np.random.default_rng(0)
mesh = surface_mesh([], Vessel(shape="box", size=[3.0, 3.0, 3.0]), 0.3, 10.0, 0.0)
x, q = rng.uniform(-1.3, 1.3, (30, 3)), rng.normal(size=(len(mesh), 3))
np.savez(sys.argv[1], A=panel_matrix(*mesh.panels), v=panel_velocity(x, *mesh.panels, q, rule=gauss_points(*mesh.panels)))
"""


def test_bits_do_not_depend_on_whether_the_kernels_were_compiled_or_loaded(tmp_path):
    """A process that compiles the panel kernels and one that loads them from its cache give the same bits (they
    did not while `_panel_flow` was a separately compiled callee: 1e-15 apart)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    (tmp_path / "bits.py").write_text(PANEL_BITS)
    for name in ("compiled", "loaded"):
        subprocess.run([sys.executable, str(tmp_path / "bits.py"), str(tmp_path / f"{name}.npz")], env=env, check=True)
    compiled, loaded = np.load(tmp_path / "compiled.npz"), np.load(tmp_path / "loaded.npz")
    assert all(np.array_equal(compiled[k], loaded[k]) for k in ("A", "v"))


def test_mesh_covers_each_wall_exactly():
    """The panels' areas add up to the walls' (box 2·(wx wy + wy wz + wz wx); the cylinder's side exactly, its
    floor and lid as rings); each panel's normal points into the liquid."""
    box = surface_mesh([], Vessel(shape="box", size=[2.0, 3.0, 4.0], centre=[0.0, -0.5, 0.0]), 0.2, 10.0, 5.0)
    assert box.area.sum() == pytest.approx(2 * (6 + 12 + 8), rel=1e-12)
    inward = box.centres - np.array([0.0, -0.5, 0.0])
    assert np.all(np.sum(box.normals * inward, axis=1) < 0)
    cylinder = surface_mesh([], Vessel(shape="cylinder", radius=1.5, height=3.0), 0.2, 10.0, 5.0)
    assert cylinder.area.sum() == pytest.approx(2 * math.pi * 1.5 * 3.0 + 2 * math.pi * 1.5**2, rel=1e-12)
    plane = surface_mesh([Wall(point=[0, 0, -2.0], normal=[0, 0, 1.0])], None, 0.2, 4.0, 0.0)
    assert plane.area.sum() == pytest.approx(64.0, rel=1e-12) and np.all(plane.centres[:, 2] == -2.0)
    assert plane.h1.max() >= 4 * plane.h1.min()  # graded: fine next to the droplet's column, coarser away


def test_a_mesh_too_fine_is_refused_before_anything_is_written(tmp_path):
    """2 million panels would be needed: `segdrop run` and `validate` say so in one line naming the field, exit 2,
    within seconds (the mesh stops at the limit), and no runs folder appears."""
    import subprocess
    import sys

    path = tmp_path / "fine.yaml"
    path.write_text("name: fine\ncase: {N0: 20, walls: [{point: [0, -3, 0], normal: [0, 1, 0]}, "
                    "{point: [0, 3, 0], normal: [0, -1, 0]}]}\nnumerics: {wall_spacing: 0.001}\n")
    for command in (["run", str(path), "--runs-dir", str(tmp_path / "runs")], ["validate", str(path)]):
        proc = subprocess.run([sys.executable, "-m", "segdrop", *command], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
        assert "numerics.wall_spacing: the walls' surface mesh needs more than 3000 panels" in proc.stderr
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("text,pattern", [
    ("vessel: {shape: box, size: [0.8, 3, 3]}", r"vessel: the vessel is smaller than the droplet or off its centre"),
    ("vessel: {shape: box, size: [3, 3]}", r"vessel\.size: .*three positive edge lengths"),
    ("vessel: {shape: cylinder, radius: 2}", r"vessel\.shape: a cylinder takes radius and height"),
    ("vessel: {shape: box, size: [3, 3, 3], centre: [0, 1.2, 0]}", r"vessel: the vessel is smaller than the droplet"),
    ("hydrodynamics: stokesian, vessel: {shape: box, size: [3, 3, 3]}}\nnumerics: {wall_method: images",
     r"numerics.wall_method: hydrodynamics: stokesian has no point-force images"),
    ("vessel: {shape: box, size: [3, 3, 3]}}\nnumerics: {wall_every: 0", r"numerics\.wall_every: must be auto or a step "
     r"count in \[1, 1000\], got 0"),
    ("vessel: {shape: box, size: [3, 3, 3]}}\nnumerics: {wall_tol: 2", r"numerics\.wall_tol: .*less than 1"),
])
def test_bad_vessels_are_one_line_errors(tmp_path, text, pattern):
    assert_validate_fails_in_one_line(tmp_path, f"name: v\ncase: {{N0: 20, {text}}}\n", pattern)


def test_a_droplet_in_a_box_runs_resumes_and_exports(tmp_path):
    """Oseen slip in a closed box with its floor 1 L under the droplet: `segdrop run` writes the trajectory with
    the box's six faces among its walls (the export and the 3D view draw them), the box slows the fall against
    the same droplet unbounded, and a run resumed after a frame gives the uninterrupted one's frames bit for bit."""
    import subprocess
    import sys

    import xarray as xr

    import segdrop
    from segdrop.analysis.export import walls_of
    from segdrop.model.scene import build_scene
    from segdrop.model.stepping import integrate

    base = ("name: box\ncase: {N0: 30, Re_d: 10, dynamics: overdamped%s}\n"
            "numerics: {t_end: 0.06, output_every: 0.02, dt: 0.005}\n")
    boxed = base % ", vessel: {shape: box, size: [3, 3, 3], centre: [0, -0.5, 0]}"
    (tmp_path / "box.yaml").write_text(boxed)
    (tmp_path / "free.yaml").write_text(base % "")
    for name in ("box", "free"):
        proc = subprocess.run([sys.executable, "-m", "segdrop", "run", f"{name}.yaml", "--runs-dir", f"runs-{name}"],
                              cwd=tmp_path, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr[-2000:]
    [done] = (tmp_path / "runs-box").rglob("seed-0.nc")
    [free] = (tmp_path / "runs-free").rglob("seed-0.nc")
    with xr.open_dataset(done) as ds, xr.open_dataset(free) as fs:
        assert -ds.vy.values[-1].mean() < 0.97 * -fs.vy.values[-1].mean()
        assert len(walls_of(ds.attrs)) == 6
    scene = build_scene(segdrop.expand(segdrop.parse_sweep(boxed))[0], 0)
    frames = []
    integrate(scene, frames.append)
    assert_resumes_bitwise(scene, frames, 1)
