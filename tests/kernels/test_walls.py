"""A plane wall under the Stokes far field (`kernels.walls`, `model.boundaries`), against published physics:
Blake's (1971) image system makes the flow vanish on the wall and obeys the reciprocal theorem; the self
mobility approaches Brenner's (1961) exact normal mobility and Faxén's parallel series as the wall recedes
(the table docs/decisions.md gives); a wall 10³ L away leaves the unbounded run; the Numba kernel equals the
component-by-component NumPy reference (Blake's own index form) on random inputs."""
from __future__ import annotations

import numpy as np
import pytest

from segdrop.kernels.reference import blake_velocity_at, wall_image_velocity_reference
from segdrop.kernels.walls import wall_image_velocity
from segdrop.model.theory import brenner_normal_mobility, faxen_parallel_mobility


def random_wall_scene(rng, n):
    point = rng.normal(size=3)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    x = rng.normal(size=(n, 3))
    heights = (x - point) @ normal
    x += np.outer(np.maximum(0.0, -heights) + 0.1 + rng.random(n), normal)  # every particle in the liquid
    radius = 0.01 + 0.04 * rng.random(n)
    return x, radius, rng.normal(size=(n, 3)), point, normal


def self_mobility(h_over_a: float, axis: str) -> float:
    """The model's mobility of one sphere (a = 0.02) at h/a above the wall y = 0, along y or x."""
    a = 0.02
    x = np.array([[0.0, h_over_a * a, 0.0]])
    slip = np.array([[0.0, 1.0, 0.0]]) if axis == "normal" else np.array([[1.0, 0.0, 0.0]])
    out = np.empty((1, 3))
    wall_image_velocity(x, np.array([a]), slip, x[:, 1].copy(), np.array([0.0, 1.0, 0.0]), out)
    return 1.0 + float(out[0] @ slip[0])


@pytest.mark.parametrize("seed", range(4))
def test_kernel_equals_the_component_reference(seed):
    rng = np.random.default_rng(seed)
    x, radius, slip, point, normal = random_wall_scene(rng, 9)
    out = np.empty((9, 3))
    wall_image_velocity(x, radius, slip, (x - point) @ normal, normal, out)
    reference = wall_image_velocity_reference(x, radius, slip, point, normal)
    assert np.abs(out - reference).max() <= 1e-12 * np.abs(reference).max()


def test_the_blake_flow_vanishes_on_the_wall(rng):
    x, radius, slip, point, normal = random_wall_scene(rng, 6)
    on_wall = rng.normal(size=(8, 3))
    on_wall -= np.outer((on_wall - point) @ normal, normal)
    scale = np.abs(blake_velocity_at(on_wall + 0.5 * normal, x, radius, slip, point, normal)).max()
    assert scale > 1e-3  # the flow half a length above the wall is not small: the check can fail
    assert np.abs(blake_velocity_at(on_wall, x, radius, slip, point, normal)).max() <= 1e-13 * scale


def test_the_image_coupling_is_reciprocal(rng):
    """Lorentz's reciprocal theorem: the wall's coupling of two point forces is symmetric, B(x_i, x_j) =
    B(x_j, x_i)ᵀ, in force units (u_i = (3/4) a_j B s_j)."""
    x, radius, _, point, normal = random_wall_scene(rng, 2)
    couplings = np.zeros((2, 2, 3, 3))
    for j in range(2):
        for k in range(3):
            slip = np.zeros((2, 3))
            slip[j, k] = 1.0
            out = np.empty((2, 3))
            wall_image_velocity(x, radius, slip, (x - point) @ normal, normal, out)
            couplings[:, j, :, k] = out / (0.75 * radius[j])
    assert np.allclose(couplings[0, 1], couplings[1, 0].T, rtol=1e-12, atol=1e-14)


