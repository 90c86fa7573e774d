"""Inputs: what a user writes and what follows from it before anything is computed.

* `schema` — the sweep file's pydantic models (`Sweep`, `Case`, `Numerics`, `Contact`, `Kind`), YAML
  loading with file:line errors;
* `physical` — cases in physical units (`Experiment`: fluid, particles, vessel), parsed by pint;
* `sweep` — sweep expansion into resolved cases (`ResolvedCase`, each with its stable ``case_id``) × seeds;
* `dimensionless` — the derived groups of a case (Re_p, ν*, St, φ; SPEC §2), pure functions;
* `shipped` — the sweep files that ship with segdrop (source tree or wheel).

Imports nothing from segdrop but `errors`.
"""
from .dimensionless import DerivedParams, derive
from .physical import Experiment
from .shipped import configs_dir, copy_configs
from .schema import Case, Contact, InitialState, Kind, Numerics, Sweep
from .sweep import Job, ResolvedCase, expand, jobs, load_sweep, parse_sweep

__all__ = ["Case", "Contact", "DerivedParams", "Experiment", "InitialState", "Job", "Kind", "Numerics",
           "ResolvedCase", "Sweep", "configs_dir", "copy_configs", "derive", "expand", "jobs", "load_sweep", "parse_sweep"]
