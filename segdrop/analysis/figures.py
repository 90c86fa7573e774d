"""Figures from analysis Datasets (matplotlib lives here and in `movie`). No physics, no reductions.

Colours follow the thesis: light/small kinds blue, heavy/large red; ensemble means with a shaded
±1 standard-error band when a case has more than one seed.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from .collect import case_label

GROUP_COLOURS = {"all": "black", "light": "tab:blue", "small": "tab:blue", "light_small": "tab:blue",
                 "heavy": "tab:red", "large": "tab:red", "heavy_large": "tab:red"}
PANELS = (("P_mean", "P [%]"), ("v_ave_mean", "v_ave [U]"), ("y_rms_mean", "y_rms [L]"), ("G_mean", "G"))
SUMMARY_CAPTION = ("P: % of the group within the 1.25 L droplet; v_ave: mean fall velocity; y_rms: vertical spread; "
                   "G (mixing index, eq. 4.4) = mean height of the group above the droplet front / the same for all "
                   "particles (1: mixed, > 1: the group sits higher). Lines: mean over seeds; bands: ±1 standard "
                   "error of that mean. t* in L/U.")


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def summary_figure(analysis: xr.Dataset, path: Path) -> Path:
    """P, v_ave, y_rms and G against t* for every case (rows) and group (colours); PNG at path."""
    plt = pyplot()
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
    handles = {}
    for ax in axes.ravel():
        for handle, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, handle)
    fig.tight_layout(rect=(0, 0.06 if len(cases) < 3 else 0.03, 1, 0.94 if len(cases) < 3 else 0.97))
    fig.legend(list(handles.values()), list(handles), loc="upper center", ncol=max(1, len(handles)), fontsize=9,
               title="group", title_fontsize=9)
    fig.text(0.01, 0.005, SUMMARY_CAPTION, fontsize=8, va="bottom", wrap=True)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def scaling_plot(result: dict, path: Path) -> Path:
    plt = pyplot()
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


def tree_plots(records: list[dict], folder: Path) -> list[Path]:
    """`segdrop bench tree` figures: error against time for each tree_tol (Pareto, one line per
    field, cloud and σ at the largest N) and seconds per evaluation against N (tree per tree_tol,
    direct; dashed N log N and N² guides)."""
    plt = pyplot()
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault((r["kernel"], r["cloud"], r["sigma"]), []).append(r)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for (kernel, cloud, sigma), rows in groups.items():
        n_max = max(r["n"] for r in rows)
        top = sorted((r for r in rows if r["n"] == n_max), key=lambda r: r["tree_tol"])
        ax.loglog([r["seconds"] for r in top], [r["rms_rel_err"] for r in top], "o-",
                  label=f"{kernel}, {cloud}, σ = {sigma:g} (N = {n_max})")
        for r in top:
            ax.annotate(f"{r['tree_tol']:g}", (r["seconds"], r["rms_rel_err"]), fontsize=6)
    ax.set_xlabel("s per evaluation (treecode)")
    ax.set_ylabel("relative RMS error against direct")
    ax.legend(fontsize=7)
    ax.set_title("labels: tree_tol", fontsize=8)
    fig.tight_layout()
    pareto = folder / "tree_pareto.png"
    fig.savefig(pareto, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for (kernel, cloud, sigma), rows in groups.items():
        for tol in sorted({r["tree_tol"] for r in rows}):
            line = sorted((r for r in rows if r["tree_tol"] == tol), key=lambda r: r["n"])
            ax.loglog([r["n"] for r in line], [r["seconds"] for r in line], "o-", lw=1,
                      label=f"tree {kernel}, {cloud}, σ = {sigma:g}, tol {tol:g}")
        direct = sorted({r["n"]: r for r in rows}.values(), key=lambda r: r["n"])
        ax.loglog([r["n"] for r in direct], [r["direct_seconds"] for r in direct], "ks--", lw=1, ms=3,
                  label=f"direct {kernel} (open: extrapolated)")
    n = np.array(sorted({r["n"] for r in records}), dtype=float)
    ax.loglog(n, n * np.log(n) / (n[-1] * np.log(n[-1])) * max(r["seconds"] for r in records), ":", color="0.5",
              label="N log N")
    ax.set_xlabel("N")
    ax.set_ylabel("s per evaluation")
    ax.legend(fontsize=6)
    fig.tight_layout()
    scaling = folder / "tree_scaling.png"
    fig.savefig(scaling, dpi=110)
    plt.close(fig)
    return [pareto, scaling]


def pareto_plot(result: dict, path: Path) -> Path:
    plt = pyplot()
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


# ------------------------------------------------------------------------------ thesis figures

KIND_COLOURS = {0: "tab:blue", 1: "tab:red"}  # light/small blue, heavy/large red (thesis)
BETA_COLOURS = {0.0: "violet", 0.05: "hotpink", 0.1: "orange", 0.25: "red", 0.5: "blue", 0.65: "green", 0.75: "black"}
ALPHA_COLOURS = {0.0: "violet", 0.14: "red", 0.22: "blue", 0.41: "green", 0.57: "black"}
RE_COLOURS = {10.0: "tab:gray", 58.0: "tab:blue", 144.0: "tab:red", 360.0: "tab:green"}


def _colour(table: dict, value: float, fallback: int = 0) -> str:
    for key, colour in table.items():
        if abs(key - value) < 1e-9:
            return colour
    return f"C{fallback % 10}"


def _series(ax, analysis: xr.Dataset, case, name: str, group: str, colour: str, style: str = "-", label=None):
    """Ensemble mean of name for (case, group) with a ±1 s.e. band when more than one seed."""
    sel = analysis.sel(case=case)
    mean = sel[f"{name}_mean"].sel(group=group)
    valid = mean.notnull().values
    if not valid.any():
        return
    t = sel["time"].values[valid]
    m = mean.values[valid]
    ax.plot(t, m, style, color=colour, label=label, lw=1.3)
    if int(sel["n_seeds"]) > 1:
        sem = sel[f"{name}_sem"].sel(group=group).values[valid]
        ax.fill_between(t, m - sem, m + sem, color=colour, alpha=0.2, lw=0)


def _cases_by(analysis: xr.Dataset, key: str) -> list[tuple[float, object]]:
    return sorted(((float(analysis[key].sel(case=c)), c) for c in analysis["case"].values), key=lambda p: p[0])


def save_figure(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path


def oseen_vs_stokes_rays_figure(path: Path, re_p: float = 0.1) -> Path:
    """The thesis's Fig. 15: |u| along rays θ = 0, π/4, π/2, π from a sphere: Oseen (solid) vs Stokes +
    doublet (dashed).

    The thesis's Re_p = 0.1 is diameter-based; eq. 3.1 takes the radius-based Re = Re_p/2 (SPEC §4).
    """
    from ..kernels.direct import field_velocity
    from ..kernels.fields import OSEEN_SLIP, STOKES

    plt = pyplot()
    a, speed = 1.0, 1.0
    nu = a * speed / (re_p / 2)
    r = np.geomspace(1.0, 200.0, 300)
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4))
    for ax, (theta, label) in zip(axes, ((0.0, "θ = 0"), (np.pi / 4, "θ = π/4"), (np.pi / 2, "θ = π/2"), (np.pi, "θ = π"))):
        direction = np.array([np.cos(theta), np.sin(theta), 0.0])
        points = r[:, None] * direction
        for oseen, style, name in ((True, "-", "Oseen"), (False, "--", "Stokeslet + doublet")):
            u = field_velocity(points, np.zeros((1, 3)), np.array([a]), np.array([[speed, 0.0, 0.0]]), nu,
                                   OSEEN_SLIP if oseen else STOKES)
            ax.loglog(r, np.linalg.norm(u, axis=1), style, color="k", label=name)
        ax.set_title(f"({'abcd'[list(axes).index(ax)]}) {label}")
        ax.set_xlabel("r / r_p")
        ax.set_ylabel("|u| / U_s")
    axes[0].legend(fontsize=8)
    return save_figure(fig, path)


def snapshots(trajectory: xr.Dataset, centres: np.ndarray, times, path: Path, title: str, colour_by: str = "kind") -> Path:
    """x–y scatter in the droplet frame at the frames nearest to times; marker size ∝ diameter."""
    plt = pyplot()
    t = trajectory["time"].values
    fig, axes = plt.subplots(1, len(times), figsize=(2.6 * len(times), 4.2), sharey=True, squeeze=False)
    diameter = trajectory["diameter"].values
    size = 6 * diameter**2
    if colour_by == "density":
        colour = trajectory["density"].values
    else:
        colour = [KIND_COLOURS.get(int(k), "tab:gray") if trajectory["kind"].attrs.get("flag_meanings", "all") != "all"
                  else "k" for k in trajectory["kind"].values]
    for ax, wanted in zip(axes[0], times):
        k = int(np.argmin(np.abs(t - wanted)))
        x = trajectory["x"].values[k] - centres[k, 0]
        y = trajectory["y"].values[k] - centres[k, 1]
        artist = ax.scatter(x, y, s=size, c=colour, cmap="coolwarm" if colour_by == "density" else None, lw=0)
        ax.set_title(f"t* = {t[k]:g}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x* − x_c")
    axes[0, 0].set_ylabel("y* − y_c")
    if colour_by == "density":
        fig.colorbar(artist, ax=axes[0, -1], label="ρ*")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def droplet_flow_field_figure(trajectory: xr.Dataset, centre: np.ndarray, droplet_velocity: float, t_wanted: float,
                              path: Path, half_width: float = 1.5, grid: int = 121) -> Path:
    """The thesis's Fig. 17: |u| contours and streamlines in the plane z = z_c, in the frame falling with
    the droplet.

    Sources are driven by the gravity slips −U_n* e_y (contact-force dipoles are left out: they are
    short-ranged); the droplet frame subtracts the droplet velocity −U_d e_y.
    """
    from ..kernels.direct import field_velocity
    from ..kernels.fields import OSEEN_SLIP, STOKES
    import yaml

    plt = pyplot()
    t = trajectory["time"].values
    k = int(np.argmin(np.abs(t - t_wanted)))
    x = np.stack([trajectory[c].values[k] for c in ("x", "y", "z")], axis=1)
    config = yaml.safe_load(trajectory.attrs["config"])
    eps = float(config["case"]["eps"])
    radius = 0.5 * eps * trajectory["diameter"].values
    slip = np.zeros_like(x)
    slip[:, 1] = -trajectory["settling_speed"].values
    nu = float(trajectory.attrs["param_nu"])
    oseen = config["case"]["interaction"] == "oseen"
    gx, gy = np.meshgrid(np.linspace(-half_width, half_width, grid), np.linspace(-half_width, half_width, grid))
    points = np.stack([gx.ravel() + centre[0], gy.ravel() + centre[1], np.full(gx.size, centre[2])], axis=1)
    u = field_velocity(points, x, radius, slip, nu, OSEEN_SLIP if oseen else STOKES)
    u[:, 1] += droplet_velocity
    ux, uy = u[:, 0].reshape(gx.shape), u[:, 1].reshape(gx.shape)
    fig, ax = plt.subplots(figsize=(6, 5.4))
    contour = ax.contourf(gx, gy, np.hypot(ux, uy), levels=30, cmap="viridis")
    fig.colorbar(contour, ax=ax, label="|u − U_d| / U")
    ax.streamplot(gx, gy, ux, uy, color="w", density=1.2, linewidth=0.6, arrowsize=0.6)
    near = np.abs(x[:, 2] - centre[2]) < 0.1
    ax.scatter(x[near, 0] - centre[0], x[near, 1] - centre[1], s=4, c="k")
    ax.set_xlim(-half_width, half_width)
    ax.set_ylim(-half_width, half_width)
    ax.set_aspect("equal")
    ax.set_xlabel("x* − x_c")
    ax.set_ylabel("y* − y_c")
    ax.set_title(f"t* = {t[k]:g}, droplet frame (U_d = {droplet_velocity:.2f})", fontsize=9)
    return save_figure(fig, path)


def uniform_figures(analysis: xr.Dataset, out: Path) -> list[Path]:
    """Figs. 18–20 for the uniform Re_d sweep (cases with Re_d = 58, 144, 360)."""
    plt = pyplot()
    cases = [(re, c) for re, c in _cases_by(analysis, "Re_d") if re > 10.0 + 1e-9]
    specs = (("fig18.png", (("y_ave", "y_ave*"), ("v_ave", "v_ave*"))),
             ("fig19.png", (("P", "P [%]"), ("U_d_ratio", "U_d* / ((6/5) N ε)"))))
    paths = []
    for name, panels in specs:
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for ax, (var, label) in zip(axes, panels):
            for re, case in cases:
                _series(ax, analysis, case, var, "all", _colour(RE_COLOURS, re), label=f"Re_d = {re:g}")
            ax.set_xlabel("t*")
            ax.set_ylabel(label)
        axes[0].legend(fontsize=8)
        paths.append(save_figure(fig, out / name))
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for re, case in cases:
        _series(ax, analysis, case, "y_rms", "all", _colour(RE_COLOURS, re), "-", f"y_rms, Re_d = {re:g}")
        _series(ax, analysis, case, "y_spread", "all", _colour(RE_COLOURS, re), "--", f"(y_max − y_min)/4, Re_d = {re:g}")
    ax.set_xlabel("t*")
    ax.set_ylabel("y_rms*, (y_max* − y_min*)/4")
    ax.legend(fontsize=7)
    paths.append(save_figure(fig, out / "fig20.png"))
    return paths


def two_kind_figures(analysis: xr.Dataset, key: str, out: Path, numbers: tuple[int, int, int]) -> list[Path]:
    """β sweep (Figs. 23–25) or α sweep (Figs. 27–29): per-kind v_ave, U_d; y_rms, P; G of the slow kind."""
    plt = pyplot()
    colours = BETA_COLOURS if key == "beta" else ALPHA_COLOURS
    slow, fast = ("light", "heavy") if key == "beta" else ("small", "large")
    cases = _cases_by(analysis, key)
    fig_a, fig_b, fig_c = numbers
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for value, case in cases:
        colour = _colour(colours, value)
        groups = list(analysis["group"].values)
        if fast in groups:
            _series(axes[0], analysis, case, "v_ave", fast, colour, "-", f"{key} = {value:g} {fast}")
            _series(axes[0], analysis, case, "v_ave", slow, colour, "--")
        _series(axes[1], analysis, case, "U_d", "all", colour, "-", f"{key} = {value:g}")
    axes[0].set_ylabel(f"v_ave* ({fast} solid, {slow} dashed)")
    axes[1].set_ylabel("U_d*")
    for ax in axes:
        ax.set_xlabel("t*")
    axes[1].legend(fontsize=7)
    paths.append(save_figure(fig, out / f"fig{fig_a}.png"))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for value, case in cases:
        colour = _colour(colours, value)
        for group, style in ((fast, "-"), (slow, "--")):
            _series(axes[0], analysis, case, "y_rms", group, colour, style, f"{key} = {value:g}" if group == fast else None)
            _series(axes[1], analysis, case, "P", group, colour, style)
    axes[0].set_ylabel(f"y_rms* ({fast} solid, {slow} dashed)")
    axes[1].set_ylabel("P [%]")
    for ax in axes:
        ax.set_xlabel("t*")
    axes[0].legend(fontsize=7)
    paths.append(save_figure(fig, out / f"fig{fig_b}.png"))
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for value, case in cases:
        if value > 0:
            _series(ax, analysis, case, "G", slow, _colour(colours, value), "-", f"{key} = {value:g}")
    ax.axhline(1.0, color="k", lw=0.6, ls=":")
    ax.set_xlabel("t*")
    ax.set_ylabel(f"G_{slow}")
    ax.legend(fontsize=7)
    paths.append(save_figure(fig, out / f"fig{fig_c}.png"))
    return paths


def sigma_figures(analysis: xr.Dataset, out: Path) -> list[Path]:
    """Figs. 30–31: per-bin y_ave, v_ave and y_rms, P for every σ (rows)."""
    plt = pyplot()
    cases = _cases_by(analysis, "sigma")
    bins = [g for g in analysis["group"].values if str(g).startswith("bin")]
    cmap = plt.get_cmap("viridis")
    paths = []
    for name, panels in (("fig30.png", (("y_ave", "y_ave*"), ("v_ave", "v_ave*"))), ("fig31.png", (("y_rms", "y_rms*"), ("P", "P [%]")))):
        fig, axes = plt.subplots(len(cases), 2, figsize=(10, 2.8 * len(cases)), squeeze=False)
        for row, (sigma, case) in enumerate(cases):
            for col, (var, label) in enumerate(panels):
                ax = axes[row, col]
                for b, group in enumerate(bins):
                    _series(ax, analysis, case, var, group, cmap(b / max(1, len(bins) - 1)), label=str(group))
                ax.set_ylabel(label)
                ax.set_title(f"σ = {sigma:g}", fontsize=9, loc="left")
                ax.set_xlabel("t*")
        axes[0, 1].legend(fontsize=7)
        paths.append(save_figure(fig, out / name))
    return paths


def _trajectory(runs_root: Path, sweep: str, case_id: str, seed: int = 0):
    from ..io.trajectory import read_trajectory

    return read_trajectory(Path(runs_root) / sweep / case_id / f"seed-{seed}.nc")


def _case_where(analysis: xr.Dataset, **values) -> str | None:
    for case in analysis["case"].values:
        if all(abs(float(analysis[k].sel(case=case)) - v) < 1e-9 for k, v in values.items()):
            return str(case)
    return None


def build_thesis_figures(runs_root: Path, out: Path) -> tuple[list[Path], list[str]]:
    """Every computational figure of thesis Ch. 4 (+ Fig. 15) and table1.md from the thesis sweeps'
    analysis.nc and trajectories under runs_root. Returns (written paths, missing pieces)."""
    from .observables import reduce, table1_markdown
    from .collect import open_analysis

    runs_root, out = Path(runs_root), Path(out)
    written = [oseen_vs_stokes_rays_figure(out / "fig15.png")]
    missing: list[str] = []

    def load(sweep):
        path = runs_root / sweep / "analysis.nc"
        if not path.is_file():
            missing.append(f"{sweep} (no {path})")
            return None
        return open_analysis(path)

    def snap(sweep, analysis, times, name, title, colour_by="kind", **values):
        case = _case_where(analysis, **values)
        if case is None:
            missing.append(f"{name}: no case {values} in {sweep}")
            return
        trajectory = _trajectory(runs_root, sweep, case)
        centres = reduce(trajectory)["x_c"].values
        written.append(snapshots(trajectory, centres, times, out / name, title, colour_by))
        return trajectory, centres

    uniform = load("uniform_re")
    if uniform is not None:
        snap("uniform_re", uniform, (0, 0.6, 0.8, 1.0, 1.2), "fig16.png", "uniform, N0 = 300, Re_d = 10", Re_d=10.0)
        case = _case_where(uniform, Re_d=144.0)
        if case is not None:
            trajectory = _trajectory(runs_root, "uniform_re", case)
            reduced = reduce(trajectory)
            k = int(np.argmin(np.abs(reduced["time"].values - 4.5)))
            written.append(droplet_flow_field_figure(trajectory, reduced["x_c"].values[k], float(reduced["U_d"].sel(group="all")[k]), 4.5,
                                 out / "fig17.png"))
        written.extend(uniform_figures(uniform, out))
    contrast = load("n0_contrast")
    if contrast is not None:
        snap("n0_contrast", contrast, (0, 0.6, 1.0, 1.4, 1.8), "fig21.png", "β = 0.5, N0 = 50", N0=50.0)
        snap("n0_contrast", contrast, (0, 0.2, 0.4, 0.6, 1.0), "fig22.png", "β = 0.5, N0 = 300", N0=300.0)
        snap("n0_contrast", contrast, (0.6, 3.0, 10.0), "fig33.png", "β = 0.5, N0 = 300: three stages", N0=300.0)
    beta = load("beta_sweep")
    if beta is not None:
        written.extend(two_kind_figures(beta, "beta", out, (23, 24, 25)))
    alpha = load("alpha_sweep")
    if alpha is not None:
        snap("alpha_sweep", alpha, (0, 0.2, 0.4, 0.6, 0.8), "fig26.png", "α = 0.57 (small blue, large red)", alpha=0.57)
        written.extend(two_kind_figures(alpha, "alpha", out, (27, 28, 29)))
    sigma = load("sigma_sweep")
    if sigma is not None:
        written.extend(sigma_figures(sigma, out))
        snap("sigma_sweep", sigma, (1, 2, 4, 5), "fig32.png", "σ = 0.4, coloured by ρ*", "density", sigma=0.4)
        table = out / "table1.md"
        table.write_text("# Table 1: mean isolated fall velocity U_n* per bin\n\n" + table1_markdown(sigma) + "\n")
        written.append(table)
    from .findings import findings_markdown

    path = out / "findings.md"
    path.write_text(findings_markdown(uniform, beta, alpha, contrast))
    written.append(path)
    return written, missing


# ---------------------------------------------------------------------------------- validation

VARIANT_STYLE = {"slip": ("tab:blue", "-"), "particle": ("tab:red", "--")}


def validation_law_plot(law: dict, path: Path) -> Path:
    """V(Re_d) of the frozen cloud for both variants, with the derived slopes and the drop law."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    slopes = {r["variant"]: r for r in law["slopes"]}
    for variant, (grid, speeds) in law["curves"].items():
        colour, style = VARIANT_STYLE[variant]
        ax.plot(grid, speeds, "o", color=colour, label=f"{variant}: measured (seed mean)")
        slope = slopes[variant]["derived"][0]
        ax.plot(grid, speeds[0] + slope * grid, style, color=colour, label=f"{variant}: derived slope {slope:.3g}")
    u_d = law["curves"]["slip"][1][0] - 1.0
    ax.plot(law["curves"]["slip"][0], law["curves"]["slip"][1][0] - 5 / 32 * u_d * law["curves"]["slip"][0], ":",
            color="k", label="drop: −(5/32) U_d Re_d")
    ax.set_xlabel("Re_d")
    ax.set_ylabel("mean initial fall speed V / U")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def validation_shape_plot(rows: list[dict], key: str, path: Path, title: str) -> Path:
    """Leaked fraction and main-cloud aspect against distance fallen (R₀), one line per row (seed mean)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    cmap = plt.get_cmap("viridis")
    for k, row in enumerate(rows):
        shapes = row["shapes"]
        fallen = np.mean([s["fallen"] for s in shapes], axis=0)
        leaked = np.mean([100.0 - s["P"] for s in shapes], axis=0)
        aspect = np.mean([s["aspect"] for s in shapes], axis=0)
        colour, style = VARIANT_STYLE.get(row.get("variant"), (cmap(k / max(1, len(rows) - 1)), "-"))
        if "variant" in row:
            colour = cmap(k // 2 / max(1, (len(rows) - 1) // 2))
        label = str(row[key]) + (f" {row['variant']}" if "variant" in row else "")
        axes[0].plot(fallen, leaked, style, color=colour, label=label)
        axes[1].plot(fallen, aspect, style, color=colour, label=label)
    axes[0].set_ylabel("leaked: 100 − P (%)")
    axes[1].set_ylabel("main cloud aspect (horizontal / vertical RMS)")
    axes[1].axhline(1.5, color="grey", lw=0.5)
    for ax in axes:
        ax.set_xlabel("distance fallen / R₀")
    axes[1].legend(fontsize=7)
    fig.suptitle(title)
    return save_figure(fig, path)


# ------------------------------------------------------------------------------------- laboratory

# one matplotlib linestyle per lab model (`lab.MODELS`; a dash tuple for the fifth): a model without a style would
# drop out of the figure
LAB_STYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)))


def lab_figure(results: dict, measured: dict, derived, path: Path) -> Path:
    """One experiment set (`lab`): (a) the droplet's fall velocity over eq. 2.9 against time in seconds,
    per model (seed mean, ±1 sd band) with the measured value and its uncertainty; (b) each kind's tail
    percentage against time, per model. ``derived``: the experiment's `experiment.Derived` (time scale)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    seconds = derived.L / derived.U
    for style, (model, r) in zip(LAB_STYLES, results.items()):
        t = r["series"][0].t
        n = min(len(s.t) for s in r["series"])
        ratio = np.array([s.ratio[:n] for s in r["series"]])
        mean, sd = np.nanmean(ratio, axis=0), np.nanstd(ratio, axis=0)
        axes[0].plot(t[:n] * seconds, mean, linestyle=style, color="k", label=model)
        axes[0].fill_between(t[:n] * seconds, mean - sd, mean + sd, color="k", alpha=0.08)
        tail = np.array([s.tail[:n] for s in r["series"]])
        for j, colour in enumerate(("tab:blue", "tab:red")):
            if j < tail.shape[2]:
                axes[1].plot(t[:n] * seconds, np.nanmean(tail[:, :, j], axis=0), linestyle=style, color=colour,
                             label=f"{r['series'][0].kind_labels[j]}, {model}")
    axes[0].axhspan(measured["ratio"] - measured["uncertainty"], measured["ratio"] + measured["uncertainty"],
                    color="tab:green", alpha=0.15, label="measured (thesis Fig. 41) ± uncertainty")
    axes[0].axhline(measured["ratio"], color="tab:green")
    axes[0].set_xlabel("t [s]")
    axes[0].set_ylabel("U_d / (6/5 N ε U)  (unbounded; wall factor not applied)")
    axes[0].set_ylim(0, 3)
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("particles of the kind in the tail [%]")
    axes[1].legend(fontsize=6)
    fig.suptitle(measured["title"])
    return save_figure(fig, path)
