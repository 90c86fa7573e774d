"""Stokesian dynamics (`segdrop.model.stokesian`, `kernels.stokesian`) against published values — Wilson's
(2013) two-sphere resistance and mobility functions, Stimson & Jeffery's (1926) exact solution, the
far-field reflection series — and against its own invariants (symmetric positive definite resistance,
dissipation ≥ 0, ordering), the far-field model in the dilute limit, and NumPy references."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from segdrop.inputs.schema import Case
from segdrop.kernels.stokesian import (SCALARS, add_lubrication, correction_scalars, near_pairs, pair_resistance, rpy_mobility)
from segdrop.model.population import initial_state
from segdrop.model.stokesian import reference, series, tables
from segdrop.model.stokesian.solver import StokesianResistance

DATA = Path(__file__).resolve().parents[1] / "data"


def _two(lam: float, s_dash: float, perpendicular: bool = False):
    """Spheres 1 and λ at separation s', along z (or x)."""
    r = 0.5 * (1.0 + lam) * s_dash
    x = np.zeros((2, 3))
    x[1, 0 if perpendicular else 2] = r
    return x, np.array([1.0, lam])


# --- the two-sphere functions ----------------------------------------------------------------------

@pytest.mark.parametrize("lam", [1.0, 0.1, 10.0])
def test_series_match_wilsons_resistance_functions(lam):
    """X^A, Y^A, Y^B, X^C, Y^C (11 and 12) from Jeffrey & Onishi's recurrences against Wilson's
    independent Lamb's-method values, s' = 2.025–4.5, size ratios 1 and 10 both ways: ≤ 1e-3."""
    data = np.loadtxt(DATA / "wilson2013_resistance_midfield.txt")
    for gamma in (0, 1):
        rows = data[(data[:, 1] == lam) & (data[:, 2] == gamma)]
        assert len(rows) == 27
        for col, family in enumerate(("XA", "YA", "YB", "XC", "YC")):
            name = f"{family[0]}1{gamma + 1}{family[1]}"
            value = series.evaluate(name, lam, rows[:, 0])
            reference_value = rows[:, 3 + col]
            scale = np.maximum(np.abs(reference_value), 1e-3)
            assert np.max(np.abs(value - reference_value) / scale) < 1e-3, name


@pytest.mark.parametrize("name", SCALARS)
@pytest.mark.parametrize("lam", [0.25, 1.0, 3.0])
def test_the_published_near_field_forms_are_the_series_singularities(name, lam):
    """Jeffrey & Onishi's near-contact forms g₁/ξ + g₂ ln(1/ξ) + g₃ ξ ln(1/ξ) are those of the exact
    far-field series: subtracting their Taylor coefficients leaves a remainder whose coefficients
    fall like m⁻³ (a wrong g would leave them O(1/m) or O(1)), and the two evaluations of the
    function (plain series, singular form) agree where both converge."""
    a = series.coefficients(name, lam)
    m = np.arange(len(a))
    odd = name in ("X12A", "Y12A", "Y11B", "X12C", "Y12C")
    h1, h2, h3 = series._singular_series(m, odd)
    g1, g2, g3 = series.singular(name, lam)
    rest = np.abs(a - g1 * h1 - g2 * h2 - g3 * h3)
    tail = rest[150:][np.nonzero(rest[150:])]
    scale = max(abs(g1), abs(g2), abs(g3), np.max(np.abs(a[1:20])))
    assert np.max(tail * (m[150:][np.nonzero(rest[150:])] / 150.0) ** 2) < 1e-5 * scale * 150, name
    s = np.array([2.7, 3.0])
    plain = (2.0 / s)[:, None] ** m[None, :] @ a
    H = series._singular_functions(s - 2.0, odd)
    singular_form = (2.0 / s)[:, None] ** m[None, :] @ (a - g1 * h1 - g2 * h2 - g3 * h3) \
        + g1 * H[0] + g2 * H[1] + g3 * H[2]
    assert np.allclose(plain, singular_form, rtol=1e-9, atol=1e-12)


def test_the_two_forms_of_the_near_field_coefficients_agree():
    """`series.singular` (Python, builds the table) and `kernels.stokesian.singular_coefficients` (Numba,
    read per pair) are the same published formulas."""
    from segdrop.kernels.stokesian import singular_coefficients

    g = np.empty((10, 3))
    for lam in (0.125, 0.3, 1.0, 2.5, 8.0):
        singular_coefficients(lam, g)
        for k, name in enumerate(SCALARS):
            assert np.allclose(series.singular(name, lam), g[k], rtol=1e-14, atol=1e-15), (name, lam)


def test_reciprocity_of_the_two_frames():
    """a₁ X₁₂(λ) = a₂ X₁₂(1/λ) and the like (Jeffrey & Onishi 1984 eq. 1.7): the assembled
    two-sphere resistance is symmetric at every gap, for unequal spheres."""
    for lam in (0.5, 2.0, 1 / 3):
        for s in (2.0005, 2.05, 2.5, 4.0):
            sc1 = np.array([series.evaluate(n, lam, s)[0] for n in SCALARS])
            sc2 = np.array([series.evaluate(n, 1 / lam, s)[0] for n in SCALARS])
            R = np.empty((12, 12))
            pair_resistance(sc1, sc2, 1.0, lam, np.array([0.6, 0.0, 0.8]), R)
            assert np.allclose(R, R.T, rtol=1e-9, atol=1e-9 * np.abs(R).max())
            assert np.allclose(R, reference.pair_resistance(sc1, sc2, 1.0, lam, np.array([0.6, 0.0, 0.8])))
            assert np.all(np.linalg.eigvalsh(R) > 0)


