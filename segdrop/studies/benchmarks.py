"""Benchmarks (not tests): kernel throughput, run time against error, scaling. They print numbers.

* ``kernel``: pair interactions per second of the Oseen and Stokes pair sums (segdrop Numba, a
  vectorised NumPy implementation of the same formulas, PyStokes's RPY ``mobilityTT`` if
  installed), median of repeats after JIT warm-up, with the relative difference from NumPy, beside
  the arithmetic limit of this CPU (flops per pair × peak FMA rate, see `arithmetic_limit`).
* ``accuracy``: the thesis case (N0 = 300, Re_d = 10, β = 0.5, t* = 10) — a tight reference and a
  ladder of cheaper settings, each with wall time and errors.
* ``scaling``: time per kernel evaluation and per unit t* against N, with the fitted log–log slope.
"""
from __future__ import annotations

import functools
import json
import math
import os
import statistics
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..io.provenance import cpu_info, machine_description
from ..inputs.schema import Case, Numerics
from ..kernels.direct import PairSumWorkspace, velocity_and_vorticity_kernel
from ..kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP, STOKES
from ..kernels.special import EXP_FULL

# flops per pair, counted from `kernels.fields.pair_field`'s slip velocity (+ 3 accumulations); sqrt and
# the division are counted once each although they occupy the divider for longer; the particle-convected
# field adds the degree-18 series of dh/dX and the wake-tensor terms
FLOPS_PER_PAIR = {"oseen": 100, "oseen-compact": 80, "stokes": 36, "particle": 165}
# ``oseen-compact``: the same cloud at ν* = 60 (the 10^5 droplet's ν*): every pair's Oseen exponent below
# EXP_SHORT_MAX, so the production sum takes the short exponential (`kernels.direct.exp_range_of`)
COMPACT_NU = 60.0


def arithmetic_limit(kernel: str, threads: int) -> tuple[float, str]:
    """Peak pairs/s = threads × GHz × DP flops/cycle / flops per pair, and how it was derived."""
    info = cpu_info()
    ghz = info.get("mhz", 2500.0) / 1000.0
    flags = info.get("flags", [])
    # two FMA pipes; AVX-512 on Zen 4 runs as 2 x 256-bit, so 4 lanes x 2 flops x 2 pipes either way
    flops_per_cycle = 16 if ("fma" in flags or "avx512f" in flags) else 8
    peak = threads * ghz * 1e9 * flops_per_cycle
    how = (f"{threads} core(s) x {ghz:.2f} GHz x {flops_per_cycle} DP flop/cycle = {peak / 1e9:.0f} GFLOP/s, "
           f"/ {FLOPS_PER_PAIR[kernel]} flop/pair")
    return peak / FLOPS_PER_PAIR[kernel], how


def numpy_pair_sum(x: np.ndarray, radius: np.ndarray, slip: np.ndarray, nu: float, oseen: bool,
                   block: int = 256) -> np.ndarray:
    """Vectorised NumPy version of the same formulas (blocks of targets; self excluded). (N, 3)."""
    n = x.shape[0]
    speed = np.linalg.norm(slip, axis=1)
    out = np.empty_like(x)
    for start in range(0, n, block):
        stop = min(n, start + block)
        r = x[start:stop, None, :] - x[None, :, :]
        r2 = np.maximum(np.einsum("ijk,ijk->ij", r, r), 1e-200)
        inv_r = 1.0 / np.sqrt(r2)
        h = r * inv_r[..., None]
        inv_re = np.minimum(inv_r, 1.0 / radius[None, :])
        q = radius[None, :] * inv_re
        rs = np.einsum("ijk,jk->ij", h, slip)
        if oseen:
            r_eval = np.maximum(r2 * inv_r, radius[None, :])
            y = np.clip((speed[None, :] + rs) * r_eval / (2 * nu), 0.0, None)
            e = np.exp(-y)
            one_minus = -np.expm1(-y)
            u_r = -0.5 * q**3 * rs - 0.75 * q * (speed[None, :] - rs) * e + 1.5 * nu * q * inv_re * one_minus
            big_a = q * (0.25 * q * q + 0.75 * e)
            radial = u_r - big_a * rs
        else:
            radial = 0.75 * q * (1 - q * q) * rs
            big_a = q * (0.75 + 0.25 * q * q)
        pair = radial[..., None] * h + big_a[..., None] * slip[None, :, :]
        idx = np.arange(start, stop)
        pair[idx - start, idx] = 0.0
        out[start:stop] = pair.sum(axis=1)
    return out


