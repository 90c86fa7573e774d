"""The laboratory comparison (`segdrop experiments`, `make experiments`): the thesis's own experiments
(Chapter 5, sets 1–3) simulated from their published parameters with every segdrop model that applies,
and compared with what was measured — under rules fixed here, before any run:

* **Models**, each with its defaults: the far-field model with slip-convected Oseenlets (the thesis's
  eq. 3.1), with particle-convected Oseenlets, and Stokes (no inertia) — all three beyond their volume
  fraction limit (``dense_far_field``), and the report says so — and the dense-droplet model these
  φ ≈ 0.5 droplets call for, Stokesian dynamics (``hydrodynamics: stokesian``: lubrication and the RPY
  grand resistance over the slip-Oseenlet far field), added with its defaults after the first three had
  run, under the same rules, unchanged.
* **Fall velocity over eq. 2.9** (Fig. 41): the droplet is the largest group of particles linked by
  surface gaps smaller than TAIL_GAP mean diameters (the "visual gap" of the thesis, made
  measurable: in its photos a gap of a particle diameter is plainly seen, a smaller one not always);
  U_d is the fall speed of that group's centroid (the smoothed derivative of `analysis`), N(t) its
  particle count, and the ratio U_d/((6/5) N(t) ε) is taken over the run after the first 10% of it
  (the thesis's analysis starts from a formed spherical droplet). The simulation is unbounded; the
  vessel slows the droplet by the Haberman–Sayre factor (`experiment.wall_factor`), applied to the
  simulated speed before comparing.
* **Tail fraction of each kind** (Fig. 40): the share of each kind's particles separated from the
  droplet group and above its centroid, over time; those separated *below* it (fallen out ahead, which
  the photos do not show) are counted apart as "ahead".
* **Which kind dominates the tail**: the kind with the larger tail fraction, time-averaged over the
  second half of the run.
* **Verdict**: the simulated mean ratio agrees with the measured one when it lies within the
  measurement's stated uncertainty (±0.16, ±0.03, ±0.25); the dominant tail kind agrees when it is
  the measured one (the lighter/smaller kind in every set).
* **Fluid density**: not given in the thesis; 1.05 g/cm³ assumed, and the default model is rerun at
  1.00 and 1.10 g/cm³ to show how much the results move.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

TAIL_GAP = 1.0  # surface gap (in mean diameters) beyond which a particle is separate from the droplet
SKIP_FRACTION = 0.1  # the first part of the run, left out of the time-averaged ratio
SETS = {  # thesis Fig. 41 and §5.2: measured fall velocity / eq. 2.9, its uncertainty; the dominant tail kind
    "faletra_set1": dict(ratio=0.65, uncertainty=0.16, dominant=0, title="set 1: A & B (sizes differ)"),
    "faletra_set2": dict(ratio=0.60, uncertainty=0.03, dominant=0, title="set 2: B & C (densities differ)"),
    "faletra_set3": dict(ratio=0.85, uncertainty=0.25, dominant=0, title="set 3: B & D (both differ)"),
}
MODELS = {  # label → case overrides
    "far-field, slip Oseenlets": {},
    "far-field, particle Oseenlets": {"oseen_velocity": "particle"},
    "Stokes": {"interaction": "stokes"},
    # the dense-droplet model: lubrication and the RPY grand resistance over the slip-Oseenlet far field
    "Stokesian dynamics": {"hydrodynamics": "stokesian", "dense_far_field": False},
    # the same with the rigid particles' stresslets in the far field (FTS): the suspension's viscosity
    "Stokesian dynamics, FTS": {"hydrodynamics": "stokesian", "dense_far_field": False, "stresslets": True},
}
FLUID_DENSITIES = ("1.00 g/cm^3", "1.10 g/cm^3")
# Inside the vessel (`segdrop experiments --vessel`, docs/experiments-vessel.md), fixed before its runs: the models
# these dense droplets call for and the thesis's own, each with its defaults, VESSEL_SEEDS seeds (the first ones of
# the unbounded runs, so each vessel run starts from the same particles as its unbounded twin); the 9 x 9 cm vessel
# filled to 28 cm (thesis §5.1) as a closed box with a no-slip lid for the free surface, the droplet's centre released
# 4 cm below the surface (~10 L; the thesis injects at the surface and films the droplet once it is spherical, but
# says not where): over their filmed durations the droplets fall 30-55 L of the 67-76 L depth, so the release decides how near
# the floor the run ends (set 3, the fastest, within ~10 L of it; released half way, 34 L up, it would hit it). The vessel effect of a model is the seed mean of U_vessel / U_unbounded (each
# the time-averaged ratio of the rule above, no wall factor applied), set against Haberman & Sayre's factor (what
# docs/experiments.md applies) and the first-order square-duct factors of a rigid sphere, 1 − DUCT_K k, and of a
# Hadamard–Rybczynski drop of the liquid's own viscosity, 1 − (5/6) DUCT_K k (k = L / W; the drop's first
# reflection is the rigid sphere's, its unbounded speed 6/5 of it). The in-vessel ratio is judged against the
# measurement by `verdicts`, unchanged.
VESSEL_MODELS = ("Stokesian dynamics", "far-field, slip Oseenlets")
VESSEL_SEEDS = 3
VESSEL_FIELDS = {"simulate": True, "height": "28 cm", "release_height": "24 cm"}
DUCT_K = 1.903  # a point force on a square duct's axis, in units of a / half-width (Happel & Brenner table 7-4.1)
TIME_STEP_CHECK = (2,)  # the default model rerun at dt / 2 ...
TIME_STEP_SEEDS = 2  # ... with this many seeds, to show how much the step moves the results


def droplet_groups(x: np.ndarray, radius: np.ndarray, eps: float) -> np.ndarray:
    """Boolean (N,): the particles of the droplet — the largest group linked by surface gaps below
    TAIL_GAP mean diameters (ε in L units). x (N, 3), radius (N,) in L."""
    from ..analysis.observables import linked_clusters

    label = linked_clusters(x, TAIL_GAP * eps, radius)
    return label == np.argmax(np.bincount(label))


@dataclass
class LabSeries:
    """One trajectory reduced as the thesis measured its droplets (module docstring). Arrays (T,)."""

    t: np.ndarray  # t*
    ratio: np.ndarray  # U_d / ((6/5) N(t) ε) of the droplet group
    tail: np.ndarray  # (T, kinds): % of each kind separated from the droplet group, above it
    ahead: np.ndarray  # (T, kinds): % of each kind separated from the droplet group, below it
    kind_labels: tuple[str, ...]
    P: np.ndarray  # % of the particles within the thesis's droplet sphere (`analysis.droplet_centre`, 1.25 L)
    wall: float = 0.0  # the run's own integration time, s (the trajectory's wall_time)


def reduce_lab(trajectory) -> LabSeries:
    """`LabSeries` of one trajectory (xarray Dataset of the trajectory layout)."""
    from ..analysis.observables import droplet_centre, eps_of, smooth_derivative

    eps = eps_of(trajectory)
    t = trajectory["time"].values
    positions = np.stack([trajectory[k].values for k in ("x", "y", "z")], axis=-1)
    radius = 0.5 * eps * trajectory["diameter"].values
    kind = trajectory["kind"].values
    labels = tuple(str(trajectory.attrs["kind_labels"]).split())
    y_c = np.empty(len(t))
    n_drop = np.empty(len(t))
    tail = np.empty((len(t), len(labels)))
    ahead = np.empty((len(t), len(labels)))
    for k in range(len(t)):
        member = droplet_groups(positions[k], radius, eps)
        y_c[k] = positions[k][member, 1].mean()
        n_drop[k] = member.sum()
        above = positions[k][:, 1] > y_c[k]
        for j in range(len(labels)):
            mine = kind == j
            tail[k, j] = 100.0 * np.mean(~member[mine] & above[mine]) if mine.any() else np.nan
            ahead[k, j] = 100.0 * np.mean(~member[mine] & ~above[mine]) if mine.any() else np.nan
    u_d = -smooth_derivative(t, y_c)
    _, inside = droplet_centre(positions)
    return LabSeries(t=t, ratio=u_d / (1.2 * n_drop * eps), tail=tail, ahead=ahead, kind_labels=labels,
                     P=100.0 * inside.mean(axis=1), wall=float(trajectory.attrs.get("wall_time", 0.0)))


def summarise(series: list[LabSeries], wall: float) -> dict:
    """Ensemble figures of a case's seeds: the ratio (wall-corrected) averaged over the run after
    SKIP_FRACTION, its seed mean ± sd (and, reported beside it, its mean over the first SKIP_FRACTION); the tail fraction of each kind at the end and averaged over the
    second half; the dominant tail kind."""
    ratios, starts, late_tails, final_tails, final_ahead = [], [], [], [], []
    for s in series:
        keep = s.t >= SKIP_FRACTION * s.t[-1]
        ratios.append(wall * float(np.nanmean(s.ratio[keep])))
        starts.append(wall * float(np.nanmean(s.ratio[~keep])))  # reported beside, not judged
        late = s.t >= 0.5 * s.t[-1]
        late_tails.append(np.nanmean(s.tail[late], axis=0))
        final_tails.append(s.tail[-1])
        final_ahead.append(s.ahead[-1])
    late = np.mean(late_tails, axis=0)
    sd = (lambda values: np.std(values, axis=0, ddof=1)) if len(series) > 1 else (lambda values: np.zeros(len(late)))
    return {"ratio_mean": float(np.mean(ratios)), "ratio_start": float(np.mean(starts)), "ratio_sd": float(np.std(ratios, ddof=1)) if len(ratios) > 1 else 0.0,
            "tail_final": np.mean(final_tails, axis=0), "tail_final_sd": sd(final_tails),
            "ahead_final": np.mean(final_ahead, axis=0), "tail_late": late, "dominant": int(np.argmax(late)),
            "P_final": float(np.mean([s.P[-1] for s in series])), "wall": float(sum(s.wall for s in series)),
            "seeds": len(series), "series": series}


def verdicts(measured: dict, result: dict) -> tuple[str, str]:
    """(ratio verdict, tail verdict) by the module docstring's rules."""
    gap = result["ratio_mean"] - measured["ratio"]
    ratio = ("agrees" if abs(gap) <= measured["uncertainty"] else "disagrees") + \
        f" ({gap:+.2f}, {abs(gap) / measured['uncertainty']:.1f}× the uncertainty)"
    tail = "agrees" if result["dominant"] == measured["dominant"] else "disagrees"
    return ratio, tail


