"""The thesis's stated findings, measured on analysis Datasets (pure: Dataset in, rows out).

Used by `segdrop figures --thesis` to write ``figures/findings.md`` beside the figures, so the
numbers quoted in docs/reproduction.md come from a command anyone can rerun.
"""
from __future__ import annotations

import numpy as np
import xarray as xr


def _mean(analysis: xr.Dataset, case, name: str, group: str) -> tuple[np.ndarray, np.ndarray]:
    series = analysis[f"{name}_mean"].sel(case=case, group=group)
    valid = series.notnull().values
    return analysis["time"].values[valid], series.values[valid]


def peak(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(time, value) of the maximum (NaNs when the series is empty)."""
    finite = np.isfinite(y)
    if not finite.any():
        return float("nan"), float("nan")
    k = int(np.argmax(np.where(finite, y, -np.inf)))
    return float(t[k]), float(y[k])


def first_time_below(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    below = np.nonzero(y <= level)[0]
    return float(t[below[0]]) if below.size else None


def _cases(analysis: xr.Dataset, key: str):
    return sorted(((float(analysis[key].sel(case=c)), c) for c in analysis["case"].values), key=lambda p: p[0])


def uniform_rows(analysis: xr.Dataset) -> list[str]:
    rows = ["| Re_d | v_ave peak t* | v_ave peak | U_d/((6/5)Nε) mean over t* ∈ [0.5, 5] | its std over t* | P(t*=5) % | P(t*=10) % | y_rms(10) |",
            "|---|---|---|---|---|---|---|---|"]
    for re, case in _cases(analysis, "Re_d"):
        t, v = _mean(analysis, case, "v_ave", "all")
        tp, vp = peak(t, v)
        tr, ratio = _mean(analysis, case, "U_d_ratio", "all")
        window = (tr >= 0.5) & (tr <= 5.0) & np.isfinite(ratio)
        if not window.any():
            window = np.isfinite(ratio)
        tpp, p = _mean(analysis, case, "P", "all")
        ty, yr = _mean(analysis, case, "y_rms", "all")
        rows.append(f"| {re:g} | {tp:.2f} | {vp:.2f} | {np.mean(ratio[window]):.2f} | {np.std(ratio[window]):.2f} | "
                    f"{_at(tpp, p, 5.0)} | {_at(tpp, p, 10.0)} | {_at(ty, yr, 10.0, '.2f')} |")
    return rows


def _at(t, y, when, fmt=".1f"):
    if len(t) == 0:
        return "–"
    k = int(np.argmin(np.abs(t - when)))
    return format(float(y[k]), fmt) if abs(t[k] - when) < 1e-6 else "–"


def two_kind_rows(analysis: xr.Dataset, key: str) -> list[str]:
    slow, fast = ("light", "heavy") if key == "beta" else ("small", "large")
    rows = [f"| {key} | v_ave peak t* (all) | v_ave peak | t* when P_{slow} = 0 | P_{slow}(10) % | P_{fast}(10) % | "
            f"G_{slow} max | at t* | U_d(t*=1) |", "|---|---|---|---|---|---|---|---|---|"]
    for value, case in _cases(analysis, key):
        t, v = _mean(analysis, case, "v_ave", "all")
        tp, vp = peak(t, v)
        groups = list(analysis["group"].values)
        if slow not in groups:
            continue
        tps, ps = _mean(analysis, case, "P", slow)
        tpf, pf = _mean(analysis, case, "P", fast)
        gone = first_time_below(tps, ps, 0.0)
        tg, g = _mean(analysis, case, "G", slow)
        tgm, gm = peak(tg, g)
        tu, ud = _mean(analysis, case, "U_d", "all")
        rows.append(f"| {value:g} | {tp:.2f} | {vp:.2f} | {'not reached' if gone is None else f'{gone:.2f}'} | "
                    f"{_at(tps, ps, 10.0)} | {_at(tpf, pf, 10.0)} | {gm:.3f} | {tgm:.2f} | {_at(tu, ud, 1.0, '.2f')} |")
    return rows


def n0_rows(analysis: xr.Dataset) -> list[str]:
    rows = ["| N0 | P_light(2) % | P_heavy(2) % | G_light(2) | P_all(10) % | y_rms all (2) |", "|---|---|---|---|---|---|"]
    for n0, case in _cases(analysis, "N0"):
        cells = []
        for name, group in (("P", "light"), ("P", "heavy"), ("G", "light"), ("P", "all"), ("y_rms", "all")):
            t, y = _mean(analysis, case, name, group)
            when = 10.0 if (name == "P" and group == "all") else 2.0
            cells.append(_at(t, y, when, ".3f" if name == "G" else ".2f" if name == "y_rms" else ".1f"))
        rows.append(f"| {n0:g} | " + " | ".join(cells) + " |")
    return rows


def findings_markdown(uniform=None, beta=None, alpha=None, n0=None) -> str:
    parts = ["# Measured findings (ensemble means over seeds)\n"]
    if uniform is not None:
        parts += ["## Uniform droplet (Figs. 18-20)\n", *uniform_rows(uniform), ""]
    if beta is not None:
        parts += ["## beta sweep (Figs. 23-25)\n", *two_kind_rows(beta, "beta"), ""]
    if alpha is not None:
        parts += ["## alpha sweep (Figs. 27-29)\n", *two_kind_rows(alpha, "alpha"), ""]
    if n0 is not None:
        parts += ["## N0 = 50 vs 300, beta = 0.5 (Figs. 21-22)\n", *n0_rows(n0), ""]
    return "\n".join(parts)
