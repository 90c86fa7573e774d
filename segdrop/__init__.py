"""segdrop: Oseen-dynamics simulator and sweep runner for falling suspension droplets.

What a user imports (``segdrop.__all__``)::

    import segdrop
    sweep = segdrop.load_sweep("configs/beta_sweep.yaml")     # a validated Sweep
    cases = segdrop.expand(sweep)                             # resolved cases, each with its case_id
    ds = segdrop.simulate(cases[0], seed=0)                   # one run in memory -> xarray.Dataset
    ds = segdrop.simulate(segdrop.Case(N0=300, beta=0.5), 0, segdrop.Numerics(t_end=2))
    segdrop.run_sweep(sweep, "runs")                          # every job not done -> NetCDF files
    analysis, _ = segdrop.analyze("runs/beta_sweep")          # P, y_rms, G, Table 1 per case
    reduced = segdrop.reduce(segdrop.read_trajectory(path))   # one trajectory's observables
    segdrop.view(ds)                                          # interactive 3D view (notebooks)

The package by role (dependencies point down; `tests/integration/test_layout.py` enforces it)::

    cli       the command line
    studies   validation, laboratory, stress scenes, benchmarks
    analysis  observables, collection, figures, movie, 3D view, export   |  run  runner, Dask, locks, warm-up, plan
    io        trajectory store, provenance, atomic writes
    model     population, scene, far field, slip solve, contacts, stepping, stokesian/
    inputs    schema, physical units, sweep expansion                    |  kernels  Numba pair sums, contacts, tree

The names of `run` and `analysis` load on first use, so ``import segdrop`` stays light.
"""
from __future__ import annotations

import importlib

from ._version import __version__
from .errors import ConfigError, SegdropError
from .inputs import Case, Contact, Experiment, Kind, Numerics, ResolvedCase, Sweep, expand, load_sweep, parse_sweep

_LAZY = {
    "simulate": "segdrop.run.runner",
    "run_sweep": "segdrop.run.runner",
    "analyze": "segdrop.analysis.collect",
    "open_analysis": "segdrop.analysis.collect",
    "reduce": "segdrop.analysis.observables",
    "table1": "segdrop.analysis.observables",
    "view": "segdrop.analysis.view",
    "export": "segdrop.analysis.export",
    "read_trajectory": "segdrop.io.trajectory",
}

__all__ = ["Case", "ConfigError", "Contact", "Experiment", "Kind", "Numerics", "ResolvedCase", "SegdropError", "Sweep",
           "__version__", "analyze", "expand", "export", "load_sweep", "open_analysis", "parse_sweep", "read_trajectory",
           "reduce", "run_sweep", "simulate", "table1", "view"]


def __getattr__(name: str):
    """The heavier public names (`_LAZY`), imported when first asked for."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'segdrop' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
