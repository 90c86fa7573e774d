"""Sweep expansion: a Sweep → resolved cases (each with a stable case_id) × seeds; and loading a sweep
file, which validates every swept case (`load_sweep`, `parse_sweep`).

``case_id`` is the first 12 hex digits of SHA-256 over the canonical JSON (sorted keys, no
whitespace, floats in repr form) of ``{"case": <resolved Case>, "numerics": <resolved
Numerics>}`` as `hash_view` sees it: every parameter that changes the result, and nothing else (not
the sweep name, not the seed list, not the package version — that is stored beside it in every file;
fields added since at their behaviour-preserving defaults are left out, so an upgrade keeps finished
runs valid; `MODEL_VERSION` changes every id when the model's results change).

``population_key`` hashes only what decides the random draws (N0, eps, population, alpha,
sigma, bins, initial): cases differing only in Re_d, chi, beta, buoyancy, dynamics,
interaction or numerics get the *same* initial state for the same seed (common random numbers,
so a sweep over those compares like with like).
"""
from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from .schema import Case, Numerics, Sweep, line_of, one_line, read_sweep_file, read_sweep_text, with_experiment_values
from .physical import case_fields, derive, numerics_fields
from ..errors import ConfigError


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep YAML file, every swept case included (``yaml.safe_load`` only).

    Parameters
    ----------
    path : str or Path
        The sweep file (`configs/*.yaml`; schema in the README's config reference).

    Returns
    -------
    Sweep
        The validated sweep: its base ``case``, ``numerics``, ``sweep``/``zip`` keys and seeds.

    Raises
    ------
    ConfigError
        One line, ``file:line: field: rule``, for the first value that breaks a rule.
    """
    path = Path(path)
    return _expanded(*read_sweep_file(path), str(path))


def parse_sweep(text: str, source: str = "<string>", base_dir: Path | None = None) -> Sweep:
    """`load_sweep` for YAML text.

    Parameters
    ----------
    text : str
        The sweep file's text.
    source : str
        The name errors give as the file.
    base_dir : Path, optional
        Where relative paths in the text (``initial.positions: file.npy``) are read from.

    Returns
    -------
    Sweep
    """
    return _expanded(*read_sweep_text(text, source, base_dir), source)


def _expanded(sweep: Sweep, node, source: str) -> Sweep:
    try:
        expand(sweep)
    except ConfigError as exc:
        raise ConfigError(one_line(f"{source}{line_of(node, ('sweep',))}: {exc}")) from None
    return sweep


def canonical_json(data: Any) -> str:
    """Deterministic JSON text: sorted keys, compact, repr floats (round-trips exactly)."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def short_hash(data: Any, digits: int = 12) -> str:
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()[:digits]


# ------------------------------------------------------------------------- case ids across upgrades
# The rule (docs/decisions.md, "Case ids across upgrades"): a case_id hashes the resolved config as
# `hash_view` sees it, so that
#   * a field added to the schema at a default that reproduces the old behaviour leaves every existing id —
#     and so every finished run — valid: such a field is registered in HASH_NEUTRAL_DEFAULTS with that value
#     and left out of the hash while it holds it (tests/inputs/test_sweep.py fails for a schema field that
#     is neither in ID_BASELINE nor registered there);
#   * a change that alters results for an unchanged config bumps MODEL_VERSION, which enters the hash from 1
#     on: every id changes, and finished runs read as pending (they are another model's).
# ID_BASELINE: the fields hashed since ids were frozen (release 0.2.0), each always hashed (their values are
# part of every existing id). Dotted paths; ``[]`` is each element of a list (``case.kinds[].label``).
ID_BASELINE = frozenset("""
case.N0 case.N0_sd case.eps case.chi case.Re_d case.beta case.alpha case.sigma case.bins case.population case.kinds
case.kinds[].label case.kinds[].fraction case.kinds[].diameter case.kinds[].diameter_sd case.kinds[].density
case.kinds[].density_sd case.buoyancy case.dynamics case.interaction case.oseen_velocity case.initial
case.initial.positions case.initial.diameter case.initial.density case.contact case.contact.enabled
case.contact.elasticity case.contact.poisson case.contact.friction case.contact.twisting case.contact.damping_ratio
case.contact.skin case.contact.substep_safety case.contact.max_substeps case.contact.integrator
case.contact.cluster_margin case.dense_far_field case.physical case.physical.length_m case.physical.velocity_m_s
case.physical.velocity_scale
numerics.t_end numerics.output_every numerics.output_times numerics.integrator numerics.dt numerics.contact_steps
numerics.tol numerics.solver numerics.solver_tol numerics.convection_tol numerics.solver_max_iter
numerics.anderson_depth numerics.st_threshold numerics.oseen_skip_tol numerics.pair_sum numerics.precision
numerics.tree_tol numerics.fluid_step
""".split())
# Fields added after ids existed, at the value that reproduces the behaviour before them (left out of the
# hash while they hold it): a far-field run keeps its id when the schema grows a model it does not use.
HASH_NEUTRAL_DEFAULTS = {"case.hydrodynamics": "far_field", "case.stresslets": False,
                         "numerics.lubrication_cutoff": 8.0, "numerics.lubrication_min_gap": 1e-5,
                         "numerics.stokesian_solver": "auto", "case.walls": [],
                         "numerics.far_field_every": 1, "numerics.far_field_near": 3.0, "numerics.far_field_tol": 1e-4,
                         "case.vessel": None, "numerics.wall_method": "auto", "numerics.wall_spacing": 0.2,
                         "numerics.wall_extent": 10.0}
# The walls' clock (`model.wall_clock`) acts only where the surface method's walls are, and reproduces the walls
# before it at ``wall_every: 1``: its fields are left out of the hash of an unbounded case (no case.walls, no
# case.vessel) whatever they hold, and of any case at wall_every 1 (wall_tol has nothing to control then). Their
# schema default (auto) changes the results of walled cases only, so only those get new ids.
HASH_WALLS_ONLY = ("numerics.wall_every", "numerics.wall_tol")
MODEL_VERSION = 0  # bump with any change that alters results for an unchanged config (then every id changes)


def _drop_at(node: Any, path: list[str], neutral: Any) -> None:
    """Remove the field at ``path`` below ``node`` (dicts; ``name[]`` walks each list element) where it holds
    ``neutral``."""
    head, rest = path[0], path[1:]
    if head.endswith("[]"):
        items = node.get(head[:-2]) if isinstance(node, dict) else None
        for item in items or []:
            if rest:
                _drop_at(item, rest, neutral)
        return
    if not isinstance(node, dict) or head not in node:
        return
    if rest:
        _drop_at(node[head], rest, neutral)
    elif node[head] == neutral:
        node.pop(head)


def hash_view(resolved: dict) -> dict:
    """The resolved config as the case_id sees it: `HASH_NEUTRAL_DEFAULTS` dropped where they hold their
    neutral value, `HASH_WALLS_ONLY` where they cannot act, ``model_version`` added once `MODEL_VERSION` > 0.

    Parameters
    ----------
    resolved : dict
        ``{"case": {...}, "numerics": {...}}`` as `ResolvedCase.resolved` gives it.

    Returns
    -------
    dict
        A new dict (``resolved`` is not changed).
    """
    view = json.loads(canonical_json(resolved))  # a deep copy
    for dotted, neutral in HASH_NEUTRAL_DEFAULTS.items():
        _drop_at(view, dotted.split("."), neutral)
    case, numerics = view.get("case", {}), view.get("numerics", {})
    if (not case.get("walls") and case.get("vessel") is None) or numerics.get("wall_every", 1) == 1:
        for dotted in HASH_WALLS_ONLY:
            numerics.pop(dotted.split(".")[1], None)
    if MODEL_VERSION > 0:
        view["model_version"] = MODEL_VERSION
    return view


@dataclass(frozen=True)
class ResolvedCase:
    """One point of a sweep: validated Case and Numerics plus the values that were swept."""

    case: Case
    numerics: Numerics
    swept: tuple[tuple[str, Any], ...]

    @property
    def resolved(self) -> dict:
        return {"case": self.case.model_dump(mode="json"), "numerics": self.numerics.model_dump(mode="json")}

    @property
    def case_id(self) -> str:
        return short_hash(hash_view(self.resolved))

    @property
    def population_key(self) -> str:
        c = self.case
        key = {"N0": c.N0, "eps": c.eps, "population": c.resolved_population, "alpha": c.alpha,
               "sigma": c.sigma, "bins": c.bins,
               "initial": None if c.initial is None else c.initial.model_dump(mode="json")}
        return short_hash(key, digits=32)

    def seed_sequence(self, seed: int) -> np.random.SeedSequence:
        """The per-(case, seed) RNG seed: independent of process, order and thread count."""
        words = [int(self.population_key[k:k + 8], 16) for k in range(0, 32, 8)]
        return np.random.SeedSequence([int(seed), *words])

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.swept) or "base"