def test_the_point_image_at_its_source_gives_the_leading_wall_corrections():
    """A target next to the source sees the image's −(9/16) a/h parallel and −(9/8) a/h normal (Lorentz 1907),
    the leading terms of the self mobility that replaces them at the source itself."""
    a, h = 0.01, 0.5
    x = np.array([[0.0, h, 0.0], [1e-7, h, 0.0]])  # the target, the source a hair away along the wall
    radius = np.array([a, a])
    for slip, expected in ((np.array([1.0, 0.0, 0.0]), -9 / 16 * a / h), (np.array([0.0, 1.0, 0.0]), -9 / 8 * a / h)):
        out = np.empty((2, 3))
        wall_image_velocity(x, radius, np.array([np.zeros(3), slip]), x[:, 1].copy(), np.array([0.0, 1.0, 0.0]), out)
        assert np.isclose(out[0] @ slip, expected, rtol=1e-5)


@pytest.mark.parametrize("h_over_a,bound", [(3.0, 1e-2), (5.0, 1.2e-3), (10.0, 1e-4), (100.0, 1e-8)])
def test_normal_self_mobility_approaches_brenner(h_over_a, bound):
    """The Rotne–Prager–Blake self mobility against Brenner's exact series: within 1% from h/a = 3 on, the
    error falling as (a/h)^6 (the far-field model has no lubrication: 5% at h/a = 2, 22% at 1.5)."""
    assert abs(self_mobility(h_over_a, "normal") / brenner_normal_mobility(h_over_a) - 1.0) < bound


@pytest.mark.parametrize("h_over_a", [3.0, 5.0, 10.0, 20.0])
def test_parallel_self_mobility_matches_faxen_to_his_fourth_order_term(h_over_a):
    q = 1.0 / h_over_a
    assert abs(self_mobility(h_over_a, "parallel") - faxen_parallel_mobility(h_over_a)) <= 45 / 256 * q**4 + 1e-12


def test_brenner_series_reproduces_its_known_values():
    """The reference itself: Brenner's λ(h/a) = 1/μ⊥ is 2.125 at h/a = 2 and ≈ a/(h − a) near contact."""
    assert abs(1.0 / brenner_normal_mobility(2.0) - 2.1255) < 1e-3
    assert abs(brenner_normal_mobility(1.01) * 100.0 - 1.0) < 0.05


def _run(walls_text: str, n0: int = 40, t_end: float = 0.3):
    import segdrop

    sweep = segdrop.parse_sweep(f"name: w\ncase: {{N0: {n0}, eps: 0.04, beta: 0.4, interaction: stokes, "
                                f"dynamics: overdamped{walls_text}}}\nnumerics: {{t_end: {t_end}, output_every: 0.1}}\n")
    return segdrop.simulate(segdrop.expand(sweep)[0], 0)


def test_a_wall_far_away_leaves_the_unbounded_run_as_its_distance_says():
    """A wall 10³ L below moves the droplet by ~2e-4 of its fall (a Stokes wall reaches as L/h: the droplet's
    collective force against its image, (9/16) × 0.5 L / h ≈ 3e-4 of its drag), and ten times less from 10⁴ L —
    the unbounded run is the limit, approached as 1/h."""
    free = _run("")
    moved = np.abs(free.y.values[-1] - free.y.values[0]).max()
    differences = []
    for depth in (1000, 10000):
        far = _run(f", walls: [{{point: [0, -{depth}, 0], normal: [0, 1, 0]}}]")
        differences.append(max(np.abs(far[a].values - free[a].values).max() for a in "xyz") / moved)
    assert differences[0] < 4e-4 and differences[1] < 4e-5  # measured 2.4e-4, 2.4e-5; the estimate 3e-4
    assert 8.0 < differences[0] / differences[1] < 12.0


