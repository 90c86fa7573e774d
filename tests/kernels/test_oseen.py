"""The slip-Oseen and Stokes fields (kernels/fields.py) summed directly (kernels/direct.py): analytic
limits, invariances and Numba == NumPy reference (SPEC §4)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from segdrop.kernels import direct, reference
from segdrop.kernels.fields import OSEEN_SLIP, STOKES
from segdrop.kernels.special import EXP_FULL, EXP_MEDIUM, EXP_MEDIUM_MAX, EXP_SHORT, EXP_SHORT_MAX, exponential


def field(use_oseen):
    return OSEEN_SLIP if use_oseen else STOKES


def random_cloud(rng, n, spread=0.5, a_range=(0.005, 0.03)):
    x = rng.uniform(-spread, spread, (n, 3))
    a = rng.uniform(*a_range, n)
    s = rng.normal(size=(n, 3))
    return x, a, s


def exp_clamp_floor(x, a, s):
    """The absolute error the exponential's clamp at y = EXP_ARG_MAX = 40 allows (kernels.special: e^{-y}
    is taken as e^{-40} ≈ 4e-18 beyond it): a vorticity ∝ E, so in a cloud whose every pair lies that
    deep in the exponential tail (hypothesis found n = 2 at ν* = 0.01: ω ~ 1e-24, computed 2e-17) the
    relative comparison alone would judge the clamp, not the sum. 1e-15 of the cloud's Stokes
    vorticity covers e^{-40} times the Oseen prefactor (2 + S r/ν) for S r/ν up to ~200."""
    return 1e-15 * np.max(np.abs(reference.induced_vorticity(x, a, s, 1.0, False)))


def single_sphere_field(points, a, slip, nu, oseen_flag=True):
    return direct.field_velocity(points, np.zeros((1, 3)), np.array([a]), np.asarray(slip, float)[None, :], nu, field(oseen_flag))


@settings(max_examples=25, deadline=None)
@given(n=st.integers(2, 60), seed=st.integers(0, 2**32 - 1), log_nu=st.floats(-2, 3), use_oseen=st.booleans())
def test_numba_equals_numpy_reference(n, seed, log_nu, use_oseen):
    rng = np.random.default_rng(seed)
    x, a, s = random_cloud(rng, n)
    nu = 10.0**log_nu
    fast = direct.induced_velocity(x, a, s, nu, field(use_oseen))
    slow = reference.induced_velocity(x, a, s, nu, use_oseen)
    assert np.max(np.abs(fast - slow)) <= 1e-12 * np.max(np.abs(slow))
    fast_w = direct.induced_vorticity(x, a, s, nu, field(use_oseen))
    slow_w = reference.induced_vorticity(x, a, s, nu, use_oseen)
    assert np.max(np.abs(fast_w - slow_w)) <= 1e-12 * np.max(np.abs(slow_w)) + exp_clamp_floor(x, a, s)


def test_small_reynolds_limit_is_stokes_field(rng):
    points = rng.normal(size=(500, 3))
    points *= rng.uniform(0.05, 3.0, (500, 1)) / np.linalg.norm(points, axis=1, keepdims=True)
    a, slip = 0.02, np.array([0.3, -1.0, 0.2])
    oseen_field = single_sphere_field(points, a, slip, nu=1e12)
    stokes_closed_form = reference.stokes_sphere_velocity(points, a, slip)
    assert np.max(np.abs(oseen_field - stokes_closed_form)) <= 1e-10 * np.max(np.abs(stokes_closed_form))
    stokes_kernel = single_sphere_field(points, a, slip, nu=1.0, oseen_flag=False)
    np.testing.assert_allclose(stokes_kernel, stokes_closed_form, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("use_oseen", [True, False])
def test_divergence_free_outside_sphere(rng, use_oseen):
    a, slip, nu = 1.0, np.array([0.0, -1.0, 0.0]), 2.0  # Re = a S / nu = 0.5
    points = rng.normal(size=(200, 3))
    points *= rng.uniform(1.5, 20.0, (200, 1)) / np.linalg.norm(points, axis=1, keepdims=True)
    h = 1e-4
    div = np.zeros(len(points))
    scale = np.zeros(len(points))
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        up = single_sphere_field(points + step, a, slip, nu, use_oseen)
        down = single_sphere_field(points - step, a, slip, nu, use_oseen)
        div += (up[:, axis] - down[:, axis]) / (2 * h)
        scale += np.abs(up - down).sum(axis=1) / (2 * h)
    assert np.max(np.abs(div) / scale) < 1e-6


def test_vorticity_equals_curl_of_velocity(rng):
    n = 5
    x, a, s = random_cloud(rng, n)
    nu = 0.3
    target = 0
    h = 1e-5
    def u_at(p):
        return direct.field_velocity(p[None, :], x[1:], a[1:], s[1:], nu, field(True))[0]
    grad = np.zeros((3, 3))
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        grad[:, axis] = (u_at(x[target] + step) - u_at(x[target] - step)) / (2 * h)
    curl = np.array([grad[2, 1] - grad[1, 2], grad[0, 2] - grad[2, 0], grad[1, 0] - grad[0, 1]])
    omega = direct.induced_vorticity(x, a, s, nu, field(True))[target]
    np.testing.assert_allclose(omega, curl, rtol=1e-6, atol=1e-8 * np.abs(curl).max())


def test_surface_velocity_equals_slip_to_order_reynolds(rng):
    a, slip = 1.0, np.array([0.0, -1.0, 0.0])
    directions = rng.normal(size=(300, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    errors = []
    for re in (1e-2, 1e-3, 1e-4):
        u = single_sphere_field(a * directions * (1 + 1e-12), a, slip, nu=a * 1.0 / re)
        errors.append(np.max(np.abs(u - slip)))
    assert errors[0] < 0.05
    assert errors[1] / errors[0] == pytest.approx(0.1, rel=0.1)
    assert errors[2] / errors[1] == pytest.approx(0.1, rel=0.1)


def test_far_field_is_potential_source_outside_wake():
    a, speed, nu = 1.0, 1.0, 10.0  # Re = 0.1, screening length l = nu / S = 10 a... far field r >> 10
    slip = np.array([0.0, -speed, 0.0])
    re = a * speed / nu
    for theta in (0.0, math.pi / 4, math.pi / 2):
        e = slip / speed
        perp = np.array([1.0, 0.0, 0.0])
        direction = math.cos(theta) * e + math.sin(theta) * perp
        r = 5e4
        u = single_sphere_field(r * direction[None, :], a, slip, nu)[0]
        u_r = u @ direction
        assert r**2 * u_r == pytest.approx(3 * speed * a**2 / (2 * re), rel=1e-3)


def test_wake_axis_equals_stokes():
    a, slip, nu = 1.0, np.array([0.0, -1.0, 0.0]), 10.0
    behind = np.array([0.0, 1.0, 0.0])  # theta = pi: opposite to the motion
    r = np.geomspace(1.0, 1e4, 50)[:, None] * behind
    np.testing.assert_allclose(single_sphere_field(r, a, slip, nu, True), single_sphere_field(r, a, slip, nu, False),
                               rtol=1e-13, atol=1e-300)


def test_zero_slip_gives_zero_field(rng):
    x, a, s = random_cloud(rng, 20)
    s[:] = 0.0
    assert np.all(direct.induced_velocity(x, a, s, 0.5, field(True)) == 0.0)
    assert np.all(direct.induced_vorticity(x, a, s, 0.5, field(True)) == 0.0)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


@pytest.mark.parametrize("use_oseen", [True, False])
def test_rotation_translation_and_permutation_invariance(rng, use_oseen):
    x, a, s = random_cloud(rng, 40)
    nu = 0.7
    base = direct.induced_velocity(x, a, s, nu, field(use_oseen))
    rot = random_rotation(rng)
    rotated = direct.induced_velocity(x @ rot.T, a, s @ rot.T, nu, field(use_oseen))
    np.testing.assert_allclose(rotated, base @ rot.T, rtol=1e-11, atol=1e-12 * np.abs(base).max())
    shifted = direct.induced_velocity(x + np.array([3.0, -100.0, 7.0]), a, s, nu, field(use_oseen))
    np.testing.assert_allclose(shifted, base, rtol=1e-9, atol=1e-10 * np.abs(base).max())
    perm = rng.permutation(len(x))
    permuted = direct.induced_velocity(x[perm], a[perm], s[perm], nu, field(use_oseen))
    np.testing.assert_allclose(permuted, base[perm], rtol=1e-12, atol=1e-13 * np.abs(base).max())


def test_close_pairs_stay_finite():
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1e-9, 0.0, 0.0], [0.0, 0.01, 0.0]])
    a = np.full(4, 0.02)
    s = np.tile([0.0, -1.0, 0.0], (4, 1))
    u = direct.induced_velocity(x, a, s, 1.0, field(True))
    assert np.all(np.isfinite(u))
    # inside the source sphere the field is capped at the sphere-surface value, i.e. about |s|
    assert np.max(np.abs(u)) < 4 * 1.5


def fig15_magnitude(theta, r_over_a, re, use_oseen):
    a, speed = 1.0, 1.0
    e = np.array([1.0, 0.0, 0.0])
    direction = np.array([math.cos(theta), math.sin(theta), 0.0])
    return np.linalg.norm(single_sphere_field(r_over_a[:, None] * direction, a, speed * e, a * speed / re, use_oseen), axis=1)


@pytest.mark.parametrize("theta", [0.0, math.pi / 4, math.pi / 2])
def test_fig15_oseen_and_stokes_agree_near_the_sphere(theta):
    """Thesis §3.1 (Fig. 15, Re_p = 0.1): within ~10% for r/r_p ≤ 2 and ~15% for r/r_p ≤ 3."""
    re = 0.05  # the thesis's Re_p = 0.1 is diameter-based; eq. 3.1 takes the radius-based Re (SPEC §4)
    for r_max, tol in ((2.0, 0.10), (3.0, 0.15)):
        r = np.linspace(1.0, r_max, 50)
        o = fig15_magnitude(theta, r, re, True)
        s = fig15_magnitude(theta, r, re, False)
        assert np.max(np.abs(o - s) / s) < tol


def test_fig15_oseen_decays_faster_far_off_wake():
    re = 0.05
    r = np.array([1e3])
    assert fig15_magnitude(math.pi / 2, r, re, True)[0] < 0.1 * fig15_magnitude(math.pi / 2, r, re, False)[0]
    np.testing.assert_allclose(fig15_magnitude(math.pi, np.geomspace(1, 1e3, 20), re, True),
                               fig15_magnitude(math.pi, np.geomspace(1, 1e3, 20), re, False), rtol=1e-12)


@pytest.fixture(scope="module")
def exp_in_range():
    """(e^{−y}, 1 − e^{−y}) of `special.exponential` per exponent range, jitted as the kernels use it."""
    import numba

    def make(exp_range):
        function = exponential("float64", exp_range)

        @numba.njit
        def evaluate(y, out_e, out_one_minus):
            for i in range(y.shape[0]):
                out_e[i], out_one_minus[i] = function(y[i])

        return evaluate

    evaluators = {r: make(r) for r in (EXP_SHORT, EXP_MEDIUM, EXP_FULL)}

    def run(y, exp_range):
        e = np.empty_like(y)
        one_minus = np.empty_like(y)
        evaluators[exp_range](y, e, one_minus)
        return e, one_minus

    return run


@pytest.mark.parametrize("exp_range, top, rtol", [(EXP_SHORT, EXP_SHORT_MAX, 2e-15),
                                                  (EXP_MEDIUM, EXP_MEDIUM_MAX, 2e-15),
                                                  (EXP_FULL, 60.0, 2e-14)])
def test_exponential_ranges_equal_numpy_to_full_relative_accuracy(rng, exp_in_range, exp_range, top, rtol):
    y = np.concatenate([rng.uniform(0.0, top, 4000), 10.0 ** rng.uniform(-300, 0, 200) * top, [0.0, top]])
    e, one_minus = exp_in_range(y, exp_range)
    # (the full range clamps y at EXP_ARG_MAX = 40: e^{−40} = 4e-18 absolute beyond it)
    assert np.all(np.abs(e - np.exp(-y)) <= rtol * np.exp(-y) + 5e-18)
    exact = -np.expm1(-y)
    assert np.all(np.abs(one_minus - exact) <= rtol * exact)  # 1 − e^{−y} keeps relative accuracy at tiny y


def test_exponent_range_bounds_every_pair(rng):
    """`direct.exp_range_of` bounds every pair's exponent (S + r̂·s) r_eval/2ν and picks the cheapest range."""
    x, a, s = random_cloud(rng, 80)
    speed = np.linalg.norm(s, axis=1)
    r = x[:, None, :] - x[None, :, :]
    dist = np.linalg.norm(r, axis=2)
    np.fill_diagonal(dist, 1.0)
    r_eval = np.maximum(dist, a[None, :])
    exponent_times_nu = (speed[None, :] + np.einsum("ijk,jk->ij", r, s) / dist) * r_eval / 2.0
    np.fill_diagonal(exponent_times_nu, 0.0)
    tops = {EXP_SHORT: EXP_SHORT_MAX, EXP_MEDIUM: EXP_MEDIUM_MAX, EXP_FULL: np.inf}
    seen = set()
    for nu in (1e-2, 0.3, 1.0, 3.0, 30.0, 300.0):
        ws = direct.PairSumWorkspace(a, nu, OSEEN_SLIP)
        ws.load(x, s)
        chosen = ws.exp_range()
        seen.add(chosen)
        assert exponent_times_nu.max() / nu <= tops[chosen]
    assert seen == {EXP_SHORT, EXP_MEDIUM, EXP_FULL}


