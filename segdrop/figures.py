"""Figures from analysis Datasets (matplotlib lives only here). No physics, no reductions.

Colours follow the thesis: light/small kinds blue, heavy/large red; ensemble means with a shaded
±1 standard-error band when a case has more than one seed.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

GROUP_COLOURS = {"all": "black", "light": "tab:blue", "small": "tab:blue", "light_small": "tab:blue",
                 "heavy": "tab:red", "large": "tab:red", "heavy_large": "tab:red"}
PANELS = (("P_mean", "P  [% in droplet]"), ("v_ave_mean", "v_ave*"), ("y_rms_mean", "y_rms*"), ("G_mean", "G"))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def case_label(analysis: xr.Dataset, case) -> str:
    sel = analysis.sel(case=case) if "case" in analysis.dims else analysis
    parts = [f"{k}={float(sel[k]):g}" for k in ("N0", "Re_d", "beta", "alpha", "sigma") if k in sel.coords
             and (k in ("N0", "Re_d") or float(sel[k]) > 0)]
    return ", ".join(parts)


def summary_figure(analysis: xr.Dataset, path: Path) -> Path:
    """P, v_ave, y_rms and G against t* for every case (rows) and group (colours); PNG at path."""
    plt = _pyplot()
    cases = list(analysis["case"].values)
    fig, axes = plt.subplots(len(cases), len(PANELS), figsize=(4 * len(PANELS), 2.8 * len(cases)), squeeze=False)
    for row, case in enumerate(cases):
        sel = analysis.sel(case=case)
        n_seeds = int(sel["n_seeds"])
        for col, (name, label) in enumerate(PANELS):
            ax = axes[row, col]
            for group in sel["group"].values:
                series = sel[name].sel(group=group)
                if bool(series.isnull().all()) or (name == "G" and group == "all"):
                    continue
                valid = series.notnull()
                t = sel["time"].values[valid.values]
                mean = series.values[valid.values]
                colour = GROUP_COLOURS.get(str(group))
                ax.plot(t, mean, color=colour, label=str(group), lw=1.4)
                if n_seeds > 1:
                    sem = sel[name.replace("_mean", "_sem")].sel(group=group).values[valid.values]
                    ax.fill_between(t, mean - sem, mean + sem, color=colour, alpha=0.25, lw=0)
            ax.set_xlabel("t*")
            ax.set_ylabel(label)
            if col == 0:
                ax.set_title(f"{case_label(analysis, case)}  ({n_seeds} seed{'s' if n_seeds > 1 else ''})", loc="left",
                             fontsize=9)
            if row == 0 and col == len(PANELS) - 1:
                ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def scaling_plot(result: dict, path: Path) -> Path:
    plt = _pyplot()
    n = np.array([r["n"] for r in result["rows"]])
    s = np.array([r["seconds_per_eval"] for r in result["rows"]])
    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    ax.loglog(n, s, "o-", label=f"Oseen pair sum, slope {result['slope']:.2f}")
    ax.loglog(n, s[0] * (n / n[0]) ** 2, "k--", lw=0.8, label="N^2")
    ax.set_xlabel("N")
    ax.set_ylabel("s per evaluation")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def pareto_plot(result: dict, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for r in result["rows"]:
        err = max(r["P_err_over_spread"], r["y_rms_err_over_spread"], r["G_light_err_over_spread"])
        ax.scatter(r["wall_s"], err)
        ax.annotate(r["setting"], (r["wall_s"], err), fontsize=7)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("wall time per run [s]")
    ax.set_ylabel("max error / seed-to-seed spread")
    ax.set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