def test_a_sphere_above_a_floor_settles_at_the_wall_corrected_speed(tmp_path):
    """The whole chain (config → scene → the boundary layer → stepping → trajectory): one sphere released at
    h = 2.5 a above a floor moves at μ⊥(a/h) U_n, and a floor slows a droplet's fall."""
    import segdrop

    text = ("name: w1\ncase: {N0: 1, eps: 0.04, interaction: stokes, dynamics: overdamped, "
            "initial: {positions: [[0.0, 0.0, 0.0]]}, walls: [{point: [0, -0.05, 0], normal: [0, 1, 0]}]}\n"
            "numerics: {t_end: 0.001, output_every: 0.001, dt: 0.001}\n")
    ds = segdrop.simulate(segdrop.expand(segdrop.parse_sweep(text))[0], 0)
    q = 0.02 / 0.05
    assert np.isclose(ds.vy.values[0, 0], -(1 - 9 / 8 * q + q**3 / 2 - q**5 / 8), rtol=1e-12)
    free = _run("", t_end=0.2)
    floor = _run(", walls: [{point: [0, -0.8, 0], normal: [0, 1, 0]}]", t_end=0.2)
    assert floor.vy.values[0].mean() > 1.05 * free.vy.values[0].mean()  # falls (vy < 0) slower


@pytest.mark.parametrize("walls,pattern", [
    ("[{point: [0, -3, 0], normal: [0, 0, 0]}]", r"walls\.0\.normal: must not be the zero vector"),
    ("[{point: [0, -0.5, 0], normal: [0, 1, 0]}]", r"walls\[0\]: the wall crosses or touches the droplet"),
    ("[{point: [0, -3], normal: [0, 1, 0]}]", r"walls\.0\.point: needs three components"),
])
def test_bad_walls_are_one_line_errors(tmp_path, walls, pattern):
    from conftest import assert_validate_fails_in_one_line

    assert_validate_fails_in_one_line(tmp_path, f"name: w\ncase: {{N0: 20, interaction: stokes, walls: {walls}}}\n",
                                      pattern)


def test_the_walls_rules_name_their_field():
    import segdrop
    from segdrop.errors import ConfigError

    walled = "name: w\ncase: {N0: 20, interaction: stokes, hydrodynamics: stokesian, walls: [{point: [0, -3, 0], normal: [0, 1, 0]}]"
    segdrop.parse_sweep(walled + "}\n")  # Stokesian dynamics takes plane walls (and vessels: test_stokesian_surface_walls)
    with pytest.raises(ConfigError, match="numerics.stokesian_solver: a plane wall under hydrodynamics: stokesian takes "
                                          "the dense solver"):
        segdrop.parse_sweep(walled + "}\nnumerics: {stokesian_solver: iterative}\n")
    with pytest.raises(ConfigError, match="case.N0: a plane wall under hydrodynamics: stokesian takes the dense solver, "
                                          "up to 800 particles"):
        segdrop.parse_sweep(walled.replace("N0: 20", "N0: 900") + "}\n")
    segdrop.parse_sweep(walled.replace("N0: 20", "N0: 900") + "}\nnumerics: {wall_method: surface}\n")
    with pytest.raises(ConfigError, match="numerics.wall_method: images need exactly one plane wall, no vessel and "
                                          "interaction: stokes"):
        segdrop.parse_sweep("name: w\ncase: {N0: 20, interaction: oseen, walls: [{point: [0, -3, 0], normal: [0, 1, 0]}]}"
                            "\nnumerics: {wall_method: images}\n")
    with pytest.raises(ConfigError, match=r"walls\[0\]: particle 0 is 0.01 L from the wall"):
        segdrop.parse_sweep("name: w\ncase: {N0: 1, interaction: stokes, initial: {positions: [[0.0, 0.0, 0.0]]}, "
                            "walls: [{point: [0, -0.01, 0], normal: [0, 1, 0]}]}\n")


