"""`segdrop experiments` (`make experiments`): run the laboratory comparison of `segdrop.studies.laboratory` and write
docs/experiments.md with its tables, verdicts and figures (experiments/*.png). Runs are ordinary
sweeps in the runs directory (finished jobs are reused, an interrupted report resumes)."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .laboratory import (FLUID_DENSITIES, MODELS, SETS, TABLE3, TIME_STEP_CHECK, TIME_STEP_SEEDS, config_path, effective_medium_ratio, effective_viscosity_ratio, fmt, reduce_lab, stokes_check, summarise, table3_check, verdicts)


def _variant(sweep, name: str, case_overrides: dict | None = None, seeds: int | None = None,
             fluid_density: str | None = None, numerics_overrides: dict | None = None, vessel: dict | None = None):
    """A copy of an experiment sweep under another name, with case or numerics overrides, seeds, fluid
    density or experiment.vessel fields (validated as any sweep file)."""
    from ..inputs.schema import Sweep

    experiment = sweep.experiment.model_dump()
    if fluid_density is not None:
        experiment["fluid"] = {**experiment["fluid"], "density": fluid_density}
    if vessel is not None:
        experiment["vessel"] = {**experiment["vessel"], **vessel}
    data = {"name": name, "experiment": experiment,
            "case": {**sweep.case.model_dump(exclude_unset=True, mode="json"), **(case_overrides or {})},
            "numerics": {**sweep.numerics.model_dump(exclude_unset=True, mode="json"), **(numerics_overrides or {})},
            "seeds": seeds if seeds is not None else sweep.seeds}
    return Sweep.model_validate(data)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-").replace("--", "-")


def run_variant(sweep, runs_dir: Path, stream) -> list:
    """Run a sweep (jobs already done are kept) and reduce its trajectories (`lab.reduce_lab`)."""
    from ..inputs.sweep import jobs
    from ..run.runner import job_path, run_sweep
    from ..io.trajectory import read_trajectory

    summary = run_sweep(sweep, runs_dir, stream=stream, force=True)  # the report owns these sweeps
    if summary.failed or summary.failed_before:
        first = summary.failed[0][1] if summary.failed else summary.failed_before[0].error
        raise RuntimeError(f"{sweep.name}: {len(summary.failed) + len(summary.failed_before)} job(s) failed: {first}")
    series = []
    for job in jobs(sweep):
        with read_trajectory(job_path(runs_dir, sweep, job)) as ds:
            series.append(reduce_lab(ds.load()))
    return series


def build(out: Path, runs_dir: Path, seeds: int | None = None, stream=None, say=print) -> Path:
    """Run every set × model (and the fluid-density reruns) and write ``out``/docs/experiments.md."""
    from ..inputs.sweep import load_sweep
    from ..inputs.physical import applied_wall_factor, derive
    from ..analysis.figures import lab_figure

    started = time.perf_counter()
    out = Path(out)
    (out / "experiments").mkdir(parents=True, exist_ok=True)
    results: dict = {}
    sensitivity: dict = {}
    timestep: dict = {}
    experiments = {}
    for name in SETS:
        sweep = load_sweep(config_path(name))
        experiments[name] = sweep.experiment
        wall = applied_wall_factor(sweep.experiment)
        for model, overrides in MODELS.items():
            variant = _variant(sweep, f"{name}-{_slug(model)}", overrides, seeds)
            say(f"{name}, {model}: {len(variant.seed_list)} seed(s)")
            try:
                results[name, model] = summarise(run_variant(variant, runs_dir, stream), wall)
            except RuntimeError as exc:  # a model that cannot run the droplet is a result too: reported
                results[name, model] = {"error": str(exc).split(": ", 1)[-1]}
        default = next(iter(MODELS))
        for density in FLUID_DENSITIES:
            variant = _variant(sweep, f"{name}-rho-f-{_slug(density)}", MODELS[default], seeds, density)
            say(f"{name}, fluid density {density}")
            try:
                sensitivity[name, density] = summarise(run_variant(variant, runs_dir, stream), wall)
            except RuntimeError as exc:
                sensitivity[name, density] = {"error": str(exc).split(": ", 1)[-1]}
        # the default run's first seeds are the dt row; the same seeds rerun at smaller steps
        if "error" not in results[name, default]:
            timestep[name, 1] = summarise(results[name, default]["series"][:TIME_STEP_SEEDS], wall)
        for divisor in TIME_STEP_CHECK:
            # the experiment's own step (`experiment.numerics_fields`), divided
            variant = _variant(sweep, f"{name}-dt-over-{divisor}", MODELS[default], min(seeds or 99, TIME_STEP_SEEDS),
                               numerics_overrides={"dt": _default_dt(name) / divisor})
            say(f"{name}, time step dt/{divisor}")
            try:
                timestep[name, divisor] = summarise(run_variant(variant, runs_dir, stream), wall)
            except RuntimeError as exc:
                timestep[name, divisor] = {"error": str(exc).split(": ", 1)[-1]}
        lab_figure({model: results[name, model] for model in MODELS if "error" not in results[name, model]},
                   SETS[name], derive(sweep.experiment),
                   out / "experiments" / f"{name}.png")
    text = report(results, sensitivity, timestep, experiments, time.perf_counter() - started)
    path = out / "docs" / "experiments.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _default_dt(name: str) -> float:
    from ..inputs.sweep import expand, load_sweep

    return expand(load_sweep(config_path(name)))[0].numerics.dt


def _dense(model: str) -> bool:
    """Whether a lab model is the dense-droplet model (Stokesian dynamics) rather than a far-field one."""
    return MODELS.get(model, {}).get("hydrodynamics") == "stokesian"


def _span(values, digits: int = 0) -> str:
    values = list(values)
    low, high = min(values), max(values)
    return f"{low:.{digits}f}" if round(low, digits) == round(high, digits) else f"{low:.{digits}f}–{high:.{digits}f}"


def _reading(results: dict, analytic: dict, experiments: dict) -> list[str]:
    """The verdicts in words, from the numbers: how many (set, model) pairs agree, by how much the rest
    miss, how far each model family (far field, Stokesian dynamics) keeps its droplet together, and what
    the seed scatter says."""
    ran = {key: r for key, r in results.items() if "error" not in r}
    agree = [(name, model) for (name, model), r in ran.items()
             if abs(r["ratio_mean"] - SETS[name]["ratio"]) <= SETS[name]["uncertainty"]]
    worst = max(ran.items(), key=lambda item: abs(item[1]["ratio_mean"] - SETS[item[0][0]]["ratio"]))
    scatter = max(r["ratio_sd"] / max(r["ratio_mean"], 1e-300) for r in ran.values())
    failed = [f"set {name[-1]} {model}" for (name, model), r in results.items() if "error" in r]
    analytic_agree = [name for name in experiments if abs(analytic[name] - SETS[name]["ratio"]) <= SETS[name]["uncertainty"]]
    far = {key: r for key, r in ran.items() if not _dense(key[1])}
    dense = {key: r for key, r in ran.items() if _dense(key[1])}
    text = (f"**Reading.** {len(agree)} of {len(results)} (set, model) pairs fall within the measured uncertainty"
            + (f" ({', '.join(f'set {n[-1]} {m}' for n, m in agree)})" if agree else "") +
            f"; the largest miss is set {worst[0][0][-1]} with {worst[0][1]}, {worst[1]['ratio_mean']:.2f} against "
            f"{SETS[worst[0][0]]['ratio']:.2f}.")
    if far:
        text += (f" The far-field droplets disperse: at the end {_span(r['P_final'] for r in far.values())}% of their "
                 "particles remain within the droplet sphere (P), and the time-averaged ratio follows the fragment that "
                 "is largest, whereas the photos show one droplet with a tail; over the first 10% of the run, before "
                 f"that, the far-field models give {_span((r['ratio_start'] for r in far.values()), 2)}.")
    for label in dict.fromkeys(model for _, model in dense):  # each dense model in turn (FT, FTS)
        rows = {key: r for key, r in dense.items() if key[1] == label}
        fts = MODELS.get(label, {}).get("stresslets", False)
        dense_agree = [name for (name, _), r in rows.items()
                       if abs(r["ratio_mean"] - SETS[name]["ratio"]) <= SETS[name]["uncertainty"]]
        text += (f" {label} keeps {_span(r['P_final'] for r in rows.values())}% of the particles within "
                 f"the droplet sphere at the end (set by set: "
                 + ", ".join(f"{r['P_final']:.0f}%" for r in rows.values()) + "); its ratio is "
                 + ", ".join(f"{r['ratio_mean']:.2f}" for r in rows.values())
                 + f" (sets {', '.join(n[-1] for n, _ in rows)}), within the measured uncertainty in "
                 f"{len(dense_agree)} of {len(rows)} set{'s' if len(rows) > 1 else ''}.")
        for (name, model), r in rows.items():  # against the best far-field model of the same set
            others = [(m, o) for (n, m), o in far.items() if n == name]
            if others:
                m, o = min(others, key=lambda item: abs(item[1]["ratio_mean"] - SETS[name]["ratio"]))
                text += (f" Set {name[-1]}: {r['ratio_mean'] - SETS[name]['ratio']:+.2f} from the measurement, against "
                         f"{o['ratio_mean'] - SETS[name]['ratio']:+.2f} for the closest far-field model ({m}).")
        faster = [(name, r) for (name, _), r in rows.items() if r["ratio_start"] > analytic[name]]
        if faster:
            text += (f" Over the first 10% of the run, before the droplet changes, {label} falls faster than "
                     "the nearly rigid effective-medium drop in " + ", ".join(
                         f"set {name[-1]} ({r['ratio_start']:.2f} against {analytic[name]:.2f})" for name, r in faster) +
                     (": what this model still leaves out is friction between touching particles and the many-body "
                      "near field beyond pairs (lubrication is pairwise); the effective-medium drop, for its part, "
                      "takes the Krieger–Dougherty viscosity of a sheared bulk suspension for a droplet of 44–156 "
                      "particles." if fts else
                      ": the most likely cause is what this FT-level model leaves out, the stresslets that make each "
                      "particle resist the strain inside the droplet (the suspension's viscosity; the FTS row has "
                      "them), and friction between touching particles; a droplet that resists too little circulates "
                      "too fast and lets its faster kind rain out ahead (the 'ahead' column of the tail table)."))
    text += (f" The seed-to-seed scatter reaches {100 * scatter:.0f}% of the mean: these droplets hold only 44–156 "
             "particles, so one droplet is a small sample. The analytic "
             f"effective-medium drop agrees in {len(analytic_agree)} of {len(experiments)} sets"
             + (f" (set{'s' if len(analytic_agree) > 1 else ''} {', '.join(n[-1] for n in analytic_agree)})" if analytic_agree else "") +
             (f". Could not run: {', '.join(failed)} (the tables give each error)" if failed else "") + ".")
    if not dense:
        text += (" A dense droplet falls as a nearly rigid body (λ ≫ 1) only through the near field (lubrication and "
                 "the particles' rigidity) that the far-field models leave out; where a far-field model is faster than "
                 "the measurement, that is the first cause to test, by the dense-droplet model.")
    return [text, ""]


def report(results: dict, sensitivity: dict, timestep: dict, experiments: dict, seconds: float) -> str:
    from ..io.provenance import machine_description
    from ..inputs.physical import derive, wall_factor

    integration = sum(r.get("wall", 0.0) for group in (results, sensitivity) for r in group.values()) + \
        sum(r.get("wall", 0.0) for (name, divisor), r in timestep.items() if divisor != 1)
    lines = ["# The thesis's experiments, simulated (Chapter 5)", "",
             "Generated by `make experiments` (`segdrop experiments`) — every number below comes from that run; "
             f"{machine_description()}: the runs' own integration time {integration / 60:.1f} core-min "
             f"(≈ {integration / 120:.1f} min on 2 cores), this report {seconds / 60:.1f} min (finished runs are reused). The configs are `configs/experiments/faletra_set{{1,2,3}}.yaml`, "
             "written straight from the thesis's Tables 2–3 and §5.1 in physical units. The comparison rules "
             "(`segdrop/studies/laboratory.py`) were fixed before any run; no parameter was tuned.", "",
             "**Read this first.** These droplets are dense (φ ≈ 0.5–0.6), beyond the far-field point-particle "
             "model's limit (φ ≤ 0.35): neighbours sit a fraction of a radius apart, where lubrication and the "
             "particles' rigidity (their stresslets) dominate, and the far-field model has neither. "
             + ("The far-field models below (" + "; ".join(m for m in MODELS if not _dense(m)) + ") run as a "
                "documented extrapolation (`case.dense_far_field: true`). **Stokesian dynamics** "
                "(`case.hydrodynamics: stokesian`, docs/decisions.md) is the model these droplets call for: the "
                "Rotne–Prager–Yamakawa grand resistance at the force–torque level with pairwise lubrication from the "
                "exact two-sphere functions, over the same slip-Oseenlet far field for the cloud-scale inertia; it "
                "runs with its defaults like the others. What it leaves out: the stresslets of the far field "
                "(FT, not FTS — the rigidity of a particle against the straining flow of distant ones), and friction "
                "between touching particles. **Stokesian dynamics, FTS** (`case.stresslets: true`) is the same model "
                "with those stresslets (each rigid particle's resistance to strain, eliminated with zero particle "
                "strain rate: docs/decisions.md, \"Stresslets\"); it still leaves out friction."
                if any(_dense(m) for m in MODELS) else
                "Every model below runs as a documented extrapolation (`case.dense_far_field: true`)."), ""]
    lines += ["## Conversions: what Table 2 and §4.1 give for Table 3", "",
              "| set | quantity | Table 3 | from Table 2, §4.1 |", "|---|---|---|---|"]
    for name, experiment in experiments.items():
        for quantity, (printed, derived) in table3_check(experiment, TABLE3[name]).items():
            lines.append(f"| {name[-1]} | {quantity} | {fmt(printed)} | {fmt(derived)} |")
    re_ratios = [c["Re_d (eq. 4.1 U)"][1] / c["Re_d (measured U)"][1]
                 for c in (table3_check(e, TABLE3[n]) for n, e in experiments.items())]
    lines += ["",
              "β, ρ̄ and d̄ follow from Table 2. **α does not**: with §4.3's definition α = |r₂ − r₁|/d̄ set 1 has "
              "α = 0.34, not 1.43 (and §4.3 bounds α below 1/√2 for an RMS-normalised pair); the text of §5.2 "
              "gives yet other values (α = 1.43 for set 1, 0.44 for set 3; β = 0.067 and 0.473 for sets 2 and 3). "
              "**Re_d** of Table 3 is reproduced only with the *measured* settling speeds as the velocity "
              "scale (the way the thesis nondimensionalised Fig. 41); with eq. 4.1 (Stokes's law) at 174 cSt it is "
              f"{min(re_ratios):.2f}–{max(re_ratios):.2f} times larger. segdrop's configs use eq. 4.1 (`velocity_scale: stokes`), the model's own "
              "scale; the ratio U_d/(2.9) compared below does not depend on that choice.", ""]
    lines += ["## The settling speeds of Table 2 against Stokes's law (174 cSt)", "",
              "| set | particle | measured (mm/s) | Stokes (mm/s) | measured / Stokes | ν Stokes would need (cSt) | "
              "or ρ_f at 174 cSt (g/cm³) |", "|---|---|---|---|---|---|---|"]
    rows = []
    for name, experiment in experiments.items():
        for row in stokes_check(experiment):
            rows.append(row)
            lines.append(f"| {name[-1]} | {row['label']} | {fmt(1e3 * row['measured'])} | {fmt(1e3 * row['stokes'])} | "
                         f"{fmt(row['ratio'], 2)} | {fmt(1e6 * row['nu_implied'])} | {fmt(1e-3 * row['rho_f_implied'])} |")
    ratios = [r["ratio"] for r in rows if r["ratio"] is not None]
    nus = [1e6 * r["nu_implied"] for r in rows if r["ratio"] is not None]
    rhos = [1e-3 * r["rho_f_implied"] for r in rows if r["ratio"] is not None]
    wall = min(r["wall"] for r in rows)  # the most slowed: the largest particle
    lines += ["", f"Every particle settles at {min(ratios):.2f}–{max(ratios):.2f} of Stokes's law in the stated liquid "
              f"(ρ_f = 1.05 g/cm³ assumed). The vessel's walls cannot explain it: the largest particle "
              f"is slowed by {100 * (1 - wall):.1f}% in its vessel (Haberman & Sayre 1958, `experiment.haberman_sayre`). A denser liquid "
              f"would have to be {min(rhos):.2f}–{max(rhos):.2f} g/cm³, a different value for each particle; a "
              f"higher viscosity, {min(nus):.0f}–{max(nus):.0f} cSt, is the more consistent single cause (UCON "
              "oil–water mixtures are strongly temperature dependent; the thesis gives no temperature). It bears on "
              "every absolute time and velocity below, not on the dimensionless ratio U_d/(2.9).", ""]
    lines += ["## Fall velocity over eq. 2.9 (Fig. 41)", "",
              "The simulated droplet falls in unbounded liquid; the vessel slows a sphere of the droplet's size by "
              "the Haberman–Sayre factor, applied before comparing (`lab.summarise`). docs/experiments-vessel.md "
              "runs the droplets inside the vessel instead and measures that factor.", "",
              "| set | wall factor | measured | " + " | ".join(MODELS) + " | effective-medium drop (analytic) |",
              "|---|---|---|" + "---|" * (len(MODELS) + 1)]
    analytic = {}
    for name, experiment in experiments.items():
        m = SETS[name]
        cells = [f"cannot run: {r['error'][:140]}" if "error" in r else
                 f"{r['ratio_mean']:.2f} ± {r['ratio_sd']:.2f} (start {r['ratio_start']:.2f}): {verdicts(m, r)[0]}"
                 for r in (results[name, model] for model in MODELS)]
        d = derive(experiment)
        analytic[name] = wall_factor(experiment) * effective_medium_ratio(d.phi)
        gap = analytic[name] - m["ratio"]
        verdict = ("agrees" if abs(gap) <= m["uncertainty"] else "disagrees") + \
            f" ({gap:+.2f}, {abs(gap) / m['uncertainty']:.1f}× the uncertainty)"
        lines.append(f"| {name[-1]} | {wall_factor(experiment):.3f} | {m['ratio']:.2f} ± {m['uncertainty']:.2f} | "
                     + " | ".join(cells) + f" | {analytic[name]:.2f} (φ = {d.phi:.2f}, λ = "
                     f"{effective_viscosity_ratio(d.phi):.0f}): {verdict} |")
    lines += ["", "(simulated: mean ± standard deviation over the seeds of the time-averaged ratio after the first "
              "10% of the run — the verdict — and, in brackets, its mean over that first 10%, before the droplet has "
              "changed much; measured: the thesis's value and its stated uncertainty for one run per set. The last column is no simulation: the "
              "droplet as a drop of the suspension's Krieger–Dougherty viscosity λμ (φ_m = 0.64) falling by "
              "Hadamard–Rybczynski, times the wall factor — `lab.effective_medium_ratio`; a dense droplet of "
              "touching spheres moves nearly as a rigid body, 5/6 of eq. 2.9, which the far-field models cannot "
              "represent: their particles pass through one another's near field as points.)", ""]
    lines += _reading(results, analytic, experiments)
    lines += ["## The tail: which kind leaves (Fig. 40)", "",
              "Fig. 40's curves are not given as numbers in the text; the text's findings are that the "
              "lighter/smaller kind dominates the tail in every set, that the share of the heavier/larger kind in "
              "the tail falls as β grows, and that in set 3 the tail holds only light particles for most of the "
              "time. Below: each kind's tail percentage at the end of the run (mean ± sd over seeds), the share "
              "fallen out *ahead* of the droplet, the kind that dominates the tail over the second half, and the "
              "verdict on it.", "",
              "| set | model | " + "tail % (kind 0 / kind 1) | ahead % (kind 0 / kind 1) | P at the end (%) | dominant in the tail | verdict |",
              "|---|---|---|---|---|---|---|"]
    for name, experiment in experiments.items():
        labels = [p.label for p in experiment.particles]
        for model in MODELS:
            r = results[name, model]
            if "error" in r:
                lines.append(f"| {name[-1]} | {model} | cannot run: {r['error'][:140]} | | | | |")
                continue
            tails = " / ".join(f"{v:.0f} ± {sd:.0f}" for v, sd in zip(r["tail_final"], r["tail_final_sd"]))
            ahead = " / ".join(f"{v:.0f}" for v in r["ahead_final"])
            lines.append(f"| {name[-1]} | {model} | {tails} | {ahead} | {r['P_final']:.0f} | {labels[r['dominant']]} | "
                         f"{verdicts(SETS[name], r)[1]} |")
    lines += ["", "## How much the unknown fluid density moves the results", "",
              f"The default model ({next(iter(MODELS))}) rerun with ρ_f = " + " and ".join(FLUID_DENSITIES) +
              " instead of 1.05 g/cm³ (which changes χ, U and Re_d together):", "",
              "| set | ρ_f | χ | Re_d | ratio | tail % (kind 0 / kind 1) |", "|---|---|---|---|---|---|"]
    from ..inputs.physical import Experiment

    for name, experiment in experiments.items():
        default = results[name, next(iter(MODELS))]
        rows = [("1.05 g/cm^3", default)] + [(rho, sensitivity[name, rho]) for rho in FLUID_DENSITIES]
        for rho, r in sorted(rows):
            d = derive(Experiment.model_validate({**experiment.model_dump(), "fluid": {**experiment.fluid.model_dump(), "density": rho}}))
            if "error" in r:
                lines.append(f"| {name[-1]} | {rho} | {d.chi:.3f} | {d.Re_d:.3g} | cannot run: {r['error'][:120]} | |")
                continue
            tails = " / ".join(f"{v:.0f}" for v in r["tail_final"])
            lines.append(f"| {name[-1]} | {rho} | {d.chi:.3f} | {d.Re_d:.3g} | {r['ratio_mean']:.2f} ± {r['ratio_sd']:.2f} | {tails} |")
    default_dt = {name: _default_dt(name) for name in experiments}
    lines += ["", "## How much the time step moves the results", "",
              f"The default model rerun with {TIME_STEP_SEEDS} seeds at the default step dt and at "
              + ", ".join(f"dt/{k}" for k in TIME_STEP_CHECK) + ". P: % of the particles within the thesis's droplet "
              "sphere (1.25 L) at the end.", "",
              "| set | dt | ratio | tail % (kind 0 / kind 1) | P at the end (%) |", "|---|---|---|---|---|"]
    for name in experiments:
        for divisor in (1, *TIME_STEP_CHECK):
            r = timestep.get((name, divisor))
            if r is None:
                continue
            if "error" in r:
                lines.append(f"| {name[-1]} | {default_dt[name] / divisor:.4g} | cannot run: {r['error'][:120]} | | |")
                continue
            tails = " / ".join(f"{v:.0f}" for v in r["tail_final"])
            lines.append(f"| {name[-1]} | {default_dt[name] / divisor:.4g} | {r['ratio_mean']:.2f} ± {r['ratio_sd']:.2f} | "
                         f"{tails} | {r['P_final']:.0f} |")
    lines += ["", "## Figures", ""]
    for name in experiments:
        lines.append(f"![{SETS[name]['title']}](../experiments/{name}.png)")
        lines.append("")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ Pignatel, Nicolas & Guazzelli (2011)

PIGNATEL_MODELS = {  # label → case overrides; the macro cloud (N0 = 16000) runs MACRO_MODELS only
    "far-field, slip Oseenlets": {},
    "far-field, particle Oseenlets": {"oseen_velocity": "particle"},
    "Stokes": {"interaction": "stokes"},
    # the micro cloud's φ = 50% is what Stokesian dynamics is for; its defaults, as in lab.MODELS (the
    # slip-Oseenlet far field), and the far-field model's own limit back in force
    "Stokesian dynamics": {"hydrodynamics": "stokesian", "dense_far_field": False},
}
# the macro cloud (N0 = 16000, φ = 6%): the three far-field models (the particle-convected field, the only one with
# cloud-scale inertia, costs ≤ 1.5x the slip field now: docs/performance.md); Stokesian dynamics' dense solver
# would need a 96000² matrix
MACRO_MODELS = ("far-field, slip Oseenlets", "far-field, particle Oseenlets", "Stokes")
OVERDAMPED = {"dynamics": "overdamped"}


def sweep_failures(summary) -> list[str]:
    """The error messages of a `run_sweep` summary's failed jobs, this run's and earlier ones'."""
    return [message for _, message in summary.failed] + [state.error or "failed" for state in summary.failed_before]


