"""Soft-sphere contacts: neighbour search, Hertz law, friction cap, conservation, robustness (SPEC §6)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import segdrop
from segdrop.inputs.schema import Case, Numerics
from segdrop.kernels import contacts as ck
from segdrop.kernels import neighbours
from segdrop.kernels.contacts import HERTZ_PREFACTOR


def brute_force_pairs(x, radius, skin):
    n = len(x)
    return [(i, j) for i in range(n) for j in range(i + 1, n)
            if np.linalg.norm(x[i] - x[j]) < radius[i] + radius[j] + skin]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 400), spread=st.sampled_from([0.3, 1.0, 100.0]),
       polydisperse=st.booleans())
def test_neighbour_list_equals_brute_force(seed, n, spread, polydisperse):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.5, 0.5, (n, 3)) * np.array([1.0, spread, 1.0])  # spread: a tail along y
    radius = 0.02 * (rng.uniform(0.3, 1.7, n) if polydisperse else np.ones(n))
    skin = 0.01
    assert [tuple(p) for p in neighbours.neighbour_pairs(x, radius, skin)] == brute_force_pairs(x, radius, skin)


def forces_for(x, v, omega, radius, spring=None, twist=None, friction=0.3, dt=0.0, elasticity=1e5):
    pairs = neighbours.neighbour_pairs(x, radius, 0.0)
    spring = np.zeros((len(pairs), 3)) if spring is None else spring
    twist = np.zeros(len(pairs)) if twist is None else twist
    force = np.zeros_like(x)
    torque = np.zeros_like(x)
    out = ck.contact_forces(x, v, omega, radius, np.zeros(len(x)), pairs, spring, twist, 0.04, elasticity, 0.25,
                            friction, True, 0.0, dt, force, torque)
    return force, torque, pairs, spring, twist, out


def test_pressed_pair_settles_at_hertz_overlap():
    """Two overdamped spheres pushed together by a constant force F settle at delta = (F/K)^(2/3)."""
    eps, elasticity = 0.04, 1e5
    radius = np.full(2, eps / 2)
    diameter = np.ones(2)
    x = np.array([[0.0, 0.0, 0.0], [0.0, eps * 0.999, 0.0]])
    push = 0.8  # held velocities: the upper one pushed down, the lower one up, each at push/2
    held = np.array([[0.0, push / 2, 0.0], [0.0, -push / 2, 0.0]])
    pairs = neighbours.neighbour_pairs(x, radius, 0.005)
    spring = np.zeros((1, 3))
    twist = np.zeros(1)
    force = np.zeros((2, 3))
    torque = np.zeros((2, 3))
    omega = np.zeros((2, 3))
    for _ in range(20):
        ck.overdamped_substeps(x, held, diameter, radius, np.zeros((2, 3)), pairs, spring, twist, eps, elasticity,
                               0.25, 0.3, True, 0.05, 0.5, 10**6, force, torque, omega)
    overlap_hat = (2 * radius[0] - np.linalg.norm(x[1] - x[0])) / eps
    f = push / 2 * diameter[0]  # the force that cancels each sphere's held velocity
    expected = (f / (HERTZ_PREFACTOR * elasticity * math.sqrt(0.25))) ** (2 / 3)
    assert overlap_hat == pytest.approx(expected, rel=1e-6)
    assert np.linalg.norm(force[0] + force[1]) < 1e-12


def random_contacts(rng, n=60):
    x = rng.uniform(-0.12, 0.12, (n, 3))
    x[-5:] += 10.0 * np.arange(1, 6)[:, None]  # a few far away: they must move straight
    radius = 0.02 * rng.uniform(0.8, 1.2, n)
    return x, radius


def test_tangential_force_is_capped_and_momentum_is_conserved(rng):
    x, radius = random_contacts(rng)
    v = rng.normal(size=x.shape)
    omega = rng.normal(size=x.shape) * 50
    force, torque, pairs, spring, twist, (count, _, _) = forces_for(x, v, omega, radius)
    assert count > 10
    for _ in range(30):  # let the springs load up until many slide
        force, torque, pairs, spring, twist, _ = forces_for(x, v, omega, radius, spring, twist, dt=0.01)
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * np.abs(force).max())
    for p, (i, j) in enumerate(pairs):
        single_spring = spring[p:p + 1].copy()
        single_twist = twist[p:p + 1].copy()
        f_pair = np.zeros_like(x)
        t_pair = np.zeros_like(x)
        ck.contact_forces(x, v, omega, radius, np.zeros(len(x)), pairs[p:p + 1], single_spring, single_twist, 0.04,
                          1e5, 0.25, 0.3, True, 0.0, 0.0, f_pair, t_pair)
        d = x[j] - x[i]
        n = d / np.linalg.norm(d)
        normal = -f_pair[i] @ n
        tangential = np.linalg.norm(f_pair[i] - (f_pair[i] @ n) * n)
        if normal > 0:
            assert tangential <= 0.3 * normal * (1 + 1e-12)
        np.testing.assert_allclose(f_pair[i], -f_pair[j], atol=1e-15)


def test_no_sliding_no_tangential_force():
    eps = 0.04
    radius = np.full(2, eps / 2)
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.99 * eps, 0.0]])
    v = np.array([[0.0, 0.3, 0.0], [0.0, -0.3, 0.0]])  # pure normal approach
    force, torque, *_ = forces_for(x, v, np.zeros((2, 3)), radius, dt=0.01)
    assert force[0, 0] == force[0, 2] == 0.0 and np.all(torque == 0.0)
    assert force[0, 1] < 0 < force[1, 1]  # repulsive


def test_symmetric_configuration_gains_no_spin():
    """A vertical stack of three equal spheres falling in contact: no torque, no spin, exact symmetry."""
    eps = 0.04
    positions = [[0, 0, 0], [0, 0.995 * eps, 0], [0, 2 * 0.995 * eps, 0]]
    for dynamics in ("overdamped", "inertial"):
        case = Case(N0=3, eps=eps, dynamics=dynamics, initial={"positions": positions, "density": [0.5, 1.0, 1.5]})
        ds = segdrop.simulate(case, 0, Numerics(t_end=0.2, output_every=0.1, dt=0.01))
        for axis in ("x", "z"):
            assert np.all(ds[axis].values == 0.0)
            assert np.all(ds[f"v{axis}"].values == 0.0)
        assert np.all(np.isfinite(ds["y"].values)) and float(ds["min_gap"].min()) > -0.02
        if dynamics == "overdamped":  # inertial spheres bounce apart from the initial 0.5% overlap first
            assert np.all(ds["contacts"].values >= 2)


def test_dense_pack_relaxes_without_blow_up():
    """phi ~ 0.3, explicit positions with 10% overlaps sprinkled in: finite, no loss, overlaps relax."""
    rng = np.random.default_rng(5)
    from segdrop.model.population import place_particles

    eps = 0.1
    positions = place_particles(np.ones(300), eps, rng)  # phi = 0.3
    positions[1] = positions[0] + np.array([0.9 * eps, 0, 0])  # a 10% overlap
    case = Case(N0=300, eps=eps, initial={"positions": positions.tolist()})
    ds = segdrop.simulate(case, 0, Numerics(t_end=0.05, output_every=0.025, dt=0.005))
    assert ds.sizes["particle"] == 300
    assert np.all(np.isfinite(ds["y"].values))
    assert float(ds["min_gap"].values[0]) <= -0.1 + 1e-9
    assert float(ds["min_gap"].values[-1]) > -0.02  # overlaps pushed out below 2% of d


def brute_force_swept_pairs(x, v, radius, h, skin, samples=2001):
    """Pairs whose distance on x + t v drops below r_i + r_j + skin for t in [0, h] (dense sampling,
    plus the exact closest approach, so the brute force does not miss a grazing minimum)."""
    n = len(x)
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            r, d = x[j] - x[i], v[j] - v[i]
            dd = d @ d
            t = np.clip(-(r @ d) / dd, 0, h) if dd > 0 else 0.0
            times = np.append(np.linspace(0, h, samples), t)
            dist = np.linalg.norm(r[None, :] + times[:, None] * d[None, :], axis=1).min()
            if dist < radius[i] + radius[j] + skin:
                out.append((i, j))
    return out


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 150), speed=st.sampled_from([0.0, 1.0, 30.0]),
       spread=st.sampled_from([0.3, 1.0, 50.0]), fall=st.sampled_from([0.0, 240.0]),
       fast=st.integers(0, 3))
def test_swept_neighbour_list_equals_brute_force(seed, n, speed, spread, fall, fast):
    """The swept (continuous) list catches pairs that pass through each other within the step — also
    in a falling droplet (a common velocity, which the grid removes) and with a few particles fast
    enough to cross the cloud in one step (boxes too long to bin)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.5, 0.5, (n, 3)) * np.array([1.0, spread, 1.0])
    v = rng.normal(size=(n, 3)) * speed
    v[:, 1] -= fall
    v[:fast] += rng.normal(size=(min(fast, n), 3)) * 400.0
    radius = 0.02 * rng.uniform(0.3, 1.7, n)
    h, skin = 0.005, 0.01
    expected = brute_force_swept_pairs(x, v, radius, h, skin)
    for method in (neighbours.SWEPT_AUTO, neighbours.SWEPT_SWEEP, neighbours.SWEPT_GRID):
        assert [tuple(p) for p in neighbours.swept_neighbour_pairs(x, v, radius, h, skin, method)] == expected
    assert [tuple(p) for p in neighbours.swept_neighbour_pairs(x, v, radius, 0.0, skin)] == brute_force_pairs(x, radius, skin)