def test_the_generated_image_flow_block_and_the_point_image_equal_the_full_mobility_blocks():
    """`wall_image_flow.image_uf` is `pair_blocks`' UF block for any sizes, and `point_image_local` its zero-size limit
    (the same derivation, generated separately and written by hand): equal to round-off on random pairs."""
    from segdrop.kernels.wall_image_flow import image_uf
    from segdrop.kernels.wall_images import pair_blocks
    from segdrop.kernels.walls import point_image_local

    rng = np.random.default_rng(1)
    blk = np.empty((4, 3, 3))
    for _ in range(100):
        x, y = rng.normal(size=3), rng.normal(size=3)
        x[2], y[2] = abs(x[2]) + 0.2, abs(y[2]) + 0.3
        ai, aj = rng.uniform(0.0, 0.2), rng.uniform(0.01, 0.3)
        pair_blocks(*x, *y, ai, aj, blk)
        assert np.allclose(np.reshape(image_uf(*x, *y, ai, aj), (3, 3)), blk[0], rtol=1e-12, atol=1e-14)
        force = rng.normal(size=3)
        pair_blocks(*x, *y, 0.0, 0.0, blk)
        assert np.allclose(point_image_local(*x, *y, *force), blk[0] @ force, rtol=1e-12, atol=1e-14)


def test_finite_image_flow_equals_the_blockwise_sum_and_cancels_its_source_on_its_plane():
    """`finite_image_flow` (Numba, parallel) against a NumPy loop over `pair_blocks` in each source's own frame, with
    sources near and far from the points (both sides of FAXEN_REACH: the far ones to the point image's (a/R)² terms),
    each point skipping its own sources; and on each source's own tilted plane, within FAXEN_REACH, its image cancels
    its free field (the Stokes field of a sphere, `kernels.reference`) to round-off — beyond, to the doublet's
    image the point image leaves out, (a/R)² of the field."""
    from segdrop.kernels.reference import stokes_sphere_velocity
    from segdrop.kernels.wall_images import pair_blocks
    from segdrop.kernels.walls import FAXEN_REACH, finite_image_flow
    from segdrop.model.stokesian.wall_lubrication import wall_frame

    rng = np.random.default_rng(7)
    k, m = 5, 40
    normals = rng.normal(size=(k, 3))
    frames = wall_frame(normals)
    feet = rng.normal(size=(k, 3))
    radius = rng.uniform(0.02, 0.1, k)
    sources = feet + (radius * rng.uniform(1.01, 3.0, k))[:, None] * frames[:, 2]
    force = rng.normal(size=(k, 3))
    points = np.concatenate([sources[rng.integers(0, k, m // 2)] + 0.3 * rng.normal(size=(m // 2, 3)),
                             5.0 * rng.normal(size=(m // 2, 3))])
    point_radius = rng.uniform(0.0, 0.05, m)
    skip = np.where(rng.random(m) < 0.3, rng.integers(0, k, m), -1)
    source_id = np.arange(k)
    out = np.zeros((m, 3))
    finite_image_flow(points, point_radius, skip, sources, radius, source_id, force, feet, frames, out)
    expected = np.zeros((m, 3))
    blk = np.empty((4, 3, 3))
    for i in range(m):
        for j in range(k):
            if skip[i] == j:
                continue
            fr = frames[j]
            p, q = fr @ (points[i] - feet[j]), fr @ (sources[j] - feet[j])
            near = np.linalg.norm(p - q) < FAXEN_REACH * radius[j]
            pair_blocks(*p, *q, point_radius[i] if near else 0.0, radius[j] if near else 0.0, blk)
            expected[i] += fr.T @ (blk[0] @ (fr @ force[j]))
    assert np.allclose(out, expected, rtol=1e-11, atol=1e-13)
    for j in range(k):  # on the source's own plane, within reach: image + free field = 0
        spread = 5.0 * radius[j]
        on_plane = feet[j] + spread * (rng.normal(size=(20, 1)) * frames[j, 0] + rng.normal(size=(20, 1)) * frames[j, 1])
        image = np.zeros((20, 3))
        finite_image_flow(on_plane, np.zeros(20), np.full(20, -1), sources[j:j + 1], radius[j:j + 1],
                          np.zeros(1, np.int64), force[j:j + 1], feet[j:j + 1], frames[j:j + 1], image)
        free = stokes_sphere_velocity(on_plane - sources[j], radius[j], force[j] / radius[j])
        assert np.max(np.abs(image + free)) < 1e-12 * np.max(np.abs(free))
