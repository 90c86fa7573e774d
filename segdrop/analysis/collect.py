"""Reduce every finished trajectory under a runs folder, with a per-trajectory cache; build analysis.nc.

Each trajectory ``seed-<k>.nc`` gets ``seed-<k>.analysis.nc`` beside it, valid while the
trajectory's size, modification time and config_hash, the effective diameter and the analysis
version are unchanged; otherwise it is reduced again. The combined Dataset has dims
(case, seed, time, group) for the series, their ``_mean``/``_sem`` over seeds, ``n_seeds``, and
``table1_U``/``table1_U_sem`` (case, bin) for binned cases. Case parameters are coordinates on
``case``; `open_analysis` re-creates their indexes so that ``ds.sel(beta=0.5)`` works.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr
import yaml

from ..io.atomic import replaced_atomically
from .observables import ANALYSIS_VERSION, EFFECTIVE_DIAMETER, annotate, ensemble, reduce, table1
from ..errors import StoreError
from ..io.trajectory import finished_hash, read_trajectory

CASE_COORDS = ("N0", "eps", "chi", "Re_d", "beta", "alpha", "sigma", "bins")
CASE_LABELS = ("population", "buoyancy", "dynamics", "interaction", "oseen_velocity")


@dataclass
class AnalyzeStats:
    reduced: int = 0
    cached: int = 0
    cases: int = 0


def trajectories(runs_dir: Path) -> dict[str, tuple[dict, list[tuple[int, Path]]]]:
    """{case_id: (resolved case dict, [(seed, path), ...])} for complete trajectories under runs_dir."""
    runs_dir = Path(runs_dir)
    records = [runs_dir / "sweep.yaml"] if (runs_dir / "sweep.yaml").is_file() else sorted(runs_dir.glob("*/sweep.yaml"))
    found: dict[str, tuple[dict, list[tuple[int, Path]]]] = {}
    for record_path in records:
        record = yaml.safe_load(record_path.read_text())
        for case_id, resolved in record["cases"].items():
            paths = []
            for seed in record["seeds"]:
                path = record_path.parent / case_id / f"seed-{seed}.nc"
                if finished_hash(path) is not None:
                    paths.append((int(seed), path))
            if paths:
                found[case_id] = (resolved, paths)
    return found


def _cache_key(path: Path, effective_diameter: float) -> dict:
    stat = path.stat()
    return {"source_size": int(stat.st_size), "source_mtime_ns": str(stat.st_mtime_ns),
            "source_config_hash": finished_hash(path) or "", "effective_diameter": float(effective_diameter),
            "analysis_version": ANALYSIS_VERSION}


def reduce_cached(path: Path, effective_diameter: float, stats: AnalyzeStats) -> xr.Dataset:
    cache = path.with_name(path.stem + ".analysis.nc")
    key = _cache_key(path, effective_diameter)
    if cache.is_file():
        try:
            with xr.open_dataset(cache) as ds:
                if all(str(ds.attrs.get(k)) == str(v) for k, v in key.items()):
                    stats.cached += 1
                    return ds.load()
        except (OSError, ValueError, KeyError):
            pass
    reduced = reduce(read_trajectory(path), effective_diameter)
    reduced.attrs.update(key)
    with replaced_atomically(cache) as tmp:
        reduced.to_netcdf(tmp, engine="netcdf4")
    stats.reduced += 1
    return reduced


def analyze(runs_dir: Path, effective_diameter: float = EFFECTIVE_DIAMETER) -> tuple[xr.Dataset, AnalyzeStats]:
    """The combined analysis of every finished trajectory under a runs folder (each reduced once and cached
    beside it; nothing else is written here).

    Parameters
    ----------
    runs_dir : Path
        A sweep's runs folder (``runs/<sweep>``) or a folder of several.
    effective_diameter : float
        The effective droplet's diameter in L (thesis: 1.25) that P and the group statistics count inside.

    Returns
    -------
    (xarray.Dataset, AnalyzeStats)
        The observables of `reduce` with dims (case, seed, time, group), the ensemble means and Table 1;
        and how many trajectories were reduced, read from cache or skipped.
    """
    stats = AnalyzeStats()
    found = trajectories(runs_dir)
    if not found:
        raise StoreError(f"{runs_dir}: no finished trajectories to analyse")
    per_case = []
    for case_id, (resolved, paths) in found.items():
        seeds = [seed for seed, _ in paths]
        reduced = [reduce_cached(path, effective_diameter, stats) for _, path in paths]
        stacked = xr.concat(reduced, dim=xr.DataArray(seeds, dims="seed", name="seed"), join="outer",
                            data_vars="all", coords="minimal", compat="override", combine_attrs="drop")
        case = resolved["case"]
        coords = {name: case[name] for name in CASE_COORDS}
        coords.update({name: case.get(name, "slip" if name == "oseen_velocity" else "") for name in CASE_LABELS})
        coords["t_end"] = resolved["numerics"]["t_end"]
        stacked = stacked.expand_dims(case=[case_id]).assign_coords({k: ("case", [v]) for k, v in coords.items()})
        per_case.append(stacked)
    stats.cases = len(per_case)
    combined = xr.concat(per_case, dim="case", join="outer", data_vars="all", coords="different",
                         compat="equals", fill_value=np.nan, combine_attrs="drop")
    combined = ensemble(combined)
    binned = table1(combined)
    if binned:
        combined = combined.merge(binned)
    annotate(combined)  # concatenation drops variable attributes: set them once, from one table
    combined.attrs.update(effective_diameter=float(effective_diameter), analysis_version=ANALYSIS_VERSION,
                          title="segdrop analysis: droplet observables per case, seed, time and group")
    return combined, stats


def case_label(analysis: xr.Dataset, case) -> str:
    """'N0=300, Re_d=10, beta=0.5' from the case coordinates (zero contrasts left out)."""
    sel = analysis.sel(case=case) if "case" in analysis.dims else analysis
    parts = [f"{k}={float(sel[k]):g}" for k in ("N0", "Re_d", "beta", "alpha", "sigma") if k in sel.coords
             and (k in ("N0", "Re_d") or float(sel[k]) > 0)]
    for k in ("interaction", "oseen_velocity", "dynamics"):
        if k in sel.coords and str(sel[k].values) not in ("oseen", "slip", "auto", ""):
            parts.append(str(sel[k].values))
    return ", ".join(parts)


def write_analysis(ds: xr.Dataset, path: Path) -> Path:
    path = Path(path)
    with replaced_atomically(path) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4")
    return path


def open_analysis(path: Path) -> xr.Dataset:
    """Open an ``analysis.nc`` with indexes on the case parameters, so that ``ds.sel(beta=0.5)`` works.

    Parameters
    ----------
    path : Path

    Returns
    -------
    xarray.Dataset
    """
    ds = xr.open_dataset(path).load()
    return with_case_indexes(ds)


def with_case_indexes(ds: xr.Dataset) -> xr.Dataset:
    for name in CASE_COORDS + ("t_end",):
        if name in ds.coords and ds[name].dims == ("case",):
            ds = ds.set_xindex(name)
    return ds