@dataclass
class KernelRecord:
    kernel: str
    impl: str
    n: int
    threads: int
    pairs_per_s: float
    rel_err: float | None
    seconds: float


def median_seconds(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def bench_kernel(sizes=(300, 3000, 10000), threads=(1, 2), budget: float = 0.5) -> list[KernelRecord]:
    import numba

    rng = np.random.default_rng(0)
    records: list[KernelRecord] = []
    max_threads = numba.config.NUMBA_NUM_THREADS
    try:
        import pystokes  # noqa: F401  (optional peer; never a dependency)
        have_pystokes = True
    except ImportError:
        have_pystokes = False
    previous = numba.get_num_threads()
    for n in sizes:
        x = rng.uniform(-0.5, 0.5, (n, 3))
        radius = np.full(n, 0.02)
        slip = rng.normal(size=(n, 3))
        nu = 1.44
        pairs = n * (n - 1)
        for kernel in ("oseen", "oseen-compact", "stokes", "particle"):
            use_oseen = kernel.startswith("oseen")
            kernel_nu = COMPACT_NU if kernel == "oseen-compact" else nu
            reference_block = min(n, 512)
            if kernel == "particle":  # Oseen tensor convected by the particle velocity (here 10 × a slip)
                from ..kernels import reference as numpy_reference

                convected = PairSumWorkspace(radius, nu, OSEEN_PARTICLE)
                convection = 10.0 * rng.normal(size=(n, 3))
                convected.load(x, slip, convection)
                implementations = {"segdrop": (convected, functools.partial(
                    velocity_and_vorticity_kernel(OSEEN_PARTICLE, "float64", EXP_FULL), convected.sources, nu,
                    np.arange(n), 0, convected.out, np.empty((3, 0))))}
                ref = (numpy_reference.convected_induced_velocity(x, radius, slip, convection, nu)[:reference_block]
                       if n <= 3000 else None)
            else:
                ref = numpy_pair_sum(x, radius, slip, kernel_nu, use_oseen)[:reference_block] if n <= 3000 else None
                # the production path (the exponent range follows the cloud), in double and mixed precision
                implementations = {impl: (ws, functools.partial(ws.velocity, x, slip)) for impl, ws in (
                    ("segdrop", PairSumWorkspace(radius, kernel_nu, OSEEN_SLIP if use_oseen else STOKES)),
                    ("segdrop-mixed", PairSumWorkspace(radius, kernel_nu, OSEEN_SLIP if use_oseen else STOKES,
                                                       "float32")))}
            for impl, (ws, run) in implementations.items():
                run()
                for t in threads:
                    if t > max_threads:
                        continue
                    numba.set_num_threads(t)
                    run()
                    single = median_seconds(run, 1)
                    repeats = max(3, min(50, int(budget / max(single, 1e-6))))
                    seconds = median_seconds(run, repeats)
                    err = None
                    if ref is not None:
                        got = ws.out.T[:reference_block]
                        err = float(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))
                    records.append(KernelRecord(kernel, impl, n, t, pairs / seconds, err, seconds))
                numba.set_num_threads(previous)
            if n <= 3000 and kernel in ("oseen", "stokes"):
                seconds = median_seconds(lambda: numpy_pair_sum(x, radius, slip, nu, use_oseen), 3 if n <= 300 else 1)
                records.append(KernelRecord(kernel, "numpy", n, 1, pairs / seconds, 0.0, seconds))
            if have_pystokes and kernel == "stokes":
                records.extend(_pystokes_record(x, radius, n))
    return records


