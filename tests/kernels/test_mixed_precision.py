"""``numerics.precision: mixed`` (kernels/direct.py, precision float32): float32 pair terms, float64 totals.

Checked against the NumPy reference and the double kernel on random inputs in every exponent range,
for Stokes and vorticity, far from the origin (the hi + lo offsets), and end to end: a run in mixed
precision is reproducible bit for bit and follows the double run to its rounding."""
import numba
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import segdrop
from segdrop.inputs.sweep import ResolvedCase
from segdrop.inputs.schema import Case, Numerics
from segdrop.model.far_field import MIXED_SOLVER_TOL_FLOOR, DirectSummation, Hydrodynamics, PairSum
from segdrop.kernels import direct, reference
from segdrop.kernels.fields import OSEEN_SLIP, STOKES
from segdrop.kernels.special import EXP_FULL, EXP_MEDIUM, EXP_MEDIUM_MAX, EXP_SHORT, EXP_SHORT_MAX, exponential
from segdrop.model.scene import build_scene



def field(use_oseen):
    return OSEEN_SLIP if use_oseen else STOKES


def mixed_workspace(a, nu, use_oseen):
    return direct.PairSumWorkspace(a, nu, field(use_oseen), "float32")


def double_workspace(a, nu, use_oseen):
    return direct.PairSumWorkspace(a, nu, field(use_oseen))


def random_cloud(rng, n, spread=0.5, a_range=(0.005, 0.03)):
    return rng.uniform(-spread, spread, (n, 3)), rng.uniform(*a_range, n), rng.normal(size=(n, 3))

def rel_rms(a, b):
    return float(np.sqrt(np.sum((a - b) ** 2) / np.sum(b**2)))


@settings(max_examples=25, deadline=None)
@given(n=st.integers(2, 60), seed=st.integers(0, 2**32 - 1), log_nu=st.floats(-2, 3), use_oseen=st.booleans())
def test_mixed_equals_numpy_reference_to_float32_rounding(n, seed, log_nu, use_oseen):
    rng = np.random.default_rng(seed)
    x, a, s = random_cloud(rng, n)
    nu = 10.0**log_nu
    ws = mixed_workspace(a, nu, use_oseen)
    targets = rng.choice(n, size=rng.integers(0, n + 1), replace=False)
    u, omega = ws.velocity_and_vorticity(x, s, targets)
    slow = reference.induced_velocity(x, a, s, nu, use_oseen)
    # + the wake's exponent: y = (S + r̂·s) r/2ν cancels along the wake (r̂·s → −S), where its float32 rounding,
    # ~ε32 S r/2ν absolute, is no longer small beside y (hypothesis found n = 6, seed = 1, ν = 0.01: a pair
    # with S r/2ν = 105, 1 + cos = 0.017, y = 1.8 erred by 2.6e-6 of the field's scale, in this commit's
    # kernels and the previous ones alike)
    wake = 0.0
    if use_oseen:
        reach = np.max(np.linalg.norm(s, axis=1)) * np.max(np.linalg.norm(x[:, None] - x[None], axis=2)) / (2 * nu)
        wake = np.finfo(np.float32).eps * reach
    assert np.max(np.abs(u - slow)) <= (2e-6 + wake) * np.max(np.abs(slow))
    # the vorticity targets' pass computes the same u (its code differs only in the compiler's contractions)
    assert np.max(np.abs(ws.velocity(x, s) - u)) <= 5e-7 * np.max(np.abs(slow))
    if len(targets):
        slow_w = reference.induced_vorticity(x, a, s, nu, use_oseen)[targets]
        # (+ the exponential clamp's absolute floor: tests/kernels/test_oseen.py::exp_clamp_floor)
        floor = 1e-15 * np.max(np.abs(reference.induced_vorticity(x, a, s, 1.0, False)))
        assert np.max(np.abs(omega - slow_w)) <= 1e-5 * np.max(np.abs(slow_w)) + floor


@pytest.fixture(scope="module")
def exp32_in_range():
    def make(exp_range):
        function = exponential("float32", exp_range)

        @numba.njit
        def evaluate(y, out_e, out_one_minus):
            for i in range(y.shape[0]):
                out_e[i], out_one_minus[i] = function(y[i])

        return evaluate

    evaluators = {r: make(r) for r in (EXP_SHORT, EXP_MEDIUM, EXP_FULL)}

    def run(y, exp_range):
        y32 = y.astype(np.float32)
        e = np.empty_like(y32)
        one_minus = np.empty_like(y32)
        evaluators[exp_range](y32, e, one_minus)
        return y32.astype(float), e.astype(float), one_minus.astype(float)

    return run


