"""Cases in physical units (segdrop.inputs.physical) and the laboratory comparison's rules (segdrop.studies.laboratory)."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from segdrop.inputs.sweep import expand, load_sweep, parse_sweep
from segdrop.errors import ConfigError
from segdrop.inputs.physical import Experiment, derive, haberman_sayre, parse_quantity

from conftest import short_experiment_run

CONFIGS = Path(__file__).resolve().parents[2] / "configs" / "experiments"


def set1() -> Experiment:
    return load_sweep(CONFIGS / "faletra_set1.yaml").experiment


@pytest.mark.parametrize("text,dimension,value,sd", [
    ("0.36 mm", "length", 0.36e-3, 0.0),
    ("0.36 ± 0.03 mm", "length", 0.36e-3, 0.03e-3),
    ("0.36+/-0.03 mm", "length", 0.36e-3, 0.03e-3),
    ("174 cSt", "kinematic viscosity", 174e-6, 0.0),
    ("2.44 g/cm^3", "density", 2440.0, 0.0),
    ("0.18 Pa s", "dynamic viscosity", 0.18, 0.0),
    ("1 ft/s**2", "acceleration", 0.3048, 0.0),
])
def test_quantities_parse_to_si(text, dimension, value, sd):
    got, got_sd = parse_quantity(text, dimension, "f")
    assert got == pytest.approx(value, rel=1e-12)
    assert got_sd == pytest.approx(sd, rel=1e-12, abs=1e-300)


@pytest.mark.parametrize("text,dimension,pattern", [
    ("0.36 kg", "length", r"^f: '0.36 kg' is a density|^f: '0.36 kg' is dimension|^f: '0.36 kg' is .*not a length"),
    ("174 cSt", "density", r"not a density"),
    ("0.36 furlongsx", "length", r"not a quantity with a unit"),
    ("0.36", "length", r"needs a unit of length"),
    ("-0.36 mm", "length", r"must be > 0"),
    ("0.36 ± -0.1 mm", "length", r"spread must be >= 0"),
    (0.36, "length", r"give a value with its unit"),
])
def test_bad_quantities_name_the_field(text, dimension, pattern):
    with pytest.raises(ConfigError, match=pattern) as info:
        parse_quantity(text, dimension, "f")
    assert "\n" not in str(info.value) and str(info.value).startswith("f:")


def test_set1_converts_as_section_4_1_defines():
    """Table 2 → β = |ρ2 − ρ1|/2ρ̄ = 0.022 (Table 3 prints 0.022) and α = |r2 − r1|/d̄ = 0.345
    (Table 3 prints 1.43: not what the definition gives); Re_d with the measured settling speeds
    0.684 (Table 3: 0.69), with eq. 4.1's Stokes speed 1.05."""
    d = derive(set1())
    assert d.beta == pytest.approx(0.11 / (2 * 2.495), rel=1e-12)
    d_bar = math.sqrt(0.5 * (0.36**2 + 0.03**2 + 0.78**2 + 0.05**2)) * 1e-3
    assert d.d_bar == pytest.approx(d_bar, rel=1e-12)
    assert d.alpha == pytest.approx(0.21e-3 / d_bar, rel=1e-12)
    assert d.eps == pytest.approx(d_bar / 4.1e-3, rel=1e-12)
    assert d.chi == pytest.approx(1.05 / 2.495, rel=1e-12)
    assert d.N0 == 156 and d.N0_sd == 18
    u_measured = 0.5 * (0.39 + 1.7) * 1e-3
    re_measured = 4.1e-3 * 1.2 * 156 * d.eps * u_measured / 174e-6
    assert re_measured == pytest.approx(0.6845, abs=5e-4)
    measured = derive(Experiment.model_validate({**set1().model_dump(), "velocity_scale": "measured"}))
    assert measured.Re_d == pytest.approx(re_measured, rel=1e-12)
    u_stokes = d_bar**2 * (1 - d.chi) * 9.80665 / (18 * 174e-6 * d.chi)
    assert d.U == pytest.approx(u_stokes, rel=1e-12)
    assert d.Re_d == pytest.approx(re_measured * u_stokes / u_measured, rel=1e-12)
    assert d.Re_p == pytest.approx(5 * d.Re_d / (6 * 156), rel=1e-12)
    assert d.St == pytest.approx(d.Re_p * d.eps / (18 * d.chi), rel=1e-12)
    assert d.t_end == pytest.approx(4.3 * d.U / 4.1e-3, rel=1e-12)


