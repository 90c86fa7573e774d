"""Dense droplets: the far-field model against Stokesian dynamics (`case.hydrodynamics`), and both against
effective-medium theory — the measurements behind docs/validation-dense.md (``make validation-dense``,
`segdrop validation-dense`). Rules fixed here before any run; nothing is tuned.

1. Initial fall speed of random clouds (Stokes flow, one kind, N0 = 150 and 600, φ = 0.02 … 0.5, 5 seeds,
   the same positions for both models: placed with the Stokesian placement gap) divided by eq. 2.9's
   U_d,HR = (6/5) N0 ε, beside the Hadamard–Rybczynski drop of effective viscosity μ_eff: eq. 2.8's
   Einstein μ(1 + 5φ/2) (the thesis's), Krieger & Dougherty's (1959) dense-suspension law, and the rigid
   sphere (5/6).
2. The cost of one Stokesian evaluation against N, dense (LAPACK) and iterative (GMRES) solvers, on this
   machine.
3. The evolution of configs/dense/dense_156.yaml (φ = 0.5, N0 = 156, Re_d = 0.69) to t* = 10 in both
   models: P(t) (thesis §4: share of particles within the effective diameter) and the aspect ratio.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .laboratory import effective_viscosity_ratio

PHIS = (0.02, 0.05, 0.1, 0.2, 0.35, 0.5)
SIZES = (150, 600)
SEEDS = 5
COST_SIZES = (50, 100, 200, 400, 600, 800, 1600, 3200)
COST_PHIS = (0.3, 0.5)
COST_DENSE_MAX = 800  # the dense solver needs three (6N)² matrices: 3 GB each at N = 3200
EVOLUTION_CONFIG = "dense/dense_156.yaml"  # a shipped config (`inputs.shipped`)


def hadamard_rybczynski_ratio(viscosity_ratio: float) -> float:
    """U/U_d,HR of a drop of viscosity κμ: 5(1 + κ)/(2(2 + 3κ)); 1 at κ = 1, 5/6 for κ → ∞."""
    if math.isinf(viscosity_ratio):
        return 5.0 / 6.0
    return 5.0 * (1.0 + viscosity_ratio) / (2.0 * (2.0 + 3.0 * viscosity_ratio))


def initial_speeds(n: int, phi: float, seed: int) -> dict[str, float]:
    """U/U_d,HR at t* = 0 of one random cloud: the far field, Stokesian dynamics FT and FTS (Stokes flow)."""
    from ..inputs.schema import Case
    from ..model.far_field import Hydrodynamics, PairSum
    from ..model.population import initial_state
    from ..model.stokesian.solver import StokesianResistance

    eps = (phi / n) ** (1.0 / 3.0)
    case = Case(N0=n, eps=eps, interaction="stokes", hydrodynamics="stokesian")
    x, population = initial_state(case, np.random.SeedSequence([seed, n, int(round(phi * 1e4))]))
    radius = 0.5 * eps * population.diameter
    slip = np.zeros((n, 3))
    slip[:, 1] = -population.settling_speed
    far = PairSum(Hydrodynamics(radius=radius, nu=1.0, oseen=False))(x, slip) + slip
    stokesian, _ = StokesianResistance(radius).solve(x, radius[:, None] * slip)
    fts, _ = StokesianResistance(radius, stresslets=True).solve(x, radius[:, None] * slip)
    scale = 1.2 * n * eps
    return {"far_field": float(-far[:, 1].mean() / scale), "stokesian": float(-stokesian[:, 1].mean() / scale),
            "stokesian_fts": float(-fts[:, 1].mean() / scale)}


def speed_table(sizes=SIZES, phis=PHIS, seeds=SEEDS) -> list[dict]:
    rows = []
    for n in sizes:
        for phi in phis:
            values = [initial_speeds(n, phi, seed) for seed in range(seeds)]
            row = {"N0": n, "phi": phi}
            for model in ("far_field", "stokesian", "stokesian_fts"):
                v = np.array([d[model] for d in values])
                row[model] = (float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))))
            row["einstein"] = hadamard_rybczynski_ratio(1.0 + 2.5 * phi)
            row["krieger"] = hadamard_rybczynski_ratio(effective_viscosity_ratio(phi))
            rows.append(row)
    return rows


def cost_table(sizes=COST_SIZES, phis=COST_PHIS, dense_max: int = COST_DENSE_MAX) -> list[dict]:
    """Per (φ, N): seconds per evaluation (best of 2) of the dense solver (N ≤ dense_max) and of the
    iterative one (FT and FTS), the iterative one's GMRES products per solve, and the pairs within the cut-off.
    Rows are dicts with keys N, phi, dense and dense_fts (s or None), iterative and iterative_fts (s), products,
    products_fts (GMRES and stresslet CG products), pairs."""
    from ..run.plan import best_solve_seconds
    from ..model.population import dense_droplet
    from ..model.stokesian.iterative import StokesianIterative
    from ..model.stokesian.solver import StokesianResistance

    rows = []
    for phi in phis:
        for n in sizes:
            x, radius = dense_droplet(n, phi, np.random.SeedSequence(n))
            force = radius[:, None] * np.array([0.0, -1.0, 0.0])
            iterative = StokesianIterative(radius)
            row = {"N": n, "phi": phi, "iterative": best_solve_seconds(iterative, x, force, 2), "dense": None,
                   "dense_fts": None}
            row["products"], row["pairs"] = iterative.iterations // iterative.solves, iterative.pairs
            iterative_fts = StokesianIterative(radius, stresslets=True)
            row["iterative_fts"] = best_solve_seconds(iterative_fts, x, force, 2)
            row["products_fts"] = (iterative_fts.iterations + iterative_fts.stresslet_products) // iterative_fts.solves
            if n <= dense_max:
                row["dense"] = best_solve_seconds(StokesianResistance(radius), x, force, 2)
                row["dense_fts"] = best_solve_seconds(StokesianResistance(radius, stresslets=True), x, force, 2)
            rows.append(row)
    return rows


def evolution(root: Path, runs_dir: Path, stream=None) -> dict:
    """Run the φ = 0.5 droplet in each model of its config (far field, Stokesian FT and FTS); per model: time,
    P, aspect, wall, min gap, overlap."""
    from ..analysis.observables import cloud_shape, reduce
    from ..inputs.sweep import jobs, load_sweep
    from ..run.runner import job_path, run_sweep
    from ..io.trajectory import read_trajectory

    from ..inputs.shipped import shipped_config

    sweep = load_sweep(shipped_config(EVOLUTION_CONFIG))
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
        model = job.case.case.hydrodynamics + ("_fts" if job.case.case.stresslets else "")
        out[model] = {
            "time": ds["time"].values, "P": reduced["P"].sel(group="all").values, "aspect": np.array(aspect),
            "min_gap": ds["min_gap"].values, "max_overlap": ds["max_overlap"].values,
            "wall": float(ds.attrs.get("wall_time", math.nan)), "U_d_ratio": reduced["U_d_ratio"].sel(group="all").values}
    return out


DT_CHECK = (0.01, 0.005, 0.0025, 0.00125)


def dt_check(t_short: float = 0.1, t_long: float = 0.5) -> dict:
    """The φ = 0.5 droplet (Stokesian) at halving time steps: RMS / largest position difference in d̄
    between successive steps at t_short, and between dt = 0.005 and 0.0025 at t_long."""
    from ..inputs.sweep import ResolvedCase
    from ..inputs.schema import Case, Numerics
    from ..model.stepping import integrate
    from ..model.scene import build_scene

    case = Case(N0=156, eps=0.14736, chi=0.4, Re_d=0.69, hydrodynamics="stokesian")

    def end(dt, t_end):
        frames = []
        integrate(build_scene(ResolvedCase(case, Numerics(t_end=t_end, output_every=t_end, dt=dt), ()), 0),
                  frames.append)
        return frames[-1].x

    def diff(a, b):
        d = np.linalg.norm(a - b, axis=1) / case.eps
        return float(np.sqrt(np.mean(d**2))), float(d.max())

    short = {dt: end(dt, t_short) for dt in DT_CHECK}
    rows = [(DT_CHECK[k], DT_CHECK[k + 1], *diff(short[DT_CHECK[k]], short[DT_CHECK[k + 1]]), t_short)
            for k in range(len(DT_CHECK) - 1)]
    rows.append((0.005, 0.0025, *diff(end(0.005, t_long), end(0.0025, t_long)), t_long))
    return {"rows": rows}


def _machine() -> str:
    from ..io.provenance import machine_description

    return machine_description()


def _figure(evo: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    labels = {"far_field": "far field (extrapolated)", "stokesian": "Stokesian dynamics (FT)",
              "stokesian_fts": "Stokesian dynamics, FTS"}
    for model, style in (("far_field", "--"), ("stokesian", "-"), ("stokesian_fts", ":")):
        if model not in evo:
            continue
        series = evo[model]
        label = labels[model]
        axes[0].plot(series["time"], series["P"], style, label=label)
        axes[1].plot(series["time"], series["aspect"], style, label=label)
    axes[0].set(xlabel="t*", ylabel="P (%)", title="particles within the droplet")
    axes[1].set(xlabel="t*", ylabel="horizontal / vertical RMS extent", title="shape of the main cloud")
    axes[0].legend()
    fig.suptitle("φ = 0.5, N0 = 156, Re_d = 0.69 (configs/dense/dense_156.yaml)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(speeds: list[dict], costs: list, evo: dict | None, wall: float, steps: dict | None = None) -> str:
    from ..model.stokesian.layer import (DENSE_MAX_PARTICLES, DENSE_MAX_PARTICLES_ONE_SOLVE, DENSE_MAX_PARTICLES_ONE_SOLVE_FTS)

    lines = ["# Dense droplets: far field against Stokesian dynamics", "",
             f"Written by `make validation-dense` (`segdrop validation-dense`) on {_machine()}; {wall / 60:.1f} min "
             "wall. The rules are fixed in `segdrop/studies/validation_dense.py`; nothing is tuned. The models: "
             "docs/decisions.md, \"Dense droplets\".", "",
             "## Initial fall speed of random clouds", "",
             f"Stokes flow, one kind, {SEEDS} seeds (mean ± standard error), the same positions for both models "
             "(every gap ≥ 0.01 d̄). U/U_d,HR with eq. 2.9's U_d,HR = (6/5) N0 ε. Beside them the Hadamard–"
             "Rybczynski drop of effective viscosity κμ, U/U_d,HR = 5(1 + κ)/(2(2 + 3κ)): eq. 2.8's Einstein "
             "κ = 1 + 5φ/2 (the thesis's), Krieger & Dougherty's κ = (1 − φ/0.64)^(−1.6), and the rigid sphere "
             "(κ → ∞) 5/6 = 0.833. The far-field model past φ = 0.35 runs as an extrapolation. Stokesian, FTS: "
             "`case.stresslets: true`, each rigid particle's stresslet in the far field (docs/decisions.md, "
             "\"Stresslets\").", "",
             "| N0 | φ | far field | Stokesian (FT) | Stokesian, FTS | Einstein drop | Krieger–Dougherty drop | rigid sphere |",
             "|---|---|---|---|---|---|---|---|"]
    for row in speeds:
        ff, sd, fts = row["far_field"], row["stokesian"], row["stokesian_fts"]
        lines.append(f"| {row['N0']} | {row['phi']:g} | {ff[0]:.3f} ± {ff[1]:.3f} | {sd[0]:.3f} ± {sd[1]:.3f} | "
                     f"{fts[0]:.3f} ± {fts[1]:.3f} | {row['einstein']:.3f} | {row['krieger']:.3f} | 0.833 |")
    lines += ["", "## Cost of one Stokesian evaluation", "",
              "One solve for the forces of gravity at a random droplet, best of 2. Dense: the assembly (RPY "
              "mobility, its Cholesky and inverse, the pair corrections), the Cholesky of R and the solve, BLAS on "
              "2 threads; it grows as (6N)³ and needs three (6N)² matrices; with stresslets (FTS) the 5N stresslet rows are eliminated first (Cholesky, triangular solve, rank update). Iterative (`stokesian/iterative.py`): "
              "the pair corrections, the sparse lubrication preconditioner's factorisation and GMRES to a relative "
              "residual of 1e-8 on the mobility form, each product a direct RPY sum over the pairs (N², on 2 "
              "threads); with stresslets a joint GMRES over the velocities and the stresslets, each product an FTS "
              "grand-mobility product (RPY sum and stresslet couplings, N²), after conjugate gradients for the loads' "
              "stresslets (products: GMRES and CG together); memory grows as the pairs within the cut-off. "
              "`numerics.stokesian_solver: auto` takes the dense solver up to "
              f"{DENSE_MAX_PARTICLES} particles where a run solves several times at one configuration (inertial, "
              f"particle-convected), and up to {DENSE_MAX_PARTICLES_ONE_SOLVE} (FT) or "
              f"{DENSE_MAX_PARTICLES_ONE_SOLVE_FTS} (FTS) particles otherwise (`stokesian.layer.solver_kind`, "
              "from measured whole runs).", "",
              "| φ | N | dense (s) | dense, FTS (s) | iterative (s) | iterative, FTS (s) | GMRES products | FTS products | "
              "pairs within the cut-off |",
              "|---|---|---|---|---|---|---|---|---|"]
    for row in costs:
        dense = "–" if row["dense"] is None else f"{row['dense']:.3f}"
        fts = "–" if row.get("dense_fts") is None else f"{row['dense_fts']:.3f}"
        lines.append(f"| {row['phi']:g} | {row['N']} | {dense} | {fts} | {row['iterative']:.3f} | "
                     f"{row['iterative_fts']:.3f} | {row['products']} | {row['products_fts']} | {row['pairs']} |")
    if evo is not None:
        lines += ["", "## A φ = 0.5 droplet to t* = 10", "",
                  "`configs/dense/dense_156.yaml`: N0 = 156, φ = 0.499, χ = 0.4, Re_d = 0.69 (set 1's), Oseen slip "
                  "far field, one seed: the Stokesian droplet placed with every gap ≥ 0.01 d̄, the far-field one by "
                  "the relaxation (touching pairs), as each model places a droplet. "
                  "P: share of the particles within the effective diameter (thesis §4); aspect: horizontal over "
                  "vertical RMS extent of the main cloud (linked within one diameter).", "",
                  "![P and shape](../validation/dense_evolution.png)", "",
                  "| model | P at t* = 1 | 2.5 | 5 | 10 | aspect at 10 | smallest gap / d̄ | largest overlap / d̄ | wall |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for model in (m for m in ("far_field", "stokesian", "stokesian_fts") if m in evo):
            s = evo[model]
            at = {t: float(np.interp(t, s["time"], s["P"])) for t in (1.0, 2.5, 5.0, 10.0)}
            lines.append(f"| {model} | {at[1.0]:.1f}% | {at[2.5]:.1f}% | {at[5.0]:.1f}% | {at[10.0]:.1f}% | "
                         f"{s['aspect'][-1]:.2f} | {np.nanmin(s['min_gap']):.2g} | {np.nanmax(s['max_overlap']):.2g} | "
                         f"{s['wall'] / 60:.1f} min |")
    if steps is not None:
        lines += ["", "## Time step and chaos", "",
                  "The same droplet (Stokesian, seed 0) at halved steps: the positions' difference between "
                  "successive steps. Over t* = 0.1 it falls with the step (RK4, limited to about first order by "
                  "the non-smooth parts: contact onset, the gap floor, the cut-off); over t* = 0.5 the difference "
                  "at dt = 0.005 against 0.0025 has grown by two orders — the dense droplet is chaotic (the growth "
                  "rate matches its strain rate, ~14 per t*), so single trajectories are not converged past "
                  "t* ≈ 0.3 at any step and only statistics (P, shape, over seeds) are compared. The configs keep "
                  "the default dt = 0.005.", "",
                  "| dt | against | at t* | RMS / d̄ | largest / d̄ |", "|---|---|---|---|---|"]
        lines += [f"| {a:g} | {b:g} | {t:g} | {rms:.2g} | {worst:.2g} |" for a, b, rms, worst, t in steps["rows"]]
    return "\n".join(lines) + "\n"


def run(root: Path, runs_dir: Path | None = None, smoke: bool = False, stream=None) -> Path:
    """Measure and write root/docs/validation-dense.md (and validation/dense_evolution.png)."""
    started = time.perf_counter()
    if smoke:
        speeds = speed_table(sizes=(40,), phis=(0.05, 0.5), seeds=2)
        costs = cost_table(sizes=(20, 40), phis=(0.5,))
        evo = None
        steps = None
    else:
        speeds = speed_table()
        costs = cost_table()
        steps = dt_check()
        evo = evolution(Path(root), Path(runs_dir or Path(root) / "runs"), stream)
        (Path(root) / "validation").mkdir(exist_ok=True)
        _figure(evo, Path(root) / "validation" / "dense_evolution.png")
    text = report(speeds, costs, evo, time.perf_counter() - started, steps)
    path = Path(root) / "docs" / ("validation-dense.md" if not smoke else "validation-dense-smoke.md")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path