@pytest.mark.parametrize("nu", [300.0, 10.0, 0.05])  # short, medium and full exponent ranges
def test_direct_sum_in_its_exponent_range_equals_full_range_and_reference(rng, nu):
    x, a, s = random_cloud(rng, 300)
    ws = direct.PairSumWorkspace(a, nu, OSEEN_SLIP)
    ws.load(x, s)
    chosen = ws.exp_range()
    assert chosen == {300.0: EXP_SHORT, 10.0: EXP_MEDIUM, 0.05: EXP_FULL}[nu]
    out = {}
    for exp_range in (chosen, EXP_FULL):
        out[exp_range] = np.empty((3, len(a)))
        direct.velocity_and_vorticity_kernel(OSEEN_SLIP, "float64", exp_range)(
            ws.sources, nu, np.arange(len(a)), 0, out[exp_range], np.empty((3, 0)))
    scale = np.max(np.abs(out[EXP_FULL]))
    assert np.max(np.abs(out[chosen] - out[EXP_FULL])) <= 1e-14 * scale
    slow = reference.induced_velocity(x, a, s, nu, True)
    assert np.max(np.abs(ws.velocity(x, s) - slow)) <= 1e-12 * np.max(np.abs(slow))


@pytest.mark.parametrize("nu", [300.0, 10.0, 0.05])  # short, medium and full exponent ranges
@pytest.mark.parametrize("use_oseen", [True, False])
def test_vorticity_at_targets_in_its_exponent_range_equals_reference(rng, nu, use_oseen):
    """Vorticity at chosen targets (two per pass; odd and even counts, repeats, unsorted) equals the
    NumPy reference at those particles, in each exponent range and for the Stokes field."""
    x, a, s = random_cloud(rng, 200)
    slow = reference.induced_vorticity(x, a, s, nu, use_oseen)
    scale = np.max(np.abs(slow))
    for targets in (np.array([7]), np.array([5, 3]), rng.choice(200, 37, replace=False), np.array([4, 4, 9])):
        fast = direct.induced_vorticity_at(targets, x, a, s, nu, field(use_oseen))
        assert np.max(np.abs(fast - slow[targets])) <= 1e-12 * scale
    assert direct.induced_vorticity_at(np.array([], np.int64), x, a, s, nu, field(use_oseen)).shape == (0, 3)


