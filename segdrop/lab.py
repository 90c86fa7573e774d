"""The laboratory comparison (`segdrop experiments`, `make experiments`): the thesis's own experiments
(Chapter 5, sets 1–3) simulated from their published parameters with every segdrop model that applies,
and compared with what was measured — under rules fixed here, before any run:

* **Models**, each with its defaults: the far-field model with slip-convected Oseenlets (the thesis's
  eq. 3.1), with particle-convected Oseenlets, and Stokes (no inertia); all three beyond their volume
  fraction limit (``dense_far_field``), which is what these φ ≈ 0.5 droplets need, and say so.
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
}
FLUID_DENSITIES = ("1.00 g/cm^3", "1.10 g/cm^3")


def droplet_groups(x: np.ndarray, radius: np.ndarray, eps: float) -> np.ndarray:
    """Boolean (N,): the particles of the droplet — the largest group linked by surface gaps below
    TAIL_GAP mean diameters (ε in L units). x (N, 3), radius (N,) in L."""
    from .kernels.contact_clusters import label_clusters
    from .kernels.neighbours import neighbour_pairs

    n = len(x)
    pairs = neighbour_pairs(np.ascontiguousarray(x), np.ascontiguousarray(radius), TAIL_GAP * eps)
    label = np.empty(n, np.int64)
    label_clusters(n, pairs, np.ones(len(pairs), np.bool_), label)
    singles = label < 0
    label[singles] = label.max(initial=-1) + 1 + np.arange(singles.sum())
    return label == np.argmax(np.bincount(label))


@dataclass
class LabSeries:
    """One trajectory reduced as the thesis measured its droplets (module docstring). Arrays (T,)."""

    t: np.ndarray  # t*
    ratio: np.ndarray  # U_d / ((6/5) N(t) ε) of the droplet group
    tail: np.ndarray  # (T, kinds): % of each kind separated from the droplet group, above it
    ahead: np.ndarray  # (T, kinds): % of each kind separated from the droplet group, below it
    kind_labels: tuple[str, ...]


def reduce_lab(trajectory) -> LabSeries:
    """`LabSeries` of one trajectory (xarray Dataset of the trajectory layout)."""
    from .analysis import eps_of, smooth_derivative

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
    return LabSeries(t=t, ratio=u_d / (1.2 * n_drop * eps), tail=tail, ahead=ahead, kind_labels=labels)


def summarise(series: list[LabSeries], wall: float) -> dict:
    """Ensemble figures of a case's seeds: the ratio (wall-corrected) averaged over the run after
    SKIP_FRACTION, its seed mean ± sd; the tail fraction of each kind at the end and averaged over the
    second half; the dominant tail kind."""
    ratios, late_tails, final_tails, final_ahead = [], [], [], []
    for s in series:
        keep = s.t >= SKIP_FRACTION * s.t[-1]
        ratios.append(wall * float(np.nanmean(s.ratio[keep])))
        late = s.t >= 0.5 * s.t[-1]
        late_tails.append(np.nanmean(s.tail[late], axis=0))
        final_tails.append(s.tail[-1])
        final_ahead.append(s.ahead[-1])
    late = np.mean(late_tails, axis=0)
    sd = (lambda values: np.std(values, axis=0, ddof=1)) if len(series) > 1 else (lambda values: np.zeros(len(late)))
    return {"ratio_mean": float(np.mean(ratios)), "ratio_sd": float(np.std(ratios, ddof=1)) if len(ratios) > 1 else 0.0,
            "tail_final": np.mean(final_tails, axis=0), "tail_final_sd": sd(final_tails),
            "ahead_final": np.mean(final_ahead, axis=0), "tail_late": late, "dominant": int(np.argmax(late)),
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
    from .experiment import derive

    d = derive(experiment)
    rows = []
    for t in d.particles:
        ratio = None if t["speed"] is None else t["speed"] / t["stokes"]
        rows.append({"label": t["label"], "d": t["d"], "measured": t["speed"], "stokes": t["stokes"], "ratio": ratio,
                     # the kinematic viscosity, or (at 174 cSt) the fluid density, that would make Stokes's law
                     # U = d² (ρ − ρ_f) g / (18 ν ρ_f) give the measured speed
                     "nu_implied": None if ratio is None else d.nu / ratio,
                     "rho_f_implied": None if ratio is None else t["rho"] / (1.0 + ratio * (t["rho"] - d.rho_f) / d.rho_f)})
    return rows


def table3_check(experiment, table3: dict) -> dict:
    """The thesis's Table 3 entries for a set against what its Table 2 and §4.1 give."""
    from .experiment import Experiment, derive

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


def config_path(name: str) -> Path:
    return Path(__file__).resolve().parent.parent / "configs" / "experiments" / f"{name}.yaml"
