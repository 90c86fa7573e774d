"""Stress scenes: extreme parameters run briefly and checked (finite state, particle count, overlap,
solver convergence or a clear stop, agreement with a limit where one exists).

``segdrop stress`` prints the table; ``--full`` uses the full sizes (``make stress``); the test
suite runs the small sizes (tests/studies/test_stress_scenes.py).
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..inputs.schema import Case, Numerics
from ..errors import SegdropError, SolverError
from ..model.population import place_particles


@dataclass
class SceneResult:
    scene: str
    passed: bool
    min_gap: float = float("nan")
    max_overlap: float = float("nan")
    solver_iterations: int = 0
    wall_time: float = 0.0
    note: str = ""


@dataclass
class StressScene:
    name: str
    run: Callable[[bool], SceneResult]
    tags: tuple[str, ...] = field(default_factory=tuple)


def _simulate(case: Case, numerics: Numerics, seed: int = 0):
    from ..run.runner import simulate

    return simulate(case, seed, numerics)


def _basic_checks(name: str, ds, n0: int, started: float, note: str = "", extra_ok: bool = True,
                  overlap_limit: float = 0.05) -> SceneResult:
    """Finite state, no particle lost, overlaps below overlap_limit (d̄), plus the scene's own check."""
    finite = all(bool(np.all(np.isfinite(ds[k].values))) for k in ("x", "y", "z", "vx", "vy", "vz"))
    count = ds.sizes["particle"] == n0 and ds.sizes["time"] >= 2
    overlap = float(np.nanmax(ds["max_overlap"].values)) if "max_overlap" in ds else float("nan")
    gap = float(np.nanmin(ds["min_gap"].values[1:])) if ds.sizes["time"] > 1 else float("nan")
    ok = finite and count and extra_ok and not (overlap > overlap_limit)
    return SceneResult(name, ok, gap, overlap, int(np.nansum(ds["solver_iterations"].values)), time.perf_counter() - started,
                       note if ok else (note + ("" if finite else " non-finite state") + ("" if count else " particles lost")).strip())


def scene_stiff_inertial(full: bool) -> SceneResult:
    """St ~ 1e-9 (Re_d = 1e-4): the inertial model at dt = 0.01 (~1e7 τ) is stable and agrees with
    the overdamped one — RMS difference below one diameter, shrinking with dt (both runs have
    contacts, whose held-fluid-velocity sub-cycling is first order in dt)."""
    started = time.perf_counter()
    n0 = 300 if full else 40
    base = dict(N0=n0, Re_d=1e-4)
    rms = {}
    for dt in (0.01, 0.005):
        numerics = Numerics(t_end=0.5, output_every=0.25, dt=dt)
        inertial = _simulate(Case(dynamics="inertial", **base), numerics)
        overdamped = _simulate(Case(dynamics="overdamped", **base), numerics)
        d2 = sum((inertial[k].values[-1] - overdamped[k].values[-1]) ** 2 for k in ("x", "y", "z"))
        rms[dt] = float(np.sqrt(np.mean(d2))) / 0.04
        if dt == 0.01:
            first = inertial
    ok = rms[0.01] < 1.0 and (rms[0.005] < 0.7 * rms[0.01] or rms[0.01] < 0.01)
    st = float(first.attrs["param_St"])
    return _basic_checks("stiff inertial (St=%.0e, dt=0.01)" % st, first, n0, started,
                         f"RMS |x_inertial - x_overdamped| = {rms[0.01]:.2g} d (dt=0.01), {rms[0.005]:.2g} d (dt=0.005)", ok)