def _pystokes_record(x, radius, n):
    import pystokes

    rbm = pystokes.unbounded.Rbm(radius=float(radius[0]), particles=n, viscosity=1.0)
    forces = np.random.default_rng(1).normal(size=3 * n)
    velocity = np.zeros(3 * n)
    positions = np.ascontiguousarray(x.T).ravel()
    rbm.mobilityTT(velocity, positions, forces)
    seconds = median_seconds(lambda: rbm.mobilityTT(velocity, positions, forces), 3)
    # PyStokes's OpenMP loop runs on every thread OpenMP gives it
    threads = int(os.environ.get("OMP_NUM_THREADS", "0") or 0) or (os.cpu_count() or 1)
    return [KernelRecord("stokes", "pystokes", n, threads, n * (n - 1) / seconds, None, seconds)]


def record_limit(r: KernelRecord) -> float:
    """The arithmetic limit (pairs/s) of a record's kernel on its threads; twice for float32 terms."""
    limit, _ = arithmetic_limit(r.kernel, r.threads)
    return 2.0 * limit if r.impl.endswith("-mixed") else limit


def pystokes_ratio(r: KernelRecord, records: list[KernelRecord]) -> float | None:
    """The record's pair rate over PyStokes's RPY sum at the same N and thread count in the same run
    (None without PyStokes): RPY is the Stokes kernel's formula, the simplest pair a code can sum."""
    for other in records:
        if other.impl == "pystokes" and other.n == r.n and other.threads == r.threads:
            return r.pairs_per_s / other.pairs_per_s
    return None


