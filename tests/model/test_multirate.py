"""The multi-rate far field (`model.multirate`): between refreshes it equals the full sum wherever the far part is
empty or frozen, its far part's extrapolation error falls as the interval squared, its runs converge to the
single-rate run as the interval shrinks, resume bit for bit, and the rules it cannot run under say so."""
from __future__ import annotations

import numpy as np
import pytest

from segdrop.errors import ConfigError
from segdrop.inputs.schema import Numerics
from segdrop.inputs.sweep import expand, parse_sweep
from segdrop.model.far_field import Hydrodynamics, PairSum
from segdrop.model.multirate import MultiRatePairSum
from segdrop.model.scene import build_scene
from segdrop.model.stepping import integrate

from conftest import assert_resumes_bitwise, resolved


def layer(hydro, every=4, near=3.0, dt=0.01):
    return MultiRatePairSum(PairSum(hydro), every, dt, near)


@pytest.mark.parametrize("oseen", [False, True])
def test_a_cluster_inside_the_near_cut_off_is_summed_exactly_between_refreshes(oseen):
    """Every pair within the cut-off: the far part is empty and the carried velocity is the full sum."""
    rng = np.random.default_rng(0)
    n = 12
    radius = 0.01 + 0.01 * rng.random(n)
    hydro = Hydrodynamics(radius=radius, nu=0.05, oseen=oseen)
    sums = layer(hydro, near=5.0)
    x0 = 0.02 * rng.normal(size=(n, 3))
    slip = rng.normal(size=(n, 3))
    assert np.max(np.linalg.norm(x0[:, None] - x0[None], axis=-1)) < sums.inner * 0.8
    sums.clock.t = 0.0
    sums(x0, slip)
    for step in (1, 2, 3):
        x = x0 + 0.001 * step * rng.normal(size=(n, 3))
        new_slip = slip + 0.1 * rng.normal(size=(n, 3))
        sums.clock.t = 0.01 * step
        carried = sums(x, new_slip)
        np.testing.assert_allclose(carried, sums.far(x, new_slip), rtol=1e-11, atol=1e-13)
    assert sums.full_evaluations == 1 and sums.carried_evaluations == 3


def test_a_frozen_configuration_is_carried_unchanged():
    rng = np.random.default_rng(1)
    n = 40
    hydro = Hydrodynamics(radius=np.full(n, 0.02), nu=0.05, oseen=True)
    sums = layer(hydro)
    x, slip = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    sums.clock.t = 0.0
    full = sums(x, slip).copy()
    sums.clock.t = 0.02
    np.testing.assert_array_equal(sums(x, slip), full)


@pytest.mark.parametrize("order", [1, 2])
def test_the_far_part_extrapolation_error_falls_as_the_interval_to_its_order(order):
    """A sparse cloud (no near pairs) in rigid rotation: the far field at each particle changes smoothly; the
    polynomial through the last order + 1 refreshes errs by O(Δ^(order + 1)) half an interval after the last
    (linear, the default: Δ²)."""
    rng = np.random.default_rng(2)
    n = 60
    x0 = rng.normal(size=(n, 3))
    hydro = Hydrodynamics(radius=np.full(n, 0.005), nu=0.05, oseen=True)
    slip = np.tile([0.0, -1.0, 0.0], (n, 1))

    def rotated(t):
        c, s = np.cos(t), np.sin(t)
        return x0 @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T

    errors = []
    for span in (0.05, 0.025, 0.0125):
        sums = MultiRatePairSum(PairSum(hydro), 2, span / 2, near=1.0, order=order)
        for k in range(order + 1):
            sums.clock.t = k * span
            sums(rotated(k * span), slip)
        t = (order + 0.5) * span  # half an interval on: carried
        sums.clock.t = t
        carried = sums(rotated(t), slip)
        assert sums.carried_evaluations == 1
        exact = sums.far(rotated(t), slip)
        errors.append(np.max(np.abs(carried - exact)) / np.max(np.abs(exact)))
    ratio = errors[-2] / errors[-1]
    expected = 2.0 ** (order + 1)
    assert 0.75 * expected < ratio < 1.25 * expected, (errors, ratio)


def numerics(**kw):
    return Numerics(t_end=0.2, output_every=0.05, dt=0.005, **kw)


@pytest.fixture(scope="module")
def single_rate():
    frames = []
    integrate(build_scene(resolved(N0=80, Re_d=10.0, beta=0.5, numerics=numerics()), 0), frames.append)
    return frames


@pytest.mark.parametrize("every", [2, 4, "auto"])
def test_multi_rate_runs_approach_the_single_rate_run_and_resume_bit_for_bit(single_rate, every):
    scene = build_scene(resolved(N0=80, Re_d=10.0, beta=0.5, numerics=numerics(far_field_every=every)), 0)
    frames = []
    integrate(scene, frames.append)
    fall = np.max(np.abs(single_rate[-1].x - single_rate[0].x))
    error = np.max(np.abs(frames[-1].x - single_rate[-1].x)) / fall
    limit = {2: 2e-3, 4: 1e-2, "auto": 2e-4}[every]  # auto at its default tolerance refreshes nearly every step
    assert error < limit, error
    assert frames[-1].diagnostics["kernel_evaluations"] < single_rate[-1].diagnostics["kernel_evaluations"] or \
        every == "auto"
    assert frames[-1].diagnostics["far_field_error"] > 0.0
    assert_resumes_bitwise(scene, frames, 1)


def test_rules_it_cannot_run_under_are_one_line_errors():
    with pytest.raises(ConfigError, match="numerics.far_field_every: the multi-rate far field is built for"):
        expand(parse_sweep("name: x\ncase: {hydrodynamics: stokesian, N0: 10}\nnumerics: {far_field_every: 4}\n"))
    for bad in (0, True, "often"):
        with pytest.raises(Exception, match="far_field_every"):
            Numerics(far_field_every=bad)
    with pytest.raises(Exception, match="far_field_every: the coarse-fluid-step"):
        Numerics(far_field_every=4, fluid_step=0.1)