def test_clusters_are_the_connected_components_of_the_active_pairs():
    from segdrop.kernels import contact_clusters as cc

    pairs = np.array([[0, 1], [1, 2], [3, 4], [5, 6], [2, 7]], np.int64)
    active = np.array([True, True, True, False, True])
    cluster = np.empty(8, np.int64)
    assert cc.label_clusters(8, pairs, active, cluster) == 2
    assert cluster.tolist() == [0, 0, 0, 1, 1, -1, -1, 0]


def dense_scene(seed, n=120, overlap=0.05):
    """Random overlapping pack in a small box with random held velocities (overdamped sub-step input)."""
    rng = np.random.default_rng(seed)
    eps = 0.04
    x = rng.uniform(-0.12, 0.12, (n, 3))
    x[-5:] += 10.0 * np.arange(1, 6)[:, None]  # a few far away: they must move straight
    radius = 0.5 * eps * rng.uniform(0.8, 1.2, n)
    held = rng.normal(size=(n, 3)) * 2.0
    return x, held, radius, eps


def one_contact_step(name, x, held, radius, eps, pairs, h, friction, safety):
    from segdrop.kernels import contact_clusters as cc

    n = len(x)
    diameter = 2 * radius / eps
    xs = x.copy()
    spring, twist = np.zeros((len(pairs), 3)), np.zeros(len(pairs))
    force, torque, omega = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    spin = np.zeros((n, 3))
    if name == "explicit":
        ck.overdamped_substeps(xs, held, diameter, radius, spin, pairs, spring, twist, eps, 1e5, 0.25, friction,
                               True, h, safety, 10**6, force, torque, omega)
        most = total = None
    else:
        xs, most, total, _, _ = cc.clustered_substeps(x, held, diameter, radius, spin, pairs, spring, twist, eps, 1e5,
                                                      0.25, friction, True, h, safety, 10**6, 0.1 * eps, force,
                                                      torque, omega)
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * np.abs(force).max())  # momentum
    return xs, most, total


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_clustered_sub_steps_are_as_accurate_as_the_explicit_sub_stepper(friction):
    """One fluid step of a dense overlapping pack (5% overlaps, random held velocities): against the
    explicit sub-stepper at 20x smaller sub-steps, the clustered integrator errs no more than the
    explicit one at the same safety; particles in no listed pair move exactly straight."""
    x, held, radius, eps = dense_scene(4)
    h = 0.002
    pairs = neighbours.swept_neighbour_pairs(x, held, radius, h, 0.5 * eps)
    fine, _, _ = one_contact_step("explicit", x, held, radius, eps, pairs, h, friction, 0.025)
    explicit, _, _ = one_contact_step("explicit", x, held, radius, eps, pairs, h, friction, 0.5)
    clustered, most, total = one_contact_step("clustered", x, held, radius, eps, pairs, h, friction, 0.5)
    assert most > 0 and total > most  # several clusters, each with its own sub-steps
    unlisted = ~np.isin(np.arange(len(x)), pairs)
    assert unlisted.any()
    np.testing.assert_array_equal(clustered[unlisted], x[unlisted] + h * held[unlisted])
    err_explicit = np.abs(explicit - fine).max() / eps
    err_clustered = np.abs(clustered - fine).max() / eps
    assert err_clustered <= 1.5 * err_explicit + 1e-3