def stokes_check(experiment) -> list[dict]:
    """Each particle type's measured settling speed against Stokes's law in the stated liquid."""
    from ..inputs.physical import derive, haberman_sayre, parse_quantity

    d = derive(experiment)
    width = None if experiment.vessel is None else parse_quantity(experiment.vessel.width, "length", "experiment.vessel.width")[0]
    rows = []
    for t in d.particles:
        ratio = None if t["speed"] is None else t["speed"] / t["stokes"]
        rows.append({"label": t["label"], "d": t["d"], "measured": t["speed"], "stokes": t["stokes"], "ratio": ratio,
                     "wall": 1.0 if width is None else haberman_sayre(t["d"] / width),  # the particle's own wall factor
                     # the kinematic viscosity, or (at 174 cSt) the fluid density, that would make Stokes's law
                     # U = d² (ρ − ρ_f) g / (18 ν ρ_f) give the measured speed
                     "nu_implied": None if ratio is None else d.nu / ratio,
                     "rho_f_implied": None if ratio is None else t["rho"] / (1.0 + ratio * (t["rho"] - d.rho_f) / d.rho_f)})
    return rows


def table3_check(experiment, table3: dict) -> dict:
    """The thesis's Table 3 entries for a set against what its Table 2 and §4.1 give."""
    from ..inputs.physical import Experiment, derive

    d = derive(experiment)
    measured = derive(Experiment.model_validate({**experiment.model_dump(), "velocity_scale": "measured"}))
    return {"beta": (table3["beta"], d.beta), "alpha": (table3["alpha"], d.alpha),
            "rho_bar": (table3["rho_bar"], d.rho_bar / 1e3), "d_bar": (table3["d_bar"], d.d_bar * 1e3),
            "Re_d (eq. 4.1 U)": (table3["Re_d"], d.Re_d), "Re_d (measured U)": (table3["Re_d"], measured.Re_d)}


