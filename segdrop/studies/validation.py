"""Validation against physics that does not depend on the thesis (`make validation`).

Each case returns plain numbers (ensembles over seeds with their spread); `segdrop validate-physics`
(``make validation``) writes them to docs/validation.md with plots. Tests run smoke versions.
"""
from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from ..io.atomic import write_text_atomically
from ..analysis import observables as analysis
from ..model import theory
from ..inputs.sweep import ResolvedCase
from ..inputs.schema import Case, Numerics
from ..model.far_field import FluidVelocity, PairSum, gravity_slip
from ..model.scene import build_scene
from ..inputs.dimensionless import DROPLET_SPEEDUP, droplet_resolving_dt


def frozen_fall_velocities(case: Case, seed: int, tol: float = 1e-13) -> np.ndarray:
    """Particle velocities (N0, 3) of the initial (frozen) cloud of a case, contacts ignored."""
    scene = build_scene(ResolvedCase(case, Numerics(oseen_skip_tol=0.0), ()), seed)
    fluid = FluidVelocity(PairSum(scene.hydrodynamics), tol, 500)
    slip = gravity_slip(scene.population.settling_speed)
    return fluid(scene.positions, slip) + slip


def cloud_speed_slope(N0: int, eps: float, oseen_velocity: str, seed: int, re_step: float = 0.01) -> dict:
    """Measured and derived dV/dRe_d at Re_d → 0 of one frozen random cloud (uniform particles).

    Measured: Richardson extrapolation of the difference quotients at Re_d = h, 2h against the
    Stokes cloud (error O(h²)); derived: `theory` (uniform O(k) Oseenlet term).
    """
    base = dict(N0=N0, eps=eps, contact={"enabled": False})
    v_stokes = frozen_fall_velocities(Case(interaction="stokes", **base), seed)
    speed0 = -v_stokes[:, 1].mean()
    speeds = [-frozen_fall_velocities(Case(Re_d=m * re_step, oseen_velocity=oseen_velocity, **base), seed)[:, 1].mean()
              for m in (1, 2)]
    q1 = (speeds[0] - speed0) / re_step
    q2 = (speeds[1] - speed0) / (2 * re_step)
    derived = (theory.slip_cloud_speed_slope(N0) if oseen_velocity == "slip"
               else theory.particle_cloud_speed_slope(v_stokes))
    return {"measured": 2 * q1 - q2, "derived": derived, "stokes_speed": speed0,
            "drop": theory.drop_speed_slope(speed0 - 1.0)}


# ------------------------------------------------------------------------- ensembles and cases

THESIS_PHI = 300 * 0.04**3  # volume fraction of the thesis case, kept when N0 changes


def eps_at_thesis_phi(n0: int) -> float:
    """ε that keeps the thesis case's volume fraction N0 ε³ = 0.0192 at another N0."""
    return float((THESIS_PHI / n0) ** (1.0 / 3.0))


def length_ratio(case: Case) -> float:
    """Pignatel et al.'s ℓ/R₀ = (ν/U)/(L/2) = 2ν* = 2ε/Re_p."""
    re_p = 5.0 * case.Re_d / (6.0 * case.N0)
    return 2.0 * case.eps / re_p


def re_d_for_length_ratio(n0: int, eps: float, ratio: float) -> float:
    """Re_d that gives ℓ/R₀ = ratio (inverse of `length_ratio`)."""
    return 12.0 * eps * n0 / (5.0 * ratio)


@dataclass
class Ensemble:
    """One validation case: a case, numerics and seeds; `run` fills trajectories and wall time."""

    name: str
    case: Case
    numerics: Numerics
    seeds: int
    runs: list = field(default_factory=list)
    wall: float = 0.0

    def run(self) -> "Ensemble":
        from ..run.runner import simulate

        started = time.perf_counter()
        self.runs = [simulate(self.case, seed, self.numerics) for seed in range(self.seeds)]
        self.wall = time.perf_counter() - started
        return self

    @property
    def reduced(self) -> list[xr.Dataset]:
        return [analysis.reduce(ds) for ds in self.runs]