def test_cover_adds_pairs_that_a_later_pass_would_cross_and_keeps_springs():
    """ContactState.cover: a pass moving particles differently from the list's velocities extends the
    list by its swept pairs; springs of listed pairs follow them to their new index."""
    from segdrop.inputs.sweep import ResolvedCase
    from segdrop.model.far_field import FluidVelocity, PairSum
    from segdrop.model.contacts import ContactState
    from segdrop.model.scene import build_scene

    positions = [[0.0, 0.0, 0.0], [0.0, 0.0399, 0.0], [1.0, 0.0, 0.0], [1.0, 0.5, 0.0]]
    scene = build_scene(ResolvedCase(Case(N0=4, initial={"positions": positions}), Numerics(), ()), 0)
    contact = ContactState(scene, FluidVelocity(PairSum(scene.hydrodynamics)))
    x = scene.positions
    assert contact.refresh(x, np.zeros_like(x), 0.01) and contact.pairs.tolist() == [[0, 1]]
    contact.spring[0] = [1.0, 2.0, 3.0]
    held = np.zeros_like(x)
    held[3, 1] = -60.0  # particle 3 sweeps down through particle 2 within h = 0.01
    spring, twist = contact.cover(x, held, 0.01, contact.spring.copy(), contact.twist.copy())
    assert contact.pairs.tolist() == [[0, 1], [2, 3]]
    np.testing.assert_array_equal(spring, [[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    assert twist.shape == (2,)
    same = contact.cover(x, np.zeros_like(x), 0.01, spring, twist)  # nothing new: arrays unchanged
    assert same[0] is spring and same[1] is twist


def test_smallest_gap_equals_the_all_pairs_minimum_to_the_bit():
    """`geometry.smallest_gap` (cell list, growing skin: the per-frame min_gap diagnostic) equals the
    minimum over all pairs — NumPy's and the O(N²) kernel's — on compact clouds, clouds with a tail 100 L
    long, lognormal radii, an overlapping pair, and two or three particles."""
    from segdrop.kernels.geometry import nearest_gap, smallest_gap

    rng = np.random.default_rng(5)
    for n, eps in ((2, 0.1), (3, 0.01), (300, 0.04), (2000, 0.001)):
        for shape in ("compact", "tail", "overlap"):
            x = rng.normal(size=(n, 3))
            x *= 0.5 * rng.random((n, 1)) ** (1 / 3) / np.linalg.norm(x, axis=1, keepdims=True)
            radius = 0.5 * eps * np.exp(0.3 * rng.normal(size=n))
            if shape == "tail":
                x[: max(1, n // 10), 1] -= 100.0 * rng.random(max(1, n // 10))
            if shape == "overlap":
                x[1] = x[0] + [0.0, 0.5 * radius[0], 0.0]
            d = np.sqrt(np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=2))
            gaps = d - radius[:, None] - radius[None, :]
            np.fill_diagonal(gaps, np.inf)
            per_particle = np.empty(n)
            nearest_gap(x, radius, per_particle)
            assert smallest_gap(x, radius) == per_particle.min()
            assert smallest_gap(x, radius) == pytest.approx(gaps.min(), rel=1e-12, abs=1e-15)
    assert smallest_gap(np.zeros((1, 3)), np.ones(1)) == np.inf
