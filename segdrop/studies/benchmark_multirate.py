"""The multi-rate far field's own error, open loop (`segdrop bench multirate`, issue #45): a single-rate
trajectory replayed through `model.multirate.MultiRatePairSum`, each carried velocity against the full sum at the
same positions. It separates the extrapolation's error from what the integrator makes of it (closed loop:
`benchmarks.bench_integrators`' multi-rate rows; docs/performance.md, "Multi-rate far field")."""
from __future__ import annotations

import time

import numpy as np

from ..inputs.schema import Case, Numerics
from ..io.provenance import machine_description

__all__ = ["bench_droplet_frame", "bench_multirate", "droplet_frame_table", "multirate_table"]

MULTIRATE_NEAR = (3.0, 10.0, 20.0)  # near cut-offs (largest diameters) of `bench_multirate`
MULTIRATE_ORDERS = (1, 2, 3)  # the far part's extrapolation: a polynomial through order + 1 refreshes
MULTIRATE_EVERY = (2, 4, 8)


def _replayed_trajectory(n0: int, t_end: float, dt: float, seed: int):
    """The replays' trajectory: `bench_integrators`' contact-free droplet at N0, rk4 at dt, a frame every step →
    (case, scene, positions (T, N, 3), times (T,), gravity slips (N, 3))."""
    from ..inputs.sweep import ResolvedCase
    from ..model.far_field import gravity_slip
    from ..model.scene import build_scene
    from ..run.runner import simulate

    case = Case(N0=n0, eps=12.0 / n0, Re_d=10.0, contact={"enabled": False})
    numerics = Numerics(t_end=t_end, output_every=dt, dt=dt, integrator="rk4")
    ds = simulate(case, seed, numerics)
    scene = build_scene(ResolvedCase(case=case, numerics=numerics, swept=()), seed)
    x = np.stack([ds.x.values, ds.y.values, ds.z.values], -1)
    return case, scene, x, ds.time.values, gravity_slip(scene.population.settling_speed)


def bench_multirate(n0: int = 3000, t_end: float = 0.4, dt: float = 0.005, seed: int = 0,
                    near=MULTIRATE_NEAR, orders=MULTIRATE_ORDERS, every=MULTIRATE_EVERY) -> dict:
    """The multi-rate far field's own error, open loop: one single-rate trajectory (rk4 at dt, `bench_integrators`'
    contact-free droplet at N0, a frame every step) is replayed through `MultiRatePairSum` for each near cut-off,
    extrapolation order and interval, and each step's carried velocity is compared with the full sum at the same
    positions. Error: RMS over particles of the difference over the RMS of the velocity relative to the droplet's
    mean (what moves the particles within the droplet); mean and max over the steps after the first refreshes."""
    from ..model.far_field import PairSum
    from ..model.multirate import MultiRatePairSum

    started = time.perf_counter()
    case, scene, x, times, slip = _replayed_trajectory(n0, t_end, dt, seed)
    full_sum = PairSum(scene.hydrodynamics)
    exact = np.array([full_sum(x[n], slip) for n in range(len(times))])
    scale = float(np.sqrt(np.mean((exact - exact.mean(axis=1, keepdims=True)) ** 2)))
    rows = []
    for cut in near:
        for order in orders:
            for k in every:
                layer = MultiRatePairSum(full_sum, k, dt, near=cut, order=order)
                errors = []
                for n, t in enumerate(times):
                    layer.clock.t = t
                    u = layer(x[n], slip)
                    if n > k * (order + 1):  # after the refreshes the extrapolation is built from
                        errors.append(float(np.sqrt(np.mean((u - exact[n]) ** 2))) / scale)
                rows.append({"near": cut, "order": order, "every": k, "mean_error": float(np.mean(errors)),
                             "max_error": float(np.max(errors))})
    return {"n0": n0, "eps": case.eps, "dt": dt, "t_end": t_end, "seed": seed, "relative_velocity_rms": scale,
            "fall_speed": float(-exact[..., 1].mean()), "seconds": time.perf_counter() - started, "rows": rows}


def multirate_table(result: dict) -> str:
    lines = [f"N0={result['n0']}, eps={result['eps']:.3g}, Re_d=10, one kind, contacts off, rk4 dt={result['dt']:g} to "
             f"t*={result['t_end']:g}, seed {result['seed']}; the droplet falls at {result['fall_speed']:.3g} U, its "
             f"particles move at {result['relative_velocity_rms']:.3g} U RMS relative to it. {machine_description()}; "
             f"{result['seconds']:.0f} s", "",
             "| near cut-off (largest d) | extrapolation order | far_field_every | error / relative velocity, mean | max |",
             "|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['near']:g} | {r['order']} | {r['every']} | {r['mean_error']:.2e} | {r['max_error']:.2e} |")
    return "\n".join(lines)


FRAME_NEAR = (4.0, 20.0, 60.0)  # near cut-offs (largest diameters) of `bench_droplet_frame`
FRAME_EVERY = (2, 4, 8, 16)


