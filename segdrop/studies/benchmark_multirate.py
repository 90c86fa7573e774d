"""The multi-rate far field's own error, open loop (`segdrop bench multirate`, issue #45): a single-rate
trajectory replayed through `model.multirate.MultiRatePairSum`, each carried velocity against the full sum at the
same positions. It separates the extrapolation's error from what the integrator makes of it (closed loop:
`benchmarks.bench_integrators`' multi-rate rows; docs/performance.md, "Multi-rate far field")."""
from __future__ import annotations

import time

import numpy as np

from ..inputs.schema import Case, Numerics
from ..io.provenance import machine_description

__all__ = ["bench_multirate", "multirate_table"]

MULTIRATE_NEAR = (3.0, 10.0, 20.0)  # near cut-offs (largest diameters) of `bench_multirate`
MULTIRATE_ORDERS = (1, 2, 3)  # the far part's extrapolation: a polynomial through order + 1 refreshes
MULTIRATE_EVERY = (2, 4, 8)


def bench_multirate(n0: int = 3000, t_end: float = 0.4, dt: float = 0.005, seed: int = 0,
                    near=MULTIRATE_NEAR, orders=MULTIRATE_ORDERS, every=MULTIRATE_EVERY) -> dict:
    """The multi-rate far field's own error, open loop: one single-rate trajectory (rk4 at dt, `bench_integrators`'
    contact-free droplet at N0, a frame every step) is replayed through `MultiRatePairSum` for each near cut-off,
    extrapolation order and interval, and each step's carried velocity is compared with the full sum at the same
    positions. Error: RMS over particles of the difference over the RMS of the velocity relative to the droplet's
    mean (what moves the particles within the droplet); mean and max over the steps after the first refreshes."""
    from ..inputs.sweep import ResolvedCase
    from ..model.far_field import PairSum, gravity_slip
    from ..model.multirate import MultiRatePairSum
    from ..model.scene import build_scene
    from ..run.runner import simulate

    case = Case(N0=n0, eps=12.0 / n0, Re_d=10.0, contact={"enabled": False})
    numerics = Numerics(t_end=t_end, output_every=dt, dt=dt, integrator="rk4")
    started = time.perf_counter()
    ds = simulate(case, seed, numerics)
    scene = build_scene(ResolvedCase(case=case, numerics=numerics, swept=()), seed)
    x = np.stack([ds.x.values, ds.y.values, ds.z.values], -1)
    times = ds.time.values
    full_sum = PairSum(scene.hydrodynamics)
    slip = gravity_slip(scene.population.settling_speed)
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
