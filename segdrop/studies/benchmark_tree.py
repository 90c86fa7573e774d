"""Treecode benchmarks (`segdrop bench tree`, `bench tree-ensemble`): the treecode's seconds and error
against the direct sum per field, cloud, σ, N and tree_tol, with fitted scaling slopes and the
crossover N; and a whole droplet run with the direct sum against the treecode (ensemble statistics in
units of the seed spread, bitwise run to run and across thread counts). They print numbers.
"""
from __future__ import annotations

import math
import statistics
import time

import numpy as np

from .benchmarks import THESIS_CASE, ensemble_difference, median_seconds
from ..io.provenance import machine_description
from ..inputs.schema import Case, Numerics
from ..model.scene import tree_cloud

TREE_KERNELS = {"oseen": 1, "stokes": 0, "oseen_particle": 2}  # kernels.tree.OSEEN_SLIP, STOKES, OSEEN_PARTICLE
def bench_tree(sizes=(10_000, 30_000, 100_000), tols=(1e-3, 1e-4, 1e-5, 1e-6), kernels_=("oseen",),
               clouds=("compact",), sigmas=(0.0,), targets: int = 2000, direct_max: int = 30_000,
               eps: float = 0.005, progress=None) -> list[dict]:
    """One record per (kernel, cloud, σ, N, tree_tol): treecode seconds per evaluation (median of 3
    below N = 10^5, one evaluation after an untimed one from 10^5 on; kernels compiled beforehand), the direct sum's seconds (measured up to ``direct_max``, above it
    extrapolated from the timed exact sum at the check targets: marked ``direct_measured``), the
    relative RMS error against the direct sum at ``targets`` random particles, and the tree's size."""
    from ..kernels import tree

    records = []
    warmed = set()
    for kernel_name in kernels_:
        kernel = TREE_KERNELS[kernel_name]
        for cloud in clouds:
            for sigma in sigmas:
                for n in sizes:
                    x, radius, slip, convection, nu = tree_cloud(n, eps, cloud, sigma)
                    check = np.random.default_rng(1).choice(n, size=min(n, targets), replace=False)
                    start = time.perf_counter()
                    exact = tree.exact_velocity_at(check, x, radius, slip, convection, nu, kernel)
                    exact_seconds = time.perf_counter() - start
                    if n <= direct_max:
                        direct = _direct_sum(kernel, radius, nu)
                        direct(x, slip, convection)
                        direct_seconds = median_seconds(lambda: direct(x, slip, convection), 2 if n > 10_000 else 5)
                        measured = True
                    else:
                        direct_seconds = exact_seconds * n / len(check)
                        measured = False
                    for tol in tols:
                        code = tree.Treecode.for_tolerance(radius, nu, kernel, tol)
                        if kernel not in warmed:  # compile once (cached code loads in the first call)
                            tree.Treecode.for_tolerance(radius[:2000], nu, kernel, tol).velocity(
                                x[:2000], slip[:2000], convection[:2000])
                            warmed.add(kernel)
                        repeats = 3 if n < 100_000 else 1
                        if n >= 100_000:
                            # one untimed call first: the first evaluation at a new size also pays the
                            # operating system's first touch of its fresh arrays (measured +0.3 s at
                            # 10^5), which a run pays once, not per evaluation
                            code.velocity(x, slip, convection)
                        times = []
                        for _ in range(repeats):
                            start = time.perf_counter()
                            u = code.velocity(x, slip, convection)
                            times.append(time.perf_counter() - start)
                        seconds = statistics.median(times)
                        err = float(np.sqrt(np.sum((u[check] - exact) ** 2) / np.sum(exact**2)))
                        record = {"kernel": kernel_name, "n": n, "tree_tol": tol, "seconds": seconds,
                                  "direct_seconds": direct_seconds, "rms_rel_err": err, "cloud": cloud, "sigma": sigma,
                                  "eps": eps, "nu": nu, "direct_measured": measured, "targets": int(len(check)),
                                  "theta": code.theta, "degree": code.degree, **code.stats}
                        records.append(record)
                        if progress is not None:
                            progress(record)
    return records


def _direct_sum(kernel: int, radius: np.ndarray, nu: float):
    """The production direct sum for one field as a function (x, slip, convection) → u."""
    from ..model.far_field import DirectSummation, Hydrodynamics

    direct = DirectSummation(Hydrodynamics(radius=radius, nu=nu, oseen=kernel != 0,
                                           convection="particle" if kernel == 2 else "slip"))
    return lambda x, slip, convection: direct.velocity(kernel, x, slip, convection, None)


