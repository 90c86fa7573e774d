"""Cases in physical units: a sweep file may give the experiment (``experiment:``) instead of the
dimensionless case, and segdrop derives the case from it (SPEC §9, "Physical units").

Every quantity is a string with its unit, parsed by pint (``"0.36 mm"``, ``"174 cSt"``,
``"2.44 g/cm^3"``, ``"9.81 m/s^2"``); a mean and its standard deviation may be written together,
``"0.36 ± 0.03 mm"`` (or ``+/-``). A unit of the wrong dimension is a one-line error naming the field.

The conversion rules, each written once here, with their definitions in the thesis:

* nominal particle (eq. 4.2): ρ̄ = mean density, d̄ = RMS diameter, over the mixture (each kind
  weighted by its share; a kind's ⟨d²⟩ = mean² + sd²);
* ε = d̄/L, χ = ρ_f/ρ̄ (§2), β = |ρ₂ − ρ₁|/2ρ̄ and α = |r₂ − r₁|/d̄ between two kinds (§4.2–4.3; reported,
  not used: the ``kinds`` population carries each kind's own size and density);
* the velocity scale U (eq. 4.1): U = d̄² g_R/(18 ν χ) with g_R = (1 − χ) g — Stokes's law for the
  nominal particle, ``velocity_scale: stokes`` (default); or ``measured``: the mean of the kinds'
  measured isolated settling speeds (what the thesis used for Table 3's Re_d and Fig. 41);
* Re_d = L U_d,HR/ν with U_d,HR = (6/5) N0 ε U (eq. 2.9), hence Re_p = 5 Re_d/(6 N0) (§2);
* St = Re_p ε/(18 χ) (§2; eq. 4.3 prints ε², one power too many), φ = N0 ε³ ⟨d*³⟩;
* time: t* = t U/L, so a duration of t seconds is t_end = t U/L; the step keeps the droplet's travel
  per step at most STEP_TRAVEL = 0.05 L (`numerics_fields`).

The case keeps its physical scales (`config.PhysicalScales`: L in m, U in m/s) so that figures and
exports can label axes in millimetres and seconds.
"""
from __future__ import annotations

import functools
import math
import re
from typing import Any, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, field_validator

from ..errors import ConfigError

G_STANDARD = "9.80665 m/s^2"

SI_UNITS = {  # quantity → its SI unit (the dimension it must have, and the unit of the values derived)
    "length": "m",
    "density": "kg/m^3",
    "kinematic viscosity": "m^2/s",
    "dynamic viscosity": "Pa s",
    "acceleration": "m/s^2",
    "velocity": "m/s",
    "time": "s",
}


@functools.cache
def units():
    """The pint unit registry (made once; pint is the field's units library)."""
    import pint

    return pint.UnitRegistry()


def _dimension_name(quantity) -> str:
    for name, si in SI_UNITS.items():
        if quantity.dimensionality == units().parse_expression("1 " + si).dimensionality:
            return f"a {name}"
    return f"dimension {quantity.dimensionality}"


def parse_quantity(text: Any, dimension: str, field: str) -> tuple[float, float]:
    """(value, sd) in SI units of ``text`` — ``"<value> [± <sd>] <unit>"`` — checked to have
    ``dimension`` (a key of SI_UNITS). Raises ConfigError naming ``field``."""
    if not isinstance(text, str):
        raise ConfigError(f"{field}: give a value with its unit, e.g. '0.36 mm' (got {text!r})")
    import pint

    parts = re.split(r"\s*(?:±|\+/-)\s*", text.strip())
    if len(parts) > 2:
        raise ConfigError(f"{field}: {text!r}: one '±' at most")
    si = SI_UNITS[dimension]
    values = []
    unit_text = None
    if len(parts) == 2:  # "0.36 ± 0.03 mm": the unit at the end applies to both
        match = re.match(r"^\s*([-+0-9.eE]+)\s*(.*)$", parts[1])
        if match is None:
            raise ConfigError(f"{field}: {text!r}: cannot read the spread after '±'")
        unit_text = match.group(2) or None
        parts = [f"{parts[0]} {unit_text or ''}".strip(), f"{match.group(1)} {unit_text or ''}".strip()]
    for part in parts:
        try:
            quantity = units().Quantity(part)
        except (pint.errors.PintError, ValueError, TypeError, AttributeError) as exc:
            raise ConfigError(f"{field}: {text!r}: not a quantity with a unit ({exc.__class__.__name__})") from None
        if quantity.dimensionless:
            raise ConfigError(f"{field}: {text!r}: needs a unit of {dimension} (e.g. {si})")
        target = units().parse_expression("1 " + si)
        if quantity.dimensionality != target.dimensionality:
            raise ConfigError(f"{field}: {text!r} is {_dimension_name(quantity)}, not a {dimension} ({si})")
        value = float(quantity.to(si).magnitude)
        if not math.isfinite(value):
            raise ConfigError(f"{field}: {text!r}: not a finite value")
        values.append(value)
    if values[0] <= 0:
        raise ConfigError(f"{field}: {text!r} must be > 0")
    if len(values) == 2 and values[1] < 0:
        raise ConfigError(f"{field}: {text!r}: the spread must be >= 0")
    return values[0], values[1] if len(values) == 2 else 0.0