@dataclass(frozen=True)
class Job:
    """A (case, seed) pair: the unit of work the runner executes."""

    case: ResolvedCase
    seed: int

    @property
    def key(self) -> str:
        return f"{self.case.case_id}/seed-{self.seed}"


def expand(sweep: Sweep) -> list[ResolvedCase]:
    """The resolved cases of a sweep: the Cartesian product over its sweep keys, each ``zip`` group varied
    together, every case validated.

    Parameters
    ----------
    sweep : Sweep

    Returns
    -------
    list of ResolvedCase
        In a stable order; each with its ``case`` and ``numerics``, the swept values and a ``case_id``
        (12 hex, a hash of the resolved config: the runs folder's name for the case).
    """
    zipped = {k for group in sweep.zip for k in group}
    axes: list[list[tuple[tuple[str, Any], ...]]] = []
    for group in sweep.zip:
        axes.append([tuple(zip(group, values)) for values in zip(*(sweep.sweep[k] for k in group))])
    for key, values in sweep.sweep.items():
        if key not in zipped:
            axes.append([((key, v),) for v in values])
    base_case = sweep.case.model_dump()
    base_numerics = sweep.numerics.model_dump()
    cases: list[ResolvedCase] = []
    seen: set[str] = set()
    for combo in itertools.product(*axes) if axes else [()]:
        swept = tuple(item for part in combo for item in part)
        case_data = dict(base_case)
        numerics_data = dict(base_numerics)
        if sweep.experiment is not None:  # physical units → the dimensionless case (segdrop.inputs.physical)
            try:
                experiment = with_experiment_values(sweep.experiment, dict(k for k in swept if k[0].startswith("experiment.")))
            except ValidationError as exc:
                raise ConfigError(one_line(f"{', '.join(f'{k}={v!r}' for k, v in swept)}: {exc.errors()[0]['msg']}")) from None
            derived = derive(experiment)  # parsed and converted once for both sets of fields
            case_data.update(case_fields(experiment, derived))
            derived_numerics = numerics_fields(derived, Numerics.model_fields["dt"].default)
            if "dt" in sweep.numerics.model_fields_set or any(k == "numerics.dt" for k, _ in swept):
                derived_numerics.pop("dt")  # the sweep file's own step wins
            numerics_data.update(derived_numerics)
        for key, value in swept:
            if key.startswith("experiment."):
                continue
            if key.startswith("numerics."):
                numerics_data[key.removeprefix("numerics.")] = value
            elif key.startswith("contact."):
                case_data["contact"] = {**case_data["contact"], key.removeprefix("contact."): value}
            else:
                case_data[key] = value
        label = ", ".join(f"{k}={v!r}" for k, v in swept)
        try:
            case = Case.model_validate(case_data)
            numerics = Numerics.model_validate(numerics_data)
        except ValidationError as exc:
            error = exc.errors(include_url=False)[0]
            loc = ".".join(str(p) for p in error["loc"])
            msg = error["msg"].removeprefix("Value error, ")
            where = f"{loc}: " if loc else ""
            if not label:  # the base case made from an experiment block: name the case field itself
                section = "numerics" if error["loc"] and error["loc"][0] in Numerics.model_fields and \
                    error["loc"][0] not in Case.model_fields else "case"
                raise ConfigError(f"{section}.{where}{msg}") from None  # model rules start with their field
            raise ConfigError(f"sweep: case {label}: {where}{msg}") from None
        clash = _cross_rule(case, numerics)
        if clash:
            raise ConfigError(clash if not label else f"sweep: case {label}: {clash}")
        resolved = ResolvedCase(case=case, numerics=numerics, swept=swept)
        if resolved.case_id in seen:
            raise ConfigError(f"sweep: case {label} duplicates an earlier case (same resolved parameters)")
        seen.add(resolved.case_id)
        cases.append(resolved)
    return cases