def tree_fit(records: list[dict], lo: int = 10_000, hi: int = 1_000_000) -> dict:
    """Fitted log–log slope of tree seconds against N in [lo, hi] per (kernel, cloud, σ, tree_tol),
    and the crossover N where the tree beats direct (the smallest measured N with seconds < direct)."""
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault((r["kernel"], r["cloud"], r["sigma"], r["tree_tol"]), []).append(r)
    out = []
    for key, rows in groups.items():
        rows = sorted(rows, key=lambda r: r["n"])
        span = [r for r in rows if lo <= r["n"] <= hi]
        slope = (float(np.polyfit(np.log([r["n"] for r in span]), np.log([r["seconds"] for r in span]), 1)[0])
                 if len(span) > 1 else math.nan)
        faster = [r["n"] for r in rows if r["seconds"] < r["direct_seconds"]]
        out.append({"kernel": key[0], "cloud": key[1], "sigma": key[2], "tree_tol": key[3], "slope": slope,
                    "crossover_n": faster[0] if faster else None})
    return {"fits": out}


def tree_table(records: list[dict]) -> str:
    lines = ["| field | cloud | σ | N | tree_tol | θ, degree | tree s | direct s | speed-up | RMS rel. error | proxies |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        direct = f"{r['direct_seconds']:.3g}" + ("" if r["direct_measured"] else " (extrap.)")
        lines.append(f"| {r['kernel']} | {r['cloud']} | {r['sigma']:g} | {r['n']} | {r['tree_tol']:g} | "
                     f"{r['theta']:g}, {r['degree']} | {r['seconds']:.3g} | {direct} | "
                     f"{r['direct_seconds'] / r['seconds']:.1f}x | {r['rms_rel_err']:.2e} | {r['proxies']} |")
    fits = tree_fit(records)["fits"]
    for f in fits:
        if not math.isnan(f["slope"]):
            lines.append(f"\n{f['kernel']}, {f['cloud']}, σ = {f['sigma']:g}, tree_tol {f['tree_tol']:g}: fitted slope "
                         f"{f['slope']:.2f}; tree faster than direct from N = {f['crossover_n']}")
    return "\n".join(lines)


def bench_tree_ensemble(n0: int = 3000, seeds: int = 4, t_end: float = 0.5, tree_tol: float = 1e-5,
                        progress=None) -> dict:
    """The thesis-parameter droplet (Re_d = 10, β = 0.5) at N0 with the thesis case's volume fraction
    (ε = 0.04 (300/N0)^(1/3)) and its resolution of L/U_d (`params.resolving_dt`), run with the
    direct sum and with the treecode for every seed: the ensemble statistics (P, y_rms, G_light) of the
    tree runs against the direct runs in units of the direct runs' seed-to-seed spread (noise floor
    sqrt(2/seeds)), wall and pair-sum seconds, the largest sampled tree error; and whether seed 0 with
    the tree is bitwise identical run to run and with 1 thread instead of all."""
    import numba

    from ..analysis.observables import reduce
    from ..kernels._jit import numba_threads
    from ..inputs.dimensionless import resolving_dt
    from ..run.runner import simulate

    eps = 0.04 * (300 / n0) ** (1 / 3)
    dt = resolving_dt(n0, eps)
    case = Case(**{**THESIS_CASE, "N0": n0, "eps": eps})
    runs = {}
    for method in ("direct", "tree"):
        numerics = Numerics(t_end=t_end, output_every=min(0.05, t_end), dt=dt, pair_sum=method, tree_tol=tree_tol)
        runs[method] = []
        for seed in range(seeds):
            start = time.perf_counter()
            ds = simulate(case, seed, numerics)
            runs[method].append((ds, time.perf_counter() - start))
            if progress is not None:
                progress(f"{method} seed {seed}: {runs[method][-1][1]:.1f} s")
    tree_numerics = Numerics(t_end=t_end, output_every=min(0.05, t_end), dt=dt, pair_sum="tree", tree_tol=tree_tol)
    threads = numba.get_num_threads()  # of the other runs (reported)
    with numba_threads(1):
        single = simulate(case, 0, tree_numerics)
    again = simulate(case, 0, tree_numerics)
    first = runs["tree"][0][0]

    def same(a, b):
        return all(np.array_equal(a[k].values, b[k].values) for k in ("x", "y", "z", "vx", "vy", "vz"))

    errors = ensemble_difference([reduce(ds) for ds, _ in runs["direct"]], [reduce(ds) for ds, _ in runs["tree"]])
    summary = {method: {"wall_s": statistics.median(w for _, w in rows),
                        "pair_sum_s": statistics.median(float(ds.attrs["pair_sum_time"]) for ds, _ in rows),
                        "kernel_evaluations": statistics.median(int(ds["kernel_evaluations"].values[-1])
                                                                for ds, _ in rows)}
               for method, rows in runs.items()}
    return {"n0": n0, "eps": eps, "dt": dt, "t_end": t_end, "seeds": seeds, "tree_tol": tree_tol,
            "noise_floor_rms": math.sqrt(2.0 / seeds), "tree_vs_direct_over_spread": errors, **summary,
            "max_tree_error": max(float(ds["tree_error"].max()) for ds, _ in runs["tree"]),
            "bitwise_run_to_run": same(first, again), "bitwise_1_thread_vs_all": same(first, single),
            "threads": threads, "machine": machine_description()}