def scene_overlapping_pairs(full: bool) -> SceneResult:
    """Explicit positions with 10% overlaps are pushed apart without blow-up."""
    started = time.perf_counter()
    rng = np.random.default_rng(3)
    n_pairs = 50 if full else 10
    eps = 0.04
    centres = place_particles(np.full(n_pairs, 2.2), eps, rng)
    axis = rng.normal(size=(n_pairs, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    positions = np.concatenate([centres - 0.45 * eps * axis, centres + 0.45 * eps * axis])  # 10% overlap each
    case = Case(N0=2 * n_pairs, eps=eps, dynamics="overdamped", initial={"positions": positions.tolist()})
    ds = _simulate(case, Numerics(t_end=0.1, output_every=0.05))
    start_gap = float(ds["min_gap"].values[0])
    final_gap = float(ds["min_gap"].values[-1])
    return _basic_checks("10% initial overlaps", ds, 2 * n_pairs, started,
                         f"min gap {start_gap:.3f} -> {final_gap:.4f} d", start_gap < -0.099 and final_gap > -0.01,
                         overlap_limit=0.1 + 1e-9)


def scene_dense(phi: float) -> Callable[[bool], SceneResult]:
    def run(full: bool) -> SceneResult:
        started = time.perf_counter()
        n0 = 300 if full else 100
        eps = (phi / n0) ** (1 / 3)
        over = _simulate(Case(N0=n0, eps=eps, dynamics="overdamped"), Numerics(t_end=0.05, output_every=0.025))
        # the thesis's implicit system u = W(v − u) (κ = 1, the hard case) on this cloud
        from ..inputs.sweep import ResolvedCase
        from ..model.far_field import PairSum, gravity_slip
        from ..model.slip_solve import solve_slip
        from ..model.scene import build_scene

        scene = build_scene(ResolvedCase(Case(N0=n0, eps=eps, interaction="stokes"), Numerics(), ()), 0)
        pair_sum = PairSum(scene.hydrodynamics)
        v = gravity_slip(scene.population.settling_speed)
        iterations = 0
        try:
            _, report = solve_slip(pair_sum, scene.positions, v, np.ones(n0), v, method="auto", tol=1e-8, max_iter=3000)
            iterations = report.iterations
            note = f"kappa=1 solve converged ({report.method}, {iterations} iterations)"
        except SolverError as exc:
            note = f"kappa=1 solve stopped cleanly: {str(exc)[:70]}"
        result = _basic_checks(f"dense cloud phi={phi}", over, n0, started, note)
        result.solver_iterations = iterations
        return result

    return run


def scene_case(label: str, n0_full: int, n0_small: int, t_end: float, **case) -> Callable[[bool], SceneResult]:
    def run(full: bool) -> SceneResult:
        started = time.perf_counter()
        n0 = n0_full if full else n0_small
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ds = _simulate(Case(N0=n0, **case), Numerics(t_end=t_end, output_every=t_end / 4))
        note = f"St={float(ds.attrs['param_St']):.2g}"
        extra_ok = True
        if case.get("buoyancy") == "archimedes":
            rising = ds["settling_speed"].values < 0
            extra_ok = bool(rising.any()) and any("rise" in str(w.message) for w in caught)
            note += f", {int(rising.sum())} buoyant particles warned"
        return _basic_checks(label, ds, n0, started, note, extra_ok)

    return run


def scene_tiny(n0: int) -> Callable[[bool], SceneResult]:
    def run(full: bool) -> SceneResult:
        started = time.perf_counter()
        positions = [[0.0, 0.0, 0.0], [0.0, 0.06, 0.0]][:n0]
        ds = _simulate(Case(N0=n0, initial={"positions": positions}, dynamics="overdamped"),
                       Numerics(t_end=1.0, output_every=0.5))
        expected = -1.0 if n0 == 1 else None
        ok = expected is None or abs(float(ds["vy"].values[-1, 0]) - expected) < 1e-12
        return _basic_checks(f"N0={n0}", ds, n0, started, "falls at U_n*" if n0 == 1 else "pair falls together", ok)

    return run


def scene_long_tail(full: bool) -> SceneResult:
    """Particles spread over 1000 L: the relative geometry keeps full precision (translation test)."""
    from ..kernels.direct import induced_velocity
    from ..kernels.fields import OSEEN_SLIP

    started = time.perf_counter()
    rng = np.random.default_rng(1)
    n0 = 300 if full else 60
    x = place_particles(np.ones(n0), 0.04, rng)
    x[: n0 // 3, 1] += np.linspace(1.0, 1000.0, n0 // 3)  # a third of them strung along a 1000 L tail
    radius = np.full(n0, 0.02)
    slip = np.tile([0.0, -1.0, 0.0], (n0, 1))
    base = induced_velocity(x, radius, slip, 1.44, OSEEN_SLIP)
    shifted = induced_velocity(x + np.array([0.0, -5000.0, 0.0]), radius, slip, 1.44, OSEEN_SLIP)
    rel = float(np.max(np.abs(shifted - base)) / np.max(np.abs(base)))
    case = Case(N0=n0, initial={"positions": x.tolist()}, dynamics="overdamped")
    ds = _simulate(case, Numerics(t_end=0.2, output_every=0.1))
    return _basic_checks("tail over 1000 L", ds, n0, started, f"shift by 5000 L changes u by {rel:.1e} (relative)",
                         rel < 1e-9)


def scene_long_run(full: bool) -> SceneResult:
    started = time.perf_counter()
    n0 = 300 if full else 30
    ds = _simulate(Case(N0=n0, beta=0.5, population="two_kinds"), Numerics(t_end=50.0, output_every=1.0))
    return _basic_checks("t*=50 long run", ds, n0, started, f"y_ave(50) = {float(ds['y'].values[-1].mean()):.1f}")


def scene_stokesian(label: str, n0_full: int, n0_small: int, phi: float, t_end: float, touching: bool = False,
                    **case) -> Callable[[bool], SceneResult]:
    """A dense droplet under Stokesian dynamics: overlaps stay ≤ 1% d̄, the state finite; ``touching``:
    half the particles start in touching pairs (gap 1e-6 d̄, inside the lubrication floor) and half of
    those overlapping by 0.5% d̄ — pushed apart, never deeper."""
    def run(full: bool) -> SceneResult:
        started = time.perf_counter()
        n0 = n0_full if full else n0_small
        eps = (phi / n0) ** (1 / 3)
        extra = {}
        if touching:
            rng = np.random.default_rng(11)
            n_pairs = n0 // 2
            centres = place_particles(np.full(n_pairs, 2.3), eps, rng)
            axis = rng.normal(size=(n_pairs, 3))
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            half = 0.5 * eps * (1.0 + 1e-6) * np.ones(n_pairs)
            half[: n_pairs // 2] = 0.5 * eps * (1.0 - 0.005)
            positions = np.concatenate([centres - half[:, None] * axis, centres + half[:, None] * axis])
            extra["initial"] = {"positions": positions.tolist()}
            n0 = 2 * n_pairs
        # the step at which the droplet moves at most 0.1 L at (6/5) N0 ε U, what `layer.check_resolved_contacts`
        # calls resolved: the full φ = 0.6 scene at the default dt moved 0.23 L per step, and reached 1.15% d̄
        # overlaps (0.31% at 0.11 L per step, 0.15% at 0.09); the small scenes keep the default
        dt = min(Numerics().dt, 0.1 / (1.2 * n0 * eps))
        ds = _simulate(Case(N0=n0, eps=eps, hydrodynamics="stokesian", **extra, **case),
                       Numerics(t_end=t_end, output_every=t_end / 2, dt=dt))
        gaps = ds["min_gap"].values
        note = f"min gap {gaps[0]:.2g} -> {gaps[-1]:.2g} d"
        ok = True
        if touching:
            ok = bool(gaps[-1] >= gaps[0] - 1e-9)
        return _basic_checks(label, ds, n0, started, note, ok, overlap_limit=0.01)

    return run


def scene_floor_impact(full: bool) -> SceneResult:
    """A droplet falling onto a floor at Re_d = 40 (the Stokes far field with the floor's image system; the
    dynamics St gives), at its default step: it lands, a layer forms on the floor, and no particle sinks more
    than 5% of d̄ into it."""
    started = time.perf_counter()
    n0, depth = (300, 2.0) if full else (60, 1.5)
    u_hr = 1.2 * n0 * 0.04
    t_end = depth / u_hr + 0.3  # the floor slows the landing: time to spread after the fall
    case = Case(N0=n0, Re_d=40.0, interaction="stokes", walls=[{"point": [0.0, -depth, 0.0], "normal": [0.0, 1.0, 0.0]}])
    ds = _simulate(case, Numerics(t_end=round(t_end, 3), output_every=round(t_end / 4, 4)))
    radius = 0.02 * ds.diameter.values[None, :]
    into = float(np.max(radius - (ds.y.values + depth))) / 0.04  # the deepest overlap with the floor, in d̄
    layer = int(np.sum(ds.y.values[-1] + depth - radius[0] < 0.1 * 0.04))
    ok = into < 0.05 and layer >= 5
    return _basic_checks(f"droplet hitting a floor (Re_d=40, {ds.attrs['dynamics']})", ds, n0, started,
                         f"{layer} particles on the floor at the end, deepest {max(into, 0.0):.2g} d into it", ok)


def scene_dense_corner(full: bool) -> SceneResult:
    """A dense droplet (φ = 0.3) falling into a corner — a floor and a side wall, two walls, so the surface method —
    under the thesis's own model (Oseen, slip convection, Re_d = 10), contacts on (``full``: N0 = 300, the dynamics
    St gives; else N0 = 40, overdamped): it lands in the corner, and no particle passes more than 5% of d̄ into
    either wall."""
    started = time.perf_counter()
    n0, depth, side = (300, 2.0, 1.0) if full else (40, 1.2, 0.8)
    eps = (0.3 / n0) ** (1.0 / 3.0)
    u_hr = 1.2 * n0 * eps
    t_end = depth / u_hr + 0.6  # the walls slow the landing: time to settle into the corner
    walls = [{"point": [0.0, -depth, 0.0], "normal": [0.0, 1.0, 0.0]},
             {"point": [-side, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}]
    case = Case(N0=n0, eps=eps, Re_d=10.0, walls=walls, dynamics="auto" if full else "overdamped")
    ds = _simulate(case, Numerics(t_end=round(t_end, 3), output_every=round(t_end / 4, 4)))
    radius = 0.5 * eps * ds.diameter.values[None, :]
    into_floor = float(np.max(radius - (ds.y.values + depth))) / eps
    into_side = float(np.max(radius - (ds.x.values + side))) / eps
    on_floor = int(np.sum(ds.y.values[-1] + depth - radius[0] < 0.1 * eps))
    ok = max(into_floor, into_side) < 0.05 and on_floor >= 5
    return _basic_checks(f"dense droplet into a corner (φ=0.3, Oseen slip, surface walls)", ds, n0, started,
                         f"{on_floor} particles on the floor at the end, deepest {max(into_floor, into_side, 0.0):.2g} d "
                         "into a wall", ok)


def scene_dense_inertial(hydrodynamics: str = "far_field"):
    """A dense cloud with micro-scale inertia (issue #44): Pignatel et al.'s micro cloud, inertial, with the
    particle-convected Oseenlets (``far_field``) or under Stokesian dynamics with the slip-convected Oseen part
    (``stokesian``). ``full``: configs/pignatel/pignatel_micro.yaml itself (seed 2 far-field, seed 0 SD) over its
    stated fall of 10 L at the Hadamard–Rybczynski speed, 201 steps; else 150 particles at its φ = 0.45,
    Re_p = 0.28, χ = 0.404 for 40 steps of 0.05 L at that speed; released from rest. Every fluid solve must
    converge — the full far-field scene's solve stalled at its 50th step before the inertial solve's velocity was
    reused (Anderson at 1.5e-4); the full SD scene stopped at its 45th with pairs 0.34 d̄ into each other before
    the added-mass term followed the far field (`StokesianPairSum.added_mass_velocity`) — the cloud must fall (at
    least 0.1 L: a dense cloud accelerating from rest falls far slower than that speed; measured far-field 0.39 L
    small, 1.2 L full), and no pair may overlap by 5% of d̄."""

    def scene(full: bool) -> SceneResult:
        from ..inputs.shipped import configs_dir
        from ..inputs.sweep import expand, load_sweep

        started = time.perf_counter()
        stokesian = hydrodynamics == "stokesian"
        model = {"dynamics": "inertial", "interaction": "oseen", "hydrodynamics": hydrodynamics,
                 "oseen_velocity": "slip" if stokesian else "particle"}
        dense = {} if stokesian else {"dense_far_field": True}
        seed = 0 if stokesian else 2
        if full:
            resolved = expand(load_sweep(configs_dir() / "pignatel" / "pignatel_micro.yaml"))[0]
            case = Case(**{**resolved.case.model_dump(exclude_unset=True, exclude={"dense_far_field"}), **model, **dense})
            numerics = resolved.numerics
            steps = round(numerics.t_end / numerics.dt)
        else:
            n0, steps = 150, 40
            eps = (600 / n0) ** (1.0 / 3.0) / 11.0  # φ = 600 (1/11)³ = 0.45, the micro cloud's
            dt = round(0.05 / (1.2 * n0 * eps), 6)
            case = Case(N0=n0, eps=eps, Re_d=1.2 * n0 * 0.28, chi=0.404, **model, **dense)
            numerics = Numerics(t_end=round(steps * dt, 6), output_every=round(steps * dt / 4, 6), dt=dt)
        ds = _simulate(case, numerics, seed=seed)
        residual = float(np.nanmax(ds["solver_residual"].values))
        fallen = -float(ds.y.values[-1].mean() - ds.y.values[0].mean())
        ok = residual <= 1e-8 and fallen > 0.1
        what = "Stokesian dynamics, slip Oseen part" if stokesian else "particle Oseenlets"
        return _basic_checks(f"dense inertial cloud (phi=0.45, {what}, Re_d={case.Re_d:.0f})", ds, case.N0,
                             started, f"fell {fallen:.2f} L in {steps} steps, worst solve residual {residual:.1e}", ok)

    return scene


def scene_sliding_on_a_wall(full: bool) -> SceneResult:
    """A square patch of particles resting 0.1 d̄ above a wall tilted 30° from the floor (gravity −y has a component
    along the plane), friction 0.3: they settle onto it and slide (and roll) down the slope — every particle's
    velocity along the plane points downhill — slower than a lone particle far from any wall would move along it
    (the wall's images hold the patch back; before the walled velocity reached the contact steps' fused
    velocity-and-spin call, the 100-particle patch slid 1.1-1.9x faster than that); none sinks in."""
    started = time.perf_counter()
    side = 10 if full else 4
    eps = 0.04
    tilt = math.radians(30.0)
    e = np.array([math.sin(tilt), math.cos(tilt), 0.0])  # the wall's normal, into the liquid
    downhill = np.array([math.cos(tilt), -math.sin(tilt), 0.0])
    across = np.array([0.0, 0.0, 1.0])
    grid = (np.arange(side) - 0.5 * (side - 1)) * 2.5 * eps
    foot = -1.0 * e  # the plane lies 1 L below the origin
    positions = [foot + (0.6 * eps) * e + a * downhill + b * across for a in grid for b in grid]
    case = Case(N0=side * side, eps=eps, interaction="stokes", contact={"friction": 0.3},
                initial={"positions": [list(map(float, q)) for q in positions]},
                walls=[{"point": foot.tolist(), "normal": e.tolist()}])
    ds = _simulate(case, Numerics(t_end=1.0, output_every=0.25))
    x = np.stack([ds.x.values, ds.y.values, ds.z.values], axis=-1)
    v = np.stack([ds.vx.values[-1], ds.vy.values[-1], ds.vz.values[-1]], axis=1)
    radius = 0.5 * eps * ds.diameter.values
    height = (x - foot) @ e
    into = float(np.max(radius[None, :] - height)) / eps
    along = (x[-1] - x[0]) @ downhill  # how far each particle went down the slope
    free = math.sin(tilt)  # a free particle's speed along the slope (U_n* = 1), without the wall's drag
    ok = bool(np.all(along > 0.0)) and float(along.max()) < free and into < 0.05
    return _basic_checks(f"particles sliding down a 30° wall (friction 0.3, {side * side})", ds, side * side, started,
                         f"slid {along.min() / eps:.2g}-{along.max() / eps:.2g} d downhill in t*=1 (free: "
                         f"{free / eps:.3g} d), deepest {max(into, 0.0):.2g} d", ok)


def scene_stokesian_floor(full: bool) -> SceneResult:
    """A dense droplet (φ = 0.5) under Stokesian dynamics falling onto a floor (its sphere–wall lubrication), the
    thesis's experimental Re_d = 0.69, contacts on (``full``: N0 = 156, set 1's droplet; else 40): it lands, comes
    nearly to rest (mean fall speed at the end under a tenth of the start's) and no particle passes more than 5% of
    d̄ into the floor."""
    started = time.perf_counter()
    n0, depth = (156, 1.5) if full else (40, 1.0)
    eps = (0.5 / n0) ** (1.0 / 3.0)
    case = Case(N0=n0, eps=eps, Re_d=0.69, chi=0.4, hydrodynamics="stokesian",
                walls=[{"point": [0.0, -depth, 0.0], "normal": [0.0, 1.0, 0.0]}])
    t_end = 1.5 if full else 1.0
    ds = _simulate(case, Numerics(t_end=t_end, output_every=t_end / 4))
    radius = 0.5 * eps * ds.diameter.values[None, :]
    into = float(np.max(radius - (ds.y.values + depth))) / eps
    fall = -ds.vy.values.mean(axis=1)
    ok = into < 0.05 and fall[-1] < 0.1 * fall[0]
    return _basic_checks("Stokesian dynamics onto a floor (φ=0.5)", ds, n0, started,
                         f"mean fall speed {fall[0]:.3g} → {fall[-1]:.3g}, deepest {max(into, 0.0):.2g} d into the floor", ok)


def scene_stokesian_corner(full: bool) -> SceneResult:
    """A dense droplet (φ = 0.5) under Stokesian dynamics falling into a corner — a floor and a side wall, so the
    surface method's reflection with each sphere's sphere–wall lubrication at its near wall
    (`wall_lubrication.SurfaceWallLubrication`) — at the thesis's experimental Re_d = 0.69, contacts on (``full``:
    N0 = 156, set 1's droplet; else 40): it lands, comes nearly to rest (mean fall speed at the end under a tenth
    of the start's) and no particle passes more than 5% of d̄ into either wall. Before the lubrication the small
    scene stopped at t* ≈ 0.22 with a sphere's centre in the floor."""
    started = time.perf_counter()
    n0, depth, side = (156, 1.5, 1.0) if full else (40, 0.8, 0.7)
    eps = (0.5 / n0) ** (1.0 / 3.0)
    walls = [{"point": [0.0, -depth, 0.0], "normal": [0.0, 1.0, 0.0]},
             {"point": [-side, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}]
    case = Case(N0=n0, eps=eps, Re_d=0.69, chi=0.4, hydrodynamics="stokesian", walls=walls)
    t_end = 1.5 if full else 1.0
    ds = _simulate(case, Numerics(t_end=t_end, output_every=t_end / 4, wall_spacing=0.2, wall_extent=4.0))
    radius = 0.5 * eps * ds.diameter.values[None, :]
    into_floor = float(np.max(radius - (ds.y.values + depth))) / eps
    into_side = float(np.max(radius - (ds.x.values + side))) / eps
    fall = -ds.vy.values.mean(axis=1)
    ok = max(into_floor, into_side) < 0.05 and fall[-1] < 0.1 * fall[0]
    return _basic_checks("Stokesian dynamics into a corner (φ=0.5, surface walls)", ds, n0, started,
                         f"mean fall speed {fall[0]:.3g} → {fall[-1]:.3g}, deepest {max(into_floor, into_side, 0.0):.2g} d "
                         "into a wall", ok)


SCENES = [
    StressScene("stiff_inertial", scene_stiff_inertial),
    StressScene("overlapping_pairs", scene_overlapping_pairs),
    StressScene("dense_0.1", scene_dense(0.1)),
    StressScene("dense_0.2", scene_dense(0.2)),
    StressScene("dense_0.3", scene_dense(0.3)),
    StressScene("re_d_360", scene_case("Re_d=360 (Re_p=1)", 300, 60, 0.5, Re_d=360.0)),
    StressScene("beta_0.95", scene_case("beta=0.95", 300, 60, 0.5, beta=0.95, population="two_kinds")),
    StressScene("alpha_0.69", scene_case("alpha=0.69", 300, 60, 0.5, alpha=0.69, population="two_kinds")),
    StressScene("sigma_0.5", scene_case("sigma=0.5, 5 bins", 300, 60, 0.5, sigma=0.5, bins=5)),
    StressScene("buoyant", scene_case("archimedes, buoyant light kind", 300, 60, 0.5, beta=0.8, chi=0.5,
                                      population="two_kinds", buoyancy="archimedes")),
    StressScene("n0_1", scene_tiny(1)),
    StressScene("n0_2", scene_tiny(2)),
    StressScene("long_tail", scene_long_tail),
    StressScene("long_run", scene_long_run),
    StressScene("stokesian_0.6", scene_stokesian("Stokesian dynamics, phi=0.6", 300, 80, 0.6, 0.05, Re_d=1.0)),
    # touching scenes at φ = 0.05: their pairs are placed as bodies of 2.3 d̄, which fill 2.3³/2 ≈ 6× the particles'
    # φ — at 0.2 that was 122%, and the full-size scenes (N0 = 200) stopped in the placement (the small ones jam less)
    StressScene("stokesian_touching", scene_stokesian("Stokesian dynamics, touching/overlapping pairs", 200, 40, 0.05,
                                                       0.05, touching=True, Re_d=1.0)),
    StressScene("stokesian_ratio_4", scene_stokesian("Stokesian dynamics, size ratio 4", 200, 60, 0.3, 0.05,
                                                      alpha=0.5145, population="two_kinds", Re_d=1.0)),
    StressScene("stokesian_inertial", scene_stokesian("Stokesian dynamics, inertial (St ~ 0.01)", 100, 30, 0.3, 0.02,
                                                       dynamics="inertial", Re_d=50.0)),
    StressScene("stokesian_fts_0.6", scene_stokesian("Stokesian dynamics with stresslets (FTS), phi=0.6", 300, 80, 0.6,
                                                      0.05, Re_d=1.0, stresslets=True)),
    StressScene("stokesian_fts_touching", scene_stokesian("Stokesian dynamics with stresslets, touching/overlapping pairs",
                                                           200, 40, 0.05, 0.05, touching=True, Re_d=1.0, stresslets=True)),
    # walls (issue #42): a dense droplet in a corner waits for several walls (images do not compose)
    StressScene("floor_impact", scene_floor_impact),
    StressScene("dense_inertial", scene_dense_inertial()),
    StressScene("dense_inertial_stokesian", scene_dense_inertial("stokesian")),
    StressScene("wall_sliding", scene_sliding_on_a_wall),
    StressScene("dense_corner", scene_dense_corner),
    StressScene("stokesian_floor", scene_stokesian_floor),
    StressScene("stokesian_corner", scene_stokesian_corner),
]


def run_scene(scene: StressScene, full: bool) -> SceneResult:
    try:
        return scene.run(full)
    except SegdropError as exc:
        return SceneResult(scene.name, False, note=f"stopped: {str(exc)[:80]}")


def stress_table(results: list[SceneResult]) -> str:
    lines = ["| scene | result | min gap / d | max overlap / d | solver iterations | wall s | note |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.scene} | {'passed' if r.passed else 'FAILED'} | {r.min_gap:.3g} | {r.max_overlap:.3g} | "
                     f"{r.solver_iterations} | {r.wall_time:.1f} | {r.note} |")
    return "\n".join(lines)
