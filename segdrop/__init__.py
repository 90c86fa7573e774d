"""segdrop: Oseen-dynamics simulator and sweep runner for falling suspension droplets.

Public API: ``load_sweep`` (validate a sweep file), ``expand`` (cases), ``simulate`` (one case
and seed → xarray.Dataset), ``view`` (an interactive 3D view of a trajectory, for notebooks).
"""
from ._version import __version__  # noqa: E402

from .cases import expand, load_sweep  # noqa: E402


def simulate(case, seed: int = 0, numerics=None, progress: bool = False):
    """Run one case and seed in memory; returns an ``xarray.Dataset`` laid out like the files.
    ``progress=True``: a progress bar (t* of t_end, ETA) on stderr."""
    from .runner import simulate as _simulate

    return _simulate(case, seed, numerics, progress)


def view(source, **options):
    """An interactive 3D view of a trajectory (a path, an ``xarray.Dataset`` or an `export.Snapshot`) for
    notebooks: returns a plotly Figure with a time slider (`segdrop.view.figure` for the options)."""
    from .view import view as _view

    return _view(source, **options)


__all__ = ["__version__", "load_sweep", "expand", "simulate", "view"]