def fall_numerics(n0: int, eps: float, distance_r0: float, frames: int, slow: float = 1.0) -> Numerics:
    """Numerics for a run to a distance fallen (initial radii) at the droplet speed U_d,HR/slow:
    t_end from the distance, dt = 0.005 × 14.4/U_d (the thesis case's resolution of L/U_d)."""
    u_d = DROPLET_SPEEDUP * n0 * eps / slow
    t_end = 0.5 * distance_r0 / u_d
    dt = droplet_resolving_dt(u_d)
    return Numerics(t_end=t_end, output_every=t_end / frames, dt=dt)


def mean_sem(values) -> tuple[float, float, int]:
    """Mean, standard error and count of the finite values."""
    finite = [float(v) for v in values if math.isfinite(v)]
    if not finite:
        return math.nan, math.nan, 0
    sem = statistics.stdev(finite) / math.sqrt(len(finite)) if len(finite) > 1 else math.nan
    return statistics.fmean(finite), sem, len(finite)


def fmt(mean: float, sem: float, count: int | None = None, total: int | None = None, digits: int = 3) -> str:
    """'mean ± sem' (with 'k/n' seeds when some seeds saw no event)."""
    if not math.isfinite(mean):
        return "none" + (f" (0/{total})" if total else "")
    text = f"{mean:.{digits}g}" + (f" ± {sem:.2g}" if math.isfinite(sem) else "")
    if count is not None and total is not None and count < total:
        text += f" ({count}/{total} seeds)"
    return text


def series_mean(reduced: list[xr.Dataset], name: str, group: str = "all") -> np.ndarray:
    """Ensemble mean over seeds of one series (T,)."""
    return np.mean([r[name].sel(group=group).values for r in reduced], axis=0)


def at_time(t: np.ndarray, values: np.ndarray, when: float) -> float:
    """Linear interpolation of a series at time ``when`` (NaN outside the run)."""
    if when < t[0] or when > t[-1] + 1e-12:
        return math.nan
    return float(np.interp(when, t, values))


# ------------------------------------------------------------------------------ the thesis's statements

def thesis_metrics(ensemble: Ensemble, time_scale: float = 1.0) -> dict[str, float]:
    """Numbers behind the thesis's statements (SPEC §8) from an ensemble; ``time_scale`` maps the
    thesis's t* to ours (1: t* in L/U; 1/U_d,HR for the hypothesis that the thesis scaled t* with U_d)."""
    reduced = ensemble.reduced
    t = reduced[0]["time"].values
    v_ave = series_mean(reduced, "v_ave")
    p = series_mean(reduced, "P")
    ratio = series_mean(reduced, "U_d_ratio")
    window = t <= 1.4 * time_scale + 1e-12
    peak = int(np.argmax(np.where(window, v_ave, -np.inf)))
    late = (t >= 0.5 * time_scale) & (t <= 5.0 * time_scale)
    aspect = np.mean([at_time(t, analysis.fall_series(ds)["aspect"], 1.0 * time_scale) for ds in ensemble.runs])
    return {"v_ave_peak_t": float(t[peak] / time_scale), "v_ave_peak_gain": float(v_ave[peak] / v_ave[0]),
            "P_0.7": at_time(t, p, 0.7 * time_scale), "P_1": at_time(t, p, 1.0 * time_scale),
            "P_3": at_time(t, p, 3.0 * time_scale), "ratio_0.05": at_time(t, ratio, 0.05 * time_scale),
            "ratio_late": float(np.nanmean(ratio[late])) if late.any() else math.nan, "aspect_1": float(aspect)}