def kernel_table(records: list[KernelRecord]) -> str:
    lines = ["| kernel | impl | N | threads | M pairs/s | rel. diff. vs NumPy | peak limit M pairs/s | % of limit "
             "| × PyStokes RPY |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        limit = record_limit(r)
        err = "–" if r.rel_err is None else f"{r.rel_err:.1e}"
        ratio = pystokes_ratio(r, records)
        ratio_text = "–" if ratio is None or r.impl == "pystokes" else f"{ratio:.2f}"
        lines.append(f"| {r.kernel} | {r.impl} | {r.n} | {r.threads} | {r.pairs_per_s / 1e6:.0f} | {err} | "
                     f"{limit / 1e6:.0f} | {100 * r.pairs_per_s / limit:.0f}% | {ratio_text} |")
    for kernel in ("oseen", "oseen-compact", "stokes", "particle"):
        _, how = arithmetic_limit(kernel, 2)
        lines.append(f"\n{kernel} limit: {how}")
    lines.append("\nsegdrop-mixed (numerics.precision: mixed): float32 pair terms, so its limit counts twice the "
                 "flops per cycle")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------- accuracy


THESIS_CASE = dict(N0=300, Re_d=10.0, beta=0.5, population="two_kinds")


def ladder() -> list[tuple[str, dict, dict]]:
    """(label, case overrides, numerics overrides) from cheapest to the defaults and beyond."""
    return [
        ("rk4 dt=0.005 (default)", {}, {}),
        ("rk4 dt=0.01", {}, {"dt": 0.01}),
        ("rk4 dt=0.02", {}, {"dt": 0.02}),
        ("heun dt=0.005", {}, {"integrator": "heun"}),
        ("dp45 tol=1e-5", {}, {"integrator": "dp45", "tol": 1e-5}),
        ("stokes interaction", {"interaction": "stokes"}, {}),
        ("no friction (no rotation)", {"contact": {"friction": 0.0}}, {}),
        ("contacts off", {"contact": {"enabled": False}}, {}),
        ("elasticity x10", {"contact": {"elasticity": 1e6}}, {}),
        ("inertial dt=0.005", {"dynamics": "inertial"}, {}),
        ("contacts explicit (previous default)", {"contact": {"integrator": "explicit"}}, {}),
        ("contact steps ab2 dt=0.005", {}, {"contact_steps": "ab2"}),
        ("contact steps ab2 dt=0.0025", {}, {"contact_steps": "ab2", "dt": 0.0025}),
        ("precision mixed", {}, {"precision": "mixed"}),
        ("contact steps ab2, precision mixed", {}, {"contact_steps": "ab2", "precision": "mixed"}),
        ("particle-convected Oseenlets", {"oseen_velocity": "particle"}, {}),
    ]


# (integrator, dt / dt_default, pair_sum): the last row puts the treecode's own error (configs/droplet_1e5.yaml's
# tree_tol 1e-3) beside the time step's
INTEGRATOR_SETTINGS = (("rk4", 1.0, "direct"), ("heun", 1.0, "direct"), ("ab2", 1.0, "direct"), ("ab2", 0.5, "direct"),
                       ("ab3", 1.0, "direct"), ("ab3", 2.0, "direct"), ("heun", 1.0, "tree"),
                       # the multi-rate far field (numerics.far_field_every), against the single-rate rows above
                       ("rk4", 1.0, "direct", 2), ("rk4", 1.0, "direct", 4), ("rk4", 1.0, "direct", "auto"),
                       ("rk4", 2.0, "direct"), ("rk4", 4.0, "direct"), ("ab3", 1.0, "direct", 2))


def bench_integrators(n0: int = 3000, t_end: float = 1.0, seeds: int = 2, dt: float = 0.005) -> dict:
    """The contact-free integrators on `configs/droplet_1e5.yaml`'s droplet family at N0 (one kind, Re_d =
    10, ε = 12/N0 so that U_d,HR = 14.4 U as in the thesis case; contacts off — the 10^5 droplet takes no
    contact step — so that every step is the integrator's): per INTEGRATOR_SETTINGS row, the RMS position
    error at t_end against rk4 at dt/4 with direct sums, in d̄ and in L (median over seeds), pair sums and
    wall (median)."""
    from ..run.runner import simulate

    case = Case(N0=n0, eps=12.0 / n0, Re_d=10.0, contact={"enabled": False})

    def run(integrator, step, seed, pair_sum="direct", every=1):
        started = time.perf_counter()
        ds = simulate(case, seed, Numerics(t_end=t_end, output_every=t_end, dt=step, integrator=integrator,
                                           pair_sum=pair_sum, tree_tol=1e-3, far_field_every=every))
        return ds, time.perf_counter() - started

    references = [run("rk4", dt / 4, seed)[0] for seed in range(seeds)]
    rows = []
    for integrator, factor, pair_sum, *multirate in INTEGRATOR_SETTINGS:
        every = multirate[0] if multirate else 1
        runs = [run(integrator, dt * factor, seed, pair_sum, every) for seed in range(seeds)]
        errors = [position_error(ds, ref, case.eps) for (ds, _), ref in zip(runs, references)]
        rows.append({"integrator": integrator, "dt": dt * factor, "pair_sum": pair_sum, "far_field_every": every,
                     "rms_position_error_dbar": float(np.median(errors)),
                     "rms_position_error_L": float(np.median(errors)) * case.eps,
                     "pair_sums": int(statistics.median(int(ds["kernel_evaluations"].values[-1]) for ds, _ in runs)),
                     "wall_s": statistics.median(w for _, w in runs)})
    return {"n0": n0, "eps": case.eps, "t_end": t_end, "seeds": seeds, "reference": f"rk4 dt={dt / 4:g}", "rows": rows}


def integrators_table(result: dict) -> str:
    lines = [f"N0={result['n0']}, eps={result['eps']:.3g}, Re_d=10, one kind, t*={result['t_end']:g}, "
             f"{result['seeds']} seeds, contacts off; reference {result['reference']}, direct sums. {machine_description()}", "",
             "| integrator | dt | pair sum | far_field_every | RMS position error / d̄ | / L | pair sums | wall s (median) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['integrator']} | {r['dt']:g} | {r['pair_sum']} | {r.get('far_field_every', 1)} | "
                     f"{r['rms_position_error_dbar']:.2e} | "
                     f"{r['rms_position_error_L']:.2e} | {r['pair_sums']} | {r['wall_s']:.1f} |")
    return "\n".join(lines)


def run_case(case_overrides: dict, numerics_overrides: dict, seed: int, t_end: float, output_every: float = 0.1,
             n0: int = 300):
    from ..run.runner import simulate

    case = Case(**{**THESIS_CASE, "N0": n0, **case_overrides})
    numerics = Numerics(**{"t_end": t_end, "output_every": output_every, **numerics_overrides})
    start = time.perf_counter()
    ds = simulate(case, seed, numerics)
    return ds, time.perf_counter() - start


def position_error(a, b, eps: float = 0.04) -> float:
    """RMS position difference at the last frame, units of d̄."""
    d2 = sum((a[k].values[-1] - b[k].values[-1]) ** 2 for k in ("x", "y", "z"))
    return float(np.sqrt(np.mean(d2)) / eps)


def bench_accuracy(seeds: int = 5, t_end: float = 10.0, short: float = 0.5, quick: bool = False, n0: int = 300) -> dict:
    """Reference (dt = 0.00125, rk4) vs the ladder; errors (a) RMS position at t* = short in d̄,
    (b) max over t* of |mean P, y_rms, G_light difference| / seed-to-seed std of the reference."""
    from ..analysis.observables import reduce

    items = ladder()[:3] if quick else ladder()
    reference_numerics = {"dt": 0.00125}
    rows = []
    ref_short = [run_case({}, reference_numerics, s, short, short, n0)[0] for s in range(seeds)]
    ref_long = [reduce(run_case({}, reference_numerics, s, t_end, n0=n0)[0]) for s in range(seeds)]
    for label, case_o, num_o in items:
        short_err = [position_error(run_case(case_o, num_o, s, short, short, n0)[0], ref_short[s]) for s in range(seeds)]
        runs = [run_case(case_o, num_o, s, t_end, n0=n0) for s in range(seeds)]
        wall = statistics.median(w for _, w in runs)
        errors = ensemble_difference(ref_long, [reduce(ds) for ds, _ in runs])
        evals = statistics.median(int(ds["kernel_evaluations"].values[-1]) for ds, _ in runs)
        overlap = max(float(ds["max_overlap"].max()) for ds, _ in runs)
        rows.append({"setting": label, "wall_s": wall, "kernel_evaluations": evals,
                     "rms_position_error_dbar": float(np.median(short_err)), **{f"{k}_err_over_spread": v for k, v in errors.items()},
                     "max_overlap_dbar": overlap})
    noise = math.sqrt(2.0 / seeds)  # RMS of the difference of two independent seed means, in units of σ
    return {"seeds": seeds, "t_end": t_end, "short": short, "n0": n0, "reference": "rk4 dt=0.00125",
            "noise_floor_rms": noise, "rows": rows}


def ensemble_difference(reference: list, runs: list) -> dict:
    """|ensemble-mean difference| / seed-to-seed std of the reference for P, y_rms, G_light
    (reduced datasets, `analysis.reduce`): RMS over t* (``*_rms``) and max over t*."""
    def stats(reduced):
        return {"P": np.stack([r["P"].sel(group="all").values for r in reduced]),
                "y_rms": np.stack([r["y_rms"].sel(group="all").values for r in reduced]),
                "G_light": np.stack([r["G"].sel(group="light").values for r in reduced])}

    ref_stats, mine = stats(reference), stats(runs)
    errors = {}
    for name in mine:
        spread = ref_stats[name].std(axis=0, ddof=1)[1:]
        diff = np.abs(mine[name].mean(axis=0) - ref_stats[name].mean(axis=0))[1:]
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = diff / np.where(spread > 0, spread, np.nan)
        finite = np.isfinite(ratio)
        errors[name] = float(np.max(ratio[finite])) if finite.any() else float("nan")
        errors[f"{name}_rms"] = float(np.sqrt(np.mean(ratio[finite] ** 2))) if finite.any() else float("nan")
    return errors


CONTACT_SETTINGS = (  # (label, case.contact, numerics)
    ("explicit, substep_safety 0.125 (reference)", {"integrator": "explicit", "substep_safety": 0.125}, {}),
    ("explicit (previous default)", {"integrator": "explicit"}, {}),
    ("clustered (default)", {"integrator": "clustered"}, {}),
    ("clustered, contact_steps ab2", {"integrator": "clustered"}, {"contact_steps": "ab2"}),
)


def bench_contacts(seeds: int = 5, t_end: float = 10.0, n0_list=(300, 1000)) -> dict:
    """Contact integrators on the thesis-parameter case (ε = 0.04, Re_d = 10, β = 0.5): wall time,
    time inside the pair sums (measured in the run), their ratio, max overlap, and the ensemble statistics
    of each setting against the explicit sub-stepper at 4× smaller substep_safety."""
    from ..analysis.observables import reduce

    rows = []
    for n0 in n0_list:
        reference = None
        for label, contact, numerics in CONTACT_SETTINGS:
            if n0 > 300 and contact["integrator"] == "explicit":
                continue  # hours per run at N0 = 1000 (issue #12): measured at N0 = 300 only
            runs = [run_case({"contact": contact}, numerics, s, t_end, n0=n0) for s in range(seeds)]
            reduced = [reduce(ds) for ds, _ in runs]
            wall = statistics.median(w for _, w in runs)
            evals = statistics.median(int(ds["kernel_evaluations"].values[-1]) for ds, _ in runs)
            pair_sums = statistics.median(float(ds.attrs["pair_sum_time"]) for ds, _ in runs)
            row = {"n0": n0, "setting": label, "wall_s": wall, "kernel_evaluations": evals,
                   "pair_sum_s": pair_sums, "ratio_to_pair_sums": wall / pair_sums,
                   "max_overlap_dbar": max(float(ds["max_overlap"].max()) for ds, _ in runs),
                   "substeps_per_contact_step": statistics.median(
                       float(ds["substeps"].sum() / max(ds["contact_steps"].sum(), 1)) for ds, _ in runs)}
            if reference is None and contact["integrator"] == "explicit":
                reference = reduced
            if reference is not None and reduced is not reference:
                row.update({f"{k}_err_over_spread": v for k, v in ensemble_difference(reference, reduced).items()})
            rows.append(row)
    return {"seeds": seeds, "t_end": t_end, "noise_floor_rms": math.sqrt(2.0 / seeds), "rows": rows,
            "machine": machine_description()}


def contacts_table(result: dict) -> str:
    lines = [f"Thesis parameters (ε = 0.04, Re_d = 10, β = 0.5), t* = {result['t_end']:g}, {result['seeds']} seeds, "
             f"{result['machine']}. Pair sums = wall time inside the pair sums of the run. (b) = |ensemble-mean "
             "difference| / seed std against the explicit reference, RMS over t* (max in brackets); two statistically "
             f"identical settings give about {result['noise_floor_rms']:.2f}.", "",
             "| N0 | contact integrator | wall s (median) | pair sums s | wall / pair sums | sub-steps per contact step "
             "| max overlap / d̄ | (b) P | (b) y_rms | (b) G_light |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        cells = [f"{r[f'{k}_rms_err_over_spread']:.2f} ({r[f'{k}_err_over_spread']:.2f})"
                 if f"{k}_err_over_spread" in r else "–" for k in ("P", "y_rms", "G_light")]
        lines.append(f"| {r['n0']} | {r['setting']} | {r['wall_s']:.1f} | {r['pair_sum_s']:.1f} | "
                     f"{r['ratio_to_pair_sums']:.2f} | {r['substeps_per_contact_step']:.0f} | "
                     f"{r['max_overlap_dbar']:.4f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def accuracy_table(result: dict) -> str:
    noise = result.get("noise_floor_rms", math.sqrt(2.0 / result["seeds"]))
    lines = [f"Thesis case N0={result.get('n0', 300)}, Re_d=10, beta=0.5, t*={result['t_end']:g}; {result['seeds']} seeds; reference "
             f"{result['reference']}. (a) RMS position error at t*={result['short']:g} in d̄ (median over seeds); "
             "(b) |ensemble-mean difference| / seed-to-seed std of the reference, RMS over t* (max over t* in brackets). "
             f"Two statistically identical settings give an RMS of about {noise:.2f} once the runs decorrelate.",
             "", "| setting | wall s (median) | kernel evals | (a) RMS pos. err / d̄ | (b) P | (b) y_rms | (b) G_light | max overlap / d̄ |",
             "|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        cells = []
        for name in ("P", "y_rms", "G_light"):
            rms = r.get(f"{name}_rms_err_over_spread")
            cells.append(f"{rms:.2f} ({r[f'{name}_err_over_spread']:.2f})" if rms is not None else f"({r[f'{name}_err_over_spread']:.2f})")
        lines.append(f"| {r['setting']} | {r['wall_s']:.1f} | {r['kernel_evaluations']} | {r['rms_position_error_dbar']:.2e} | "
                     + " | ".join(cells) + f" | {r['max_overlap_dbar']:.4f} |")
    return "\n".join(lines)


# -------------------------------------------------------------------------------------- scaling


END_TO_END_EPS = {300: 0.04, 1000: 0.04, 3000: 0.03, 10000: 0.02}  # thesis φ at 300, dilute enough beyond


def end_to_end_rate(n0: int, steps: int = 20, eps: float | None = None, progress: bool = False,
                    dt: float | None = None, contact_steps: str = "heun", precision: str = "double",
                    elasticity: float | None = None) -> dict:
    """Whole-step cost with contacts on: the thesis-parameter case (Re_d = 10, β = 0.5) at N0 with ε
    (default END_TO_END_EPS), ``steps`` fluid steps of the default dt in memory; wall and pair-sum
    seconds per unit t*, and the run's largest overlap."""
    eps = eps if eps is not None else END_TO_END_EPS.get(n0, 0.04 * (300 / n0) ** (1 / 3))
    dt = dt or Numerics().dt
    case = Case(**{**THESIS_CASE, "N0": n0, "eps": eps})
    if elasticity is not None:
        case = case.model_copy(update={"contact": case.contact.model_copy(update={"elasticity": elasticity})})
    start = time.perf_counter()
    from ..run.runner import simulate

    span = steps * dt
    ds = simulate(case, 0, Numerics(t_end=span, output_every=min(span, 0.05), dt=dt, contact_steps=contact_steps,
                                     precision=precision),
                  progress=progress)
    wall = time.perf_counter() - start
    return {"eps": eps, "wall_per_unit_t": wall / span, "pair_sums_per_unit_t": float(ds.attrs["pair_sum_time"]) / span,
            "contact_steps": int(ds["contact_steps"].sum()), "steps": steps, "wall": wall,
            "pair_sum_wall": float(ds.attrs["pair_sum_time"]), "max_overlap_dbar": float(ds["max_overlap"].max()),
            "kernel_evaluations": int(ds["kernel_evaluations"].values[-1]), "contact_steps_scheme": contact_steps,
            "precision": precision, "elasticity": case.contact.elasticity,
            "integration_wall": float(ds.attrs["wall_time"])}


def bench_scaling(sizes=(300, 1000, 3000, 10000, 20000), end_to_end_max: int = 10000) -> dict:
    """Seconds per Oseen kernel evaluation vs N (2 threads), fitted slope; per-t* estimate at default dt;
    and, up to ``end_to_end_max``, the measured whole-step cost per unit t* with contacts on."""
    rng = np.random.default_rng(0)
    rows = []
    if any(n <= end_to_end_max for n in sizes):
        end_to_end_rate(min(sizes), steps=2)  # one-time costs (imports, cached-kernel loading) out of the timings
    for n in sizes:
        x = rng.uniform(-0.5, 0.5, (n, 3)) * (n / 300) ** (1 / 3)
        radius = np.full(n, 0.02)
        slip = np.tile([0.0, -1.0, 0.0], (n, 1))
        ws = PairSumWorkspace(radius, 1.44, OSEEN_SLIP)
        ws.load(x, slip)
        kernel = velocity_and_vorticity_kernel(OSEEN_SLIP, "float64", EXP_FULL)
        order = np.arange(n)

        def run():
            kernel(ws.sources, ws.nu, order, 0, ws.out, np.empty((3, 0)))

        run()
        seconds = median_seconds(run, max(1, min(20, int(1.0 / max(median_seconds(run, 1), 1e-6)))))
        per_t = seconds * 4 / Numerics().dt  # rk4: 4 evaluations per step
        row = {"n": n, "seconds_per_eval": seconds, "seconds_per_unit_t": per_t}
        if n <= end_to_end_max:
            row.update({f"end_to_end_{k}": v for k, v in end_to_end_rate(n).items()})
        rows.append(row)
    logs = np.log([r["n"] for r in rows]), np.log([r["seconds_per_eval"] for r in rows])
    slope = float(np.polyfit(*logs, 1)[0]) if len(rows) > 1 else math.nan
    return {"rows": rows, "slope": slope}


def scaling_table(result: dict) -> str:
    lines = ["| N | s per Oseen evaluation (2 threads) | s per unit t* (rk4, dt = 0.005, kernel only) | "
             "end to end, contacts on: ε | s per unit t* | of which pair sums | contact steps / steps |",
             "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        e2e = (f"{r['end_to_end_eps']:g} | {r['end_to_end_wall_per_unit_t']:.3g} | "
               f"{r['end_to_end_pair_sums_per_unit_t']:.3g} | {r['end_to_end_contact_steps']}/{r['end_to_end_steps']}"
               if "end_to_end_eps" in r else "– | – | – | –")
        lines.append(f"| {r['n']} | {r['seconds_per_eval']:.3g} | {r['seconds_per_unit_t']:.3g} | {e2e} |")
    lines.append(f"\nfitted log-log slope: {result['slope']:.2f}")
    return "\n".join(lines)


def records_json(records: list[KernelRecord]) -> str:
    return json.dumps([{**{k: v for k, v in asdict(r).items() if k != "seconds"},
                        "fraction_of_limit": r.pairs_per_s / record_limit(r),
                        "vs_pystokes": pystokes_ratio(r, records)} for r in records], indent=1)


# ------------------------------------------------------------------------------------- Stokesian


def bench_stokesian(n0: int = 156, phi: float = 0.5, evaluations: int = 40, seed: int = 0,
                    solver: str = "dense") -> dict:
    """One Stokesian solve's parts (`StokesianResistance.part_seconds`), ms per evaluation, at the
    initial state of a random droplet of N0 spheres at volume fraction φ (the dense_156 case's sizes:
    chi = 0.4), with a small random ambient flow; each evaluation at a slightly moved state (so that
    nothing is reused), after two warm-up solves."""
    from ..model.population import dense_droplet
    from ..model.stokesian.layer import resistance_solver
    from ..model.stokesian.solver import DEFAULT_CUTOFF, DEFAULT_XI_MIN

    x, radius = dense_droplet(n0, phi, np.random.SeedSequence(seed), chi=0.4)
    name = solver
    solver = resistance_solver(radius, DEFAULT_CUTOFF, DEFAULT_XI_MIN, name)
    force = radius[:, None] * np.array([0.0, -1.0, 0.0])
    ambient = np.random.default_rng(seed).normal(size=(n0, 3)) * 1e-2
    for k in range(2):
        solver.solve(x * (1.0 + 1e-12 * k), force, ambient=ambient)
    solver.part_seconds.clear()
    started = time.perf_counter()
    for k in range(evaluations):
        solver.solve(x * (1.0 + 1e-12 * (k + 2)), force, ambient=ambient)
    total = (time.perf_counter() - started) / evaluations
    parts = {name: 1e3 * value / evaluations for name, value in solver.part_seconds.items()}
    products = getattr(solver, "iterations", 0) / max(getattr(solver, "solves", 1), 1)
    return {"N0": n0, "phi": phi, "pairs": solver.pairs, "evaluations": evaluations, "ms_per_evaluation": 1e3 * total,
            "parts_ms": parts, "cpu": cpu_info(), "solver": name, "products": products}


def stokesian_table(result: dict) -> str:
    solver = result.get("solver", "dense")
    products = f", {result['products']:.1f} GMRES products per solve" if solver == "iterative" else ""
    lines = [f"Stokesian solve ({solver}), N0 = {result['N0']}, phi = {result['phi']}, {result['pairs']} pairs in the "
             f"cut-off{products}, {result['evaluations']} evaluations, {result['cpu'].get('model', '?')}:", "",
             "| part | ms per evaluation | share |", "|---|---|---|"]
    total = result["ms_per_evaluation"]
    for name, ms in result["parts_ms"].items():
        lines.append(f"| {name} | {ms:.2f} | {100 * ms / total:.0f}% |")
    lines.append(f"| **whole solve** | **{total:.2f}** | |")
    return "\n".join(lines)
