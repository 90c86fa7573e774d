"""Sweep files: pydantic models, YAML loading with file:line errors, and the ConfigError rule.

A sweep file has ``name``, ``case`` (base parameters), ``numerics``, ``sweep`` (lists of values
per key, Cartesian product, plus optional ``zip`` groups varied together) and ``seeds`` (a
count or a list). Every model forbids unknown keys; every float must be finite.

Why one module: the models validate against one another (a sweep's keys against Case and Numerics, a
case's limits against its population and hydrodynamics), and the schema reads as one contract.
"""
from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Any, Literal, Optional, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..errors import ConfigError
from .physical import EXPERIMENT_CASE_FIELDS, Experiment

MAX_N0 = 100_000
MAX_PLACEABLE_PHI = 0.64  # the densest random packing of centres in the droplet sphere that placement reaches
ALPHA_MAX = 1.0 / math.sqrt(2.0)
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True, strict=True)


class InitialState(_Model):
    """Explicit initial state: positions in units of L, optional d* and ρ* per particle.

    Each field is inline (a list) or a path to ``.npy``/``.csv``/``.nc`` relative to the sweep
    file. Paths are loaded and inlined when the sweep is resolved, so outputs are self-contained.
    """

    positions: Union[list[list[float]], str]
    diameter: Optional[Union[list[float], str]] = None
    density: Optional[Union[list[float], str]] = None

    @field_validator("positions")
    @classmethod
    def _three_columns(cls, value):
        if isinstance(value, list):
            if not value:
                raise ValueError("must hold at least one position")
            if any(len(row) != 3 for row in value):
                raise ValueError("every position must have 3 coordinates")
        return value

    @field_validator("diameter", "density")
    @classmethod
    def _positive(cls, value):
        if isinstance(value, list) and any(not (v > 0) for v in value):
            raise ValueError("must be > 0 for every particle")
        return value


class Contact(_Model):
    """Soft-sphere contact model and material (SPEC §6); dimensionless."""

    enabled: bool = Field(True, description="compute contacts (off: particles may overlap; the kernel guard keeps it finite)")
    elasticity: float = Field(1e5, gt=0, le=1e12, description="elasticity number E* d_bar / (mu U)")
    poisson: float = Field(0.25, ge=0, lt=0.5, description="Poisson ratio (sets the tangential/twisting stiffness)")
    friction: float = Field(0.3, ge=0, le=10, description="sliding friction coefficient mu_f (0: no rotation needed)")
    twisting: bool = Field(True, description="twisting spring-slider (Marshall 2009)")
    damping_ratio: float = Field(1.0, ge=0, le=100, description="inertial dashpot damping ratio (>= 1: restitution 0)")
    skin: float = Field(0.5, gt=0, le=10, description="neighbour-list skin, units of d_bar")
    substep_safety: float = Field(0.5, gt=0, le=1, description="contact sub-step as a fraction of the stability limit")
    max_substeps: int = Field(200_000, ge=1, description="sub-steps allowed per fluid step before it is an error")
    integrator: Literal["explicit", "clustered"] = Field(
        "clustered", description="overdamped contact sub-stepping: one global sub-step (explicit) or per contact cluster")
    cluster_margin: float = Field(0.1, gt=0, le=10, description="clustered: a pair joins a cluster when its gap comes "
                                  "within this many d_bar during the fluid step")


class Wall(_Model):
    """A plane no-slip wall: the plane through ``point`` with the liquid on the side ``normal`` points to
    (units of L; gravity is −y, so a floor under the droplet is ``{point: [0, -3, 0], normal: [0, 1, 0]}``)."""

    point: list[float] = Field(..., description="a point of the plane [x, y, z], units of L")
    normal: list[float] = Field(..., description="[nx, ny, nz] towards the liquid (any length but zero)")

    @field_validator("point", "normal")
    @classmethod
    def _three(cls, value, info):
        if len(value) != 3:
            raise ValueError(f"needs three components [x, y, z], got {len(value)}")
        if info.field_name == "normal" and math.sqrt(sum(c * c for c in value)) < 1e-12:
            raise ValueError("must not be the zero vector")
        return value

    def unit_normal(self) -> tuple[float, float, float]:
        length = math.sqrt(sum(c * c for c in self.normal))
        return tuple(c / length for c in self.normal)

    def height(self, position):
        """Signed distance of a position (3,) — or of each of positions (N, 3) — from the plane along the unit
        normal (positive: in the liquid)."""
        return (np.asarray(position, dtype=float) - np.asarray(self.point, dtype=float)) @ np.asarray(self.unit_normal())