def _pignatel_variant(sweep, name: str, overrides: dict):
    from ..inputs.schema import Sweep

    data = sweep.model_dump(mode="json", exclude_unset=True)
    data["name"] = name
    data["case"] = {**data.get("case", {}), **overrides}
    return Sweep.model_validate(data)


def build_pignatel(out: Path, runs_dir: Path, stream=None, say=print, macro: bool = True) -> Path:
    """Run Pignatel et al.'s two clouds with each model (`lab.PIGNATEL`) → ``out``/docs/experiments-pignatel.md.
    A model whose default dynamics cannot run the cloud is reported with its error and rerun overdamped."""
    from ..inputs.sweep import jobs, load_sweep
    from .laboratory import PIGNATEL, cloud_verdicts, reduce_cloud
    from ..run.runner import job_path, run_sweep
    from ..io.trajectory import read_trajectory

    started = time.perf_counter()
    rows = []
    for name, observed in PIGNATEL.items():
        if name == "pignatel_macro" and not macro:
            continue
        sweep = load_sweep(config_path(name, "pignatel"))
        models = PIGNATEL_MODELS if name != "pignatel_macro" else {
            k: v for k, v in PIGNATEL_MODELS.items() if k in MACRO_MODELS}
        for model, overrides in models.items():
            attempts = [(model, overrides)]
            while attempts:
                label, case_overrides = attempts.pop(0)
                variant = _pignatel_variant(sweep, f"{name}-{_slug(label)}", case_overrides)
                say(f"{name}, {label}")
                summary = run_sweep(variant, runs_dir, stream=stream, force=True)  # the report owns these sweeps
                failures = sweep_failures(summary)
                if failures:
                    rows.append(dict(cloud=name, model=label, error=failures[0]))
                    if "dynamics" not in case_overrides:
                        attempts.append((f"{label}, overdamped", {**case_overrides, **OVERDAMPED}))
                    continue
                series, walls = [], []
                for job in jobs(variant):
                    with read_trajectory(job_path(runs_dir, variant, job)) as ds:
                        ds = ds.load()
                        series.append(reduce_cloud(ds))
                        dynamics = ds.attrs["dynamics"]
                        walls.append(float(ds.attrs["wall_time"]))
                seconds = float(np.mean(walls))  # each run's own integration time (finished runs are reused)
                case = variant.case
                hr_travel = variant.numerics.t_end * 1.2 * case.N0 * case.eps  # L fallen at eq. 2.9's speed
                verdict = cloud_verdicts(observed, series)
                rows.append(dict(cloud=name, model=label, dynamics=dynamics, seconds=seconds, seeds=len(series),
                                 speed_ratio=verdict["fallen"] / hr_travel,
                                 Re_c=0.5 * case.Re_d * verdict["fallen"] / hr_travel, **verdict))
    path = Path(out) / "docs" / "experiments-pignatel.md"
    kept = [] if macro or not path.exists() else kept_macro_rows(path.read_text())
    text = pignatel_report(rows, time.perf_counter() - started, kept)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def kept_macro_rows(page: str) -> list[str]:
    """The macro cloud's table rows of an earlier experiments-pignatel.md, verbatim: ``--skip-macro`` reruns the
    micro cloud only (minutes, where the macro cloud takes hours) and keeps these."""
    return [line for line in page.splitlines() if line.startswith("| macro |")]


