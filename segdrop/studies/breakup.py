"""Break-up at finite Reynolds number (issue #44, item 2): a ladder over the cloud Reynolds number Re_c for each
far-field model, each cloud followed until it breaks up or has fallen MAX_FALL_R0 initial radii.

Pignatel, Nicolas & Guazzelli (2011, J. Fluid Mech. 671) observe that a cloud at small but finite Re_c flattens,
becomes a torus, widens and breaks into droplets like a Stokes cloud, but sooner: "the evolution of the cloud
deformation is accelerated as inertia is increased". The ladder asks which of segdrop's models reproduces that
trend, against the Stokes limit (Re_c → 0) as the baseline.

Rules, fixed here before any run (none is tuned toward a published number):

* **The cloud.** N0 = LADDER_N0 equal particles at φ = LADDER_PHI (ε = (φ/N0)^{1/3}), placed as every segdrop
  droplet is; Re_c = U_c R0/ν in Pignatel's radius-based form with U_c the Hadamard–Rybczynski speed, so that
  segdrop's Re_d = 2 Re_c (SPEC §2); each model with its defaults otherwise (the dynamics ``auto``: these
  clouds' Stokes numbers are ~1e-5, so all run overdamped). The step moves the cloud 0.05 L at its
  Hadamard–Rybczynski speed (the Pignatel configs' rule); a frame every FRAME_FALL_R0 radii of that fall.
* **Shape** (`laboratory.reduce_cloud`, the rules of docs/experiments-pignatel.md): leaked particles lie more
  than LEAK_HEIGHT above the cloud's median height; the cloud proper has **flattened** when its RMS
  vertical / horizontal extent falls below FLAT_ASPECT and is a **torus** when its share near the axis is
  below TORUS_HOLE of a uniform sphere's.
* **Groups.** Particles of the cloud proper are linked when their centres lie within LINK_SPACING × the initial
  mean spacing s0 = (π/(6 N0))^{1/3} L of each other (friends of friends); a **droplet** is a linked group that
  holds at least DROPLET_SHARE of the cloud proper.
* **Break-up**: the first frame at which the largest linked group holds less than BREAKUP_SHARE of the cloud
  proper. The distances to flattening, torus and break-up are the cloud's median fall at the first frame
  where each rule holds, in R0; a rule never met is reported as "> the distance followed".
* **The torus's radius**: the median horizontal distance of the cloud proper from its axis, in R0.
* **Verdict on the trend**: a model reproduces it when its mean distance to break-up (or, where no run broke
  up, to the torus) falls from the lowest to the highest Re_c by more than the seeds' spread (the sum of
  the two standard errors), while the Stokes baseline gives the Re_c → 0 value.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

LADDER_RE_C = (0.05, 0.1, 0.3, 0.7, 1.5)
LADDER_N0 = 1000
LADDER_PHI = 0.05
LADDER_SEEDS = 3
MAX_FALL_R0 = 400.0  # the cloud is followed at most this far (initial radii, at the Hadamard–Rybczynski speed)
FRAME_FALL_R0 = 5.0  # one frame per this much fall
STEP_FALL_L = 0.05  # the step moves the cloud this far (L) at its Hadamard–Rybczynski speed
LINK_SPACING = 2.0  # linking length, in initial mean spacings
DROPLET_SHARE = 0.1  # a linked group is a droplet when it holds at least this share of the cloud proper
BREAKUP_SHARE = 0.5  # broken up: the largest linked group holds less than this share of the cloud proper
MODELS = {  # label → case overrides (each model with its defaults otherwise)
    "Stokes": {"interaction": "stokes"},
    "far-field, slip Oseenlets": {"interaction": "oseen", "oseen_velocity": "slip"},
    "far-field, particle Oseenlets": {"interaction": "oseen", "oseen_velocity": "particle"},
}

__all__ = ["LADDER_RE_C", "MODELS", "BreakupSeries", "ladder_sweep", "reduce_breakup",
           "first_distance", "summarise_ladder", "build_breakup"]


def ladder_case(re_c: float, overrides: dict, n0: int = LADDER_N0, phi: float = LADDER_PHI) -> dict:
    """The case block of one ladder rung (module rules)."""
    eps = (phi / n0) ** (1.0 / 3.0)
    return {"N0": n0, "eps": eps, "Re_d": 2.0 * re_c, **overrides}


def ladder_numerics(n0: int = LADDER_N0, phi: float = LADDER_PHI, max_fall_r0: float = MAX_FALL_R0) -> dict:
    """t_end, output_every and dt of the rules: the fall is counted at the Hadamard–Rybczynski speed
    (6/5) N0 ε U, in L = 2 R0."""
    eps = (phi / n0) ** (1.0 / 3.0)
    speed = 1.2 * n0 * eps
    frames = max(1, round(max_fall_r0 / FRAME_FALL_R0))
    t_end = 0.5 * max_fall_r0 / speed
    return {"t_end": t_end, "output_every": t_end / frames, "dt": STEP_FALL_L / speed}


def ladder_sweep(label: str, re_c: float, seeds: int = LADDER_SEEDS, n0: int = LADDER_N0,
                 max_fall_r0: float = MAX_FALL_R0):
    """The sweep of one (model, Re_c) rung: ``seeds`` seeds of the same case."""
    from ..inputs.schema import Sweep

    slug = label.lower().replace(",", "").replace(" ", "-")
    return Sweep.model_validate({
        "name": f"breakup-{slug}-rec{re_c:g}-n{n0}", "case": ladder_case(re_c, MODELS[label], n0),
        "numerics": ladder_numerics(n0, max_fall_r0=max_fall_r0), "seeds": seeds})


@dataclass
class BreakupSeries:
    """One run reduced by the module's rules. Arrays (T,); lengths in R0."""

    fallen: np.ndarray  # the cloud's median fall
    leaked: np.ndarray  # % of the particles leaked
    aspect: np.ndarray
    hole: np.ndarray
    largest: np.ndarray  # the largest linked group's share of the cloud proper
    droplets: np.ndarray  # linked groups holding ≥ DROPLET_SHARE of the cloud proper
    torus_radius: np.ndarray  # median horizontal distance of the cloud proper from its axis
    wall: float = 0.0