class Vessel(_Model):
    """A closed vessel around the droplet (units of L; the droplet's centre starts at the origin): a ``box``
    (edges along x, y, z; ``size`` [wx, wy, wz]) or a vertical ``cylinder`` (axis along y, gravity's line;
    ``radius`` and ``height``), centred at ``centre``. Its walls are no-slip; the surface method carries them
    (`model.boundaries`)."""

    shape: Literal["box", "cylinder"] = Field(..., description="box or cylinder (vertical axis)")
    centre: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="the vessel's centre [x, y, z], L")
    size: Optional[list[float]] = Field(None, description="box: the edge lengths [wx, wy, wz], L")
    radius: Optional[float] = Field(None, gt=0, description="cylinder: the inner radius, L")
    height: Optional[float] = Field(None, gt=0, description="cylinder: the inner height (floor to lid), L")

    @field_validator("centre")
    @classmethod
    def _centre(cls, value):
        if len(value) != 3:
            raise ValueError(f"needs three components [x, y, z], got {len(value)}")
        return value

    @field_validator("size")
    @classmethod
    def _size(cls, value):
        if value is not None and (len(value) != 3 or min(value) <= 0):
            raise ValueError(f"needs three positive edge lengths [wx, wy, wz], got {value}")
        return value

    @model_validator(mode="after")
    def _shape(self):
        if self.shape == "box" and (self.size is None or self.radius is not None or self.height is not None):
            raise ValueError("shape: a box takes size [wx, wy, wz] (and no radius or height)")
        if self.shape == "cylinder" and (self.radius is None or self.height is None or self.size is not None):
            raise ValueError("shape: a cylinder takes radius and height (and no size)")
        return self

    def planes(self) -> list["Wall"]:
        """A box's six faces as plane walls, normals into the liquid (a cylinder has none: [])."""
        if self.shape != "box":
            return []
        out = []
        for axis in range(3):
            for sign in (-1.0, 1.0):
                point = list(self.centre)
                point[axis] += sign * 0.5 * self.size[axis]
                normal = [0.0, 0.0, 0.0]
                normal[axis] = -sign
                out.append(Wall(point=point, normal=normal))
        return out

    def clearance(self, position):
        """Distance of a position (3,) — or of each of positions (N, 3) — from the nearest wall, positive inside."""
        rel = np.asarray(position, dtype=float) - np.asarray(self.centre, dtype=float)
        if self.shape == "box":
            return np.min(0.5 * np.asarray(self.size) - np.abs(rel), axis=-1)
        return np.minimum(self.radius - np.hypot(rel[..., 0], rel[..., 2]), 0.5 * self.height - np.abs(rel[..., 1]))


class Kind(_Model):
    """One particle kind of the ``kinds`` population (a measured mixture), dimensionless: diameters in
    units of d̄, densities in units of ρ̄ (the mixture's RMS diameter and mean density, eq. 4.2);
    each particle's d* and ρ* are drawn from N(mean, sd²) (draws ≤ DRAW_FLOOR redrawn)."""

    label: str = Field(..., pattern=NAME_PATTERN)
    fraction: float = Field(..., gt=0, le=1, description="share of the particles of this kind")
    diameter: float = Field(..., gt=0, le=100)
    diameter_sd: float = Field(0.0, ge=0, le=10)
    density: float = Field(..., gt=0, le=100)
    density_sd: float = Field(0.0, ge=0, le=10)


class PhysicalScales(_Model):
    """The physical units of a case made from an experiment (`segdrop.inputs.physical`): L in metres, U in
    metres per second (time in L/U seconds). Labels only: the dynamics never reads them."""

    length_m: float = Field(..., gt=0)
    velocity_m_s: float = Field(..., gt=0)
    velocity_scale: Literal["stokes", "measured"] = "stokes"


FAR_FIELD_PHI_MAX = 0.35  # the far-field point-particle model's limit (neighbours several radii apart)


