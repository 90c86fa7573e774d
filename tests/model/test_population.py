"""Populations and initial placement (SPEC §3)."""
import math

import numpy as np
import pytest

from segdrop.inputs.schema import Case
from segdrop.errors import PlacementError
from segdrop.model.population import assign_bins, make_population, place_particles, settling_speed

from conftest import resolved


@pytest.mark.parametrize("beta,alpha", [(0.5, 0.0), (0.0, 0.41), (0.25, 0.22), (0.95, 0.69)])
def test_two_kinds_exact_moments(beta, alpha, rng):
    pop = make_population(Case(N0=300, beta=beta, alpha=alpha, population="two_kinds", eps=0.01), rng)
    assert pop.density.mean() == pytest.approx(1.0, abs=1e-14)
    assert math.sqrt(np.mean(pop.diameter**2)) == pytest.approx(1.0, abs=1e-14)
    light, heavy = pop.kind == 0, pop.kind == 1
    assert light.sum() == heavy.sum() == 150
    assert (pop.density[heavy] - pop.density[light]).max() == pytest.approx(2 * beta)
    # alpha = |r2 - r1| / d_bar = (d2 - d1) / (2 d_bar)
    assert (pop.diameter[heavy][0] - pop.diameter[light][0]) / 2 == pytest.approx(alpha)
    assert np.all(pop.settling_speed[light] <= pop.settling_speed[heavy])


@pytest.mark.parametrize("sigma", [0.1, 0.2, 0.4])
def test_distribution_moments_spread_and_bins(sigma, rng):
    pop = make_population(Case(N0=3000, sigma=sigma, bins=5, eps=0.01), rng)
    assert pop.density.mean() == pytest.approx(1.0, abs=1e-12)
    assert math.sqrt(np.mean(pop.diameter**2)) == pytest.approx(1.0, abs=1e-12)
    # requested spread (before renormalisation): relative std close to sigma (3000 draws)
    assert np.std(pop.density) / pop.density.mean() == pytest.approx(sigma, rel=0.08)
    assert np.std(pop.diameter) / pop.diameter.mean() == pytest.approx(sigma, rel=0.1)
    counts = np.bincount(pop.kind)[1:]
    assert list(counts) == [600] * 5
    for b in range(1, 5):
        assert pop.settling_speed[pop.kind == b].max() <= pop.settling_speed[pop.kind == b + 1].min()


def test_table1_is_reproduced_by_the_nominal_law():
    """Thesis Table 1 (mean U_n* per bin, 5 bins, N0 = 300) for sigma = 0.1, 0.2, 0.3.

    The thesis's numbers are single draws, so each bin must lie within 4 single-draw standard
    deviations of our ensemble mean (400 draws). sigma = 0.4 differs (our bins 1-4 are lower; the
    thesis's five bin means average 1.098, not the renormalised 1): see docs/decisions.md.
    """
    thesis = {0.1: [0.701, 0.859, 0.958, 1.083, 1.305], 0.2: [0.459, 0.719, 0.907, 1.156, 1.654],
              0.3: [0.308, 0.591, 0.853, 1.276, 2.040]}
    rng = np.random.default_rng(7)
    for sigma, expected in thesis.items():
        means = []
        for _ in range(400):
            pop = make_population(Case(N0=300, sigma=sigma, bins=5, eps=0.01), rng)
            means.append([pop.settling_speed[pop.kind == b].mean() for b in range(1, 6)])
        means = np.asarray(means)
        deviation = np.abs(means.mean(axis=0) - expected) / means.std(axis=0)
        assert np.all(deviation < 4.0), (sigma, deviation)
        # and the renormalisation makes the all-particle mean exactly E[rho] E[d^2] = 1 on average
        assert means.mean() == pytest.approx(1.0, abs=0.01)


def test_archimedes_law_and_buoyant_warning(rng):
    d = np.array([1.0, 1.0])
    rho = np.array([0.2, 1.8])
    u = settling_speed(d, rho, chi=1 / 3, buoyancy="archimedes")
    assert u[0] < 0 < u[1]
    assert settling_speed(np.ones(1), np.ones(1), 1 / 3, "archimedes")[0] == pytest.approx(1.0)
    with pytest.warns(RuntimeWarning, match="rise"):
        make_population(Case(N0=2, beta=0.9, population="two_kinds", buoyancy="archimedes", chi=0.5), rng)


def test_bins_ties_are_equal_count():
    kind = assign_bins(np.ones(10), 5)
    assert list(np.bincount(kind)[1:]) == [2] * 5


def test_placement_is_inside_and_non_overlapping(rng):
    d = rng.uniform(0.5, 1.5, 400)
    eps = 0.06
    x = place_particles(d, eps, rng)
    assert np.all(np.linalg.norm(x, axis=1) <= 0.5)
    r = 0.5 * eps * d
    dist = np.linalg.norm(x[:, None] - x[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    assert np.all(dist >= r[:, None] + r[None, :])


def test_placement_failure_is_a_clear_error(rng):
    with pytest.raises(PlacementError, match="cannot place 1000 particles .* jammed"):
        place_particles(np.ones(1000), 0.1, rng)  # phi = 1: beyond any packing


@pytest.mark.parametrize("n", [500, 640])
def test_dense_placement_is_inside_and_non_overlapping(n):
    """phi = 0.5 and 0.64 (the experiments' and the limit), past where sequential addition jams: the
    relaxed placement still leaves no pair overlapping and every centre inside."""
    rng = np.random.default_rng(n)
    d = rng.normal(1.0, 0.1, n)
    eps = 0.1 / np.cbrt(np.mean(d**3))
    x = place_particles(d, eps, rng)
    assert np.all(np.linalg.norm(x, axis=1) <= 0.5 + 1e-12)
    r = 0.5 * eps * d
    dist = np.linalg.norm(x[:, None] - x[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    assert np.all(dist >= r[:, None] + r[None, :])


def test_seed_reproducible_and_common_random_numbers():
    from segdrop.model.scene import build_scene

    a = build_scene(resolved(N0=50, Re_d=10), 3)
    b = build_scene(resolved(N0=50, Re_d=10), 3)
    c = build_scene(resolved(N0=50, Re_d=144, chi=0.5), 3)
    d = build_scene(resolved(N0=50, Re_d=10), 4)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.positions, c.positions)  # Re_d and chi do not change the draw
    assert not np.array_equal(a.positions, d.positions)