def test_correction_table_interpolates_the_exact_functions():
    """Between the table's nodes (ln λ, ln ξ) the interpolated correction equals exact − RPY to 1e-5
    of the scalars; the shipped table was built from the current sources."""
    table = tables.correction_table()
    assert str(np.load(tables.TABLE_FILE)["digest"]) == tables.source_digest()
    rng = np.random.default_rng(4)
    out, g, wv, wu = np.empty(10), np.empty((10, 3)), np.empty(4), np.empty(4)
    for lam, xi in zip(np.exp(rng.uniform(-np.log(4), np.log(4), 6)), np.exp(rng.uniform(np.log(1e-5), np.log(5), 6))):
        exact = tables.exact_scalars(lam, np.array([2 + xi]))[0] - tables.rpy_inverse_scalars(lam, np.array([2 + xi]))[0]
        correction_scalars(lam, xi, table.values, table.v0, table.dv, table.u0, table.du, out, g, wv, wu)
        # ≤ 1e-5 absolute (measured ≤ 3e-6; the scalars are O(0.01–1); the validations ask for 1e-3)
        assert np.allclose(out, exact, rtol=1e-6, atol=1e-5), (lam, xi)


# --- the solver against exact two-sphere motion --------------------------------------------------------

def stimson_jeffery(alpha: float, terms: int = 6000) -> float:
    """Stimson & Jeffery (1926): F/(6πμaU) of two equal spheres falling along their line of centres,
    centre distance 2a cosh α (the bispherical series, written to avoid overflow)."""
    total = 0.0
    for n in range(1, terms):
        k = 2 * n + 1
        # 4 sinh²((n+½)α) / (2 sinh(kα)) → 1 for large kα; keep the ratio finite
        num = 4 * math.sinh((n + 0.5) * alpha) ** 2 - k**2 * math.sinh(alpha) ** 2
        den = 2 * math.sinh(k * alpha) + k * math.sinh(2 * alpha)
        if k * alpha > 600:
            ratio = 1.0
        else:
            ratio = num / den
        term = n * (n + 1) / ((2 * n - 1) * (2 * n + 3)) * (1 - ratio)
        total += term
        if n > 50 and abs(term) < 1e-16 * abs(total):
            break
    return 4.0 / 3.0 * math.sinh(alpha) * total


@pytest.mark.parametrize("stresslets", [False, True])
@pytest.mark.parametrize("gap", [1e-4, 1e-3, 1e-2, 0.1, 0.5, 1.0, 3.0, 10.0])
def test_two_equal_spheres_along_their_line_of_centres_fall_as_stimson_and_jeffery(gap, stresslets):
    solver = StokesianResistance(np.array([1.0, 1.0]), stresslets=stresslets)
    x, _ = _two(1.0, 2.0 + gap)
    velocity, spin = solver.solve(x, np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]))
    exact = 1.0 / stimson_jeffery(math.acosh(1.0 + gap / 2.0))
    assert abs(-velocity[0, 2] / exact - 1.0) < 1e-3
    assert np.allclose(velocity[0], velocity[1]) and np.allclose(spin, 0.0, atol=1e-12)


def test_two_equal_spheres_match_wilsons_mobility_functions():
    """Velocities and spins of two equal spheres for a force along and across the line of centres,
    and for a torque (the mobility scalars x^a, y^a, y^b, x^c, y^c, 11 and 12), s' = 2.025–4.5: ≤ 1e-3."""
    data = np.loadtxt(DATA / "wilson2013_mobility_equal_midfield.txt")
    solver = StokesianResistance(np.array([1.0, 1.0]))
    for row in data:
        x, _ = _two(1.0, row[0])
        mobility = np.linalg.inv(solver.resistance(x))
        gamma = int(row[2])
        if gamma == 0:
            mine = [mobility[2, 2], mobility[0, 0], mobility[6, 1] / 1.5, mobility[8, 8] / 0.75, mobility[6, 6] / 0.75]
        else:
            mine = [mobility[2, 5], mobility[0, 3], mobility[6, 4] / 1.5, mobility[8, 11] / 0.75, mobility[6, 9] / 0.75]
        assert np.all(np.abs(np.array(mine) - row[3:8]) <= 1e-3 * np.maximum(np.abs(row[3:8]), 1e-3)), row


def test_far_field_mobility_follows_the_reflection_series():
    """Equal spheres far apart (s' = r/a = 6, 7): Jeffrey & Onishi's (1984) mobility series at λ = 1,
    x₁₁ᵃ = 1 − 15/4 s⁻⁴ + 11/2 s⁻⁶ and x₁₂ᵃ = 3/2 s⁻¹ − s⁻³ + 75/4 s⁻⁷, to the next order."""
    solver = StokesianResistance(np.array([1.0, 1.0]))
    for s in (6.0, 7.0):
        x, _ = _two(1.0, s)
        mobility = np.linalg.inv(solver.resistance(x))
        assert abs(mobility[2, 2] - (1 - 15 / 4 / s**4 + 5.5 / s**6)) < 20 / s**8
        assert abs(mobility[2, 5] - (1.5 / s - 1 / s**3 + 18.75 / s**7)) < 50 / s**9