class Case(_Model):
    """Physical parameters of one case (SPEC §2–3); all dimensionless."""

    N0: int = Field(300, ge=1, le=MAX_N0, description="number of particles")
    eps: float = Field(0.04, gt=0, lt=0.5, description="ε = d̄ / L")
    chi: float = Field(1.0 / 3.0, gt=0, lt=1, description="χ = ρ_f / ρ̄_p")
    Re_d: float = Field(10.0, gt=0, le=1e4, description="droplet Reynolds number L U_d,HR / ν")
    beta: float = Field(0.0, ge=0, lt=1, description="density contrast |ρ2 − ρ1| / 2ρ̄")
    alpha: float = Field(0.0, ge=0, lt=ALPHA_MAX, description="size contrast |r2 − r1| / d̄")
    sigma: float = Field(0.0, ge=0, le=1, description="std. dev. of Gaussian ρ* and d*")
    bins: int = Field(1, ge=1, le=1000, description="equal-count bins by U_n* (σ > 0 only)")
    population: Literal["auto", "uniform", "two_kinds", "distribution", "kinds"] = "auto"
    kinds: Optional[tuple[Kind, ...]] = Field(None, description="the kinds population: per-kind size and density")
    N0_sd: float = Field(0.0, ge=0, description="spread of N0 over seeds (each seed draws N0 ~ N(N0, N0_sd²))")
    buoyancy: Literal["nominal", "archimedes"] = "nominal"
    dynamics: Literal["auto", "overdamped", "inertial"] = "auto"
    interaction: Literal["oseen", "stokes"] = "oseen"
    oseen_velocity: Literal["slip", "particle"] = Field(
        "slip", description="what convects each Oseenlet: its slip (thesis eq. 3.1) or the particle's own velocity")
    initial: Optional[InitialState] = None
    contact: Contact = Contact()
    dense_far_field: bool = Field(False, description="allow the far-field model beyond its phi limit (a documented "
                                  "extrapolation, for comparisons: the output carries a warning)")
    hydrodynamics: Literal["far_field", "stokesian"] = Field("far_field", description="far_field: point particles "
        "(the thesis's model); stokesian: FT Stokesian dynamics under the far field's Oseen part, for dense droplets")
    stresslets: bool = Field(False, description="with hydrodynamics: stokesian, the rigid particles' stresslets in the "
                             "far field (FTS: each particle resists the straining flow of the others); the dense solver only")
    physical: Optional[PhysicalScales] = None
    walls: list[Wall] = Field(default_factory=list, description="plane no-slip walls (hydrodynamics: far_field: one "
                              "wall under interaction: stokes by the Blake image system, anything else by the surface "
                              "method, numerics.wall_method; hydrodynamics: stokesian: one wall exactly (its images in the "
                              "far field and the sphere-wall lubrication), anything else by the surface method's "
                              "reflected flow; docs/decisions.md, \"Walls\")")
    vessel: Optional[Vessel] = Field(None, description="a closed box or vertical cylinder around the droplet (the surface "
                                     "method, every model)")

    def planes(self) -> list[Wall]:
        """Every plane wall the contacts see: ``walls`` and a box vessel's six faces."""
        return list(self.walls) + (self.vessel.planes() if self.vessel is not None else [])

    @property
    def resolved_population(self) -> str:
        """The population kind after ``auto``: σ > 0 → distribution; β or α > 0 → two_kinds."""
        if self.population != "auto":
            return self.population
        if self.kinds is not None:
            return "kinds"
        if self.sigma > 0:
            return "distribution"
        if self.beta > 0 or self.alpha > 0:
            return "two_kinds"
        return "uniform"

    @model_validator(mode="after")
    def _consistent(self):
        population = self.resolved_population
        if population == "two_kinds" and self.N0 % 2:
            raise ValueError(f"N0: two_kinds needs an even N0 (half light/small, half heavy/large), got {self.N0}")
        if population == "distribution" and self.sigma == 0:
            raise ValueError("sigma: population 'distribution' needs sigma > 0")
        if population != "distribution" and self.sigma > 0:
            raise ValueError(f"sigma: only the 'distribution' population uses sigma, got population {population!r}")
        if population == "distribution" and (self.beta > 0 or self.alpha > 0):
            raise ValueError("sigma: a Gaussian distribution cannot be combined with beta or alpha")
        if population == "uniform" and (self.beta > 0 or self.alpha > 0):
            raise ValueError("population: 'uniform' cannot have beta or alpha > 0")
        if self.bins > 1 and population != "distribution":
            raise ValueError(f"bins: bins > 1 needs a Gaussian distribution (sigma > 0), got bins={self.bins}")
        if self.oseen_velocity == "particle" and self.interaction != "oseen":
            raise ValueError("oseen_velocity: 'particle' convects Oseenlets and needs interaction: oseen")
        if self.N0 % self.bins:
            raise ValueError(f"bins: N0={self.N0} is not divisible by bins={self.bins} (bins must have equal counts)")
        if (population == "kinds") != (self.kinds is not None):
            raise ValueError("kinds: the 'kinds' population needs a list of kinds, and only it takes one")
        if self.kinds is not None:
            if abs(sum(k.fraction for k in self.kinds) - 1.0) > 1e-9:
                raise ValueError(f"kinds: the fractions must add up to 1, got {sum(k.fraction for k in self.kinds):.6g}")
            if len({k.label for k in self.kinds}) != len(self.kinds):
                raise ValueError("kinds: labels must be distinct")
            if self.beta > 0 or self.alpha > 0 or self.sigma > 0:
                raise ValueError("kinds: a kinds population takes no beta, alpha or sigma (each kind has its own)")
        if self.N0_sd > 0 and self.initial is not None:
            raise ValueError("N0_sd: a spread of N0 over seeds cannot go with explicit initial positions")
        if self.initial is not None and isinstance(self.initial.positions, list) and len(self.initial.positions) != self.N0:
            raise ValueError(f"initial.positions: N0={self.N0} but {len(self.initial.positions)} positions given")
        phi = self.N0 * self.eps**3 * _mean_cube_diameter(self)
        if phi > MAX_PLACEABLE_PHI:
            raise ValueError(f"N0: volume fraction phi = N0 eps^3 <d^3> = {phi:.3g} is beyond random close packing "
                             f"of the droplet (limit {MAX_PLACEABLE_PHI})")
        if phi > FAR_FIELD_PHI_MAX and self.hydrodynamics == "far_field" and not self.dense_far_field:
            raise ValueError(f"N0: volume fraction phi = {phi:.3g} is beyond the far-field model's limit "
                             f"{FAR_FIELD_PHI_MAX} (neighbours closer than a few radii): use hydrodynamics: stokesian "
                             "for a dense droplet, or set dense_far_field: true to run the far-field model anyway, as "
                             "a documented extrapolation")
        if self.stresslets and self.hydrodynamics != "stokesian":
            raise ValueError("stresslets: only hydrodynamics: stokesian has stresslets (the far-field model's particles "
                             "are points)")
        if self.hydrodynamics == "stokesian" and self.dense_far_field:
            raise ValueError("dense_far_field: only the far_field hydrodynamics takes this override")
        if self.walls or self.vessel is not None:
            _check_walls(self, population)
        if self.hydrodynamics == "stokesian" and _nominal_size_ratio(self) > STOKESIAN_SIZE_RATIO_MAX:
            raise ValueError(f"{'alpha' if population == 'two_kinds' else 'kinds'}: hydrodynamics: stokesian covers "
                             f"size ratios up to {STOKESIAN_SIZE_RATIO_MAX:g} (its lubrication table), this case has "
                             f"{_nominal_size_ratio(self):.3g}")
        return self


