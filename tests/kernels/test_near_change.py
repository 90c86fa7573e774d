"""The near part's change (`kernels.near_change`) equals its brute-force NumPy sum over every pair, for the three
fields, on random inputs; the CSR lists hold each pair both ways in increasing order."""
from __future__ import annotations

import numpy as np
import pytest

from segdrop.kernels.direct import fill_sources
from segdrop.kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP, SOURCE_ROWS, STOKES
from segdrop.kernels.near_change import both_ways, near_change_kernel
from segdrop.kernels.neighbours import neighbour_pairs
from segdrop.kernels.reference import convected_oseenlet_velocity, oseen_sphere_velocity, stokes_sphere_velocity


def switch(r, inner, outer):
    s = np.clip((r - inner) / (outer - inner), 0.0, 1.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


def pair_velocity(field, r_vec, a, slip, convection, nu):
    if field == STOKES:
        return stokes_sphere_velocity(r_vec, a, slip)[0]
    if field == OSEEN_SLIP:
        return oseen_sphere_velocity(r_vec, a, slip, nu)[0]
    return convected_oseenlet_velocity(r_vec, a, slip, convection, nu)[0]


def cloud(rng, n, spacing=0.1):
    """n particles on a jittered lattice (no two closer than their radii allow), radii 0.01-0.03."""
    side = int(np.ceil(n ** (1 / 3)))
    grid = np.stack(np.meshgrid(*[np.arange(side)] * 3, indexing="ij"), -1).reshape(-1, 3)[:n]
    return spacing * (grid + 0.2 * rng.random((n, 3))), 0.01 + 0.02 * rng.random(n)


@pytest.mark.parametrize("field", [STOKES, OSEEN_SLIP, OSEEN_PARTICLE])
def test_near_change_equals_brute_force(field):
    rng = np.random.default_rng(field)
    n, nu = 80, 0.05
    x_ref, radius = cloud(rng, n)
    x_now = x_ref + 0.01 * rng.normal(size=(n, 3))
    slip_ref, slip_now = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    conv_ref, conv_now = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    inner, outer = 0.12, 0.18
    particle = field == OSEEN_PARTICLE
    field_nu = 1.0 if field == STOKES else nu
    now, ref = np.zeros((SOURCE_ROWS, n)), np.zeros((SOURCE_ROWS, n))
    fill_sources(x_now, radius, slip_now, conv_now, field_nu, particle, now)
    fill_sources(x_ref, radius, slip_ref, conv_ref, field_nu, particle, ref)
    start, neighbour = both_ways(neighbour_pairs(x_now, radius, outer - 2 * radius.min()), n)
    out = np.empty((3, n))
    near_change_kernel(field)(start, neighbour, now, ref, field_nu, inner, outer, out)
    expected = np.zeros((n, 3))
    listed = 0
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            r_now = x_now[i] - x_now[j]
            w = switch(np.linalg.norm(r_now), inner, outer)
            if w == 0.0:
                continue
            listed += w == 1.0
            expected[i] += w * (pair_velocity(field, r_now[None], radius[j], slip_now[j], conv_now[j], nu)
                                - pair_velocity(field, (x_ref[i] - x_ref[j])[None], radius[j], slip_ref[j],
                                                conv_ref[j], nu))
    assert listed > 2 * n  # the test reaches many pairs, some inside the switch
    np.testing.assert_allclose(out.T, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_both_ways_lists_each_pair_twice_in_order():
    rng = np.random.default_rng(1)
    x, radius = cloud(rng, 50)
    pairs = neighbour_pairs(x, radius, 0.1)
    start, neighbour = both_ways(pairs, len(x))
    assert start[-1] == 2 * len(pairs)
    for i in range(len(x)):
        mine = neighbour[start[i]:start[i + 1]]
        assert np.all(np.diff(mine) > 0)
        expected = sorted([j for a, j in pairs if a == i] + [a for a, j in pairs if j == i])
        assert list(mine) == expected