STATEMENTS = (
    ("v_ave peaks at t* ≈ 0.7, well above its start (Fig. 18)",
     lambda m: 0.35 <= m["v_ave_peak_t"] <= 1.4 and m["v_ave_peak_gain"] >= 1.1,
     lambda m: f"peak at t*={m['v_ave_peak_t']:.2g}, ×{m['v_ave_peak_gain']:.2f}"),
    ("P ≈ 100% until t* ≈ 0.7 (Fig. 19a)", lambda m: m["P_0.7"] >= 95.0, lambda m: f"P(0.7)={m['P_0.7']:.0f}%"),
    ("then a gradual decrease (Fig. 19a)", lambda m: m["P_3"] >= 50.0 and m["P_3"] < m["P_0.7"] - 5,
     lambda m: f"P(3)={m['P_3']:.0f}%"),
    ("U_d/((6/5)Nε) a bit below 1, within ~30% (Fig. 19b)",
     lambda m: 0.7 <= m["ratio_0.05"] <= 1.0 and 0.7 <= m["ratio_late"] <= 1.3,
     lambda m: f"{m['ratio_0.05']:.2f} at t*=0.05, {m['ratio_late']:.2f} over [0.5, 5]"),
    ("falls as a ball, slight flattening (Fig. 16)", lambda m: m["aspect_1"] <= 1.3,
     lambda m: f"aspect(1)={m['aspect_1']:.2f}"),
)


def statement_rows(metrics: dict[str, float]) -> list[tuple[str, bool, str]]:
    return [(text, bool(test(metrics)), show(metrics)) for text, test, show in STATEMENTS]


def re_d_dependence(metrics_by_re: dict[float, dict]) -> tuple[bool, str]:
    """'little Re_d dependence': P(1) spread over the Re_d values ≤ 10 percentage points."""
    values = [m["P_1"] for m in metrics_by_re.values()]
    spread = max(values) - min(values)
    return spread <= 10.0, f"P(1) = {', '.join(f'{v:.0f}' for v in values)}% (spread {spread:.0f})"


# ------------------------------------------------------------------------------------ the run

@dataclass(frozen=True)
class Scale:
    """Sizes of `make validation` (full) and of its CI smoke version."""

    law_n0: tuple = (300, 1000)
    law_seeds: int = 8
    cloud_n0: tuple = (300, 1000, 3000)
    seeds: int = 5
    cloud_distance: float = 150.0  # initial radii
    regime_n0: int = 300
    regime_distance: float = 60.0
    frames: int = 120
    thesis_n0: int = 300
    thesis_t_end: float = 5.0


FULL = Scale()
SMOKE = Scale(law_n0=(40,), law_seeds=2, cloud_n0=(40, 80), seeds=2, cloud_distance=6.0, regime_n0=40,
              regime_distance=4.0, frames=8, thesis_n0=40, thesis_t_end=0.3)


def law_results(scale: Scale) -> dict:
    """(a) measured vs derived O(Re_d) slopes, and V(Re_d) curves at the smallest N0 for the plot."""
    out = {"slopes": [], "curves": {}}
    for n0 in scale.law_n0:
        for variant in ("slip", "particle"):
            rows = [cloud_speed_slope(n0, 0.04, variant, seed) for seed in range(scale.law_seeds)]
            measured = [r["measured"] for r in rows]
            derived = [r["derived"] for r in rows]
            out["slopes"].append({"N0": n0, "variant": variant, "measured": mean_sem(measured),
                                  "derived": mean_sem(derived), "drop": mean_sem([r["drop"] for r in rows]),
                                  "worst_seed": max(abs(a / b - 1) for a, b in zip(measured, derived))})
    n0 = scale.law_n0[0]
    grid = np.array([0.0, 0.05, 0.1, 0.15, 0.2])
    base = dict(N0=n0, contact={"enabled": False})
    for variant in ("slip", "particle"):
        speeds = []
        for re_d in grid:
            case = Case(interaction="stokes", **base) if re_d == 0 else Case(Re_d=re_d, oseen_velocity=variant, **base)
            speeds.append(np.mean([-frozen_fall_velocities(case, s)[:, 1].mean() for s in range(scale.law_seeds)]))
        out["curves"][variant] = (grid, np.array(speeds))
    return out


def cloud_results(scale: Scale) -> list[dict]:
    """(b) Stokes clouds at the thesis's volume fraction: events and shape against distance fallen."""
    rows = []
    for n0 in scale.cloud_n0:
        eps = eps_at_thesis_phi(n0)
        case = Case(N0=n0, eps=eps, interaction="stokes")
        ens = Ensemble(f"stokes N0={n0}", case, fall_numerics(n0, eps, scale.cloud_distance, scale.frames),
                       scale.seeds).run()
        shapes = [analysis.fall_series(ds) for ds in ens.runs]
        rows.append({"N0": n0, "eps": eps, "ensemble": ens, "events": [analysis.fall_events(s) for s in shapes],
                     "shapes": shapes})
    return rows