@pytest.mark.parametrize("nu", [300.0, 10.0, 0.05])  # short, medium and full exponent ranges
@pytest.mark.parametrize("use_oseen", [True, False])
def test_velocity_and_vorticity_in_one_pass_equal_the_separate_sums(rng, nu, use_oseen):
    """The fused pass (velocity everywhere, vorticity at some targets) equals the velocity and the
    vorticity-at-targets kernels, for odd/even/no/all targets; repeated targets are refused."""
    x, a, s = random_cloud(rng, 201)
    ws = direct.PairSumWorkspace(a, nu, field(use_oseen))
    u_ref = ws.velocity(x, s)
    scale_u = np.max(np.abs(u_ref))
    for targets in (np.array([], np.int64), np.array([17]), rng.choice(201, 40, replace=False),
                    rng.choice(201, 41, replace=False), np.arange(201)):
        u, omega = ws.velocity_and_vorticity(x, s, targets)
        assert np.max(np.abs(u - u_ref)) <= 1e-13 * scale_u
        if len(targets):
            w_ref = direct.induced_vorticity_at(targets, x, a, s, nu, field(use_oseen))
            assert np.max(np.abs(omega - w_ref)) <= 1e-13 * np.max(np.abs(w_ref))
    with pytest.raises(ValueError, match="distinct"):
        ws.velocity_and_vorticity(x, s, np.array([3, 3]))