def reduce_breakup(trajectory) -> BreakupSeries:
    """`BreakupSeries` of one trajectory (xarray Dataset of the trajectory layout)."""
    from ..analysis.observables import linked_clusters
    from .laboratory import leaked_particles, reduce_cloud

    shape = reduce_cloud(trajectory)
    n0 = trajectory.sizes["particle"]
    link = LINK_SPACING * (math.pi / (6.0 * n0)) ** (1.0 / 3.0)
    x, y, z = (trajectory[k].values for k in ("x", "y", "z"))
    leaked = leaked_particles(y)
    largest, droplets, radius = (np.empty(len(y)) for _ in range(3))
    for k in range(len(y)):
        keep = ~leaked[k]
        points = np.stack([x[k, keep], y[k, keep], z[k, keep]], axis=1)
        sizes = np.bincount(linked_clusters(points, link)) / max(len(points), 1)
        largest[k] = sizes.max(initial=0.0)
        droplets[k] = int(np.sum(sizes >= DROPLET_SHARE))
        r = np.hypot(points[:, 0] - points[:, 0].mean(), points[:, 2] - points[:, 2].mean())
        radius[k] = 2.0 * np.median(r)  # L → R0
    return BreakupSeries(fallen=2.0 * shape.fallen, leaked=shape.leaked, aspect=shape.aspect, hole=shape.hole,
                         largest=largest, droplets=droplets, torus_radius=radius,
                         wall=float(trajectory.attrs.get("wall_time", 0.0)))


def first_distance(series: BreakupSeries, rule: str) -> float:
    """The fall (R0) at the first frame where ``rule`` (flat, torus, broken) holds; nan when never."""
    from .laboratory import FLAT_ASPECT, TORUS_HOLE

    holds = {"flat": series.aspect < FLAT_ASPECT, "torus": series.hole < TORUS_HOLE,
             "broken": series.largest < BREAKUP_SHARE}[rule]
    holds = holds.copy()
    holds[0] = False  # the placed cloud is no verdict
    hit = np.flatnonzero(holds)
    return float(series.fallen[hit[0]]) if len(hit) else float("nan")