@pytest.mark.parametrize("exp_range, top, rtol", [(EXP_SHORT, EXP_SHORT_MAX, 3e-7),
                                                  (EXP_MEDIUM, EXP_MEDIUM_MAX, 5e-7),
                                                  (EXP_FULL, 40.0, 4e-7)])
def test_float32_exponential_ranges_equal_numpy(rng, exp32_in_range, exp_range, top, rtol):
    """Each range's e^{−y} and 1 − e^{−y} to float32 accuracy (the medium range's three squarings
    double the relative error each; the full range scales by 2^−k in the exponent bits, its complement
    up to y = 1 the medium form's); the complement keeps relative accuracy at tiny y."""
    y, e, one_minus = exp32_in_range(np.concatenate([rng.uniform(0.0, top, 4000),
                                                      10.0 ** rng.uniform(-30, 0, 200) * top, [0.0, top]]), exp_range)
    assert np.all(np.abs(e - np.exp(-y)) <= rtol * np.exp(-y))
    exact = -np.expm1(-y)
    assert np.all(np.abs(one_minus - exact) <= rtol * exact)


@pytest.mark.parametrize("nu", [300.0, 10.0, 0.05])  # short, medium and full exponent ranges
@pytest.mark.parametrize("use_oseen", [True, False])
@pytest.mark.parametrize("offset", [0.0, 1000.0])
def test_mixed_equals_double_kernel_in_every_range_and_far_from_the_origin(rng, nu, use_oseen, offset):
    """N = 1100 (three source blocks, the last partial), a touching pair and an overlapping pair: the
    mixed sums equal the double ones to float32 rounding — also 1000 L from the origin, where plain
    float32 positions would lose 6e-5 L (a relative 1e-2 on the touching pair's offset)."""
    n = 1100
    x, a, s = random_cloud(rng, n)
    x[1] = x[0] + [a[0] + a[1], 0.0, 0.0]  # touching
    x[3] = x[2] + [0.0, 0.5 * a[2], 0.0]  # overlapping: the close-pair guard
    x += offset
    double = double_workspace(a, nu, use_oseen)
    mixed = mixed_workspace(a, nu, use_oseen)
    targets = np.concatenate([[0, 1, 2, 3], rng.choice(np.arange(4, n), 300, replace=False)])
    u, w = double.velocity_and_vorticity(x, s, targets)
    um, wm = mixed.velocity_and_vorticity(x, s, targets)
    assert rel_rms(um, u) <= 5e-7
    assert np.max(np.abs(um - u)) <= 2e-6 * np.max(np.abs(u))
    assert rel_rms(wm, w) <= 5e-6
    # the touching pair's mutual term alone, at float32 relative accuracy
    pair_double = double_workspace(a[:2], nu, use_oseen).velocity(x[:2], s[:2])
    pair_mixed = mixed_workspace(a[:2], nu, use_oseen).velocity(x[:2], s[:2])
    assert np.max(np.abs(pair_mixed - pair_double)) <= 2e-6 * np.max(np.abs(pair_double))


def test_mixed_zero_slip_gives_zero_and_self_is_excluded(rng):
    x, a, s = random_cloud(rng, 40)
    ws = mixed_workspace(a, 2.0, True)
    assert np.all(ws.velocity(x, np.zeros_like(s)) == 0.0)
    alone = mixed_workspace(a[:1], 2.0, True).velocity(x[:1], s[:1])
    assert np.all(alone == 0.0)


def test_mixed_is_thread_count_independent(rng):
    x, a, s = random_cloud(rng, 1500)
    ws = mixed_workspace(a, 10.0, True)
    targets = rng.choice(1500, 200, replace=False)
    previous = numba.get_num_threads()
    try:
        results = []
        for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(threads)
            results.append(ws.velocity_and_vorticity(x, s, targets))
    finally:
        numba.set_num_threads(previous)
    for u, w in results[1:]:
        np.testing.assert_array_equal(u, results[0][0])
        np.testing.assert_array_equal(w, results[0][1])


def test_direct_summation_precision_seam(rng):
    x, a, s = random_cloud(rng, 50)
    hydro = Hydrodynamics(radius=a, nu=2.0, oseen=True)
    assert DirectSummation(hydro, "mixed").workspaces[OSEEN_SLIP].precision == "float32"
    double = PairSum(hydro)(x, s)
    mixed = PairSum(hydro, precision="mixed")(x, s)
    assert 0.0 < rel_rms(mixed, double) <= 5e-7
    with pytest.raises(ValueError, match="precision"):
        DirectSummation(hydro, "single")