def bench_droplet_frame(n0: int = 3000, t_end: float = 0.4, dt: float = 0.005, seed: int = 0,
                        near=FRAME_NEAR, every=FRAME_EVERY) -> dict:
    """Is the far part slow in the droplet's frame, if not at a particle? The trajectory of `bench_multirate` (rk4,
    a frame a step, one kind: equal slips) is cut into intervals of k steps, and the full sum at each interval's end
    is predicted from its start n by: the far part held (the near pairs' terms, within the cut-off and switched off
    over one more diameter as `kernels.near_change`, always exact); the far part extrapolated linearly in time
    (`MultiRatePairSum`'s order 1); the far part of the sources as they stood at n evaluated exactly at the targets'
    new positions less the droplet's mean displacement — the best any spatial expansion of the far part (gradients,
    the treecode's Taylor terms) could do, as the droplet's flow were steady in its frame; and that plus the change of
    the far part at a fixed point of the droplet's frame over the previous interval (its drift). Error: RMS over the
    particles over the RMS velocity relative to the droplet, mean over the intervals. Slip-convected Oseenlets;
    NumPy for the near terms (`kernels.reference`, O(N · neighbours))."""
    from ..kernels.direct import PairSumWorkspace
    from ..kernels.fields import OSEEN_SLIP
    from ..kernels.neighbours import neighbour_pairs
    from ..kernels.reference import oseen_sphere_velocity
    from ..model.far_field import PairSum

    started = time.perf_counter()
    case, scene, x, _, slip = _replayed_trajectory(n0, t_end, dt, seed)
    hydro = scene.hydrodynamics
    if not np.allclose(slip, slip[0]):
        raise ValueError("bench_droplet_frame: one kind only (equal slips)")
    a, s0, nu = float(hydro.radius[0]), slip[0], hydro.nu
    exact = np.array([PairSum(hydro)(x[n], slip) for n in range(len(x))])
    scale = float(np.sqrt(np.mean((exact - exact.mean(axis=1, keepdims=True)) ** 2)))
    workspace = PairSumWorkspace(hydro.radius, nu, OSEEN_SLIP)

    def frozen(points, n):  # the sources of frame n at points (N, 3), each point without its own source
        return workspace.field_velocity(points, x[n], slip) - oseen_sphere_velocity(points - x[n], a, s0, nu)

    def near_terms(targets, sources, pairs):  # Σ_j w u^(j)(target_i − source_j) over the near pairs (both ways)
        i, j, w = pairs
        out = np.zeros_like(targets)
        np.add.at(out, i, w[:, None] * oseen_sphere_velocity(targets[i] - sources[j], a, s0, nu))
        return out

    def rms(e):
        return float(np.sqrt(np.mean(e ** 2))) / scale

    rows = []
    for cut in near:
        for k in every:
            errors = {"held": [], "linear": [], "frozen": [], "frozen_drift": []}
            for n in range(2 * k, len(x) - k, max(1, 32 // k)):
                now = x[n + k]
                listed = neighbour_pairs(now, hydro.radius, (cut - 2.0) * 2.0 * a)
                i, j = np.concatenate([listed[:, 0], listed[:, 1]]), np.concatenate([listed[:, 1], listed[:, 0]])
                sigma = np.clip((np.linalg.norm(now[i] - now[j], axis=1) - (cut - 1.0) * 2.0 * a) / (2.0 * a), 0.0, 1.0)
                pairs = (i, j, 1.0 - 3.0 * sigma ** 2 + 2.0 * sigma ** 3)
                near_now = near_terms(now, now, pairs)
                far_n = exact[n] - near_terms(x[n], x[n], pairs)
                far_before = exact[n - k] - near_terms(x[n - k], x[n - k], pairs)
                target = exact[n + k]
                errors["held"].append(rms(far_n + near_now - target))
                errors["linear"].append(rms(2.0 * far_n - far_before + near_now - target))
                moved = now - (now.mean(axis=0) - x[n].mean(axis=0))
                far_moved = frozen(moved, n) - near_terms(moved, x[n], pairs)
                errors["frozen"].append(rms(far_moved + near_now - target))
                fixed_point = x[n] - (x[n].mean(axis=0) - x[n - k].mean(axis=0))
                drift = far_n - (frozen(fixed_point, n - k) - near_terms(fixed_point, x[n - k], pairs))
                errors["frozen_drift"].append(rms(far_moved + drift + near_now - target))
            if errors["held"]:  # an interval fits in the trajectory
                rows.append({"near": cut, "every": k, **{name: float(np.mean(v)) for name, v in errors.items()}})
    return {"n0": n0, "eps": case.eps, "dt": dt, "t_end": t_end, "seed": seed, "relative_velocity_rms": scale,
            "seconds": time.perf_counter() - started, "rows": rows}


def droplet_frame_table(result: dict) -> str:
    lines = [f"N0={result['n0']}, eps={result['eps']:.3g}, Re_d=10, one kind, contacts off, rk4 dt={result['dt']:g} to "
             f"t*={result['t_end']:g}, seed {result['seed']}; error at an interval's end over the particles' RMS velocity "
             f"relative to the droplet ({result['relative_velocity_rms']:.3g} U). {machine_description()}; "
             f"{result['seconds']:.0f} s", "",
             "| near cut-off (largest d) | k (steps) | far part held | linear in time | sources held, targets moved "
             "| same + its drift |", "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['near']:g} | {r['every']} | {r['held']:.2e} | {r['linear']:.2e} | {r['frozen']:.2e} "
                     f"| {r['frozen_drift']:.2e} |")
    return "\n".join(lines)