def test_experiment_sweep_expands_to_a_kinds_case():
    sweep = load_sweep(CONFIGS / "faletra_set1.yaml")
    (case,) = expand(sweep)
    d = derive(sweep.experiment)
    assert case.case.population == "kinds" and case.case.resolved_population == "kinds"
    assert [k.label for k in case.case.kinds] == ["A_small", "B_large"]
    assert case.case.eps == d.eps and case.case.Re_d == d.Re_d and case.case.N0 == 156
    # kinds are in units of the nominal particle: the fractions' ⟨d*²⟩ = 1 and ⟨ρ*⟩ = 1
    kinds = case.case.kinds
    assert sum(k.fraction * (k.diameter**2 + k.diameter_sd**2) for k in kinds) == pytest.approx(1, rel=1e-12)
    assert sum(k.fraction * k.density for k in kinds) == pytest.approx(1, rel=1e-12)
    assert case.numerics.t_end == pytest.approx(d.t_end, rel=1e-12)
    assert case.case.physical.length_m == pytest.approx(4.1e-3)


def test_experiment_fields_sweep():
    text = (CONFIGS / "faletra_set1.yaml").read_text() + \
        "sweep:\n  experiment.fluid.density: [1.00 g/cm^3, 1.10 g/cm^3]\n"
    cases = expand(parse_sweep(text, "f.yaml"))
    assert len(cases) == 2
    chis = sorted(c.case.chi for c in cases)
    assert chis == pytest.approx([1.00 / 2.495, 1.10 / 2.495], rel=1e-12)
    assert len({c.case_id for c in cases}) == 2


def _experiment_file(tmp_path, **changes) -> Path:
    data = yaml.safe_load((CONFIGS / "faletra_set1.yaml").read_text())
    for key, value in changes.items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node[int(part)] if isinstance(node, list) else node[part]
        node[int(parts[-1]) if isinstance(node, list) else parts[-1]] = value
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    return path