def test_precision_config_rule_solver_floor_and_differentiated_runs():
    """``precision: mixed`` floors solver_tol at 1e-6 where it applies; a run that differentiates the
    pair sum (the inertial Oseen solve's finite-difference Newton–Krylov products) sums in double,
    direct and tree alike."""
    with pytest.raises(Exception, match="precision"):
        Numerics(precision="single")
    mixed = Numerics(precision="mixed")
    overdamped = build_scene(ResolvedCase(case=Case(N0=20, dynamics="overdamped"), numerics=mixed, swept=()), 0)
    assert overdamped.pair_precision == "mixed" and overdamped.solver_tol == MIXED_SOLVER_TOL_FLOOR
    inertial = build_scene(ResolvedCase(case=Case(N0=20, dynamics="inertial"), numerics=mixed, swept=()), 0)
    assert inertial.differentiated_pair_sum and inertial.pair_precision == "double"
    assert inertial.solver_tol == Numerics().solver_tol
    stokes = build_scene(ResolvedCase(case=Case(N0=20, dynamics="inertial", interaction="stokes"), numerics=mixed,
                                      swept=()), 0)
    assert stokes.pair_precision == "mixed"  # linear: its products are exact sums, no differences
    hydro = Hydrodynamics(radius=np.full(30, 0.01), nu=2.0, oseen=True)
    assert PairSum(hydro, precision="mixed", differentiated=True).summation.workspaces[OSEEN_SLIP].precision == "float64"
    tree_sum = PairSum(hydro, summation="tree", tree_tol=1e-4, differentiated=True).summation
    assert not any(code.single for code in tree_sum.codes.values())
    assert PairSum(hydro, summation="tree", tree_tol=1e-4).summation.codes[1].single


def test_mixed_run_is_reproducible_and_follows_the_double_run():
    """An overdamped droplet with contacts (thesis parameters, N0 = 120): the mixed run is bitwise
    identical run to run, and its positions stay within a tiny fraction of a diameter of the double
    run over a short span (before the chaotic dynamics amplifies rounding)."""
    case = Case(N0=120, Re_d=10.0, beta=0.5, population="two_kinds")
    numerics = dict(t_end=0.1, output_every=0.05, contact_steps="ab2")
    first = segdrop.simulate(case, 3, Numerics(precision="mixed", **numerics))
    second = segdrop.simulate(case, 3, Numerics(precision="mixed", **numerics))
    double = segdrop.simulate(case, 3, Numerics(**numerics))
    np.testing.assert_array_equal(first["x"].values, second["x"].values)
    d_bar = case.eps
    gap = np.max(np.abs(first["x"].values - double["x"].values))
    assert 0.0 < gap <= 1e-4 * d_bar
    assert first.attrs["config_hash"] != double.attrs["config_hash"]


@pytest.mark.parametrize("nu", [300.0, 10.0, 0.05])  # the particle field's short, medium and full ranges
@pytest.mark.parametrize("offset", [0.0, 1000.0])
def test_mixed_particle_convected_sum_equals_double(rng, nu, offset):
    """The particle-convected field in mixed precision (`DirectSummation`'s float32 workspace): equal
    to the double sum to float32 rounding over three source blocks, with a touching and an overlapping
    pair, near the origin and 1000 L from it; its spin (double, by design) equal to the double one's."""
    from segdrop.kernels.fields import OSEEN_PARTICLE

    n = 1100
    x, a, s = random_cloud(rng, n)
    x[1] = x[0] + [a[0] + a[1], 0.0, 0.0]
    x[3] = x[2] + [0.0, 0.5 * a[2], 0.0]
    x += offset
    c = 2.0 * s + 0.3 * rng.normal(size=s.shape)
    hydro = Hydrodynamics(radius=a, nu=nu, oseen=True, convection="particle")
    mixed = DirectSummation(hydro, "mixed")
    assert mixed.workspaces[OSEEN_PARTICLE].precision == "float32"
    double = PairSum(hydro)(x, s, convection=c)
    single = PairSum(hydro, precision="mixed")(x, s, convection=c)
    # the full range's exponents reach X ~ 30 here: X's float32 rounding (6e-8 X) is e^{-X}'s relative error
    assert 0.0 < rel_rms(single, double) <= (1e-6 if nu < 1.0 else 5e-7)
    assert np.max(np.abs(single - double)) <= 5e-6 * np.max(np.abs(double))
    targets = np.array([0, 1, 2, 3, 500])
    np.testing.assert_allclose(PairSum(hydro, precision="mixed").vorticity_at(targets, x, s, c),
                               PairSum(hydro).vorticity_at(targets, x, s, c), rtol=1e-12, atol=1e-14)