@pytest.mark.parametrize("stresslets", [False, True])
@pytest.mark.parametrize("lam", [0.5, 2.0])
@pytest.mark.parametrize("perpendicular", [False, True])
def test_size_ratio_two_equals_the_exact_two_sphere_problem(lam, perpendicular, stresslets):
    """Spheres of size ratio 2 sedimenting along / across their line of centres, gaps 1e-4 to 10
    (in units of the smaller radius): the solver (table, frames, RPY subtraction — FT or FTS) gives the
    velocities of the exact two-sphere resistance built straight from Jeffrey & Onishi's functions to ≤ 1e-3."""
    a = np.array([1.0, lam])
    solver = StokesianResistance(a, stresslets=stresslets)
    small = min(1.0, lam)
    for gap in (1e-4, 1e-3, 1e-2, 0.1, 1.0, 3.0, 10.0):
        s = 2.0 + 2.0 * gap * small / (1.0 + lam)
        x, _ = _two(lam, s, perpendicular)
        d = (x[1] - x[0]) / np.linalg.norm(x[1] - x[0])
        sc1 = np.array([series.evaluate(n, lam, s)[0] for n in SCALARS])
        sc2 = np.array([series.evaluate(n, 1 / lam, s)[0] for n in SCALARS])
        exact = reference.pair_resistance(sc1, sc2, 1.0, lam, d)
        force = np.zeros(12)
        force[1] = -a[0] ** 3  # gravity ∝ volume, along −y: across (along z) or along x … either way
        force[4] = -a[1] ** 3
        if not perpendicular:
            force[1], force[4], force[2], force[5] = 0.0, 0.0, -a[0] ** 3, -a[1] ** 3
        if s - 2.0 >= solver.cutoff - 2.0:  # beyond the cut-off the model is RPY by design
            continue
        want = np.linalg.solve(exact, force)
        got_u, got_w = solver.solve(x, force[:6].reshape(2, 3))
        got = np.concatenate([got_u.ravel(), got_w.ravel()])
        assert np.allclose(got, want, rtol=1e-3, atol=1e-3 * np.abs(want).max()), gap


# --- many spheres ------------------------------------------------------------------------------------

def _dense(n: int, phi: float, seed: int, alpha: float = 0.0):
    eps = (phi / n) ** (1 / 3)
    case = Case(N0=n, eps=eps, hydrodynamics="stokesian", Re_d=1.0, alpha=alpha)
    x, population = initial_state(case, np.random.SeedSequence(seed))
    return x, 0.5 * eps * population.diameter


@pytest.mark.parametrize("phi,stresslets", [(0.1, False), (0.35, False), (0.6, False), (0.35, True), (0.6, True)])
def test_dense_resistance_is_symmetric_positive_definite_and_dissipates(phi, stresslets):
    x, a = _dense(80, phi, 2)
    solver = StokesianResistance(a, stresslets=stresslets)
    R = solver.resistance(x)
    assert np.allclose(R, R.T, rtol=0, atol=1e-10 * np.abs(R).max())
    assert np.linalg.eigvalsh(R).min() > 0
    force = np.random.default_rng(1).normal(size=(len(a), 3))
    velocity, spin = solver.solve(x, force)
    assert np.sum(force * velocity) > 0  # dissipation F·U = [U Ω]ᵀ R [U Ω] ≥ 0 with T = 0
    # touching and slightly overlapping pairs keep it positive definite (contacts allow ≤ 1% overlaps)
    squeezed = x * (1 - 0.004)
    assert np.linalg.eigvalsh(solver.resistance(squeezed)).min() > 0


@pytest.mark.parametrize("stresslets", [False, True])
def test_results_do_not_depend_on_particle_order(stresslets):
    x, a = _dense(60, 0.45, 3, alpha=0.2)
    force = np.random.default_rng(2).normal(size=(len(a), 3))
    u, w = StokesianResistance(a, stresslets=stresslets).solve(x, force)
    order = np.random.default_rng(3).permutation(len(a))
    u2, w2 = StokesianResistance(a[order], stresslets=stresslets).solve(x[order], force[order])
    assert np.allclose(u2, u[order], rtol=1e-10, atol=1e-12)
    assert np.allclose(w2, w[order], rtol=1e-10, atol=1e-12)


def test_dilute_limit_is_the_far_field_model():
    """φ = 1e-3 with every pair beyond the lubrication cut-off: the Stokesian velocities equal the
    far-field Stokes model's (SPEC §4 point particles) to ≤ 1e-3 of the droplet's speed (what differs
    is RPY's Faxén term a_i²∇²u/6). With random close pairs the two differ by the exact two-body
    interaction the far-field model lacks (docs/validation.md, "Dense droplets")."""
    from segdrop.kernels.reference import induced_velocity

    n = 200
    eps = (1e-3 / n) ** (1 / 3)
    rng = np.random.default_rng(5)
    diameter = rng.normal(1.0, 0.1, n)
    a = 0.5 * eps * diameter
    x = np.zeros((n, 3))
    placed = 0
    while placed < n:
        c = rng.uniform(-0.5, 0.5, 3)
        if c @ c < 0.25 and all(np.linalg.norm(c - x[k]) > 4.2 * (a[placed] + a[k]) for k in range(placed)):
            x[placed] = c
            placed += 1
    slip = np.zeros((n, 3))
    slip[:, 1] = -diameter**2  # Stokes settling ∝ d² at equal densities
    far = induced_velocity(x, a, slip, 1.0, oseen=False) + slip
    solver = StokesianResistance(a)
    velocity, _ = solver.solve(x, a[:, None] * slip)
    assert solver.pairs == 0  # every pair beyond s' = 8.4
    assert np.max(np.abs(velocity - far)) < 1e-3 * np.abs(far[:, 1]).mean()


@pytest.mark.parametrize("phi", [0.1, 0.5])
def test_a_dense_cloud_falls_no_slower_than_a_rigid_sphere(phi):
    """A random cloud is a porous sphere: it falls at least as fast as the solid sphere of its size,
    5/6 of eq. 2.9's U_d,HR (Hadamard–Rybczynski, infinite viscosity ratio), and at φ = 0.1 within 5%
    of the far-field model. (Pair corrections acting on absolute velocities gave 0.59 and 0.16.)"""
    from segdrop.studies.validation_dense import initial_speeds

    speeds = initial_speeds(156, phi, 0)
    assert speeds["stokesian"] > 5.0 / 6.0
    if phi <= 0.1:
        assert abs(speeds["stokesian"] / speeds["far_field"] - 1.0) < 0.05


