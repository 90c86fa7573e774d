"""Particle-convected Oseenlet (SPEC §4 variant `particle`): tensor kernel against analytic properties,
the slip kernel (aligned case) and a NumPy reference."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from segdrop.kernels import direct, reference
from segdrop.kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP
from segdrop.kernels.special import EXP_FULL, EXP_MEDIUM, EXP_SHORT


def field(points, a, slip, convection, nu):
    return direct.field_velocity(points, np.zeros((1, 3)), np.array([a]), np.asarray(slip, float)[None], nu,
                                 OSEEN_PARTICLE, np.asarray(convection, float)[None])


def shell_points(rng, m, r_min, r_max):
    p = rng.normal(size=(m, 3))
    return p * rng.uniform(r_min, r_max, (m, 1)) / np.linalg.norm(p, axis=1, keepdims=True)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(2, 50), seed=st.integers(0, 2**32 - 1), log_nu=st.floats(-2, 3), log_c=st.floats(-3, 1.5))
def test_numba_equals_numpy_tensor_reference(n, seed, log_nu, log_c):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.5, 0.5, (n, 3))
    a = rng.uniform(0.005, 0.03, n)
    s = rng.normal(size=(n, 3))
    c = rng.normal(size=(n, 3)) * 10.0**log_c
    c[0] = 0.0  # a source at rest: pure Stokes
    fast = direct.induced_velocity(x, a, s, 10.0**log_nu, OSEEN_PARTICLE, c)
    slow = reference.convected_induced_velocity(x, a, s, c, 10.0**log_nu)
    assert np.max(np.abs(fast - slow)) <= 1e-11 * np.max(np.abs(slow))


@pytest.mark.parametrize("nu", [0.01, 0.3, 50.0])
def test_aligned_convection_is_the_slip_kernel_eq_3_1(rng, nu):
    """c ∥ s (either sense of |c|/|s|): the tensor field equals eq. 3.1 with Re from |c|."""
    n = 60
    x = rng.uniform(-0.5, 0.5, (n, 3))
    a = rng.uniform(0.005, 0.03, n)
    s = rng.normal(size=(n, 3))
    slip_kernel = direct.induced_velocity(x, a, s, nu, OSEEN_SLIP)
    tensor = direct.induced_velocity(x, a, s, nu, OSEEN_PARTICLE, s)
    assert np.max(np.abs(tensor - slip_kernel)) <= 1e-12 * np.max(np.abs(slip_kernel))
    # scaling c by λ along s is the slip kernel with ν/λ (same exponent), the doublet being unchanged
    tensor2 = direct.induced_velocity(x, a, s, nu, OSEEN_PARTICLE, 3.0 * s)
    slip2 = direct.induced_velocity(x, a, s, nu / 3.0, OSEEN_SLIP)
    assert np.max(np.abs(tensor2 - slip2)) <= 1e-12 * np.max(np.abs(slip2))


def test_convection_at_rest_is_stokeslet_plus_doublet(rng):
    points = shell_points(rng, 400, 0.05, 3.0)
    a, s = 0.02, np.array([0.3, -1.0, 0.2])
    closed = reference.stokes_sphere_velocity(points, a, s)
    np.testing.assert_allclose(field(points, a, s, np.zeros(3), 1.0), closed, rtol=1e-13, atol=1e-16)
    tiny = field(points, a, s, 1e-9 * np.array([1.0, 0.5, -2.0]), 1.0)  # |c| → 0 continuously
    assert np.max(np.abs(tiny - closed)) <= 1e-8 * np.max(np.abs(closed))


def test_divergence_free_outside_sphere(rng):
    a, s, c, nu = 1.0, np.array([0.4, -1.0, 0.1]), np.array([-1.5, 0.8, 0.3]), 2.0
    points = shell_points(rng, 200, 1.5, 20.0)
    h = 1e-4
    div = np.zeros(len(points))
    scale = np.zeros(len(points))
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        up, down = field(points + step, a, s, c, nu), field(points - step, a, s, c, nu)
        div += (up[:, axis] - down[:, axis]) / (2 * h)
        scale += np.abs(up - down).sum(axis=1) / (2 * h)
    assert np.max(np.abs(div) / scale) < 1e-6


def test_oseen_momentum_equation_holds_by_finite_differences(rng):
    """Away from the source, −(c·∇)u = −∇p/ρ + ν∇²u with p/ρ = (3/2)νa s·r/r³ (Oseenlet) + c·u_doublet."""
    a, s, c, nu = 0.2, np.array([0.4, -1.0, 0.1]), np.array([-1.5, 0.8, 0.3]), 0.5
    points = shell_points(rng, 60, 1.0, 4.0)
    h = 2e-3

    def pressure(p):
        r = np.linalg.norm(p, axis=1)
        doublet = 0.25 * a**3 * (s / r[:, None] ** 3 - 3 * (p @ s)[:, None] * p / r[:, None] ** 5)
        return 1.5 * nu * a * (p @ s) / r**3 + doublet @ c

    u0 = field(points, a, s, c, nu)
    convective = np.zeros_like(u0)
    laplacian = np.zeros_like(u0)
    grad_p = np.zeros_like(u0)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        up, down = field(points + step, a, s, c, nu), field(points - step, a, s, c, nu)
        convective += c[axis] * (up - down) / (2 * h)
        laplacian += (up - 2 * u0 + down) / h**2
        grad_p[:, axis] = (pressure(points + step) - pressure(points - step)) / (2 * h)
    residual = -convective + grad_p - nu * laplacian
    scale = np.abs(convective) + np.abs(grad_p) + nu * np.abs(laplacian)
    assert np.max(np.abs(residual) / scale.max(axis=1, keepdims=True)) < 1e-4


def test_mirror_symmetry(rng):
    """Reflecting positions, slip and convection through a plane reflects the field."""
    a, s, c, nu = 0.05, rng.normal(size=3), 4 * rng.normal(size=3), 0.1
    points = shell_points(rng, 100, 0.06, 2.0)
    for normal in np.eye(3):
        mirror = np.eye(3) - 2 * np.outer(normal, normal)
        reflected = field(points @ mirror, a, mirror @ s, mirror @ c, nu)
        np.testing.assert_allclose(reflected, field(points, a, s, c, nu) @ mirror, rtol=1e-12, atol=1e-15)


def test_wake_lies_behind_the_particle_motion(rng):
    """The O(1/r) wake follows −c, not the slip: with s ⟂ c, |u| far behind c exceeds |u| far ahead."""
    a, s, c, nu = 0.02, np.array([1.0, 0.0, 0.0]), np.array([0.0, -5.0, 0.0]), 0.01
    ahead = field(np.array([[0.0, -2.0, 0.0]]), a, s, c, nu)[0]
    behind = field(np.array([[0.0, 2.0, 0.0]]), a, s, c, nu)[0]
    assert np.linalg.norm(behind) > 50 * np.linalg.norm(ahead)


def test_vorticity_equals_curl_of_velocity(rng):
    n = 6
    x = rng.uniform(-0.5, 0.5, (n, 3))
    a = rng.uniform(0.005, 0.03, n)
    s, c = rng.normal(size=(n, 3)), 5 * rng.normal(size=(n, 3))
    nu, h = 0.3, 1e-5
    grad = np.zeros((3, 3))
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        up = direct.field_velocity((x[0] + step)[None], x[1:], a[1:], s[1:], nu, OSEEN_PARTICLE, c[1:])[0]
        down = direct.field_velocity((x[0] - step)[None], x[1:], a[1:], s[1:], nu, OSEEN_PARTICLE, c[1:])[0]
        grad[:, axis] = (up - down) / (2 * h)
    curl = np.array([grad[2, 1] - grad[1, 2], grad[0, 2] - grad[2, 0], grad[1, 0] - grad[0, 1]])
    omega = direct.induced_vorticity_at(np.array([0]), x, a, s, nu, OSEEN_PARTICLE, c)[0]
    np.testing.assert_allclose(omega, curl, rtol=1e-6, atol=1e-8 * np.abs(curl).max())
    aligned = direct.induced_vorticity_at(np.arange(n), x, a, s, nu, OSEEN_PARTICLE, s)
    np.testing.assert_allclose(aligned, direct.induced_vorticity(x, a, s, nu, OSEEN_SLIP), rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, np.pi / 2, np.pi / 3])
def test_first_order_term_averages_to_the_uniform_stream(angle):
    """Correction to SPEC §4's shorthand: to O(k) the Oseenlet adds a degree-0 field (not uniform near
    the source) whose direction average is −(3ak/16)[6s − 2ĉ(ĉ·s)] — the SPEC's −k f/(8πμ) only when
    the force is along the convection; for f ⟂ c it is 3/2 of that. This average is what a cloud sums."""
    n = 20000
    i = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * i / n)
    azimuth = np.pi * (1 + 5**0.5) * i
    points = np.stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), np.cos(polar)], axis=1)
    a, nu = 0.01, 1.0
    s = np.array([np.sin(angle), 0.0, np.cos(angle)])  # force direction at `angle` to the convection (z)
    w = np.array([0.0, 0.0, 1.0])
    k = 1e-4
    oseen_part = field(points, a, s, 2 * nu * k * w, nu) - field(points, a, s, np.zeros(3), nu)
    average = oseen_part.mean(axis=0) / k
    expected = -(3 * a / 16) * (6 * s - 2 * w * (w @ s))
    np.testing.assert_allclose(average, expected, atol=2e-3 * np.abs(expected).max())


@pytest.mark.parametrize("nu", [300.0, 10.0, 0.05])  # short, medium and full exponent ranges
def test_direct_sum_in_its_exponent_range_equals_full_range_and_reference(rng, nu):
    n = 300
    x = rng.uniform(-0.5, 0.5, (n, 3))
    a = rng.uniform(0.005, 0.03, n)
    s = rng.normal(size=(n, 3))
    c = rng.normal(size=(n, 3))
    ws = direct.PairSumWorkspace(a, nu, OSEEN_PARTICLE)
    ws.load(x, s, c)
    chosen = ws.exp_range()
    assert chosen == {300.0: EXP_SHORT, 10.0: EXP_MEDIUM, 0.05: EXP_FULL}[nu]
    out = {}
    for exp_range in (chosen, EXP_FULL):
        out[exp_range] = np.empty((3, n))
        direct.velocity_and_vorticity_kernel(OSEEN_PARTICLE, "float64", exp_range)(
            ws.sources, nu, np.arange(n), 0, out[exp_range], np.empty((3, 0)))
    scale = np.max(np.abs(out[EXP_FULL]))
    assert np.max(np.abs(out[chosen] - out[EXP_FULL])) <= 1e-14 * scale
    slow = reference.convected_induced_velocity(x, a, s, c, nu)
    assert np.max(np.abs(ws.velocity(x, s, c) - slow)) <= 1e-11 * np.max(np.abs(slow))