def regime_results(scale: Scale) -> list[dict]:
    """(c) Pignatel et al.'s regimes ℓ/R₀ ≈ 1 and ≈ 20, both variants; and Re_d growing at ℓ/R₀ ≫ 1."""
    n0, eps = scale.regime_n0, 0.04
    settings = [("ℓ/R₀ = 1", re_d_for_length_ratio(n0, eps, 1.0)), ("ℓ/R₀ = 20", re_d_for_length_ratio(n0, eps, 20.0))]
    settings += [(f"Re_d = {r:g}", r) for r in (0.5, 1.0, 2.0)]
    rows = []
    for label, re_d in settings:
        for variant in ("slip", "particle"):
            case = Case(N0=n0, eps=eps, Re_d=re_d, oseen_velocity=variant, dynamics="overdamped")
            slow = 1.0 + theory.DROP_DRAG_SLOPE * re_d if variant == "particle" else 1.0
            ens = Ensemble(f"{label} {variant}", case,
                           fall_numerics(n0, eps, scale.regime_distance, scale.frames, slow), scale.seeds).run()
            shapes = [analysis.fall_series(ds) for ds in ens.runs]
            rows.append({"label": label, "Re_d": re_d, "ratio": length_ratio(case), "variant": variant,
                         "ensemble": ens, "events": [analysis.fall_events(s) for s in shapes], "shapes": shapes})
    return rows


THESIS_UNIFORM_RE = (10.0, 58.0, 144.0, 360.0)


def thesis_results(scale: Scale) -> dict:
    """(d, e) the uniform thesis cases under slip and particle, and the thesis-difference hypotheses,
    each reduced to the numbers behind the thesis's statements."""
    numerics = Numerics(t_end=scale.thesis_t_end, output_every=min(0.05, scale.thesis_t_end / 6))
    base = dict(N0=scale.thesis_n0, dynamics="overdamped")
    out: dict = {"variants": {}, "hypotheses": {}}
    for variant in ("slip", "particle"):
        out["variants"][variant] = {
            re_d: thesis_metrics(Ensemble(f"{variant} Re_d={re_d:g}", Case(Re_d=re_d, oseen_velocity=variant, **base),
                                          numerics, scale.seeds).run()) for re_d in THESIS_UNIFORM_RE}
    # screening length too long by L/a = 2/ε: the thesis's Re_d evaluated as Re_d ε/2
    out["hypotheses"]["screening length × L/a"] = {
        re_d: thesis_metrics(Ensemble(f"screening Re_d={re_d:g}", Case(Re_d=re_d * 0.02, **base), numerics,
                                      scale.seeds).run()) for re_d in THESIS_UNIFORM_RE[1:]}
    # t* in units of L/U_d,HR instead of L/U: the thesis's t* = 0.7 is our t* = 0.7/U_d,HR
    u_d = DROPLET_SPEEDUP * scale.thesis_n0 * 0.04
    short = Numerics(t_end=5.0 / u_d, output_every=0.05 / u_d)
    out["hypotheses"]["t* scaled with U_d"] = {
        re_d: thesis_metrics(Ensemble(f"U_d time Re_d={re_d:g}", Case(Re_d=re_d, **base), short, scale.seeds).run(),
                             time_scale=1.0 / u_d) for re_d in THESIS_UNIFORM_RE}
    # released into a quiescent liquid with the fluid velocity one coarse fluid step late
    for step in (0.35, 0.7):
        lagged = numerics.model_copy(update={"fluid_step": step})
        out["hypotheses"][f"fluid step {step:g}, lagged"] = {
            re_d: thesis_metrics(Ensemble(f"lag {step} Re_d={re_d:g}", Case(Re_d=re_d, **base), lagged,
                                          scale.seeds).run()) for re_d in (10.0, 144.0)}
    return out


SEGREGATION_CASES = (("β = 0.5", dict(beta=0.5, population="two_kinds"), "light", "heavy"),
                     ("α = 0.57", dict(alpha=0.57, population="two_kinds"), "small", "large"),
                     ("σ = 0.4, 5 bins", dict(sigma=0.4, bins=5), "bin1", "bin5"))