def _check_walls(case: "Case", population: str) -> None:
    """The boundaries' rules: a droplet clear of every wall (placed droplets: the droplet sphere, diameter 1 L at
    the origin, farther than 0.5 L + its largest particle's radius from each wall; explicit positions: each
    particle farther than its own radius). Which method carries them is `inputs.sweep.wall_method`'s
    (and its rules `inputs.sweep._cross_rule`'s)."""
    vessel = case.vessel
    bounds = [(f"walls[{k}]", wall.height) for k, wall in enumerate(case.walls)]
    if vessel is not None:
        bounds.append(("vessel", vessel.clearance))
    for name, clearance_of in bounds:
        if case.initial is not None and isinstance(case.initial.positions, list):
            diameters = case.initial.diameter if isinstance(case.initial.diameter, list) else None
            for i, position in enumerate(case.initial.positions):
                radius = 0.5 * case.eps * (diameters[i] if diameters else 1.0)
                if clearance_of(position) <= radius:
                    raise ValueError(f"{name}: particle {i} is {clearance_of(position):.4g} L from the wall, not "
                                     f"clear of it (its radius is {radius:.4g} L; the liquid is on the normal's side)")
            continue
        largest = 0.5 * case.eps * _largest_nominal_diameter(case, population)
        clearance = clearance_of((0.0, 0.0, 0.0))
        if clearance <= 0.5 + largest:
            what = ("the vessel is smaller than the droplet or off its centre" if name == "vessel"
                    else "the wall crosses or touches the droplet")
            raise ValueError(f"{name}: {what}: the droplet's centre (the origin) is {clearance:.4g} L from the "
                             f"{'nearest wall' if name == 'vessel' else 'plane'} on the liquid side, needs more than "
                             f"0.5 L + the largest particle radius {largest:.3g} L")


def _largest_nominal_diameter(case: "Case", population: str) -> float:
    """The largest diameter d* a placement can draw (Gaussian tails to 4 sd)."""
    if population == "kinds":
        return max(k.diameter + 4 * k.diameter_sd for k in case.kinds)
    if population == "two_kinds":
        return math.sqrt(1 - case.alpha**2) + case.alpha
    if population == "distribution":
        return 1 + 4 * case.sigma
    return 1.0


STOKESIAN_SIZE_RATIO_MAX = 8.0  # = stokesian.tables.RATIO_MAX (the correction table's reach; a test ties them)


def _nominal_size_ratio(case: Case) -> float:
    """Largest over smallest nominal diameter (two kinds' α, the kinds' means; 1 otherwise)."""
    if case.resolved_population == "two_kinds":
        return (math.sqrt(1 - case.alpha**2) + case.alpha) / (math.sqrt(1 - case.alpha**2) - case.alpha)
    sizes = [k.diameter for k in case.kinds] if case.resolved_population == "kinds" else [1.0]
    return max(sizes) / min(sizes)


def _mean_cube_diameter(case: Case) -> float:
    """⟨d*³⟩ of the population (exact for two kinds, Gaussian moments for σ and for kinds) to check φ up
    front."""
    if case.resolved_population == "kinds":
        return sum(k.fraction * (k.diameter**3 + 3 * k.diameter * k.diameter_sd**2) for k in case.kinds)
    if case.resolved_population == "two_kinds":
        root = math.sqrt(1 - case.alpha**2)
        return 0.5 * ((root - case.alpha) ** 3 + (root + case.alpha) ** 3)
    if case.resolved_population == "distribution":
        return 1 + 3 * case.sigma**2
    return 1.0