def test_kernels_match_numpy_references():
    rng = np.random.default_rng(7)
    n = 12
    a = rng.uniform(0.05, 0.12, n)
    x = np.zeros((n, 3))
    placed = 0
    while placed < n:  # non-overlapping random spheres (the reference is the non-overlapping RPY)
        c = rng.uniform(-0.5, 0.5, 3)
        if all(np.linalg.norm(c - x[k]) > a[placed] + a[k] for k in range(placed)):
            x[placed] = c
            placed += 1
    M = np.empty((6 * n, 6 * n))
    rpy_mobility(x, a, M)
    assert np.allclose(M, reference.rpy_mobility(x, a), rtol=1e-12, atol=1e-12)
    # the lubrication sum against pair blocks built from the exact functions
    R = np.zeros((6 * n, 6 * n))
    pairs = near_pairs(x, a, 8.0)
    table = tables.correction_table()
    added = add_lubrication(R, x, a, pairs, table.values, table.v0, table.dv, table.u0, table.du, 1e-5, 6.0,
                            np.empty((len(pairs), 12, 12)), np.empty((len(pairs), 2), dtype=np.int64))
    want = np.zeros_like(R)
    for i, j in pairs:
        r = np.linalg.norm(x[j] - x[i])
        s = 2 * r / (a[i] + a[j])
        lam = a[j] / a[i]
        d = (x[j] - x[i]) / r
        exact = [tables.exact_scalars(l, np.array([s]))[0] - tables.rpy_inverse_scalars(l, np.array([s]))[0]
                 for l in (lam, 1 / lam)]
        blk = reference.pair_resistance(exact[0], exact[1], a[i], a[j], d)
        idx = np.r_[3 * i:3 * i + 3, 3 * j:3 * j + 3, 3 * n + 3 * i:3 * n + 3 * i + 3, 3 * n + 3 * j:3 * n + 3 * j + 3]
        want[np.ix_(idx, idx)] += blk
    assert added == len(pairs) > 0
    # the table's interpolation error (≤ 1e-5 of a scalar, × the radius scale of each block)
    assert np.allclose(R, want, rtol=0, atol=2e-5 * np.abs(want).max())
    # the solver's lower-triangle forms: the same lower entries bit for bit, the strict upper untouched
    lower = np.tril(np.ones_like(M, dtype=bool))
    M_low = np.full_like(M, np.nan)
    rpy_mobility(x, a, M_low, True)
    assert np.array_equal(M_low[lower], M[lower]) and np.isnan(M_low[~lower]).all()
    R_low = np.full_like(R, 7.0)
    R_low[lower] = 0.0
    add_lubrication(R_low, x, a, pairs, table.values, table.v0, table.dv, table.u0, table.du, 1e-5, 6.0,
                    np.empty((len(pairs), 12, 12)), np.empty((len(pairs), 2), dtype=np.int64), True)
    assert np.array_equal(R_low[lower], R[lower]) and (R_low[~lower] == 7.0).all()
    assert np.array_equal(R, R.T)  # the blocks are exactly symmetric, so the lower triangle holds all of R


def _solve_in_processes(tmp_path, solver: str, n: int, set_numba_threads: bool, stresslets: bool = False) -> list[np.ndarray]:
    """A dense droplet's gravity solve by ``solver`` (a class of segdrop.model.stokesian) in two fresh processes,
    on 1 and on 2 threads (OpenBLAS's; Numba's too with set_numba_threads): the two answers (U; Ω)."""
    module = "iterative" if solver == "StokesianIterative" else "solver"
    script = ("import numpy as np, sys, numba\n"
              + ("numba.set_num_threads(min(int(sys.argv[2]), numba.config.NUMBA_NUM_THREADS))\n"
                 if set_numba_threads else "")
              + "from segdrop.inputs.schema import Case\n"
              "from segdrop.model.population import initial_state\n"
              f"from segdrop.model.stokesian.{module} import {solver}\n"
              f"eps = (0.5 / {n}) ** (1 / 3)\n"
              f"x, p = initial_state(Case(N0={n}, eps=eps, hydrodynamics='stokesian'), np.random.SeedSequence(1))\n"
              "a = 0.5 * eps * p.diameter\n"
              f"u, w = {solver}(a, stresslets={stresslets}).solve(x, a[:, None] * np.array([0.0, -1.0, 0.0]))\n"
              "np.save(sys.argv[1], np.concatenate([u, w]))\n")
    root = Path(__file__).resolve().parents[2]
    results = []
    for threads in ("1", "2"):
        out = tmp_path / f"u{threads}.npy"
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, PYTHONPATH=str(root))
        subprocess.run([sys.executable, "-c", script, str(out), threads], check=True, env=env, cwd=root)
        results.append(np.load(out))
    return results


def test_bits_do_not_depend_on_the_blas_thread_count(tmp_path):
    results = _solve_in_processes(tmp_path, "StokesianResistance", 150, set_numba_threads=False)
    assert np.array_equal(results[0], results[1])


# --- the iterative (matrix-free) solver -------------------------------------------------------------

