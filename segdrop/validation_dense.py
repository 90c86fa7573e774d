"""Dense droplets: the far-field model against Stokesian dynamics (`case.hydrodynamics`), and both against
effective-medium theory — the measurements behind docs/validation-dense.md (``make validation-dense``,
`segdrop validation-dense`). Rules fixed here before any run; nothing is tuned.

1. Initial fall speed of random clouds (Stokes flow, one kind, N0 = 150 and 600, φ = 0.02 … 0.5, 5 seeds,
   the same positions for both models: placed with the Stokesian placement gap) divided by eq. 2.9's
   U_d,HR = (6/5) N0 ε, beside the Hadamard–Rybczynski drop of effective viscosity μ_eff: eq. 2.8's
   Einstein μ(1 + 5φ/2) (the thesis's), Krieger & Dougherty's (1959) dense-suspension law, and the rigid
   sphere (5/6).
2. The cost of one Stokesian evaluation against N (dense LAPACK solver), on this machine.
3. The evolution of configs/dense/dense_156.yaml (φ = 0.5, N0 = 156, Re_d = 0.69) to t* = 10 in both
   models: P(t) (thesis §4: share of particles within the effective diameter) and the aspect ratio.
"""
from __future__ import annotations

import math
import platform
import time
from pathlib import Path

import numpy as np

from .lab import effective_viscosity_ratio

PHIS = (0.02, 0.05, 0.1, 0.2, 0.35, 0.5)
SIZES = (150, 600)
SEEDS = 5
COST_SIZES = (50, 100, 200, 400, 600, 800)
EVOLUTION_CONFIG = "configs/dense/dense_156.yaml"


def hadamard_rybczynski_ratio(viscosity_ratio: float) -> float:
    """U/U_d,HR of a drop of viscosity κμ: 5(1 + κ)/(2(2 + 3κ)); 1 at κ = 1, 5/6 for κ → ∞."""
    if math.isinf(viscosity_ratio):
        return 5.0 / 6.0
    return 5.0 * (1.0 + viscosity_ratio) / (2.0 * (2.0 + 3.0 * viscosity_ratio))


def initial_speeds(n: int, phi: float, seed: int) -> dict[str, float]:
    """U/U_d,HR at t* = 0 of one random cloud, both models (Stokes flow)."""
    from .config import Case
    from .dynamics import Hydrodynamics, PairSum
    from .population import initial_state
    from .stokesian.solver import StokesianResistance

    eps = (phi / n) ** (1.0 / 3.0)
    case = Case(N0=n, eps=eps, interaction="stokes", hydrodynamics="stokesian")
    x, population = initial_state(case, np.random.SeedSequence([seed, n, int(round(phi * 1e4))]))
    radius = 0.5 * eps * population.diameter
    slip = np.zeros((n, 3))
    slip[:, 1] = -population.settling_speed
    far = PairSum(Hydrodynamics(radius=radius, nu=1.0, oseen=False))(x, slip) + slip
    stokesian, _ = StokesianResistance(radius).solve(x, radius[:, None] * slip)
    scale = 1.2 * n * eps
    return {"far_field": float(-far[:, 1].mean() / scale), "stokesian": float(-stokesian[:, 1].mean() / scale)}


def speed_table(sizes=SIZES, phis=PHIS, seeds=SEEDS) -> list[dict]:
    rows = []
    for n in sizes:
        for phi in phis:
            values = [initial_speeds(n, phi, seed) for seed in range(seeds)]
            row = {"N0": n, "phi": phi}
            for model in ("far_field", "stokesian"):
                v = np.array([d[model] for d in values])
                row[model] = (float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))))
            row["einstein"] = hadamard_rybczynski_ratio(1.0 + 2.5 * phi)
            row["krieger"] = hadamard_rybczynski_ratio(effective_viscosity_ratio(phi))
            rows.append(row)
    return rows


def cost_table(sizes=COST_SIZES, phi: float = 0.3) -> list[tuple[int, float, int]]:
    """(N, seconds per evaluation (best of 2), pairs in the lubrication cut-off)."""
    from .config import Case
    from .population import initial_state
    from .stokesian.solver import StokesianResistance

    rows = []
    for n in sizes:
        eps = (phi / n) ** (1.0 / 3.0)
        x, population = initial_state(Case(N0=n, eps=eps, hydrodynamics="stokesian"), np.random.SeedSequence(n))
        radius = 0.5 * eps * population.diameter
        solver = StokesianResistance(radius)
        force = radius[:, None] * np.array([0.0, -1.0, 0.0])
        best = math.inf
        for k in range(2):
            start = time.perf_counter()
            solver.solve(x * (1.0 + 1e-12 * k), force)
            best = min(best, time.perf_counter() - start)
        rows.append((n, best, solver.pairs))
    return rows


def evolution(root: Path, runs_dir: Path, stream=None) -> dict:
    """Run the φ = 0.5 droplet in both models; per model: time, P, aspect, wall, min gap, overlap."""
    from .analysis import cloud_shape, reduce
    from .cases import jobs, load_sweep
    from .runner import job_path, run_sweep
    from .store import read_trajectory

    sweep = load_sweep(root / EVOLUTION_CONFIG)
    started = time.perf_counter()
    summary = run_sweep(sweep, runs_dir, stream=stream, force=True)
    if summary.failed or summary.failed_before:
        raise RuntimeError(f"{sweep.name}: a job failed")
    out = {"wall": time.perf_counter() - started}
    for job in jobs(sweep):
        with read_trajectory(job_path(runs_dir, sweep, job)) as ds:
            ds = ds.load()
        reduced = reduce(ds)
        positions = np.stack([ds[k].values for k in ("x", "y", "z")], axis=-1)
        eps = float(job.case.case.eps)
        aspect = cloud_shape(positions, 2.0 * eps, 10)["aspect"]  # linked within one diameter gap
        out[job.case.case.hydrodynamics] = {
            "time": ds["time"].values, "P": reduced["P"].sel(group="all").values, "aspect": np.array(aspect),
            "min_gap": ds["min_gap"].values, "max_overlap": ds["max_overlap"].values,
            "wall": float(ds.attrs.get("wall_time", math.nan)), "U_d_ratio": reduced["U_d_ratio"].sel(group="all").values}
    return out