class Numerics(_Model):
    """Time span, output cadence and integrator settings (defaults chosen by `segdrop bench accuracy`)."""

    t_end: float = Field(10.0, gt=0, le=1e4, description="end time t*")
    output_every: Optional[float] = Field(0.05, gt=0, description="frame spacing in t*")
    output_times: Optional[list[float]] = Field(None, description="explicit frame times (instead of output_every)")
    integrator: Literal["rk4", "heun", "euler", "ab2", "ab3", "dp45"] = Field(
        "rk4", description="overdamped steps with no pair near contact: rk4 (order 4, 4 pair sums a step), heun "
                           "(order 2, 2), euler (order 1, 1), ab2 / ab3 (Adams-Bashforth from the previous steps, "
                           "order 2 / 3, 1 pair sum; the first step Heun) or dp45 (adaptive, to tol)")
    dt: float = Field(0.005, gt=0, le=10, description="fixed time step (rk4/heun/euler/ab2/ab3; initial step for dp45)")
    contact_steps: Literal["heun", "ab2"] = Field(
        "heun", description="overdamped steps with pairs in contact: the fluid velocity held during the contact "
                            "sub-steps — heun (predictor pass, two pair sums per step) or ab2 (Adams–Bashforth "
                            "extrapolation from the previous contact step, one pair sum; bench accuracy)")
    tol: float = Field(1e-6, gt=0, lt=1, description="dp45: local position error per step, units of L")
    solver: Literal["auto", "gauss_seidel", "newton_krylov", "anderson"] = "auto"
    solver_tol: float = Field(1e-8, gt=0, lt=1, description="relative residual of the implicit fluid solve")
    convection_tol: Optional[float] = Field(None, gt=0, lt=1, description="particle convection: relative residual of "
                                            "the fixed point c = s + U(x; s, c) per evaluation; default (none): "
                                            "0.02 h² with h = dt (6/5) N0 ε the droplet's travel per step (at most "
                                            "1e-2; dp45: 100 tol; never below solver_tol), so that its error stays "
                                            "far below the time step's own (docs/performance.md)")
    solver_max_iter: int = Field(1000, ge=1, le=100_000)
    anderson_depth: int = Field(8, ge=1, le=50)
    lubrication_cutoff: float = Field(8.0, gt=2, le=8, description="stokesian: pairs closer than this s' = 2r/(a1+a2) "
                                      "get the exact two-sphere correction")
    lubrication_min_gap: float = Field(1e-5, gt=0, le=0.1, description="stokesian: the gap xi = s' - 2 below which "
                                       "lubrication stops growing (contacts take over)")
    stokesian_solver: Literal["auto", "dense", "iterative"] = Field("auto", description="stokesian: dense (LAPACK "
        "Cholesky), iterative (GMRES, matrix-free; to solver_tol) or auto (dense up to 800 particles)")
    st_threshold: float = Field(1e-3, gt=0, lt=1, description="dynamics auto: overdamped when St below this")
    oseen_skip_tol: float = Field(1e-6, ge=0, lt=1, description="use the Stokes kernel when every pair's Oseen exponent is below this (0: never)")
    pair_sum: Literal["auto", "direct", "tree"] = Field(
        "auto", description="how the pair sums are summed: direct O(N^2), the treecode O(N log N), or auto "
        "(the treecode from 20000 particles on)")
    precision: Literal["double", "mixed"] = Field(
        "double", description="arithmetic of the direct pair sums: double, or mixed (each pair term in float32 from "
        "exact float32-pair offsets, totals in float64: relative error ~1e-7, about 2x faster; inertial Oseen runs stay "
        "double; docs/numerics.md)")
    tree_tol: float = Field(1e-5, ge=1e-12, le=1e-2, description="treecode: target relative RMS error of the induced "
                            "velocity (each evaluation is checked against the direct sum at 64 particles)")
    far_field_every: Union[int, Literal["auto"]] = Field(
        1, description="multi-rate far field: a full pair sum every this many steps (1: every step, the "
        "single-rate default); between them each particle's velocity is the last full sum, its far part extrapolated "
        "linearly in time and its near neighbours' terms updated every evaluation; auto: the interval from the "
        "far part's measured extrapolation error (far_field_tol), at most 64 steps (docs/numerics.md)")
    far_field_near: float = Field(3.0, ge=1.0, le=20.0, description="multi-rate far field: pairs closer than this "
                                  "many largest diameters are updated every evaluation (switched off smoothly over "
                                  "one more diameter)")
    far_field_tol: float = Field(1e-4, gt=0, lt=1, description="far_field_every auto: the far part's extrapolation "
                                 "error allowed over an interval, relative to the largest particle velocity")
    wall_method: Literal["auto", "images", "surface"] = Field(
        "auto", description="walls: images (one plane wall, interaction: stokes: the Blake image system), surface "
        "(regularised Stokeslets on the walls, every model, several walls and vessels) or auto (images where they apply)")
    wall_spacing: float = Field(0.2, gt=0, le=10, description="surface method: the walls' finest node spacing (L), "
                                "where they pass the droplet's column; coarser away from it (docs/validation-walls.md)")
    wall_extent: float = Field(10.0, gt=0, le=1000, description="surface method: each plane wall is meshed as a "
                               "square of this half-width (L) around the foot of the droplet's centre")
    wall_every: Union[int, Literal["auto"]] = Field(
        "auto", description="surface method: the walls' panel tractions solved every this many steps (1: every "
        "evaluation); between solves carried linearly in time, their flow evaluated at the particles' current positions; "
        "auto: the interval from the walls' measured error over the last one (wall_tol), at most 256 steps "
        "(docs/numerics.md)")
    wall_tol: float = Field(1e-4, gt=0, lt=1, description="wall_every auto: the walls' flow error allowed over an "
                            "interval, relative to the largest particle velocity")
    fluid_step: Optional[float] = Field(
        None, gt=0, le=100, description="thesis reproduction only (not physics): coarse fluid step; the fluid velocity "
        "used during each fluid step is the one of the configuration one fluid step earlier (zero during the first)")

    @model_validator(mode="after")
    def _frames(self):
        if self.output_times is not None:
            times = self.output_times
            if not times:
                raise ValueError("output_times: must not be empty")
            if any(not math.isfinite(t) for t in times):
                raise ValueError("output_times: must be finite")
            if any(b <= a for a, b in zip(times, times[1:])):
                raise ValueError("output_times: must be strictly increasing")
            if times[0] < 0 or times[-1] > self.t_end:
                raise ValueError(f"output_times: must lie in [0, t_end={self.t_end}]")
        elif self.output_every is None:
            raise ValueError("output_every: give output_every or output_times")
        elif self.t_end / self.output_every > 1_000_000:
            raise ValueError("output_every: more than 1e6 frames; choose a larger spacing")
        return self

    @model_validator(mode="after")
    def _fluid_step(self):
        if self.fluid_step is not None and self.integrator == "dp45":
            raise ValueError("fluid_step: the coarse-fluid-step reproduction uses fixed steps (integrator rk4/heun/euler/ab2/ab3)")
        return self

    @field_validator("far_field_every", "wall_every")
    @classmethod
    def _far_field_every(cls, value):
        if isinstance(value, bool) or (isinstance(value, int) and not 1 <= value <= 1000):
            raise ValueError(f"must be auto or a step count in [1, 1000], got {value!r}")
        return value

    @model_validator(mode="after")
    def _multirate(self):
        if self.far_field_every != 1 and self.fluid_step is not None:
            raise ValueError("far_field_every: the coarse-fluid-step reproduction (fluid_step) holds the fluid velocity "
                             "already; give one of them")
        return self

    @property
    def multirate(self) -> bool:
        """Whether the far field runs on its own clock (``far_field_every`` other than 1)."""
        return self.far_field_every != 1

    def frame_times(self) -> np.ndarray:
        """Frame times (F,), always starting at t* = 0 and ending at t_end."""
        if self.output_times is not None:
            times = [0.0] + [t for t in self.output_times if t > 0]
            if times[-1] < self.t_end:
                times.append(self.t_end)
            return np.asarray(times, dtype=float)
        count = int(math.floor(self.t_end / self.output_every + 1e-9))
        times = np.arange(count + 1) * self.output_every
        if self.t_end - times[-1] > 1e-9 * self.t_end:
            times = np.append(times, self.t_end)
        else:
            times[-1] = self.t_end
        return times