def segregation_results(scale: Scale) -> dict:
    """Figs 21–25, 29–31: the slow group's G and P against the fast group's, both variants."""
    numerics = Numerics(t_end=scale.thesis_t_end, output_every=min(0.05, scale.thesis_t_end / 6))
    out = {}
    for label, extra, slow, fast in SEGREGATION_CASES:
        for variant in ("slip", "particle"):
            case = Case(N0=scale.thesis_n0, Re_d=10.0, dynamics="overdamped", oseen_velocity=variant, **extra)
            reduced = Ensemble(f"{label} {variant}", case, numerics, scale.seeds).run().reduced
            t = reduced[0]["time"].values
            g = series_mean(reduced, "G", slow)
            k = int(np.nanargmax(g))
            out[(label, variant)] = {"G_max": float(g[k]), "G_max_t": float(t[k]),
                                     "P_slow_end": float(series_mean(reduced, "P", slow)[-1]),
                                     "P_fast_end": float(series_mean(reduced, "P", fast)[-1]), "t_end": float(t[-1])}
    return out


def report(law: dict, clouds: list, regimes: list, thesis: dict, segregation: dict, scale: Scale, wall: float,
           machine: str, figures: dict[str, str]) -> str:
    """docs/validation.md text from the measured results."""
    lines = ["# Validation against physics that does not depend on the thesis", "",
             f"Written by `make validation` (`segdrop validation`) on {machine}; {wall / 60:.1f} min wall. Every "
             f"number is an ensemble over seeds (mean ± standard error; {scale.seeds} seeds unless noted). "
             "Nothing here was tuned: each variant runs with the defaults and the verdict rules below were "
             "fixed in `segdrop/studies/validation.py` before the runs.", "",
             "Dense droplets (φ to 0.6, Stokesian dynamics against the far-field model): "
             "[validation-dense.md](validation-dense.md), `make validation-dense`.", ""]
    lines += ["## Verdicts", "", "| case | literature / analytic | slip | particle |", "|---|---|---|---|"]
    law_ok = {v: all(r["worst_seed"] < 0.02 for r in law["slopes"] if r["variant"] == v) for v in ("slip", "particle")}
    lines.append("| (a) O(Re_d) cloud-speed law | slope derived from the uniform O(k) Oseenlet term; drop: −(5/32)U_d "
                 f"(Taylor & Acrivos) | {'agrees' if law_ok['slip'] else 'differs'} with its derived slope (−5/32, no "
                 f"cloud-scale inertia) | {'agrees' if law_ok['particle'] else 'differs'} with its derived slope, "
                 "≈ the drop's |")
    tail_first = all(e["tail"] <= min((e[k] for k in ("aspect", "torus", "breakup") if math.isfinite(e[k])),
                                      default=math.inf)
                     for c in clouds for e in c["events"] if math.isfinite(e["tail"]))
    stages = "; ".join(f"N0 = {c['N0']}: " + ", ".join(
        f"{k} {sum(math.isfinite(e[k]) for e in c['events'])}/{len(c['events'])}" for k in ("tail", "aspect", "torus", "breakup"))
        for c in clouds)
    lines.append(f"| (b) Stokes clouds (`interaction: stokes`) | a tail leaks from the rear; the cloud flattens, opens "
                 f"into a torus and breaks up (Nitsche & Batchelor 1997; Metzger et al. 2007) | tail first in every run: "
                 f"{'yes' if tail_first else 'no'}; stages reached within {scale.cloud_distance:g} R₀ — {stages} | – |")
    flat = {}
    for r in regimes:
        if r["label"] in ("ℓ/R₀ = 1", "ℓ/R₀ = 20"):
            flat[(r["label"], r["variant"])] = mean_sem([e["aspect"] for e in r["events"]])
    lines.append("| (c) Pignatel et al. 2011 regimes | more inertia: faster flattening, torus and break-up | "
                 + " | ".join(
                     f"aspect 1.5 after {fmt(*flat[('ℓ/R₀ = 1', v)][:2])} R₀ at ℓ/R₀ = 1, "
                     f"{fmt(*flat[('ℓ/R₀ = 20', v)][:2])} R₀ at ℓ/R₀ = 20" for v in ("slip", "particle")) + " |")
    lines.append("| (d) thesis statements, uniform N0 = 300 | thesis Ch. 4 | see the statement table | see the statement table |")
    lines.append("")
    # (a)
    lines += ["## (a) The O(Re_d) law of a frozen random cloud", "",
              "Mean initial fall speed V of N0 uniform spheres (ε = 0.04, contacts off) against Re_d; measured slope "
              "dV/dRe_d by Richardson extrapolation from Re_d = 0.01, 0.02 against the Stokes cloud; derived from "
              "the uniform O(k) term (`segdrop/model/theory.py`, docs/decisions.md). Drop: the Taylor–Acrivos O(Re) drag "
              "of a drop of viscosity ratio 1, dU_d/dRe_d = −(5/32)U_d, with U_d = V − 1.", "",
              "| N0 | variant | measured | derived | worst seed: abs(measured/derived − 1) | drop law | seeds |",
              "|---|---|---|---|---|---|---|"]
    for r in law["slopes"]:
        lines.append(f"| {r['N0']} | {r['variant']} | {fmt(*r['measured'][:2], digits=5)} | {fmt(*r['derived'][:2], digits=5)} | "
                     f"{r['worst_seed']:.2e} | {fmt(*r['drop'][:2], digits=4)} | {r['measured'][2]} |")
    lines += ["", f"![law]({figures['law']})", ""]
    # (b)
    lines += ["## (b) Stokes clouds", "",
              "`interaction: stokes` (Stokeslet + doublet, no inertia), the thesis's volume fraction "
              f"φ = {THESIS_PHI:.4f} (ε = (φ/N0)^(1/3)), contacts on, run to {scale.cloud_distance:g} initial "
              "radii R₀ at U_d,HR. Distance fallen (R₀) at each event (definitions in `segdrop/analysis/observables.py`: tail = "
              "P < 99%; flattening = main cloud's horizontal/vertical RMS extent ≥ 1.5; torus = under 5% of the "
              "main cloud within half its RMS radius of the axis; break-up = two clouds of ≥ 10% of N0, linked at "
              "2 × the initial spacing).", "",
              "| N0 | ε | tail onset | aspect 1.5 | torus | break-up | wall s |", "|---|---|---|---|---|---|---|"]
    for c in clouds:
        cells = []
        for k in ("tail", "aspect", "torus", "breakup"):
            m, s, n = mean_sem([e[k] for e in c["events"]])
            cells.append(fmt(m, s, n, len(c["events"])))
        lines.append(f"| {c['N0']} | {c['eps']:.4f} | " + " | ".join(cells) + f" | {c['ensemble'].wall:.0f} |")
    lines += ["", f"![clouds]({figures['clouds']})", ""]
    # (c)
    lines += ["## (c) Pignatel, Nicolas & Guazzelli's regimes", "",
              f"N0 = {scale.regime_n0}, ε = 0.04 (their simulations used N = 2000 at ℓ/R₀ ≈ 1 and 7500 at ≈ 20; "
              "the particle variant's fixed point costs ≈ 6 pair sums per evaluation, so the N that fits the "
              "60-minute budget is used), overdamped. ℓ/R₀ = 2ε/Re_p. Distances in R₀.", "",
              "| setting | Re_d | ℓ/R₀ | variant | leaked at the end % | aspect 1.5 | torus | break-up | fallen |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in regimes:
        leaked = mean_sem([100.0 - s["P"][-1] for s in r["shapes"]])
        fallen = mean_sem([s["fallen"][-1] for s in r["shapes"]])
        cells = [fmt(*mean_sem([e[k] for e in r["events"]])[:2], mean_sem([e[k] for e in r["events"]])[2],
                     len(r["events"])) for k in ("aspect", "torus", "breakup")]
        lines.append(f"| {r['label']} | {r['Re_d']:.3g} | {r['ratio']:.3g} | {r['variant']} | {fmt(*leaked[:2])} | "
                     + " | ".join(cells) + f" | {fmt(*fallen[:2])} |")
    lines += ["", f"![regimes]({figures['regimes']})", ""]
    # (d, e)
    lines += ["## (d, e) The thesis's statements: slip, particle and the thesis-difference hypotheses", "",
              f"Uniform N0 = {scale.thesis_n0}, ε = 0.04, overdamped (St ≤ 6.7e-3 for every Re_d here, so the "
              f"inertial model differs by O(St)), t* ≤ {scale.thesis_t_end:g}. Each cell: the measured numbers and "
              "whether the thesis's statement holds under the rule in `segdrop/studies/validation.py` (STATEMENTS).", ""]
    models = [(f"{v}", thesis["variants"][v]) for v in ("slip", "particle")]
    models += [(f"hypothesis: {k}", v) for k, v in thesis["hypotheses"].items()]
    header = "| model | Re_d | " + " | ".join(s[0] for s in STATEMENTS) + " |"
    lines += [header, "|" + "---|" * (len(STATEMENTS) + 2)]
    summary = []
    for name, by_re in models:
        held = 0
        total = 0
        for re_d, m in by_re.items():
            rows = statement_rows(m)
            held += sum(ok for _, ok, _ in rows)
            total += len(rows)
            lines.append(f"| {name} | {re_d:g} | " + " | ".join(f"{'✓' if ok else '✗'} {shown}" for _, ok, shown in rows) + " |")
        ok, shown = re_d_dependence(by_re)
        summary.append((name, held, total, ok, shown))
    lines += ["", "| model | statements reproduced | 'little Re_d dependence' (P(1) spread ≤ 10 points) | verdict |",
              "|---|---|---|---|"]
    for name, held, total, ok, shown in summary:
        verdict = "reproduces the thesis" if held == total and ok else (
            "partly" if held >= total / 2 else "fails")
        lines.append(f"| {name} | {held}/{total} | {'✓' if ok else '✗'} {shown} | {verdict} |")
    lines += ["", "### Segregation (Figs 21–25, 29–31), Re_d = 10", "",
              "| case | variant | max G of the slow group (at t*) | P slow / fast at the end % |", "|---|---|---|---|"]
    for (label, variant), m in segregation.items():
        lines.append(f"| {label} | {variant} | {m['G_max']:.2f} (t* = {m['G_max_t']:.2g}) | "
                     f"{m['P_slow_end']:.0f} / {m['P_fast_end']:.0f} (t* = {m['t_end']:g}) |")
    lines += ["", "The thesis: G_light peaks near t* ≈ 2 and grows with β up to 0.5; the slow (light, small, "
              "slow-bin) particles leave first.", ""]
    return "\n".join(lines) + "\n"


def run_validation(root: Path, smoke: bool = False) -> Path:
    """Run every validation case and write ``root/docs/validation.md`` and ``root/validation/*.png``."""
    from ..io.provenance import machine_description
    from ..analysis.figures import validation_law_plot, validation_shape_plot

    import sys

    scale = SMOKE if smoke else FULL
    started = time.perf_counter()

    def stage(name, compute):
        print(f"[{time.perf_counter() - started:7.0f} s] validation: {name} …", file=sys.stderr, flush=True)
        return compute(scale)

    law = stage("(a) O(Re_d) law", law_results)
    clouds = stage("(b) Stokes clouds", cloud_results)
    regimes = stage("(c) Pignatel et al. regimes", regime_results)
    thesis = stage("(d, e) thesis statements and hypotheses", thesis_results)
    segregation = stage("segregation", segregation_results)
    pictures = Path(root) / "validation"
    pictures.mkdir(parents=True, exist_ok=True)
    validation_law_plot(law, pictures / "law.png")
    validation_shape_plot(clouds, "N0", pictures / "clouds.png", "Stokes clouds: leakage and flattening")
    validation_shape_plot(regimes, "label", pictures / "regimes.png", "Pignatel et al. regimes and Re_d at ℓ/R₀ ≫ 1")
    text = report(law, clouds, regimes, thesis, segregation, scale, time.perf_counter() - started,
                  machine_description(), {k: f"../validation/{k}.png" for k in ("law", "clouds", "regimes")})
    doc = Path(root) / "docs" / "validation.md"
    doc.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomically(doc, text)