@pytest.mark.parametrize("field", ["slip", "particle"])
@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_staged_pair_loop_equals_the_fused_loop(rng, field, precision):
    """`kernels.loops.staged_pair_loop` (loop fission) returns what the fused `near_pair_loop` does, over
    a sub-range [a, b) that spans several stage blocks and a partial one, with each target's own source
    masked, overlapping pairs, a target inside its source and a pair at the same point."""
    import numba

    from segdrop.kernels.direct import PairSumWorkspace, _target
    from segdrop.kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP
    from segdrop.kernels.loops import STAGE_BLOCK, STAGE_ROWS, VELOCITY, near_pair_loop, staged_pair_loop
    from segdrop.kernels.special import EXP_FULL

    kind = OSEEN_PARTICLE if field == "particle" else OSEEN_SLIP
    n = 2 * STAGE_BLOCK + 41
    x = rng.uniform(-0.15, 0.15, (n, 3))
    x[1] = x[0] + 0.005  # inside sphere 0 (a = 0.02)
    x[3] = x[2]  # the same point
    radius = rng.uniform(0.01, 0.03, n)
    ws = PairSumWorkspace(radius, 0.7, kind, precision)
    ws.load(x, rng.normal(size=(n, 3)), 5.0 * rng.normal(size=(n, 3)) if kind == OSEEN_PARTICLE else None)
    sources = ws._terms()
    staged = staged_pair_loop(kind, precision, EXP_FULL)
    fused = near_pair_loop(kind, precision, EXP_FULL, VELOCITY)

    @numba.njit
    def both(sources, a, b, nu, out_staged, out_fused):
        scratch = np.empty((STAGE_ROWS, STAGE_BLOCK), sources.dtype)
        for i in range(0, sources.shape[1] - 1, 2):
            p1 = _target(sources, i)
            p2 = _target(sources, i + 1)
            r = staged(p1, i - a, p2, i + 1 - a, sources, a, b, nu, 0.5 / nu, scratch)
            s = fused(p1, i - a, p2, i + 1 - a, sources, a, b, nu, 0.5 / nu)
            for k in range(12):
                out_staged[k, i // 2] = r[k]
                out_fused[k, i // 2] = s[k]

    out_staged = np.empty((12, n // 2))
    out_fused = np.empty((12, n // 2))
    both(sources, 3, n - 2, 0.7, out_staged, out_fused)
    assert np.all(np.isfinite(out_staged)) and np.all(out_staged[6:] == 0.0)
    scale = np.max(np.abs(out_fused[:6]))
    tolerance = 1e-13 if precision == "float64" else 2e-6
    assert np.max(np.abs(out_staged - out_fused)) <= tolerance * scale