class Sweep(_Model):
    """A sweep file: base case, numerics, swept values (product + zip groups) and seeds."""

    name: str = Field(pattern=NAME_PATTERN, description="output folder name under the runs directory")
    case: Case = Case()
    numerics: Numerics = Numerics()
    experiment: Optional[Experiment] = Field(None, description="a laboratory droplet in physical units, from which "
                                             "the case's N0, eps, chi, Re_d and kinds are derived (segdrop.inputs.physical)")
    sweep: dict[str, list[Any]] = Field(default_factory=dict, description="swept keys (case fields, numerics.*, "
                                        "contact.*, experiment.*) and their values: the Cartesian product")
    zip: list[list[str]] = Field(default_factory=list, description="groups of swept keys varied together instead")
    seeds: Union[int, list[int]] = Field(1, description="a count (seeds 0..n−1) or a list of distinct seeds")

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, value):
        if isinstance(value, bool):
            raise ValueError("must be a count or a list of integers")
        if isinstance(value, int):
            if not 1 <= value <= 10_000:
                raise ValueError(f"a seed count must be in [1, 10000], got {value}")
        else:
            if not value:
                raise ValueError("the seed list must not be empty")
            if any(s < 0 for s in value):
                raise ValueError(f"seeds must be >= 0, got {min(value)}")
            if len(set(value)) != len(value):
                raise ValueError("seeds must not repeat")
        return value

    @model_validator(mode="after")
    def _sweep_keys(self):
        case_keys = set(Case.model_fields) - {"initial", "contact"}
        case_keys |= {f"contact.{k}" for k in Contact.model_fields}
        numerics_keys = {f"numerics.{k}" for k in Numerics.model_fields}
        if self.experiment is not None:
            given = sorted(set(self.case.model_fields_set) & set(EXPERIMENT_CASE_FIELDS))
            if given:
                raise ValueError(f"case.{given[0]}: set by the experiment (remove it, or drop the experiment block)")
            vessel = self.experiment.vessel
            if vessel is not None and vessel.simulate and self.case.vessel is not None:
                raise ValueError("case.vessel: set by experiment.vessel (simulate: true); give one of them")
            if self.experiment.duration is not None and "t_end" in self.numerics.model_fields_set:
                raise ValueError("numerics.t_end: set by experiment.duration (give one of them)")
            if self.experiment.frame_interval is not None and "output_every" in self.numerics.model_fields_set:
                raise ValueError("numerics.output_every: set by experiment.frame_interval (give one of them)")
        for key, values in self.sweep.items():
            if key.startswith("experiment."):
                if self.experiment is None:
                    raise ValueError(f"sweep.{key}: there is no experiment block to sweep")
                _check_experiment_path(self.experiment.model_dump(), key)
                if not values:
                    raise ValueError(f"sweep.{key}: needs at least one value")
                continue
            if key not in case_keys and key not in numerics_keys:
                hint = difflib.get_close_matches(key, sorted(case_keys | numerics_keys), n=1)
                raise ValueError(f"sweep.{key}: unknown sweep key" + (f" (did you mean {hint[0]!r}?)" if hint else ""))
            if not values:
                raise ValueError(f"sweep.{key}: needs at least one value")
        zipped: set[str] = set()
        for group in self.zip:
            for key in group:
                if key not in self.sweep:
                    raise ValueError(f"zip: {key!r} is not a sweep key")
                if key in zipped:
                    raise ValueError(f"zip: {key!r} appears in two zip groups")
                zipped.add(key)
            lengths = {len(self.sweep[k]) for k in group}
            if len(lengths) > 1:
                raise ValueError(f"zip: keys {group} have lists of different lengths")
        return self

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)