def _mean_and_error(values: list[float]) -> tuple[float, float, int]:
    """Mean and standard error of the finite values, and how many there are."""
    finite = np.array([v for v in values if math.isfinite(v)])
    if not len(finite):
        return float("nan"), float("nan"), 0
    error = float(finite.std(ddof=1) / math.sqrt(len(finite))) if len(finite) > 1 else 0.0
    return float(finite.mean()), error, len(finite)


def summarise_ladder(results: dict) -> list[dict]:
    """One row per (model, Re_c) from ``results[(label, re_c)] = [BreakupSeries per seed]``."""
    rows = []
    for (label, re_c), series in results.items():
        row = {"model": label, "Re_c": re_c, "seeds": len(series),
               "followed": float(np.mean([s.fallen[-1] for s in series])),
               "wall": float(np.mean([s.wall for s in series]))}
        for rule in ("flat", "torus", "broken"):
            mean, error, count = _mean_and_error([first_distance(s, rule) for s in series])
            row[rule] = mean
            row[f"{rule}_error"] = error
            row[f"{rule}_count"] = count
        row["leaked"] = float(np.mean([s.leaked[-1] for s in series]))
        row["droplets"] = float(np.mean([s.droplets[-1] for s in series]))
        row["torus_radius"] = float(np.mean([s.torus_radius[-1] for s in series]))
        rows.append(row)
    return rows


def trend_verdicts(rows: list[dict]) -> dict:
    """Per model: whether its distance to break-up (or to the torus where none broke up) falls from the lowest
    to the highest Re_c by more than the sum of the two standard errors (module rules)."""
    out = {}
    for label in MODELS:
        mine = sorted((r for r in rows if r["model"] == label), key=lambda r: r["Re_c"])
        if len(mine) < 2:
            continue
        rule = "broken" if all(r["broken_count"] for r in mine) else "torus"
        low, high = mine[0], mine[-1]
        if not (low[f"{rule}_count"] and high[f"{rule}_count"]):
            out[label] = {"rule": rule, "verdict": "no verdict (the rule was not met at both ends)", "drop": float("nan")}
            continue
        drop = low[rule] - high[rule]
        spread = low[f"{rule}_error"] + high[f"{rule}_error"]
        verdict = "reproduces the trend" if drop > spread else "does not reproduce the trend"
        out[label] = {"rule": rule, "verdict": verdict, "drop": drop, "spread": spread,
                      "ratio": high[rule] / low[rule] if low[rule] else float("nan")}
    return out


# the macro cloud's runs here: the model with cloud-scale inertia, and the Stokes limit (Re_c → 0) as the baseline.
# The slip-convected field is left to docs/experiments-pignatel.md's 40 R0: 160 R0 would cost ≈ 52 min (775 s for
# 40 R0 there), and its cloud drag has no cloud-scale inertia (docs/validation.md) — its ladder rungs below 0.7 stay
# with Stokes'.
MACRO_MODELS = ("far-field, particle Oseenlets", "Stokes")
# The macro cloud is followed this far (R0 at the Hadamard–Rybczynski speed, as the ladder counts), four times the
# config's stated 40 R0: the ladder's particle-convected rung at the same Re_c (0.7) broke up after 48 ± 2 R0 of
# real fall, which took 115 R0 at that speed. Fixed before the run; 1600 steps of N0 = 16000 (≈ 1.4 s a step,
# treecode, 2-core Zen 3). Frames as the config's, one per R0.
MACRO_FALL_R0 = 160.0