@pytest.mark.parametrize("phi,alpha", [(0.5, 0.0), (0.5, 0.3), (0.05, 0.0)])
def test_iterative_solver_equals_the_dense_one(phi, alpha):
    """GMRES on the mobility form (`stokesian.iterative`) gives the dense Cholesky's velocities and spins,
    with torques and an ambient flow, at a random close packing, two sizes, and dilute."""
    from segdrop.model.stokesian.iterative import StokesianIterative

    x, a = _dense(70, phi, 4, alpha=alpha)
    rng = np.random.default_rng(5)
    force = a[:, None] * rng.normal(size=(len(a), 3))
    torque = a[:, None] ** 2 * rng.normal(size=(len(a), 3))
    ambient = 0.1 * rng.normal(size=(len(a), 3))
    u, w = StokesianResistance(a).solve(x, force, torque, ambient)
    solver = StokesianIterative(a, tol=1e-11)
    u2, w2 = solver.solve(x, force, torque, ambient)
    assert np.abs(u2 - u).max() <= 1e-8 * np.abs(u).max()
    assert np.abs(w2 - w).max() <= 1e-8 * np.abs(w).max()
    assert solver.pairs > 0 and solver.iterations > 0
    if phi >= 0.5:
        assert solver.preconditioner_pairs > len(a)  # the close pairs are in the preconditioner


def test_matrix_free_products_match_numpy_references():
    """`rpy_apply` is the product with the RPY grand mobility (the formula's NumPy reference for
    non-overlapping spheres, the dense kernel for overlapping ones); `apply_blocks` the product with the
    sum of the pairs' 12 × 12 blocks, scattered by NumPy."""
    from segdrop.kernels.products import apply_blocks, pair_incidence, rpy_apply
    from segdrop.kernels.stokesian import lubrication_blocks

    rng = np.random.default_rng(11)
    x, a = _dense(40, 0.5, 6, alpha=0.25)
    n = len(a)
    f, t = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    u, w = np.empty((n, 3)), np.empty((n, 3))
    M = np.empty((6 * n, 6 * n))
    rpy_mobility(x, a, M)  # overlaps included (the test above ties it to the formula without them)
    rpy_apply(x, a, f, t, u, w)
    want = M @ np.concatenate([f.ravel(), t.ravel()])
    assert np.allclose(np.concatenate([u.ravel(), w.ravel()]), want, rtol=0, atol=1e-12 * np.abs(want).max())
    spread = x * 3.0  # no overlaps: against the NumPy formula itself
    rpy_apply(spread, a, f, t, u, w)
    want = reference.rpy_mobility(spread, a) @ np.concatenate([f.ravel(), t.ravel()])
    assert np.allclose(np.concatenate([u.ravel(), w.ravel()]), want, rtol=0, atol=1e-12 * np.abs(want).max())

    pairs = near_pairs(x, a, 8.0)
    table = tables.correction_table()
    blocks, oriented = np.empty((len(pairs), 12, 12)), np.empty((len(pairs), 2), dtype=np.int64)
    lubrication_blocks(x, a, pairs, table.values, table.v0, table.dv, table.u0, table.du, 1e-5, 3.0, blocks, oriented)
    assert (oriented[:, 0] < 0).any() and (oriented[:, 0] >= 0).any()  # some pairs past the cut-off
    dense = np.zeros((6 * n, 6 * n))
    for p, (i, j) in enumerate(oriented):
        if i < 0:
            continue
        idx = np.r_[3 * i:3 * i + 3, 3 * j:3 * j + 3, 3 * n + 3 * i:3 * n + 3 * i + 3, 3 * n + 3 * j:3 * n + 3 * j + 3]
        dense[np.ix_(idx, idx)] += blocks[p]
    z = rng.normal(size=6 * n)
    out = np.full(6 * n, np.nan)
    apply_blocks(blocks, oriented, *pair_incidence(oriented, n), z, out, np.empty((len(pairs), 12)))
    want = dense @ z
    assert np.allclose(out, want, rtol=0, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("phi,alpha", [(0.5, 0.0), (0.5, 0.3), (0.05, 0.0)])
def test_iterative_fts_solver_equals_the_dense_one(phi, alpha):
    """The joint (U, σ) GMRES of the FTS problem (`stokesian.iterative`, no (11N)² matrix) gives the dense
    solver's Schur-complement velocities and spins, with torques and an ambient flow."""
    from segdrop.model.stokesian.iterative import StokesianIterative

    x, a = _dense(70, phi, 4, alpha=alpha)
    rng = np.random.default_rng(5)
    force = a[:, None] * rng.normal(size=(len(a), 3))
    torque = a[:, None] ** 2 * rng.normal(size=(len(a), 3))
    ambient = 0.1 * rng.normal(size=(len(a), 3))
    u, w = StokesianResistance(a, stresslets=True).solve(x, force, torque, ambient)
    u_ft, _ = StokesianResistance(a).solve(x, force, torque, ambient)
    solver = StokesianIterative(a, tol=1e-11, stresslets=True)
    u2, w2 = solver.solve(x, force, torque, ambient)
    assert np.abs(u2 - u).max() <= 1e-8 * np.abs(u).max()
    assert np.abs(w2 - w).max() <= 1e-8 * np.abs(w).max()
    assert np.abs(u_ft - u).max() > 1e-4 * np.abs(u).max()  # and the stresslets matter: not the FT answer
    assert solver.stresslet_products > 0


def test_matrix_free_fts_product_matches_the_numpy_grand_mobility():
    """`rpy_apply` + `stresslet_apply` (the sources' stresslets as tensors) is the product with the FTS grand
    mobility that `fts.fts_mobility` builds from the einsum tensors, on random unequal spheres with deep
    overlaps and spheres inside others (the couplings at contact distance), and on a dense droplet."""
    from segdrop.kernels.products import rpy_apply
    from segdrop.kernels.stresslets import stresslet_apply
    from segdrop.model.stokesian import fts
    from segdrop.model.stokesian.iterative import FROM_TENSOR, TO_TENSOR

    rng = np.random.default_rng(3)
    cases = [(rng.uniform(-s, s, (n, 3)), rng.uniform(0.2, 0.6, n)) for n, s in ((7, 1.2), (30, 3.0))]
    cases.append(_dense(60, 0.5, 2, alpha=0.3))
    for x, a in cases:
        n = len(a)
        f, t, s = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 5))
        want = fts.fts_mobility(x, a) @ np.concatenate([f.ravel(), t.ravel(), s.ravel()])
        u, w, e = np.empty((n, 3)), np.empty((n, 3)), np.full((n, 6), np.nan)
        rpy_apply(x, a, f, t, u, w)
        stresslet_apply(x, a, f, t, np.ascontiguousarray(s @ TO_TENSOR), u, w, e)
        got = np.concatenate([u.ravel(), w.ravel(), (e @ FROM_TENSOR + fts.SELF_STRAIN / a[:, None] ** 3 * s).ravel()])
        assert np.allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())
    assert np.allclose(TO_TENSOR @ FROM_TENSOR, np.eye(5))  # tensor ↔ 5-vector round trip