class _Physical(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class Fluid(_Physical):
    """The liquid: its density and one of its viscosities."""

    density: str = Field(..., description="e.g. '1.05 g/cm^3'")
    kinematic_viscosity: Optional[str] = Field(None, description="e.g. '174 cSt'")
    dynamic_viscosity: Optional[str] = Field(None, description="e.g. '0.18 Pa s'")


class ParticleType(_Physical):
    """One kind of particle: diameter and density as mean ± sd, its share, its measured isolated
    settling speed where known."""

    label: str = Field(..., pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")
    diameter: str = Field(..., description="mean ± sd, e.g. '0.36 ± 0.03 mm'")
    density: str = Field(..., description="mean ± sd, e.g. '2.44 ± 0.1 g/cm^3'")
    fraction: float = Field(..., gt=0, le=1, description="share of the particles (counts N1/N2 = 1: 0.5 each)")
    settling_speed: Optional[str] = Field(None, description="measured isolated terminal speed, e.g. '0.39 mm/s'")


class Vessel(_Physical):
    """The container: a square duct of ``width`` for the wall-effect estimate (`wall_factor`); with
    ``simulate: true`` also a closed box of width × height × width (floor to the liquid's surface, taken as a
    no-slip lid) around the droplet, which the run then simulates (`case.vessel`, the surface method), the
    droplet's centre starting on the vessel's axis at ``release_height`` above the floor (default: half way)."""

    width: str = Field(..., description="inner width of the square vessel, e.g. '9 cm'")
    height: Optional[str] = Field(None, description="with simulate: the liquid's depth, floor to surface, e.g. '28 cm'")
    simulate: bool = Field(False, description="simulate the vessel's walls (else they enter only the wall_factor estimate)")
    release_height: Optional[str] = Field(None, description="with simulate: the droplet centre's starting height above "
                                          "the floor (default: half the height)")


class Experiment(_Physical):
    """A laboratory suspension droplet (module docstring for every conversion)."""

    fluid: Fluid
    droplet_diameter: str = Field(..., description="L, e.g. '4.1 mm'")
    gravity: str = G_STANDARD
    particles: list[ParticleType] = Field(..., min_length=1, max_length=20)
    count: str = Field(..., description="N0 as a number, or mean ± sd over droplets: '156 ± 18'")
    duration: Optional[str] = Field(None, description="the time the run covers, e.g. '4.3 s' (sets numerics.t_end)")
    frame_interval: Optional[str] = Field(None, description="time between frames, e.g. '0.05 s' (numerics.output_every)")
    velocity_scale: Literal["stokes", "measured"] = "stokes"
    vessel: Optional[Vessel] = None

    @field_validator("particles")
    @classmethod
    def _shares(cls, value):
        total = sum(p.fraction for p in value)
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"the particle fractions must add up to 1, got {total:.6g}")
        if len({p.label for p in value}) != len(value):
            raise ValueError("particle labels must be distinct")
        return value


def count_of(text: str, field: str = "experiment.count") -> tuple[float, float]:
    """(mean, sd) of ``'156 ± 18'`` or ``'156'`` (a plain number, no unit)."""
    parts = re.split(r"\s*(?:±|\+/-)\s*", str(text).strip())
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ConfigError(f"{field}: {text!r}: a number of particles, or mean ± sd (e.g. '156 ± 18')") from None
    if len(values) > 2 or values[0] < 1 or (len(values) == 2 and values[1] < 0):
        raise ConfigError(f"{field}: {text!r}: a number of particles >= 1, or mean ± sd with sd >= 0")
    return values[0], values[1] if len(values) == 2 else 0.0


class Derived(BaseModel):
    """The SI values read from an experiment and everything derived from them (module docstring)."""

    model_config = ConfigDict(frozen=True)
    L: float
    g: float
    rho_f: float
    nu: float
    d_bar: float
    rho_bar: float
    N0: int
    N0_sd: float
    U: float
    U_stokes: float
    U_measured: Optional[float]
    eps: float
    chi: float
    Re_d: float
    Re_p: float
    St: float
    phi: float
    beta: Optional[float]
    alpha: Optional[float]
    kinds: list[dict]
    t_end: Optional[float]
    output_every: Optional[float]
    particles: list[dict]  # per type: d, d_sd, rho, rho_sd, measured speed, Stokes speed (SI)


def derive(experiment: Experiment) -> Derived:
    """Read the experiment's quantities and derive the dimensionless case's values."""
    f = "experiment"
    L, _ = parse_quantity(experiment.droplet_diameter, "length", f"{f}.droplet_diameter")
    g, _ = parse_quantity(experiment.gravity, "acceleration", f"{f}.gravity")
    rho_f, _ = parse_quantity(experiment.fluid.density, "density", f"{f}.fluid.density")
    fluid = experiment.fluid
    if (fluid.kinematic_viscosity is None) == (fluid.dynamic_viscosity is None):
        raise ConfigError(f"{f}.fluid: give one of kinematic_viscosity and dynamic_viscosity")
    if fluid.kinematic_viscosity is not None:
        nu, _ = parse_quantity(fluid.kinematic_viscosity, "kinematic viscosity", f"{f}.fluid.kinematic_viscosity")
    else:
        mu, _ = parse_quantity(fluid.dynamic_viscosity, "dynamic viscosity", f"{f}.fluid.dynamic_viscosity")
        nu = mu / rho_f
    types = []
    for k, p in enumerate(experiment.particles):
        d, d_sd = parse_quantity(p.diameter, "length", f"{f}.particles[{k}].diameter")
        rho, rho_sd = parse_quantity(p.density, "density", f"{f}.particles[{k}].density")
        speed = None if p.settling_speed is None else parse_quantity(
            p.settling_speed, "velocity", f"{f}.particles[{k}].settling_speed")[0]
        if rho <= rho_f:
            raise ConfigError(f"{f}.particles[{k}].density: {p.density!r} is not denser than the fluid "
                              f"({experiment.fluid.density!r}): it would not settle")
        stokes = d**2 * (rho - rho_f) * g / (18.0 * nu * rho_f)  # Stokes's law, each type on its own
        types.append(dict(label=p.label, fraction=p.fraction, d=d, d_sd=d_sd, rho=rho, rho_sd=rho_sd,
                          speed=speed, stokes=stokes))
    rho_bar = sum(t["fraction"] * t["rho"] for t in types)
    d_bar = math.sqrt(sum(t["fraction"] * (t["d"] ** 2 + t["d_sd"] ** 2) for t in types))
    n_mean, n_sd = count_of(experiment.count)
    n0 = int(round(n_mean))
    chi = rho_f / rho_bar
    eps = d_bar / L
    U_stokes = d_bar**2 * (1.0 - chi) * g / (18.0 * nu * chi)  # eq. 4.1
    measured = [t["speed"] for t in types]
    U_measured = sum(t["fraction"] * t["speed"] for t in types) if all(s is not None for s in measured) else None
    if experiment.velocity_scale == "measured":
        if U_measured is None:
            raise ConfigError(f"{f}.velocity_scale: 'measured' needs every particle type's settling_speed")
        U = U_measured
    else:
        U = U_stokes
    Re_d = L * 1.2 * n0 * eps * U / nu  # eq. 2.9
    Re_p = 5.0 * Re_d / (6.0 * n0)
    kinds = [dict(label=t["label"], fraction=t["fraction"], diameter=t["d"] / d_bar, diameter_sd=t["d_sd"] / d_bar,
                  density=t["rho"] / rho_bar, density_sd=t["rho_sd"] / rho_bar) for t in types]
    mean_cube = sum(k["fraction"] * (k["diameter"] ** 3 + 3 * k["diameter"] * k["diameter_sd"] ** 2) for k in kinds)
    beta = alpha = None
    if len(types) == 2:
        beta = abs(types[1]["rho"] - types[0]["rho"]) / (2.0 * rho_bar)
        alpha = abs(types[1]["d"] - types[0]["d"]) / (2.0 * d_bar)  # |r2 − r1|/d̄
    t_end = None
    if experiment.duration is not None:
        t_end = parse_quantity(experiment.duration, "time", f"{f}.duration")[0] * U / L
    output_every = None
    if experiment.frame_interval is not None:
        output_every = parse_quantity(experiment.frame_interval, "time", f"{f}.frame_interval")[0] * U / L
    return Derived(L=L, g=g, rho_f=rho_f, nu=nu, d_bar=d_bar, rho_bar=rho_bar, N0=n0, N0_sd=n_sd, U=U,
                   U_stokes=U_stokes, U_measured=U_measured, eps=eps, chi=chi, Re_d=Re_d, Re_p=Re_p,
                   St=Re_p * eps / (18.0 * chi), phi=n0 * eps**3 * mean_cube, beta=beta, alpha=alpha, kinds=kinds,
                   t_end=t_end, output_every=output_every, particles=types)


# the case fields an experiment sets; a sweep file's own ``case:`` may set anything else
EXPERIMENT_CASE_FIELDS = ("N0", "N0_sd", "eps", "chi", "Re_d", "population", "kinds", "physical")


def case_fields(experiment: Experiment, d: Derived) -> dict:
    """The dimensionless case fields (EXPERIMENT_CASE_FIELDS) of an experiment, from its `derive`; ``vessel`` too
    where the experiment's vessel is simulated (`vessel_case`)."""
    out = {"N0": d.N0, "N0_sd": d.N0_sd, "eps": d.eps, "chi": d.chi, "Re_d": d.Re_d, "population": "kinds",
           "kinds": tuple(d.kinds), "physical": {"length_m": d.L, "velocity_m_s": d.U,
                                                 "velocity_scale": experiment.velocity_scale}}
    vessel = vessel_case(experiment, d)
    if vessel is not None:
        out["vessel"] = vessel
    return out


def vessel_case(experiment: Experiment, d: Derived) -> Optional[dict]:
    """``case.vessel`` (units of L, the droplet's centre at the origin) of an experiment whose vessel is
    simulated: a box of width × height × width, its axis through the droplet's centre, its floor
    ``release_height`` below it. None where the vessel is not simulated."""
    vessel, f = experiment.vessel, "experiment.vessel"
    if vessel is None or not vessel.simulate:
        for name in ("height", "release_height"):
            if vessel is not None and getattr(vessel, name) is not None:
                raise ConfigError(f"{f}.{name}: only a simulated vessel takes it (add simulate: true)")
        return None
    if vessel.height is None:
        raise ConfigError(f"{f}.height: a simulated vessel needs the liquid's depth, e.g. '28 cm'")
    width = parse_quantity(vessel.width, "length", f"{f}.width")[0] / d.L
    height = parse_quantity(vessel.height, "length", f"{f}.height")[0] / d.L
    release = 0.5 * height if vessel.release_height is None else \
        parse_quantity(vessel.release_height, "length", f"{f}.release_height")[0] / d.L
    if width <= 1.0:
        raise ConfigError(f"{f}.width: {vessel.width!r} is not wider than the droplet ({d.L * 1e3:.4g} mm)")
    if not 0.5 < release < height - 0.5:
        raise ConfigError(f"{f}.release_height: the droplet ({d.L * 1e3:.4g} mm across) must start inside the liquid "
                          f"(its centre more than half its diameter from the floor and the surface)")
    return {"shape": "box", "size": [width, height, width], "centre": [0.0, 0.5 * height - release, 0.0]}


STEP_TRAVEL = 0.05  # the droplet moves at most this many L per step at its speed (6/5) N0 ε U (eq. 2.9)


def numerics_fields(d: Derived, default_dt: float) -> dict:
    """numerics.t_end and output_every from the experiment's duration and frame interval (if given, in its
    `derive` ``d``), and
    the step: ``default_dt``, or smaller where the droplet would move more than STEP_TRAVEL L per step —
    a laboratory droplet of few large particles falls fast in units of U (set 1: 28 U), and the default
    step (made for the thesis's droplets, 0.07 L per step) is not converged for it (docs/experiments.md,
    the time-step check). A ``numerics.dt`` given in the sweep file wins (`cases.expand`)."""
    out = {"dt": min(default_dt, STEP_TRAVEL / (1.2 * d.N0 * d.eps))}
    if d.t_end is not None:
        out["t_end"] = d.t_end
    if d.output_every is not None:
        out["output_every"] = d.output_every
    return out


def summary(experiment: Experiment) -> str:
    """The resolved dimensionless case and its physical scales, as lines for `segdrop validate`/`plan`."""
    d = derive(experiment)
    lines = [f"  experiment: L = {d.L * 1e3:.4g} mm, ν = {d.nu * 1e6:.4g} cSt, ρ_f = {d.rho_f / 1e3:.4g} g/cm^3, "
             f"d̄ = {d.d_bar * 1e3:.4g} mm (RMS), ρ̄ = {d.rho_bar / 1e3:.4g} g/cm^3 (mean)",
             f"  velocity scale U = {d.U * 1e3:.4g} mm/s ({experiment.velocity_scale}; eq. 4.1 gives "
             f"{d.U_stokes * 1e3:.4g}" + (f", measured {d.U_measured * 1e3:.4g}" if d.U_measured else "") +
             f"), time scale L/U = {d.L / d.U:.4g} s",
             f"  dimensionless: N0 = {d.N0}" + (f" ± {d.N0_sd:g}" if d.N0_sd else "") +
             f", eps = {d.eps:.4g}, chi = {d.chi:.4g}, Re_d = {d.Re_d:.4g}, Re_p = {d.Re_p:.3g}, St = {d.St:.3g}, "
             f"phi = {d.phi:.3g}" + (f", beta = {d.beta:.4g}, alpha = {d.alpha:.4g}" if d.beta is not None else "")
             + (f", t_end = {d.t_end:.4g}" if d.t_end is not None else "")]
    for t, k in zip(d.particles, d.kinds):
        speed = f", measured {t['speed'] * 1e3:.3g} mm/s" if t["speed"] is not None else ""
        lines.append(f"  kind {k['label']}: d* = {k['diameter']:.4g} ± {k['diameter_sd']:.3g}, rho* = "
                     f"{k['density']:.4g} ± {k['density_sd']:.3g}, share {k['fraction']:g}; Stokes speed "
                     f"{t['stokes'] * 1e3:.3g} mm/s{speed}")
    return "\n".join(lines)


def haberman_sayre(k: float) -> float:
    """U/U∞ of a rigid sphere of diameter ratio k = d/D falling on the axis of a cylinder of diameter
    D (Haberman & Sayre 1958, the standard wall correction, valid to k ≈ 0.8)."""
    return (1 - 2.105 * k + 2.0865 * k**3 - 1.7068 * k**5 + 0.72603 * k**6) / (1 - 0.75857 * k**5)


def applied_wall_factor(experiment: Experiment) -> Optional[float]:
    """The factor the laboratory comparison applies to a run's fall speed afterwards: `wall_factor`, but 1 where
    the run simulates the vessel itself (``experiment.vessel.simulate``: applying the estimate on top would count
    the walls twice). None without a vessel."""
    if experiment.vessel is not None and experiment.vessel.simulate:
        return 1.0
    return wall_factor(experiment)


def wall_factor(experiment: Experiment) -> Optional[float]:
    """The droplet's fall speed in the vessel over its speed in unbounded liquid, estimated as a rigid
    sphere of the droplet's diameter on the axis of a cylinder of the vessel's width
    (`haberman_sayre`; a square duct of width W slows a sphere by about as much as a cylinder of
    diameter W — Miyamura, Iwasaki & Ishii 1981). None without a vessel."""
    if experiment.vessel is None:
        return None
    L, _ = parse_quantity(experiment.droplet_diameter, "length", "experiment.droplet_diameter")
    W, _ = parse_quantity(experiment.vessel.width, "length", "experiment.vessel.width")
    return haberman_sayre(L / W)