def build_breakup(out: Path, runs_dir: Path, say=print, seeds: int = LADDER_SEEDS, n0: int = LADDER_N0,
                  max_fall_r0: float = MAX_FALL_R0, re_cs=LADDER_RE_C, models=tuple(MODELS),
                  macro: bool = True) -> Path:
    """Run the ladder (finished runs are reused) → ``out``/docs/experiments-breakup.md and
    ``out``/experiments/breakup_ladder.png. The Stokes model does not depend on Re_c: it runs once, at the
    lowest rung, as the baseline. ``macro``: also Pignatel et al.'s macro cloud (configs/pignatel/
    pignatel_macro.yaml, N0 = 16000) with each of MACRO_MODELS, followed MACRO_FALL_R0 and reduced by the same rules
    (its 40-R0 runs with the slip model are in docs/experiments-pignatel.md)."""
    started = time.perf_counter()
    results, errors = {}, {}
    for label in models:
        for re_c in (re_cs[:1] if label == "Stokes" else re_cs):
            say(f"breakup ladder: {label}, Re_c = {re_c:g}")
            series, error = _run_and_reduce(ladder_sweep(label, re_c, seeds, n0, max_fall_r0), runs_dir)
            if error is None:
                results[(label, re_c)] = series
            else:
                errors[(label, re_c)] = error
    macro_rows = {model: _run_macro(runs_dir, say, model) for model in MACRO_MODELS} if macro else {}
    rows = summarise_ladder(results)
    verdicts = trend_verdicts(rows)
    figure = Path(out) / "experiments" / "breakup_ladder.png"
    _figure(results, figure)
    text = breakup_report(rows, verdicts, errors, time.perf_counter() - started, n0, seeds, max_fall_r0, macro_rows)
    path = Path(out) / "docs" / "experiments-breakup.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _run_and_reduce(sweep, runs_dir: Path) -> tuple[list[BreakupSeries], str | None]:
    """Run a sweep's unfinished jobs (finished ones are reused) and reduce every seed; or its first error."""
    from ..inputs.sweep import jobs
    from ..io.trajectory import read_trajectory
    from ..run.runner import job_path, run_sweep
    from .laboratory_report import sweep_failures

    failures = sweep_failures(run_sweep(sweep, runs_dir))
    if failures:
        return [], failures[0]
    series = []
    for job in jobs(sweep):
        with read_trajectory(job_path(runs_dir, sweep, job)) as ds:
            series.append(reduce_breakup(ds.load()))
    return series, None


def _run_macro(runs_dir: Path, say, model: str) -> dict:
    """Pignatel's macro cloud with ``model`` (a MACRO_MODELS label): one row of the module's measures at the end of its
    run, or its error."""
    from ..inputs.sweep import load_sweep
    from .laboratory import config_path
    from .laboratory_report import PIGNATEL_MODELS, _slug

    sweep = _macro_sweep(load_sweep(config_path("pignatel_macro", "pignatel")),
                         f"pignatel_macro-{_slug(model)}-{MACRO_FALL_R0:g}r0", PIGNATEL_MODELS[model])
    say(f"breakup: Pignatel's macro cloud, {model}")
    series, error = _run_and_reduce(sweep, runs_dir)
    if error is not None:
        return {"error": error}
    row = {"seeds": len(series), "wall": float(np.mean([s.wall for s in series])),
           "fallen": float(np.mean([s.fallen[-1] for s in series]))}
    for name in ("aspect", "hole", "largest", "droplets", "torus_radius", "leaked"):
        row[name] = float(np.mean([getattr(s, name)[-1] for s in series]))
    for rule in ("flat", "torus", "broken"):
        row[rule] = _mean_and_error([first_distance(s, rule) for s in series])
    return row


def _macro_sweep(sweep, name: str, overrides: dict):
    """The config's sweep with a model's overrides, followed MACRO_FALL_R0 instead of its stated 40 R0 (its
    step and frame interval kept; t_end a whole number of frames)."""
    from .laboratory_report import _pignatel_variant

    variant = _pignatel_variant(sweep, name, overrides)
    data = variant.model_dump(mode="json", exclude_unset=True)
    per_r0 = 0.5 / (1.2 * variant.case.N0 * variant.case.eps)  # time to fall one R0 = L/2 at that speed
    frame = variant.numerics.output_every
    data["numerics"] = {**data["numerics"], "t_end": round(MACRO_FALL_R0 * per_r0 / frame) * frame}
    return type(sweep).model_validate(data)