def test_the_vectorised_rpy_scalars_are_the_reference_ones():
    """`_rpy_scalars_selected` (every branch computed, one selected: what lets `rpy_apply` vectorise) equals
    `_rpy_scalars` (the dense matrix's and the tables') apart, overlapping, and one sphere inside the other."""
    from segdrop.kernels.products import _rpy_scalars_selected
    from segdrop.kernels.stokesian import _rpy_scalars

    for ai, aj in ((0.3, 0.3), (0.5, 0.2), (0.2, 0.5)):
        for r in np.concatenate([np.linspace(0.01, 2.0, 397), [abs(ai - aj), ai + aj]]):
            if r == 0.0:
                continue
            want = np.array(_rpy_scalars(r, ai, aj))
            got = np.array(_rpy_scalars_selected.py_func(r, ai, aj))
            assert np.allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max()), (ai, aj, r)


@pytest.mark.parametrize("stresslets", [False, True])
def test_iterative_bits_do_not_depend_on_the_thread_count(tmp_path, stresslets):
    results = _solve_in_processes(tmp_path, "StokesianIterative", 120, set_numba_threads=True, stresslets=stresslets)
    assert np.array_equal(results[0], results[1])


# --- stresslets (FTS) ----------------------------------------------------------------------------------

def test_oseen_derivative_tensors_are_the_derivatives():
    """`fts.oseen_derivatives` (closed forms from G = 2δ/r − ∂∂r, ∇²G = −2∂∂(1/r)) against central finite
    differences of G itself and of the analytic ∇²G."""
    from segdrop.model.stokesian import fts

    x0 = np.array([0.7, -1.3, 0.4])
    t = fts.oseen_derivatives(x0[None])
    G = lambda x: np.eye(3) / np.linalg.norm(x) + np.outer(x, x) / np.linalg.norm(x) ** 3  # noqa: E731
    LG = lambda x: 2 * np.eye(3) / np.linalg.norm(x) ** 3 - 6 * np.outer(x, x) / np.linalg.norm(x) ** 5  # noqa: E731
    h = 1e-5

    def grad(f):
        return np.stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)

    assert np.allclose(grad(G), t["dG"][0], atol=1e-9)
    assert np.allclose(grad(LG), t["dLG"][0], atol=1e-9)
    assert np.allclose(grad(lambda x: fts.oseen_derivatives(x[None])["dG"][0]), t["ddG"][0], atol=1e-9)
    assert np.allclose(grad(lambda x: fts.oseen_derivatives(x[None])["dLG"][0]), t["ddLG"][0], atol=1e-8)
    assert np.allclose(np.einsum("mij,nij->mn", fts.STRAIN_BASIS, fts.STRAIN_BASIS), np.eye(5))


def test_stresslet_kernel_matches_the_numpy_tensors():
    """`kernels.stokesian.stresslet_rows` (closed-form contractions) equals `fts.stresslet_blocks`
    (einsum over the derivative tensors) on random unequal spheres, overlapping pairs included; the grand
    FTS mobility is symmetric, and positive definite for dense droplets squeezed by up to 5%."""
    from segdrop.kernels.stresslets import stresslet_rows
    from segdrop.model.stokesian import fts

    rng = np.random.default_rng(11)
    for n, spread in ((7, 1.2), (30, 3.0)):
        x = rng.uniform(-spread, spread, (n, 3))
        a = rng.uniform(0.2, 0.6, n)
        want_sft, want_ss = fts.stresslet_blocks(x, a)
        sft, ss = np.empty((5 * n, 6 * n)), np.empty((5 * n, 5 * n))
        stresslet_rows(x, a, fts.STRAIN_BASIS, sft, ss)
        assert np.allclose(sft, want_sft, rtol=0, atol=1e-13 * np.abs(want_sft).max())
        assert np.allclose(ss, want_ss, rtol=0, atol=1e-13 * np.abs(want_ss).max())
        M = fts.fts_mobility(x, a)
        assert np.allclose(M, M.T, atol=1e-14)
    # positive definite for dense packings squeezed into the overlaps a run can reach (≤ 0.05 d̄, beyond which
    # `layer.check_resolved_contacts` stops it): the couplings are held at contact distance, not regularised
    # like RPY's FT part, so deep overlaps of unequal spheres (the random sets above) may not be
    x, a = _dense(150, 0.6, 1)
    for squeeze in (0.0, 0.01, 0.05):
        assert np.linalg.eigvalsh(fts.fts_mobility(x * (1 - squeeze), a)).min() > 0, squeeze