TABLE3 = {  # the thesis's Table 3, as printed
    "faletra_set1": dict(beta=0.022, alpha=1.43, Re_d=0.69, rho_bar=2.495, d_bar=0.61),
    "faletra_set2": dict(beta=0.057, alpha=0.02, Re_d=0.87, rho_bar=2.705, d_bar=0.775),
    "faletra_set3": dict(beta=0.556, alpha=0.24, Re_d=1.94, rho_bar=5.75, d_bar=0.87),
}


def fmt(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}g}"


def config_path(name: str, folder: str = "experiments") -> Path:
    """The shipped configs/<folder>/<name>.yaml (the thesis's sets; ``folder="pignatel"``: their clouds), from
    the source tree or an installed wheel (`inputs.shipped`)."""
    from ..inputs.shipped import shipped_config

    return shipped_config(f"{folder}/{name}.yaml")


# ------------------------------------------------------------------ an analytic dense-droplet reference

KRIEGER_PHI_MAX = 0.64  # random close packing
KRIEGER_INTRINSIC = 2.5  # Einstein's intrinsic viscosity


def effective_viscosity_ratio(phi: float) -> float:
    """μ_eff/μ of a suspension at volume fraction φ (Krieger & Dougherty 1959, φ_m = 0.64, [η] = 2.5)."""
    if phi >= KRIEGER_PHI_MAX:
        return math.inf
    return (1.0 - phi / KRIEGER_PHI_MAX) ** (-KRIEGER_INTRINSIC * KRIEGER_PHI_MAX)