def _check_experiment_path(data: dict, key: str) -> None:
    """A sweep key ``experiment.a.b`` (list items by index: ``experiment.particles.0.density``) must name
    a field of the experiment."""
    node: Any = data
    for part in key.split(".")[1:]:
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise ValueError(f"sweep.{key}: no such experiment field")


def with_experiment_values(experiment: Experiment, values: dict[str, Any]) -> Experiment:
    """The experiment with ``values`` ({"experiment.a.b": value}) put in place, validated again."""
    data = experiment.model_dump()
    for key, value in values.items():
        parts = key.split(".")[1:]
        node: Any = data
        for part in parts[:-1]:
            node = node[int(part)] if isinstance(node, list) else node[part]
        last = parts[-1]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value
    return Experiment.model_validate(data)


# ---------------------------------------------------------------- loading with file:line errors


def read_sweep_file(path: str | Path) -> tuple[Sweep, Any]:
    """Read and validate a sweep YAML file (``yaml.safe_load`` only): (Sweep, its YAML node for error
    lines). Raises ConfigError. The swept cases are validated one step later in the flow
    (`cases.load_sweep`)."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read sweep file ({exc.__class__.__name__}: {exc})") from None
    return read_sweep_text(text, source=str(path), base_dir=path.parent)


def read_sweep_text(text: str, source: str = "<string>", base_dir: Path | None = None) -> tuple[Sweep, Any]:
    """Validate sweep YAML text: (Sweep, its YAML node); errors are ``ConfigError('source:line: field:
    rule')``."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{source}{line}: YAML syntax error: {problem}") from None
    except RecursionError:
        raise ConfigError(f"{source}: YAML nesting too deep") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a sweep file must be a mapping with at least 'name', got {type(data).__name__}")
    duplicate = _first_duplicate_key(node)
    if duplicate is not None:
        path, first, second = duplicate
        raise ConfigError(one_line(f"{source}:{second}: {path}: duplicate key (first given on line {first}; "
                                   "YAML would silently keep the last)"))
    try:
        sweep = Sweep.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_describe(exc, node, source)) from None
    except RecursionError:
        raise ConfigError(f"{source}: configuration nesting too deep") from None
    if sweep.case.initial is not None:
        try:
            sweep = sweep.model_copy(update={"case": resolve_initial(sweep.case, base_dir or Path("."))})
        except ConfigError as exc:
            line = line_of(node, ("case", "initial"))
            raise ConfigError(one_line(f"{source}{line}: {exc}")) from None
    return sweep, node


def _first_duplicate_key(node, path: str = "", seen_nodes: set | None = None) -> tuple[str, int, int] | None:
    """(dotted key path, first line, repeated line) of the first key given twice in one mapping.
    Aliased nodes are visited once (a recursive alias cannot loop)."""
    seen_nodes = set() if seen_nodes is None else seen_nodes
    if id(node) in seen_nodes:
        return None
    seen_nodes.add(id(node))
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = str(getattr(key_node, "value", ""))
            full = f"{path}.{key}" if path else key
            line = key_node.start_mark.line + 1
            if key in seen:
                return full, seen[key], line
            seen[key] = line
            found = _first_duplicate_key(value_node, full, seen_nodes)
            if found:
                return found
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            found = _first_duplicate_key(item, f"{path}.{index}", seen_nodes)
            if found:
                return found
    return None