def test_stresslet_couplings_obey_the_reciprocal_theorem():
    """The velocity and spin couplings to a source's stresslet (U ← S, Ω ← S, from the stresslet's own flow)
    equal the transposed strain couplings of the reversed pair (−E ← F, −E ← T, from the force's and torque's
    flows), unequal radii: the grand mobility that `fts.stresslet_blocks` fills from the −E rows alone is symmetric
    by Lorentz reciprocity, not by construction."""
    from segdrop.model.stokesian import fts

    rng = np.random.default_rng(8)
    x = rng.normal(size=(20, 3)) * 3.0
    a_r, a_s = rng.uniform(0.2, 1.0, 20), rng.uniform(0.2, 1.0, 20)
    forward = fts.stresslet_couplings(x, a_r, a_s)
    backward = fts.stresslet_couplings(-x, a_s, a_r)
    scale = np.abs(forward["US"]).max()
    assert np.allclose(forward["US"], np.swapaxes(backward["EF"], 1, 2), rtol=0, atol=1e-13 * scale)
    assert np.allclose(forward["WS"], np.swapaxes(backward["ET"], 1, 2), rtol=0, atol=1e-13 * np.abs(forward["WS"]).max())
    assert np.allclose(forward["ES"], np.swapaxes(backward["ES"], 1, 2), rtol=0, atol=1e-13 * np.abs(forward["ES"]).max())


@pytest.mark.parametrize("lam", [1.0, 0.5])
def test_fts_far_field_carries_the_two_sphere_functions_to_higher_order(lam):
    """The FT block of the two-body FTS mobility's inverse against Jeffrey & Onishi's exact X11A, X12A,
    Y11B, Y11C (`series`): the stresslet captures the O(s'⁻⁴) reflection that the FT level misses, so its
    error is ≤ 2% of the FT level's at s' = 12 (Y11B: ≤ 25%) and falls by ≥ 2⁵ from s' = 12 to 24 (X11A: FT by 2⁴, FTS by 2⁶)."""
    from segdrop.model.stokesian import fts

    s_dash = np.array([12.0, 24.0])
    exact = tables.exact_scalars(lam, s_dash)
    ft = np.abs(tables.rpy_inverse_scalars(lam, s_dash) - exact)
    fts_scalars = np.abs(tables.rpy_inverse_scalars(lam, s_dash, stresslets=True) - exact)
    for name in ("X11A", "X12A", "Y11B", "Y11C"):
        k = SCALARS.index(name)
        assert fts_scalars[0, k] < (0.25 if name == "Y11B" else 0.02) * ft[0, k], name  # Y11B: 0.05–0.2 measured
        assert fts_scalars[0, k] / fts_scalars[1, k] > 2**5, name
    k = SCALARS.index("X11A")  # its s'⁻⁴ term, −15/4 s⁻⁴ in the mobility, is the stresslet's reflection
    assert ft[0, k] / ft[1, k] < 2**4.3 and fts_scalars[0, k] / fts_scalars[1, k] > 2**5.7
    # the same numbers through the assembled pair mobility
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5 * (1 + lam) * 12.0]])
    R = np.linalg.inv(fts.fts_mobility(x, np.array([1.0, lam])))[:12, :12]
    assert np.allclose(tables.scalars_of_pair(R, 1.0), tables.rpy_inverse_scalars(lam, s_dash[:1], True)[0])


def test_fts_resistance_without_pairs_is_the_inverse_schur_complement():
    """Far apart (no pair within the cut-off) the FTS solver's R is (M_FT − M_FS M_SS⁻¹ M_SF)⁻¹, built in
    NumPy from the full grand mobility; its velocities are slower than the FT level's (the stresslets)."""
    from segdrop.model.stokesian import fts

    rng = np.random.default_rng(0)
    x = rng.uniform(-3, 3, (12, 3))
    a = rng.uniform(0.2, 0.4, 12)
    solver = StokesianResistance(a, cutoff=2.0 + 1e-9, stresslets=True)
    R = solver.resistance(x)
    assert solver.pairs == 0
    assert np.allclose(R, np.linalg.inv(fts.schur_mobility(x, a)), rtol=0, atol=1e-13 * np.abs(R).max())


def test_the_fts_table_is_current_and_interpolates():
    table = tables.correction_table(stresslets=True)
    assert str(np.load(tables.TABLE_FILES[True])["digest"]) == tables.source_digest(stresslets=True)
    out, g, wv, wu = np.empty(10), np.empty((10, 3)), np.empty(4), np.empty(4)
    rng = np.random.default_rng(6)
    for lam, xi in zip(np.exp(rng.uniform(-np.log(4), np.log(4), 4)), np.exp(rng.uniform(np.log(1e-5), np.log(5), 4))):
        s = np.array([2 + xi])
        exact = tables.exact_scalars(lam, s)[0] - tables.rpy_inverse_scalars(lam, s, stresslets=True)[0]
        correction_scalars(lam, xi, table.values, table.v0, table.dv, table.u0, table.du, out, g, wv, wu)
        # measured ≤ 1.7e-5 (the FT table's ≤ 1.2e-5): the FTS inverse varies faster with λ
        assert np.allclose(out, exact, rtol=1e-6, atol=3e-5), (lam, xi)


@pytest.mark.parametrize("phi", [0.35, 0.5])
def test_stresslets_give_a_dense_cloud_the_suspensions_viscosity(phi):
    """With the particles' stresslets (FTS) a random cloud of 156 falls as a drop of Krieger & Dougherty's
    (1959) suspension viscosity (Hadamard–Rybczynski, `validation_dense.hadamard_rybczynski_ratio`) within 5%,
    slower than at the FT level (docs/validation-dense.md: 0.833 and 0.858 against 0.856 at φ = 0.5, N0 = 150
    and 600; FT 0.909 and 0.963) and no slower than the rigid sphere's 5/6 minus 1%."""
    from segdrop.studies.laboratory import effective_viscosity_ratio
    from segdrop.studies.validation_dense import hadamard_rybczynski_ratio, initial_speeds

    speeds = initial_speeds(156, phi, 0)
    krieger = hadamard_rybczynski_ratio(effective_viscosity_ratio(phi))
    assert abs(speeds["stokesian_fts"] / krieger - 1.0) < 0.05
    assert speeds["stokesian_fts"] < speeds["stokesian"] and speeds["stokesian_fts"] > 0.99 * 5.0 / 6.0