def effective_medium_ratio(phi: float) -> float:
    """U_d/U_d,HR of the droplet treated as a drop of the suspension's effective viscosity λ μ falling
    through the liquid (Hadamard 1911, Rybczynski 1911): U ∝ (1 + λ)/(2 + 3λ), and eq. 2.9's U_d,HR is
    the λ = 1 drop, so the ratio is 5(1 + λ)/(2(2 + 3λ)) — 1 for a dilute cloud, 5/6 for a rigid one.
    No parameter is fitted: φ is the experiment's, λ Krieger–Dougherty's."""
    lam = effective_viscosity_ratio(phi)
    return 5.0 / 6.0 if math.isinf(lam) else 5.0 * (1.0 + lam) / (2.0 * (2.0 + 3.0 * lam))


# ------------------------------------------------------------------ Pignatel, Nicolas & Guazzelli (2011)

LEAK_HEIGHT = 1.0  # a particle has leaked when it lies more than this (in L) above the cloud's median height
SIGNIFICANT_LEAK = 10.0  # % of the particles leaked by the end: "significant leakage"
FLAT_ASPECT = 0.8  # the cloud has flattened when its vertical over horizontal RMS extent falls below this
TORUS_HOLE = 0.5  # a torus: the cloud's share near its axis below this fraction of a uniform sphere's
HOLE_RADIUS = 0.3  # "near its axis": horizontal distance below this fraction of the RMS horizontal distance
PIGNATEL = {  # their observations, and the configs (configs/pignatel/*.yaml)
    "pignatel_macro": dict(title="macro-scale inertia: Re_c = 0.7, N0 = 16000, ℓ/R0 = 179, φ = 6%",
                           leaks=False, torus=True, Re_c=0.7),
    "pignatel_micro": dict(title="micro-scale inertia: Re_c = 15, N0 = 600, ℓ/R0 = 0.65, φ = 50%",
                           leaks=False, torus=None, Re_c=15.0),
}


def uniform_sphere_hole_share() -> float:
    """The share of a uniform sphere's particles within HOLE_RADIUS × (RMS horizontal distance) of its
    vertical axis: 1 − (1 − a²/R²)^{3/2} with a = HOLE_RADIUS √(2/5) R."""
    a2 = HOLE_RADIUS**2 * 0.4
    return 1.0 - (1.0 - a2) ** 1.5


@dataclass
class CloudSeries:
    """A cloud's shape over time (rules above). Arrays (T,)."""

    t: np.ndarray
    fallen: np.ndarray  # distance the cloud's median height has fallen, in L
    leaked: np.ndarray  # % of the particles more than LEAK_HEIGHT above the median height
    aspect: np.ndarray  # RMS vertical / RMS horizontal (per axis) extent of the cloud proper
    hole: np.ndarray  # the cloud's share near its axis / a uniform sphere's


def leaked_particles(y: np.ndarray) -> np.ndarray:
    """Boolean (T, N): the particles more than LEAK_HEIGHT above their frame's median height; y (T, N) in L."""
    return y - np.median(y, axis=1)[:, None] > LEAK_HEIGHT


def reduce_cloud(trajectory) -> CloudSeries:
    t = trajectory["time"].values
    x, y, z = (trajectory[k].values for k in ("x", "y", "z"))
    median = np.median(y, axis=1)
    leaked_mask = leaked_particles(y)
    aspect, hole = np.empty(len(t)), np.empty(len(t))
    uniform = uniform_sphere_hole_share()
    for k in range(len(t)):
        keep = ~leaked_mask[k]
        cx, cz = x[k, keep].mean(), z[k, keep].mean()
        r2 = (x[k, keep] - cx) ** 2 + (z[k, keep] - cz) ** 2
        vertical = np.sqrt(np.mean((y[k, keep] - y[k, keep].mean()) ** 2))
        horizontal = np.sqrt(0.5 * np.mean(r2))
        aspect[k] = vertical / horizontal
        hole[k] = np.mean(r2 < (HOLE_RADIUS**2) * np.mean(r2)) / uniform
    return CloudSeries(t=t, fallen=median[0] - median, leaked=100.0 * leaked_mask.mean(axis=1), aspect=aspect,
                       hole=hole)


def cloud_verdicts(observed: dict, series: list[CloudSeries]) -> dict:
    """The end-of-run leakage, aspect and hole (mean over seeds) and whether they match the observations."""
    leaked = float(np.mean([s.leaked[-1] for s in series]))
    aspect = float(np.mean([s.aspect[-1] for s in series]))
    hole = float(np.mean([s.hole[-1] for s in series]))
    out = {"leaked": leaked, "aspect": aspect, "hole": hole, "fallen": float(np.mean([s.fallen[-1] for s in series])),
           "leaks": leaked > SIGNIFICANT_LEAK, "flat": aspect < FLAT_ASPECT, "torus": hole < TORUS_HOLE}
    out["leak_verdict"] = "agrees" if out["leaks"] == observed["leaks"] else "disagrees"
    out["torus_verdict"] = "–" if observed["torus"] is None else (
        "agrees" if out["torus"] == observed["torus"] else "disagrees")
    return out