def resolve_initial(case: Case, base_dir: Path) -> Case:
    """Load file-based initial-state fields and inline them; check counts against N0."""
    initial = case.initial
    positions = _load_array(initial.positions, base_dir, "initial.positions", columns=3)
    if positions.shape[0] != case.N0:
        raise ConfigError(f"initial.positions: N0={case.N0} but {positions.shape[0]} positions given")
    if not np.all(np.isfinite(positions)):
        raise ConfigError("initial.positions: must be finite")
    fields: dict[str, Any] = {"positions": positions.tolist()}
    for name in ("diameter", "density"):
        value = getattr(initial, name)
        if value is None:
            continue
        array = _load_array(value, base_dir, f"initial.{name}", columns=None).reshape(-1)
        if array.shape[0] != case.N0:
            raise ConfigError(f"initial.{name}: N0={case.N0} but {array.shape[0]} values given")
        if not np.all(np.isfinite(array)) or np.any(array <= 0):
            raise ConfigError(f"initial.{name}: must be finite and > 0 for every particle")
        fields[name] = array.tolist()
    return case.model_copy(update={"initial": InitialState(**fields)})


def _load_array(value, base_dir: Path, field: str, columns: int | None) -> np.ndarray:
    if isinstance(value, list):
        return np.asarray(value, dtype=float)
    path = (base_dir / value) if not Path(value).is_absolute() else Path(value)
    try:
        if path.suffix == ".npy":
            array = np.load(path, allow_pickle=False)
        elif path.suffix == ".csv":
            array = np.loadtxt(path, delimiter=",", ndmin=2 if columns else 1)
        elif path.suffix == ".nc":
            import netCDF4

            with netCDF4.Dataset(path) as ds:
                if columns == 3:
                    array = np.stack([np.asarray(ds.variables[k][-1] if ds.variables[k].ndim == 2 else ds.variables[k][:])
                                      for k in ("x", "y", "z")], axis=-1)
                else:
                    key = field.split(".")[-1]
                    array = np.asarray(ds.variables[key][:])
        else:
            raise ConfigError(f"{field}: unsupported file type {path.suffix!r} (use .npy, .csv or .nc)")
    except ConfigError:
        raise
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(f"{field}: cannot load {path} ({exc.__class__.__name__}: {exc})") from None
    array = np.asarray(array, dtype=float)
    if columns and (array.ndim != 2 or array.shape[1] != columns):
        raise ConfigError(f"{field}: expected an (N, {columns}) array in {path}, got shape {array.shape}")
    return array


def _describe(exc: ValidationError, node, source: str) -> str:
    """One line for the first validation error: 'source:line: field: rule (got value)'."""
    error = exc.errors(include_url=False)[0]
    loc = tuple(str(p) for p in error["loc"])
    message = error["msg"].removeprefix("Value error, ")
    if error["type"] == "extra_forbidden":
        key = loc[-1]
        model = _model_at(loc[:-1])
        hint = difflib.get_close_matches(key, list(model.model_fields), n=1, cutoff=0.5) if model else []
        message = "unknown key" + (f" (did you mean {hint[0]!r}?)" if hint else "")
    loc = tuple(p for p in loc if not p.startswith(("list[", "int", "str", "float", "union", "function-")))
    head, sep, rest = message.partition(": ")
    if sep and " " not in head and error["type"] == "value_error":
        # a model-level rule names its own field ("N0: ...", "zip: ..."): attach it to the path
        loc = loc + tuple(head.split("."))
        message = rest
    got = ""
    if "input" in error and error["type"] not in ("extra_forbidden", "value_error") and not isinstance(error["input"], (dict, list)):
        got = f" (got {error['input']!r})"
    field = ".".join(_printable(part) for part in loc)
    prefix = f"{field}: " if field else ""
    return one_line(f"{source}{line_of(node, loc)}: {prefix}{message}{got}")


def _printable(text: str) -> str:
    return text if text.isprintable() and text.strip() == text and text else repr(text)


def one_line(message: str) -> str:
    """Messages stay on one line whatever the input held (newlines and control characters escaped)."""
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in message)


def _model_at(loc: tuple[str, ...]):
    model: Any = Sweep
    for part in loc:
        field = model.model_fields.get(part) if hasattr(model, "model_fields") else None
        if field is None:
            return None
        annotation = field.annotation
        candidates = [a for a in getattr(annotation, "__args__", (annotation,)) if isinstance(a, type) and issubclass(a, BaseModel)]
        if not candidates:
            return None
        model = candidates[0]
    return model


def line_of(node, loc: tuple[str, ...]) -> str:
    """':line' of the deepest YAML node along loc, or '' if the path is not in the file."""
    best = node
    current = node
    for part in loc:
        if isinstance(current, yaml.MappingNode):
            nxt = None
            for key_node, value_node in current.value:
                if getattr(key_node, "value", None) == part:
                    nxt = value_node
                    best = key_node
                    break
        elif isinstance(current, yaml.SequenceNode) and part.isdigit() and int(part) < len(current.value):
            nxt = current.value[int(part)]
            best = nxt
        else:
            nxt = None
        if nxt is None:
            break
        current = nxt
    if best is None:
        return ""
    return f":{best.start_mark.line + 1}"
