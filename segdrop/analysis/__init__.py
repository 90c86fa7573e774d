"""Analysis: trajectories in, observables, tables, figures and views out.

* `observables` — the thesis's observables (SPEC §7): Dataset in, Dataset out (`reduce`);
* `collect` — every finished trajectory under a runs folder reduced, cached, gathered (`analyze`);
* `findings` — the thesis's stated findings measured on analysis Datasets;
* `figures`, `movie` — matplotlib figures and movies;
* `view` — the interactive 3D view (plotly);
* `export` — particle files for ParaView and OVITO.

Imports `io`, `inputs`; not `run`.
"""
from .collect import analyze, open_analysis, write_analysis
from .observables import droplet_centre, reduce, table1

# (`view.view` and `export.export` are not re-exported here: their names are their modules'; `segdrop.view` and
# `segdrop.export` are the functions)
__all__ = ["analyze", "droplet_centre", "open_analysis", "reduce", "table1", "write_analysis"]