def pignatel_report(rows: list[dict], seconds: float, kept_macro: list[str] = ()) -> str:
    from ..io.provenance import machine_description
    from .laboratory import FLAT_ASPECT, HOLE_RADIUS, LEAK_HEIGHT, PIGNATEL, SIGNIFICANT_LEAK, TORUS_HOLE

    lines = ["# Pignatel, Nicolas & Guazzelli (2011): two clouds, simulated", "",
             f"Generated by `make pignatel` (`segdrop experiments --pignatel`); {machine_description()}, "
             f"{seconds / 60:.1f} min for this build (finished runs are reused; each run's own wall is in the table)"
             + ("; the macro rows are kept from the page's earlier build (`--skip-macro` reran the micro cloud only)"
                if kept_macro else "") + f". Configs: `configs/pignatel/pignatel_{{macro,micro}}.yaml`, from the paper's "
             "published parameters (their radius-based R0, a and Re_p converted to segdrop's diameter-based L, d̄ "
             "and Re_p = 2 × theirs; χ = 0.39 assumed). Each cloud is followed until it would have fallen its "
             "stated distance at the Hadamard–Rybczynski speed (6/5) N0 ε U; the step moves it 0.05 L.", "",
             "Rules, fixed in `segdrop/studies/laboratory.py` before the runs: a particle has **leaked** when it lies more than "
             f"{LEAK_HEIGHT:g} L above the cloud's median height; leakage is **significant** above "
             f"{SIGNIFICANT_LEAK:g}% of the particles at the end. The cloud (the particles not leaked) has "
             f"**flattened** when its vertical over horizontal RMS extent is below {FLAT_ASPECT:g}, and is a "
             f"**torus** when its share within {HOLE_RADIUS:g} × its RMS horizontal distance of its axis is "
             f"below {TORUS_HOLE:g} of a uniform sphere's (the 'hole'). Observed by Pignatel et al.: the macro "
             "cloud flattens, becomes a torus and breaks into droplets without significant leakage; the micro "
             "cloud (ℓ/R0 ≈ 1) shows no significant leakage either (at ℓ/R0 ≈ 20 leakage is significant).", "",
             "The cloud's mean speed over the run is given over eq. 2.9's (6/5) N0 ε U, and as the Reynolds number "
             "Re_c = U_c R0/ν it implies (their radius-based definition, taking U_c as the cloud's measured speed; "
             "eq. 2.9's speed alone gives Re_c = Re_d/2 = 1.54 and 101).", "",
             "| cloud | model | dynamics | fallen (L) | speed / eq. 2.9 | Re_c (published) | leaked % | aspect | hole | "
             "leakage verdict | torus verdict | wall per run (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|", *kept_macro]
    for row in rows:
        cloud = row["cloud"].removeprefix("pignatel_")
        if "error" in row:
            lines.append(f"| {cloud} | {row['model']} | cannot run: {row['error'][:160]} | | | | | | | | | |")
            continue
        published = PIGNATEL[row["cloud"]]["Re_c"]
        lines.append(f"| {cloud} | {row['model']} | {row['dynamics']} | {row['fallen']:.2f} | {row['speed_ratio']:.2f} | "
                     f"{row['Re_c']:.3g} ({published:g}) | {row['leaked']:.1f} | "
                     f"{row['aspect']:.2f} | {row['hole']:.2f} | {row['leak_verdict']} | {row['torus_verdict']} | "
                     f"{row['seconds']:.0f} |")
    lines += ["", *[f"* {name.removeprefix('pignatel_')}: {observed['title']}" for name, observed in PIGNATEL.items()],
              ""]
    return "\n".join(lines) + "\n"