# --- the inertial slip system's preconditioner ---------------------------------------------------------

def _stokesian_pair_sum(a: np.ndarray, oseen: bool, stresslets: bool = False):
    from segdrop.model.far_field import Hydrodynamics, PairSum
    from segdrop.model.stokesian.layer import StokesianPairSum

    hydro = Hydrodynamics(radius=a, nu=0.5 if oseen else 1.0, oseen=oseen)
    return StokesianPairSum(PairSum(hydro), 8.0, 1e-5, "dense", 1e-8, stresslets)


@pytest.mark.parametrize("stresslets", [False, True])
def test_the_inertial_preconditioner_inverts_the_stokesian_linearisation(stresslets):
    """`StokesianPairSum.preconditioner` (Woodbury over one Cholesky of R + mass/h) is the exact inverse of
    P s = (I − K) s + K M a s, M = [R⁻¹]_UU the torque-free SD mobility, against R inverted by NumPy —
    κ up to 0.999, where P → M a and its lubricated modes make GMRES stall unpreconditioned."""
    x, a = _dense(60, 0.5, 4, alpha=0.3)
    n = len(a)
    pair_sum = _stokesian_pair_sum(a, oseen=False, stresslets=stresslets)
    M = np.linalg.inv(pair_sum.resistance.resistance(x))[:3 * n, :3 * n]
    rng = np.random.default_rng(0)
    kappa = rng.uniform(0.5, 0.999, n)
    v = rng.normal(size=(n, 3))
    s = pair_sum.preconditioner(x, kappa)(v)
    back = (1 - kappa)[:, None] * s + kappa[:, None] * (M @ (a[:, None] * s).ravel()).reshape(n, 3)
    assert np.abs(back - v).max() <= 1e-11 * np.abs(v).max()


def test_preconditioned_newton_krylov_solves_the_same_inertial_system_in_fewer_products():
    """The inertial slip system of a dense Oseen SD droplet at κ = 0.99 (h ≪ τ): the preconditioned
    Newton–Krylov reaches the same slips as the plain one (to the tolerance) with fewer products."""
    from segdrop.model.slip_solve import solve_slip

    x, a = _dense(80, 0.45, 7)
    n = len(a)
    pair_sum = _stokesian_pair_sum(a, oseen=True)

    class Plain:  # the same pair sum without the preconditioner
        linear, gauss_seidel = pair_sum.linear, None

        def __call__(self, x, s, out=None):
            return pair_sum(x, s, out)

    kappa = np.full(n, 0.99)
    rhs = np.tile([0.0, -1.0, 0.0], (n, 1)) * (1 - kappa)[:, None] + 0.01 * np.random.default_rng(1).normal(size=(n, 3))
    with_p, report_p = solve_slip(pair_sum, x, rhs, kappa, rhs.copy(), "newton_krylov", 1e-9, 1000)
    plain, report = solve_slip(Plain(), x, rhs, kappa, rhs.copy(), "newton_krylov", 1e-9, 1000)
    assert report_p.residual <= 1e-9 and report.residual <= 1e-9
    assert np.abs(with_p - plain).max() <= 1e-6 * np.abs(plain).max()
    assert report_p.iterations < report.iterations


# --- the added-mass term under Stokesian dynamics --------------------------------------------------------

@pytest.mark.parametrize("oseen", [False, True])
def test_the_added_mass_term_follows_the_ambient_flow_not_the_lubrication_force(oseen):
    """Under SD the velocity the inertial added-mass term differentiates (`StokesianPairSum.added_mass_velocity`)
    is the resistance problem's ambient flow u' = U_Oseen − U_Stokes of the same point forces (brute force: the two
    far-field pair sums), zero for ``interaction: stokes`` — not u = v − s, which holds the spheres' lubrication
    and Stokes interactions: for two spheres 1e-3 a apart u is O(1) while u' is the small Oseen correction."""
    from segdrop.model.far_field import FluidVelocity, Hydrodynamics, PairSum

    a = np.array([0.05, 0.05, 0.04])
    x = np.array([[0.0, 0.0, 0.0], [2.001 * 0.05, 0.0, 0.0], [0.0, 0.4, 0.1]])
    slip = np.array([[1.0, -1.0, 0.0], [-1.0, -1.0, 0.0], [0.0, -1.0, 0.2]])
    pair_sum = _stokesian_pair_sum(a, oseen=oseen)
    u = pair_sum(x, slip)  # v − s: the SD solution less the slips
    followed = FluidVelocity(pair_sum).added_mass_velocity(x, slip, u)
    if not oseen:
        assert np.array_equal(followed, np.zeros_like(x))
        return
    stokes = PairSum(Hydrodynamics(radius=a, nu=1.0, oseen=False))
    ambient = pair_sum.far(x, slip) - stokes(x, slip)
    assert np.allclose(followed, ambient, rtol=1e-13, atol=1e-15)
    # asked without an evaluation before it (a resumed step): summed afresh, the same numbers
    assert np.allclose(_stokesian_pair_sum(a, oseen=True).added_mass_velocity(x, slip), ambient, rtol=1e-13, atol=1e-15)
    assert 0 < np.abs(followed).max() < 0.2 * np.abs(u).max()