STOKESIAN_WALLS_MAX_PARTICLES = 800  # = model.stokesian.layer.DENSE_MAX_PARTICLES (a test ties them)


def _cross_rule(case: Case, numerics: Numerics) -> str | None:
    """The rules between a case and its numerics (each model's own rules are the schema's): the broken one's
    message, naming the field, or None."""
    if numerics.multirate and case.hydrodynamics == "stokesian":
        return ("numerics.far_field_every: the multi-rate far field is built for hydrodynamics: far_field (the "
                "Stokesian solve needs the far field as a linear operator every evaluation); use 1")
    if case.hydrodynamics == "stokesian" and numerics.wall_method == "images":
        return ("numerics.wall_method: hydrodynamics: stokesian has no point-force images (its one plane wall is "
                "exact, anything else the surface method's): use auto or surface")
    if wall_method(case, numerics) == "stokesian":
        if numerics.stokesian_solver == "iterative":
            return ("numerics.stokesian_solver: a plane wall under hydrodynamics: stokesian takes the dense solver (the "
                    "wall's images are a dense matrix): use auto or dense, or numerics.wall_method: surface")
        if case.N0 > STOKESIAN_WALLS_MAX_PARTICLES:
            return (f"case.N0: a plane wall under hydrodynamics: stokesian takes the dense solver, up to "
                    f"{STOKESIAN_WALLS_MAX_PARTICLES} particles (this case has {case.N0}): or numerics.wall_method: "
                    "surface")
    if numerics.wall_method == "images" and not _images_apply(case):
        return ("numerics.wall_method: images need exactly one plane wall, no vessel and interaction: stokes (the "
                "Blake image system; several walls and the Oseen fields take the surface method)")
    return None