@pytest.mark.parametrize("change,pattern", [
    ({"experiment.droplet_diameter": "4.1 kg"}, r"experiment\.droplet_diameter: '4.1 kg' is .*not a length"),
    ({"experiment.droplet_diameter": "-4.1 mm"}, r"experiment\.droplet_diameter: .* must be > 0"),
    ({"experiment.fluid.kinematic_viscosity": "174 centistokesx"}, r"kinematic_viscosity: .* not a quantity"),
    ({"experiment.particles.0.diameter": "0.36 ± 0.03 s"}, r"particles\[0\]\.diameter: .*not a length"),
    ({"experiment.particles.1.density": "0.9 g/cm^3"}, r"particles\[1\]\.density: .* not denser than the fluid"),
    ({"experiment.count": "many"}, r"experiment\.count: 'many'"),
    ({"experiment.particles.0.fraction": 0.7}, r"fractions must add up to 1"),
    ({"case.dense_far_field": False}, r"case\.N0: volume fraction phi = 0\.\d+ is beyond the far-field model's limit"),
    ({"experiment.droplet_diameter": "2.5 mm"}, r"beyond random close packing"),
    ({"experiment.vessel": {"width": "9 cm", "simulate": True}}, r"experiment\.vessel\.height: a simulated vessel needs"),
    ({"experiment.vessel": {"width": "9 cm", "height": "28 cm"}}, r"experiment\.vessel\.height: only a simulated vessel"),
    ({"experiment.vessel": {"width": "3 mm", "height": "28 cm", "simulate": True}},
     r"experiment\.vessel\.width: '3 mm' is not wider than the droplet"),
    ({"experiment.vessel": {"width": "9 cm", "height": "28 cm", "simulate": True, "release_height": "1 mm"}},
     r"experiment\.vessel\.release_height: the droplet .* must start inside the liquid"),
    ({"experiment.vessel": {"width": "9 cm", "height": "28 kg", "simulate": True}},
     r"experiment\.vessel\.height: '28 kg' is .*not a length"),
])
def test_bad_physical_input_is_one_line_exit_2(tmp_path, change, pattern):
    path = _experiment_file(tmp_path, **change)
    with pytest.raises(ConfigError, match=pattern) as info:
        expand(load_sweep(path))
    assert "\n" not in str(info.value)
    proc = subprocess.run([sys.executable, "-m", "segdrop", "validate", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_case_fields_an_experiment_sets_cannot_be_given_twice(tmp_path):
    path = _experiment_file(tmp_path, **{"case.eps": 0.1})
    with pytest.raises(ConfigError, match=r"case\.eps: set by the experiment"):
        load_sweep(path)


def test_a_simulated_vessel_becomes_the_cases_box_in_units_of_L(tmp_path):
    """experiment.vessel with simulate: the 9 × 28 × 9 cm box around set 1's 4.1 mm droplet, in L, its axis through
    the droplet's centre, the floor release_height below it (default half way; 3 cm here, nearer than the side walls); without simulate the case has no
    vessel and keeps its id (the wall factor alone)."""
    plain = expand(load_sweep(_experiment_file(tmp_path)))[0]
    assert plain.case.vessel is None
    assert plain.case_id == expand(load_sweep(CONFIGS / "faletra_set1.yaml"))[0].case_id
    vessel = {"width": "9 cm", "height": "28 cm", "simulate": True}
    box = expand(load_sweep(_experiment_file(tmp_path, **{"experiment.vessel": vessel})))[0]
    width, height = 90 / 4.1, 280 / 4.1
    assert box.case.vessel.shape == "box"
    assert box.case.vessel.size == pytest.approx([width, height, width], rel=1e-12)
    assert box.case.vessel.centre == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert box.case_id != plain.case_id
    low = expand(load_sweep(_experiment_file(tmp_path, **{"experiment.vessel": {**vessel, "release_height": "3 cm"}})))[0]
    assert low.case.vessel.centre == pytest.approx([0.0, (140 - 30) / 4.1, 0.0], rel=1e-12)
    assert low.case.vessel.clearance([0.0, 0.0, 0.0]) == pytest.approx(30 / 4.1, rel=1e-12)  # the floor, 3 cm below
    # the comparison applies the Haberman-Sayre estimate afterwards only where the walls were not simulated
    from segdrop.inputs.physical import applied_wall_factor, wall_factor

    simulated = load_sweep(_experiment_file(tmp_path, **{"experiment.vessel": vessel})).experiment
    assert applied_wall_factor(simulated) == 1.0
    assert applied_wall_factor(set1()) == wall_factor(set1()) == pytest.approx(haberman_sayre(4.1 / 90), rel=1e-12)
    data = yaml.safe_load(_experiment_file(tmp_path, **{"experiment.vessel": vessel}).read_text())
    data["case"]["vessel"] = {"shape": "box", "size": [20, 60, 20]}
    (tmp_path / "twice.yaml").write_text(yaml.safe_dump(data, allow_unicode=True))
    with pytest.raises(ConfigError, match=r"case\.vessel: set by experiment\.vessel"):
        load_sweep(tmp_path / "twice.yaml")


def test_validate_prints_the_resolved_case():
    proc = subprocess.run([sys.executable, "-m", "segdrop", "validate", str(CONFIGS / "faletra_set1.yaml")],
                          capture_output=True, text=True, check=True)
    for needle in ("N0 = 156 ± 18", "eps = 0.1485", "beta = 0.02204", "alpha = 0.3449", "Re_d = ", "St = ", "phi = ",
                   "kind A_small", "kind B_large"):
        assert needle in proc.stdout, needle


def test_kinds_population_draws_each_kind_and_N0_over_seeds():
    from segdrop.model.scene import build_scene

    sweep = load_sweep(CONFIGS / "faletra_set2.yaml")
    (case,) = expand(sweep)
    counts = []
    for seed in range(12):
        scene = build_scene(case, seed)
        pop = scene.population
        n = len(pop.diameter)
        counts.append(n)
        assert np.all(pop.diameter > 0) and np.all(pop.density > 0)
        assert np.bincount(pop.kind, minlength=2).tolist() == [n // 2 + n % 2, n // 2] or \
            abs(int(np.bincount(pop.kind)[0]) - int(np.bincount(pop.kind)[1])) <= 1
    counts = np.array(counts)
    assert counts.std() > 0  # N0 varies over seeds...
    assert abs(counts.mean() - case.case.N0) < 4 * case.case.N0_sd / math.sqrt(len(counts))  # ...around N0
    # each kind's sizes and densities from its own Gaussian (pooled over seeds)
    pooled = [build_scene(case, seed).population for seed in range(12)]
    for j, kind in enumerate(case.case.kinds):
        d = np.concatenate([p.diameter[p.kind == j] for p in pooled])
        rho = np.concatenate([p.density[p.kind == j] for p in pooled])
        assert d.mean() == pytest.approx(kind.diameter, abs=4 * kind.diameter_sd / math.sqrt(len(d)) + 1e-12)
        assert rho.mean() == pytest.approx(kind.density, abs=4 * kind.density_sd / math.sqrt(len(rho)) + 1e-12)
        assert d.std() == pytest.approx(kind.diameter_sd, rel=0.2)


def test_kind_counts_remainders():
    from segdrop.model.population import kind_counts

    assert kind_counts(7, [0.5, 0.5]).tolist() == [4, 3]
    assert kind_counts(10, [0.25, 0.25, 0.5]).tolist() == [3, 2, 5]
    for n in range(1, 40):
        assert kind_counts(n, [0.2, 0.3, 0.5]).sum() == n


def test_haberman_sayre_limits():
    assert haberman_sayre(0.0) == 1.0
    # first-order wall effect of a cylinder: 1 − 2.104 k (Faxén/Haberman–Sayre), and monotone decrease
    assert haberman_sayre(0.01) == pytest.approx(1 - 2.105 * 0.01, rel=1e-4)
    ks = np.linspace(0, 0.8, 50)
    assert np.all(np.diff([haberman_sayre(k) for k in ks]) < 0)
    assert 0.9 < haberman_sayre(4.1 / 90) < 0.92  # the thesis's vessel: about 9% slower


def test_droplet_group_rule():
    """The tail rule on a hand-made scene: a compact group, one particle a surface gap of 0.5 d̄ off
    its edge (in the droplet), one 2 d̄ off (tail, above), one 2 d̄ below (ahead)."""
    from segdrop.studies.laboratory import droplet_groups

    eps = 0.01
    grid = np.array([(i, j, k) for i in range(5) for j in range(5) for k in range(5)], float) * 1.2 * eps
    top = grid[:, 1].max()
    near = [0.0, top + 1.5 * eps, 0.0]  # gap 0.5 d̄
    tail = [0.0, top + 1.0 * eps + 2.0 * eps + 1.0 * eps, 0.0]
    ahead = [0.0, -3.0 * eps, 0.0]
    x = np.vstack([grid, near, tail, ahead])
    member = droplet_groups(x, np.full(len(x), 0.5 * eps), eps)
    assert member[:len(grid)].all() and member[len(grid)]
    assert not member[len(grid) + 1] and not member[len(grid) + 2]


def test_figure_and_export_in_physical_units(tmp_path):
    """A short experiment run: the trajectory carries its physical scales and the export writes mm."""
    from segdrop.analysis.export import export
    from segdrop.io.trajectory import read_trajectory

    path, trajectory = short_experiment_run(tmp_path, "faletra_set3", {"seeds: 8": "seeds: 1",
                                                                       "duration: 1.74 s": "duration: 0.05 s"})
    ds = read_trajectory(trajectory)
    d = derive(load_sweep(path).experiment)
    assert ds.attrs["physical_length_m"] == pytest.approx(d.L)
    assert ds.attrs["physical_time_s"] == pytest.approx(d.L / d.U)
    assert float(ds["time"][-1]) * ds.attrs["physical_time_s"] == pytest.approx(0.05, rel=1e-9)
    (xyz,) = export(trajectory, "xyz", tmp_path / "x", "0", units="physical")
    from ase.io import read

    atoms = read(xyz, index=0, format="extxyz")
    assert atoms.info["length_unit"] == "mm"
    assert np.allclose(atoms.positions[:, 1], ds["y"].values[0] * 1e3 * d.L)
    assert np.abs(atoms.positions).max() < 0.5 * d.L * 1e3 + 1e-9


def test_effective_medium_limits():
    from segdrop.studies.laboratory import effective_medium_ratio, effective_viscosity_ratio

    assert effective_viscosity_ratio(0.0) == 1.0
    assert effective_medium_ratio(0.0) == pytest.approx(1.0, rel=1e-12)  # λ = 1: eq. 2.9 itself
    assert effective_medium_ratio(0.64) == pytest.approx(5 / 6, rel=1e-12)  # rigid
    assert effective_viscosity_ratio(0.01) == pytest.approx(1 + 2.5 * 0.01, rel=1e-3)  # Einstein
    phis = np.linspace(0, 0.63, 30)
    assert np.all(np.diff([effective_medium_ratio(p) for p in phis]) < 0)


def _cloud_dataset(positions: np.ndarray):
    import xarray as xr

    t = np.arange(len(positions), dtype=float)
    return xr.Dataset({k: (("time", "particle"), positions[..., i]) for i, k in enumerate("xyz")},
                      coords={"time": t})


def test_cloud_shape_rules_on_made_shapes():
    """The Pignatel rules (lab.reduce_cloud) on shapes made by hand: a uniform sphere (aspect 1, hole 1,
    nothing leaked), a flat disc, a torus (a hole), and a sphere with a fifth of it left 2 L behind."""
    from segdrop.studies.laboratory import reduce_cloud

    rng = np.random.default_rng(0)
    n = 20000
    sphere = rng.normal(size=(n, 3))
    sphere *= (0.5 * rng.uniform(size=n) ** (1 / 3) / np.linalg.norm(sphere, axis=1))[:, None]
    disc = sphere * np.array([1.5, 0.3, 1.5])
    angle = rng.uniform(0, 2 * np.pi, n)
    tube = rng.normal(scale=0.08, size=(n, 3))
    torus = np.stack([0.6 * np.cos(angle), np.zeros(n), 0.6 * np.sin(angle)], axis=1) + tube
    leaky = sphere.copy()
    leaky[: n // 5, 1] += 2.0
    s = reduce_cloud(_cloud_dataset(np.stack([sphere, disc, torus, leaky])))
    assert s.aspect[0] == pytest.approx(1.0, abs=0.03) and s.hole[0] == pytest.approx(1.0, abs=0.1)
    assert s.leaked[0] == 0 and s.leaked[3] == pytest.approx(20.0, abs=0.5)
    assert s.aspect[1] < 0.8 and s.hole[1] > 0.5  # flat, no hole
    assert s.hole[2] < 0.5  # a torus
    assert s.aspect[3] == pytest.approx(1.0, abs=0.05)  # the leaked part is not the cloud


def test_experiment_step_rule_and_explicit_step(tmp_path):
    """The step keeps the droplet's travel per step at STEP_TRAVEL L (set 1 falls at 28 U); a numerics.dt
    in the sweep file wins."""
    from segdrop.inputs.physical import STEP_TRAVEL

    (case,) = expand(load_sweep(CONFIGS / "faletra_set1.yaml"))
    assert case.numerics.dt == pytest.approx(STEP_TRAVEL / (1.2 * 156 * case.case.eps), rel=1e-12)
    path = _experiment_file(tmp_path)
    path.write_text(path.read_text() + "numerics: {dt: 0.004}\n")
    (case,) = expand(load_sweep(path))
    assert case.numerics.dt == 0.004


def test_lab_report_from_made_results():
    """The report's tables and reading from hand-made reductions, one model failing: every set and model
    appears, the failure is reported as such, the verdicts follow the rules."""
    from segdrop.studies.laboratory import MODELS, SETS, TIME_STEP_CHECK, LabSeries, summarise
    from segdrop.studies.laboratory_report import report

    t = np.linspace(0, 1, 21)

    def series(ratio):
        return LabSeries(t=t, ratio=np.full_like(t, ratio), tail=np.tile([30.0, 10.0], (len(t), 1)),
                         ahead=np.zeros((len(t), 2)), kind_labels=("a", "b"), P=np.full_like(t, 80.0))

    experiments = {name: load_sweep(CONFIGS / f"{name}.yaml").experiment for name in SETS}
    results, sensitivity, timestep = {}, {}, {}
    for name in SETS:
        for k, model in enumerate(MODELS):
            results[name, model] = summarise([series(SETS[name]["ratio"] + 0.01 * k)] * 2, 1.0)
        for rho in ("1.00 g/cm^3", "1.10 g/cm^3"):
            sensitivity[name, rho] = summarise([series(1.0)], 1.0)
        for divisor in (1, *TIME_STEP_CHECK):
            timestep[name, divisor] = summarise([series(1.0)], 1.0)
    results["faletra_set3", "Stokes"] = {"error": "fluid solve: did not converge"}
    text = report(results, sensitivity, timestep, experiments, 60.0)
    assert text.count("agrees (+0.00") >= 3  # the first model sits on each measured value
    assert "cannot run: fluid solve: did not converge" in text
    assert "Could not run: set 3 Stokes" in text
    for heading in ("## Conversions", "## The settling speeds", "## Fall velocity", "## The tail",
                    "## How much the unknown fluid density", "## How much the time step"):
        assert heading in text


def test_every_lab_model_has_a_line_style(tmp_path):
    """lab_figure zips the models with LAB_STYLES: a model without a style would silently drop out."""
    from segdrop.analysis.figures import LAB_STYLES
    from segdrop.studies.laboratory import MODELS

    assert len(LAB_STYLES) >= len(MODELS)
    assert any(overrides.get("hydrodynamics") == "stokesian" for overrides in MODELS.values())
    from types import SimpleNamespace

    from segdrop.analysis.figures import lab_figure

    t = np.linspace(0.0, 1.0, 5)  # the figure itself with every model (a fifth style once crashed the report)
    series = [SimpleNamespace(t=t, ratio=np.ones(5), tail=np.zeros((5, 2)), kind_labels=("a", "b"))]
    path = lab_figure({model: {"series": series} for model in MODELS},
                      {"ratio": 0.7, "uncertainty": 0.1, "title": "test"}, SimpleNamespace(L=1.0, U=1.0),
                      Path(tmp_path) / "lab.png")
    assert Path(path).stat().st_size > 0