def _figure(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    colours = {"Stokes": "k", "far-field, slip Oseenlets": "tab:blue", "far-field, particle Oseenlets": "tab:red"}
    for (label, re_c), series in results.items():
        for k, s in enumerate(series):
            style = dict(color=colours[label], alpha=0.35 + 0.65 * re_c / max(LADDER_RE_C), lw=1)
            tag = f"{label}, Re_c = {re_c:g}" if k == 0 else None
            axes[0].plot(s.fallen, s.aspect, label=tag, **style)
            axes[1].plot(s.fallen, s.hole, **style)
            axes[2].plot(s.fallen, s.largest, **style)
    for ax, name in zip(axes, ("aspect (RMS vertical / horizontal)", "hole (share near the axis / sphere's)",
                               "largest linked group / cloud")):
        ax.set_xlabel("fallen (R0)")
        ax.set_ylabel(name)
    from .laboratory import FLAT_ASPECT, TORUS_HOLE

    axes[0].axhline(FLAT_ASPECT, ls=":", c="grey")
    axes[1].axhline(TORUS_HOLE, ls=":", c="grey")
    axes[2].axhline(BREAKUP_SHARE, ls=":", c="grey")
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(mean: float, error: float, count: int, seeds: int, followed: float) -> str:
    if not count:
        return f"> {followed:.0f}"
    text = f"{mean:.0f} ± {error:.0f}" if count > 1 else f"{mean:.0f}"
    return text if count == seeds else f"{text} ({count} of {seeds})"


def breakup_report(rows: list[dict], verdicts: dict, errors: dict, seconds: float, n0: int, seeds: int,
                   max_fall_r0: float, macro_rows: dict | None = None) -> str:
    from ..io.provenance import machine_description
    from .laboratory import FLAT_ASPECT, LEAK_HEIGHT, TORUS_HOLE

    lines = ["# Break-up at finite Reynolds number: a Re_c ladder", "",
             f"Generated by `make pignatel` (`segdrop experiments --breakup`); {machine_description()}, "
             f"{seconds / 60:.1f} min for this build (finished runs are reused). Rules, fixed in "
             "`segdrop/studies/breakup.py` before the runs: "
             f"N0 = {n0} equal particles at φ = {LADDER_PHI:g}, Re_d = 2 Re_c (Pignatel's radius-based Re_c at the "
             f"Hadamard–Rybczynski speed), each model with its defaults (all overdamped: St ~ 1e-5), {seeds} seeds, "
             f"followed {max_fall_r0:g} R0 at that speed (0.05 L a step, a frame every {FRAME_FALL_R0:g} R0). "
             f"Leaked: more than {LEAK_HEIGHT:g} L above the median height. Flattened: aspect below {FLAT_ASPECT:g}. "
             f"Torus: hole below {TORUS_HOLE:g}. Linked: centres within {LINK_SPACING:g} initial mean spacings. "
             f"**Broken up**: the largest linked group holds less than {BREAKUP_SHARE:.0%} of the cloud proper; "
             f"droplets: groups of at least {DROPLET_SHARE:.0%}. Distances are the cloud's median fall at the "
             "first frame where each rule holds, mean ± standard error over the seeds that met it.", "",
             "Published (Pignatel, Nicolas & Guazzelli 2011, abstract): the cloud flattens, becomes a torus, widens "
             "and breaks into droplets as at zero inertia, and \"the evolution of the cloud deformation is "
             "accelerated as inertia is increased\". Their Fig. 12's values were not available to this build, so "
             "the comparison is with that trend's direction, by the rule in the module.", "",
             "| model | Re_c | to flatten (R0) | to torus (R0) | to break-up (R0) | droplets at the end | "
             "torus radius at the end (R0) | leaked % | followed (R0) | wall per run (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (list(MODELS).index(r["model"]), r["Re_c"])):
        re_c = "→ 0 (any)" if r["model"] == "Stokes" else f"{r['Re_c']:g}"
        lines.append(f"| {r['model']} | {re_c} | {_fmt(r['flat'], r['flat_error'], r['flat_count'], r['seeds'], r['followed'])} | "
                     f"{_fmt(r['torus'], r['torus_error'], r['torus_count'], r['seeds'], r['followed'])} | "
                     f"{_fmt(r['broken'], r['broken_error'], r['broken_count'], r['seeds'], r['followed'])} | "
                     f"{r['droplets']:.1f} | {r['torus_radius']:.2f} | {r['leaked']:.1f} | {r['followed']:.0f} | "
                     f"{r['wall']:.0f} |")
    for (label, re_c), message in errors.items():
        lines.append(f"| {label} | {re_c:g} | cannot run: {message[:160]} | | | | | | | |")
    lines += ["", "Trend (module rule: the distance falls from the lowest to the highest Re_c by more than the sum of "
              "the two standard errors):", ""]
    for label, v in verdicts.items():
        if math.isfinite(v.get("drop", float("nan"))):
            lines.append(f"* {label}: {v['verdict']} — distance to {'break-up' if v['rule'] == 'broken' else 'the torus'} "
                         f"{v['drop']:+.0f} R0 shorter at the top rung (× {v['ratio']:.2f}; seeds' spread {v['spread']:.0f} R0)")
        else:
            lines.append(f"* {label}: {v['verdict']}")
    lines += ["", "![the ladder: aspect, hole and the largest group against the fall](../experiments/breakup_ladder.png)", ""]
    if macro_rows:
        from .laboratory import SIGNIFICANT_LEAK

        lines += ["## Pignatel's macro cloud, followed to break-up", "",
                  f"configs/pignatel/pignatel_macro.yaml (N0 = 16000, φ = 6%, Re_c = 0.7 published, Re_d = 3.07: "
                  f"1.54 at the Hadamard–Rybczynski speed), followed {MACRO_FALL_R0:g} R0 at that speed (four times the "
                  "config's stated 40 R0; a rule fixed in this module before the runs), one seed, the rules above. "
                  "Observed by Pignatel et al.: it flattens, becomes a torus and breaks into droplets without "
                  "significant leakage. The slip-convected model is not run this far (module rule MACRO_MODELS: "
                  "≈ 52 min; docs/experiments-pignatel.md has its 40 R0).", "",
                  "| model | fallen (R0) | to flatten (R0) | to torus (R0) | to break-up (R0) | aspect | hole | largest group "
                  "| droplets | torus radius (R0) | leaked % | wall per run (s) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        verdict_lines = []
        for model, r in macro_rows.items():
            if "error" in r:
                lines.append(f"| {model} | cannot run: {r['error'][:200]} |" + " |" * 10)
                continue
            cell = {rule: _fmt(*r[rule], r["seeds"], r["fallen"]) for rule in ("flat", "torus", "broken")}
            lines.append(f"| {model} | {r['fallen']:.1f} | {cell['flat']} | {cell['torus']} | {cell['broken']} | "
                         f"{r['aspect']:.2f} | {r['hole']:.2f} | {r['largest']:.2f} | {r['droplets']:.0f} | "
                         f"{r['torus_radius']:.2f} | {r['leaked']:.1f} | {r['wall']:.0f} |")
            met = [name for name, rule in (("flattens", "flat"), ("becomes a torus", "torus"), ("breaks up", "broken"))
                   if r[rule][2]]
            significant = r["leaked"] > SIGNIFICANT_LEAK
            shape = ", ".join(met) if met else "neither flattens nor breaks up"
            when = f" (break-up after {r['broken'][0]:.0f} R0 of fall)" if r["broken"][2] else ""
            leakage = "significant, where Pignatel et al. saw none" if significant else "not significant, as observed"
            verdict_lines.append(f"* {model}: {shape}{when}; leakage {r['leaked']:.1f}% — {leakage}")
        lines += ["", *verdict_lines, ""]
    return "\n".join(lines) + "\n"