def wall_method(case: Case, numerics: Numerics) -> str | None:
    """The method that carries the case's walls (None: no walls). Under Stokesian dynamics ``stokesian`` for one
    plane wall at the FT level (the others' Blake images in its far field and the exact sphere–wall lubrication,
    `model.stokesian.layer`), ``stokesian_surface`` for anything else — several walls, a vessel, stresslets, or
    numerics.wall_method: surface (the surface method's reflection of the far field as the resistance problem's
    ambient flow: exact as a/h → 0, no sphere–wall lubrication). Under the far field ``images`` for one plane wall
    under the Stokes far field (exact and cheap), ``surface`` otherwise, unless numerics.wall_method names one."""
    if not case.walls and case.vessel is None:
        return None
    if case.hydrodynamics == "stokesian":
        return "stokesian" if stokesian_exact_walls(case, numerics) else "stokesian_surface"
    if numerics.wall_method != "auto":
        return numerics.wall_method
    return "images" if _images_apply(case) else "surface"


def stokesian_exact_walls(case: Case, numerics: Numerics) -> bool:
    """Whether Stokesian dynamics carries the case's walls exactly (`model.stokesian.wall_lubrication`): one plane
    wall, no vessel, the FT level, numerics.wall_method auto. Why not more: two planes' images superposed lost the
    far field's positive definiteness in a corner (LAPACK info 231), and the images of the stresslets are not
    built; those cases take the surface method's reflection (docs/decisions.md, "Walls")."""
    return (len(case.walls) == 1 and case.vessel is None and not case.stresslets
            and numerics.wall_method == "auto")


def needs_surface_mesh(case: Case, numerics: Numerics) -> bool:
    """Whether a run builds the surface method's panels: the surface method's walls (over the far field or under
    Stokesian dynamics), or Stokesian dynamics' exact plane wall under the Oseen interaction (whose ambient flow
    u' the panels reflect, `model.stokesian.layer`)."""
    method = wall_method(case, numerics)
    return method in ("surface", "stokesian_surface") or (method == "stokesian" and case.interaction == "oseen")


def _images_apply(case: Case) -> bool:
    """Blake's image system carries the case's walls: one plane wall, no vessel, the Stokes far field."""
    return case.vessel is None and len(case.walls) == 1 and case.interaction == "stokes"


def jobs(sweep: Sweep) -> list[Job]:
    """Every case × seed, in sweep order then seed order."""
    return [Job(case, seed) for case in expand(sweep) for seed in sweep.seed_list]
