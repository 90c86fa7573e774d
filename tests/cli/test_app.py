"""CLI, runner and store: exit codes, nothing half-written, resume/skip, round trips, determinism."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from typer.testing import CliRunner

from segdrop.cli.app import app
from segdrop.inputs.sweep import parse_sweep
from segdrop.inputs.schema import Case, Numerics
from segdrop.inputs.sweep import expand

runner = CliRunner()

SMALL = """name: small
case: {N0: 12, Re_d: 10, beta: 0.5, population: two_kinds, dynamics: overdamped}
numerics: {t_end: 0.2, output_every: 0.1, dt: 0.01}
sweep:
  Re_d: [10, 58]
seeds: 2
"""


def write(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def all_files(root: Path):
    return sorted(p for p in root.rglob("*") if p.is_file()) if root.exists() else []


@pytest.mark.parametrize("text", [
    "name: t\ncase:\n  N0: -1\n",
    "name: t\ncase:\n  N_0: 1\n",
    "name: t\ncase: [unclosed\n",
    "name: t\ncase:\n  beta: 0.5\n  N0: 7\n",
    "name: ../escape\n",
    "name: t\nseeds: 0\n",
])
@pytest.mark.parametrize("command", ["validate", "plan", "run"])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, text, command):
    config = write(tmp_path, text)
    runs = tmp_path / "runs"
    args = [command, str(config)] + (["--runs-dir", str(runs)] if command != "validate" else [])
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert "Traceback" not in result.output
    assert all_files(runs) == []


def test_missing_file_and_unwritable_runs_dir(tmp_path):
    result = runner.invoke(app, ["run", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2 and "cannot read" in result.stderr
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = runner.invoke(app, ["run", str(write(tmp_path, SMALL)), "--runs-dir", str(blocker)])
    assert result.exit_code == 2 and "cannot write" in result.stderr


def test_run_skip_status_plan_and_round_trip(tmp_path):
    config = write(tmp_path, SMALL)
    runs = tmp_path / "runs"
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    files = sorted(runs.glob("small/*/seed-*.nc"))
    assert len(files) == 4
    assert not list(runs.rglob("*.partial.nc"))
    mtimes = [f.stat().st_mtime_ns for f in files]
    again = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs)])
    assert again.exit_code == 0 and "0 job(s) run, 4 already done" in again.stdout
    assert [f.stat().st_mtime_ns for f in files] == mtimes
    assert "done=4 running=0 partial=0 pending=0" in runner.invoke(app, ["status", str(runs)]).stdout
    assert "done=4 running=0 partial=0 pending=0" in runner.invoke(app, ["plan", str(config), "--runs-dir", str(runs)]).stdout

    ds = xr.open_dataset(files[0])
    for name in ("x", "y", "z", "vx", "vy", "vz", "diameter", "density", "settling_speed", "kind", "time"):
        assert ds[name].attrs["units"] == "1" and ds[name].attrs["long_name"]
    assert ds.attrs["complete"] == 1 and ds.attrs["git_commit"] and ds.attrs["source"].startswith("segdrop ")
    stored = yaml.safe_load(ds.attrs["config"])
    case = Case.model_validate(stored["case"])
    numerics = Numerics.model_validate(stored["numerics"])
    originals = {c.case_id: c for c in expand(parse_sweep(SMALL))}
    original = originals[ds.attrs["case_id"]]
    assert case == original.case and numerics == original.numerics
    assert ds.attrs["config_hash"].startswith(ds.attrs["case_id"])
    assert ds.sizes["time"] == 3 and ds.time.values[0] == 0.0
    # frame 0 carries the velocities at t = 0 (overdamped: u + s)
    assert np.all(ds.vy.isel(time=0).values < 0)
    ds.close()


def test_changed_sweep_is_refused_without_force(tmp_path):
    runs = tmp_path / "runs"
    runner.invoke(app, ["run", str(write(tmp_path, SMALL)), "--runs-dir", str(runs)])
    changed = write(tmp_path, SMALL.replace("seeds: 2", "seeds: 3"), "changed.yaml")
    refused = runner.invoke(app, ["run", str(changed), "--runs-dir", str(runs)])
    assert refused.exit_code == 2 and "different configuration" in refused.stderr
    accepted = runner.invoke(app, ["run", str(changed), "--runs-dir", str(runs), "--force"])
    assert accepted.exit_code == 0 and "2 job(s) run, 4 already done" in accepted.stdout


def test_failing_case_is_reported_and_others_finish(tmp_path):
    text = """name: mixed
case: {N0: 12, population: uniform}
numerics: {t_end: 0.1, output_every: 0.1, dt: 0.01, solver: gauss_seidel, solver_max_iter: 1, solver_tol: 1.0e-14}
sweep:
  dynamics: [overdamped, inertial]
seeds: 1
"""
    runs = tmp_path / "runs"
    result = runner.invoke(app, ["run", str(write(tmp_path, text)), "--runs-dir", str(runs), "--jobs", "1"])
    assert result.exit_code == 1
    assert "did not reach" in result.stderr
    assert len(list(runs.glob("mixed/*/seed-0.nc"))) == 1
    assert len(list(runs.glob("mixed/*/seed-0.failed.json"))) == 1
    assert not list(runs.rglob("*.partial.nc"))
    status = runner.invoke(app, ["status", str(runs / "mixed")])
    assert status.exit_code == 1 and "failed=1" in status.stdout


def test_simulate_matches_the_file(tmp_path):
    import segdrop

    config = write(tmp_path, SMALL)
    runs = tmp_path / "runs"
    runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    case = expand(parse_sweep(SMALL))[0]
    from_file = xr.open_dataset(runs / "small" / case.case_id / "seed-1.nc")
    in_memory = segdrop.simulate(case, 1)
    assert set(from_file.data_vars) == set(in_memory.data_vars)
    for name in in_memory.data_vars:
        if name != "wall_time":
            np.testing.assert_array_equal(from_file[name].values, in_memory[name].values, err_msg=name)
        for key, value in in_memory[name].attrs.items():
            np.testing.assert_array_equal(from_file[name].attrs[key], value, err_msg=f"{name}.{key}")
    from_file.close()


def test_bitwise_identical_with_one_or_two_numba_threads(tmp_path):
    config = write(tmp_path, SMALL.replace("N0: 12", "N0: 64").replace("seeds: 2", "seeds: 1").replace("[10, 58]", "[10]"))
    outputs = []
    for threads in ("1", "2"):
        runs = tmp_path / f"runs{threads}"
        env = dict(os.environ, NUMBA_NUM_THREADS=threads)
        subprocess.run([sys.executable, "-m", "segdrop", "run", str(config), "--runs-dir", str(runs), "--jobs", "1"],
                       check=True, env=env, capture_output=True)
        (path,) = runs.glob("small/*/seed-0.nc")
        outputs.append(xr.open_dataset(path).load())
    for name in ("x", "y", "z", "vx", "vy", "vz"):
        assert np.array_equal(outputs[0][name].values, outputs[1][name].values), name


def test_process_pool_gives_the_same_data(tmp_path):
    config = write(tmp_path, SMALL)
    data = []
    for jobs in ("1", "2"):
        runs = tmp_path / f"runs{jobs}"
        assert runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", jobs]).exit_code == 0
        data.append({p.relative_to(runs): xr.open_dataset(p).load() for p in runs.glob("small/*/seed-*.nc")})
    assert data[0].keys() == data[1].keys()
    for key in data[0]:
        assert np.array_equal(data[0][key].y.values, data[1][key].y.values)


def test_analyze_caches_and_reduces_only_new_cases(tmp_path):
    from segdrop.analysis.collect import open_analysis

    runs = tmp_path / "runs"
    config = write(tmp_path, SMALL.replace("Re_d: [10, 58]", "beta: [0.25, 0.5]"))
    assert runner.invoke(app, ["run", str(config), "--runs-dir", str(runs)]).exit_code == 0
    first = runner.invoke(app, ["analyze", str(runs / "small")])
    assert first.exit_code == 0 and "4 trajectory(ies) reduced, 0 from cache" in first.stdout
    ds = open_analysis(runs / "small" / "analysis.nc")
    for name in ("P", "y_ave", "v_ave", "U_d", "U_d_ratio", "y_rms", "y_spread", "G"):
        assert set(ds[name].dims) == {"case", "seed", "time", "group"}
        assert f"{name}_mean" in ds and f"{name}_sem" in ds
    assert set(ds.group.values) == {"all", "light", "heavy"}
    assert ds.sel(beta=0.5).sizes["seed"] == 2
    bigger = write(tmp_path, SMALL.replace("Re_d: [10, 58]", "beta: [0.25, 0.5, 0.75]"), "bigger.yaml")
    assert runner.invoke(app, ["run", str(bigger), "--runs-dir", str(runs), "--force"]).exit_code == 0
    second = runner.invoke(app, ["analyze", str(runs / "small")])
    assert "2 trajectory(ies) reduced, 4 from cache" in second.stdout
    # a changed trajectory is reduced again
    (path,) = list(runs.glob("small/*/seed-0.nc"))[:1]
    with xr.open_dataset(path) as original:
        original = original.load()
    original.to_netcdf(path)
    third = runner.invoke(app, ["analyze", str(runs / "small")])
    assert "1 trajectory(ies) reduced, 5 from cache" in third.stdout


def test_analyze_bad_input(tmp_path):
    result = runner.invoke(app, ["analyze", str(tmp_path / "nothing")])
    assert result.exit_code == 2 and result.stderr.startswith("error: ")
    result = runner.invoke(app, ["analyze", str(tmp_path)])
    assert result.exit_code == 2 and "no finished trajectories" in result.stderr


def _all_commands():
    import typer as _typer

    def walk(cmd, path):
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                yield from walk(sub, path + [name])
        else:
            yield path, cmd

    yield from walk(_typer.main.get_command(app), [])


def test_every_option_has_help_and_flags_show_no_metavar():
    missing = [(" ".join(path), p.opts) for path, cmd in _all_commands() for p in cmd.params
               if p.param_type_name == "option" and not p.help]
    assert not missing
    for path, _ in _all_commands():
        text = runner.invoke(app, path + ["-h"]).stdout
        assert "<bool>" not in text and "Usage:" in text, path


def test_version_and_unknown_option_suggestion():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.startswith("segdrop ")
    result = runner.invoke(app, ["run", "x.yaml", "--forc"])
    assert result.exit_code == 2 and "--force" in result.output


def test_rerun_of_a_failed_sweep_counts_each_job_once_and_hints(tmp_path):
    text = """name: onlyfail
case: {N0: 12, population: uniform, dynamics: inertial}
numerics: {t_end: 0.1, output_every: 0.1, dt: 0.01, solver: gauss_seidel, solver_max_iter: 1, solver_tol: 1.0e-14}
seeds: 1
"""
    config = write(tmp_path, text)
    runs = tmp_path / "runs"
    assert runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"]).exit_code == 1
    again = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    assert again.exit_code == 1
    assert "0 job(s) run, 0 already done, 0 failed, 1 failed earlier and not rerun" in again.stdout
    assert "--rerun-failed" in again.stdout
    assert "(earlier run)" in again.stderr


def test_plan_says_when_run_needs_force_and_estimates_cost(tmp_path):
    runs = tmp_path / "runs"
    runner.invoke(app, ["run", str(write(tmp_path, SMALL)), "--runs-dir", str(runs)])
    same = runner.invoke(app, ["plan", str(write(tmp_path, SMALL)), "--runs-dir", str(runs)])
    assert "--force" not in same.stdout and "est. wall" in same.stdout and "estimated wall" in same.stdout
    changed = runner.invoke(app, ["plan", str(write(tmp_path, SMALL.replace("seeds: 2", "seeds: 3"), "c.yaml")),
                                  "--runs-dir", str(runs)])
    assert changed.exit_code == 0
    assert "will refuse this sweep without --force" in changed.stdout and "seeds [0, 1] -> [0, 1, 2]" in changed.stdout


def test_cost_estimate_follows_its_model(monkeypatch):
    """The estimate's arithmetic, with the kernel calibration replaced by a fixed N² law (no timing)."""
    from segdrop.run import plan as estimate

    monkeypatch.setattr(estimate, "seconds_per_pair_sum", lambda n, kernel, precision="double": {
        "oseen": 1e-9, "stokes": 4e-10, "particle": 2e-9}[kernel] * n * n * (0.5 if precision == "mixed" else 1.0))
    # the treecode's calibration replaced by 4800 direct-pair equivalents a particle at tree_tol 1e-4
    monkeypatch.setattr(estimate, "seconds_per_tree_evaluation",
                        lambda n, eps, nu, tol, kernel: {1e-4: 4800.0}[tol] * 1e-9 * n)
    base = expand(parse_sweep(SMALL))[0]  # N0 = 12, overdamped rk4, t_end 0.2, dt 0.01, contacts on
    assert estimate.job_seconds(base) == pytest.approx(estimate.JOB_SETUP_SECONDS + estimate._steps_seconds(base))
    monkeypatch.setattr(estimate, "JOB_SETUP_SECONDS", 0.0)  # the steps' model from here on
    share = {"f": 1.0}  # every step a contact step, until said otherwise below
    monkeypatch.setattr(estimate, "contact_step_fraction", lambda resolved: share["f"])

    def with_contacts(n, sums, overhead, per_pair=1e-9):
        # every overdamped step with contacts is a contact step: its pair sums (∝ N²) plus the contact work,
        # the thesis case's overhead at N0 = 300 scaled as N
        return 20 * sums * per_pair * (n * n + (overhead - 1) * 300 ** 2 * n / 300)

    assert estimate.job_seconds(base) == pytest.approx(with_contacts(12, 2, 1.8))  # heun's 2 pair sums
    ab2 = base.__class__(case=base.case, numerics=base.numerics.model_copy(update={"contact_steps": "ab2"}), swept=())
    assert estimate.job_seconds(ab2) == pytest.approx(with_contacts(12, 1, 2.2))
    thesis = base.__class__(case=base.case.model_copy(update={"N0": 300}), numerics=base.numerics, swept=())
    assert estimate.job_seconds(thesis) == pytest.approx(20 * 2 * 1e-9 * 300 ** 2 * 1.8)  # its measured overhead
    large = base.__class__(case=base.case.model_copy(update={"N0": 10_000}), numerics=base.numerics, swept=())
    assert estimate.job_seconds(large) == pytest.approx(with_contacts(10_000, 2, 1.8))
    mixed = base.__class__(case=base.case, numerics=base.numerics.model_copy(update={"precision": "mixed"}), swept=())
    assert estimate.job_seconds(mixed) == pytest.approx(0.5 * estimate.job_seconds(base))  # timed in its precision
    no_contacts = base.__class__(case=base.case.model_copy(update={"contact": base.case.contact.model_copy(update={"enabled": False})}),
                                 numerics=base.numerics, swept=())
    # rk4's 4, and the rest of a step without contacts: 0.2 of the pair sums at N0 = 300, scaled as N
    free_rest = (estimate.FREE_STEP_OVERHEAD - 1) * 1e-9 * 300 ** 2 * 12 / 300
    assert estimate.job_seconds(no_contacts) == pytest.approx(20 * 4 * (1e-9 * 144 + free_rest))
    longer = base.__class__(case=base.case, numerics=base.numerics.model_copy(update={"t_end": 2.0}), swept=())
    assert estimate.job_seconds(longer) == pytest.approx(10 * estimate.job_seconds(base))
    particle = base.__class__(case=base.case.model_copy(update={"oseen_velocity": "particle"}),
                              numerics=base.numerics, swept=())
    assert estimate.job_seconds(particle) == pytest.approx(20 * 2 * (2e-9 * 144 * 6 + 0.8 * 1e-9 * 300 * 12))
    big = base.__class__(case=base.case.model_copy(update={"N0": 100_000}),
                         numerics=base.numerics.model_copy(update={"tree_tol": 1e-4}), swept=())
    direct = big.__class__(case=big.case, numerics=big.numerics.model_copy(update={"pair_sum": "direct"}), swept=())
    # auto: the tree, its calibrated evaluation; the contact work is the same
    tree_sum, contact_work = 1e-9 * 100_000 * 4800.0, 1e-9 * 0.8 * 300 * 100_000
    assert estimate.job_seconds(big) == pytest.approx(20 * 2 * (tree_sum + contact_work))
    assert estimate.job_seconds(direct) == pytest.approx(20 * 2 * (1e-9 * 100_000 ** 2 + contact_work))
    big_mixed = big.__class__(case=big.case, numerics=big.numerics.model_copy(update={"precision": "mixed"}), swept=())
    assert estimate.job_seconds(big_mixed) == pytest.approx(estimate.job_seconds(big))  # the tree sums in double
    # a dilute droplet: no step a contact step — the integrator's own pair sums (ab3: 1) and the free steps' overhead
    ab3 = base.__class__(case=base.case, numerics=base.numerics.model_copy(update={"integrator": "ab3"}), swept=())
    share["f"] = 0.0
    assert estimate.job_seconds(ab3) == pytest.approx(20 * 1 * (1e-9 * 144 + free_rest))
    # a quarter of them: heun contact steps with their contact work, and after one a Heun restart (2 sums, not 1)
    share["f"] = 0.25
    free = 0.75 * (1 + 0.25 * (2 - 1)) * (1e-9 * 144 + free_rest)
    assert estimate.job_seconds(ab3) == pytest.approx(20 * (0.25 * with_contacts(12, 2, 1.8) / 20 + free))
    # the multi-rate far field: 1/k of the full pair sums, the rest carried at the calibrated per-particle cost
    multirate = base.__class__(case=base.case, numerics=ab3.numerics.model_copy(update={"far_field_every": 4}), swept=())
    share["f"] = 0.0
    pair = 0.25 * 1e-9 * 144 + 0.75 * estimate.carried_seconds(12, multirate.case.eps ** 3 * 12, 3.0)
    assert estimate.job_seconds(multirate) == pytest.approx(20 * 1 * (pair + free_rest))
    auto = base.__class__(case=base.case, numerics=ab3.numerics.model_copy(update={"far_field_every": "auto"}), swept=())
    assert estimate.job_seconds(auto) == pytest.approx(estimate.job_seconds(ab3))  # planned as single-rate
    assert estimate.human(42) == "42 s" and estimate.human(600) == "10.0 min" and estimate.human(7200) == "2.0 h"


@pytest.mark.parametrize("case", ["{N0: 2000, eps: 0.008, beta: 0.5, alpha: 0.3, population: two_kinds}",
                                  "{N0: 2000, eps: 0.008, population: distribution, sigma: 0.3}",
                                  "{N0: 300, eps: 0.04}"])
def test_expected_listed_pairs_match_the_placed_droplets(case):
    """`plan`'s share of contact steps rests on E, the pairs expected within the contact list's reach of the
    placed droplet: the mean count over 10 placements (seeds) agrees with it within Poisson noise (3σ) and
    5% (the shells cut by the droplet's surface), for two sizes, a size distribution and the thesis case."""
    from segdrop.run import plan as estimate
    from segdrop.kernels import neighbours
    from segdrop.model.population import initial_state

    resolved = expand(parse_sweep(f"name: e\ncase: {case}\nseeds: 1\n"))[0]
    expected = estimate.expected_listed_pairs(resolved)
    counts = []
    for seed in range(10):
        x, population = initial_state(resolved.case, resolved.seed_sequence(seed))
        radius = 0.5 * resolved.case.eps * population.diameter
        counts.append(len(neighbours.neighbour_pairs(x, radius, resolved.case.contact.skin * resolved.case.eps)))
    assert expected > 10
    assert abs(np.mean(counts) - expected) < 3 * np.sqrt(expected / len(counts)) + 0.05 * expected
    assert estimate.contact_step_fraction(resolved) == pytest.approx(-np.expm1(-expected))
    off = resolved.__class__(case=resolved.case.model_copy(update={"contact": resolved.case.contact.model_copy(
        update={"enabled": False})}), numerics=resolved.numerics, swept=())
    assert estimate.contact_step_fraction(off) == 0.0
    # explicit positions (and sizes): their own count
    from segdrop.inputs.schema import InitialState

    x, population = initial_state(resolved.case, resolved.seed_sequence(0))
    initial = InitialState(positions=x.tolist(), diameter=population.diameter.tolist())
    given = resolved.__class__(case=resolved.case.model_copy(update={"initial": initial}),
                               numerics=resolved.numerics, swept=())
    assert estimate.expected_listed_pairs(given) == counts[0]


def test_iterative_stokesian_estimate_scales_its_calibration_by_parts(monkeypatch):
    """Past the calibration's 600 spheres the iterative solve is split into its RPY products (N²) and the
    rest (as the pairs, N^1.15), times the GMRES count's growth; the case's φ picks the calibration."""
    from segdrop.run import plan as estimate

    seen = []

    def fake(n, phi, stresslets):
        seen.append((n, phi, stresslets))
        return 1.0, 50.0, 0.004  # s per solve, products per solve, s per RPY product: 0.2 s of it N²

    monkeypatch.setattr(estimate, "_iterative_solve", fake)
    estimate.seconds_per_stokesian_evaluation.cache_clear()
    assert estimate.seconds_per_stokesian_evaluation(400, "iterative", 0.5) == 1.0
    assert estimate.seconds_per_stokesian_evaluation(2400, "iterative", 0.5) == pytest.approx(
        4.0**0.15 * (0.2 * 16.0 + 0.8 * 4.0**1.15))
    assert estimate.seconds_per_stokesian_evaluation(400, "iterative", 0.5, True) == 1.0
    assert seen == [(400, 0.5, False), (600, 0.5, False), (400, 0.5, True)]  # FTS: a calibration of its own
    estimate.seconds_per_stokesian_evaluation.cache_clear()


def test_trajectory_records_software_versions_and_cpu(tmp_path):
    import llvmlite
    import numba

    import segdrop

    ds = segdrop.simulate(expand(parse_sweep(SMALL))[0], 0)
    assert ds.attrs["version_numba"] == numba.__version__ and ds.attrs["version_llvmlite"] == llvmlite.__version__
    for key in ("version_python", "version_numpy", "version_netcdf4", "version_segdrop", "cpu_model"):
        assert ds.attrs[key]
    assert ds.attrs["pair_sum_time"] > 0


def test_analysis_variables_all_carry_cf_attributes(tmp_path):
    runs = tmp_path / "runs"
    runner.invoke(app, ["run", str(write(tmp_path, SMALL)), "--runs-dir", str(runs)])
    result = runner.invoke(app, ["analyze", str(runs / "small")])
    assert result.exit_code == 0 and "Re_d=58" in result.stdout  # parameters, not only hashes
    ds = xr.open_dataset(runs / "small" / "analysis.nc")
    for name in list(ds.data_vars) + [c for c in ds.coords if c not in ("case",)]:
        assert ds[name].attrs.get("long_name"), name
        if ds[name].dtype.kind in "fi" and name not in ("group", "axis"):
            assert "units" in ds[name].attrs, name
    assert ds["P"].attrs["units"] == "percent" and ds["P_mean"].attrs["units"] == "percent"
    assert ds["G"].attrs["units"] == "1" and ds["y_rms"].attrs["unit_scale"] == "L"
    ds.close()


def test_progress_shows_percent_eta_and_resume_note():
    import io

    from segdrop.run.progress import Progress

    stream = io.StringIO()
    progress = Progress({"a/seed-0": 2.0, "b/seed-0": 1.0}, stream)
    progress.last_log = -1e9
    progress.update("a/seed-0", 1.0, "resumed from t* = 1")
    text = stream.getvalue()
    assert "a/seed-0: resumed from t* = 1" in text and "a/seed-0 50%" in text and "25% of 2 jobs" in text
    assert "ETA" in text


def test_cost_estimate_adds_the_walls_set_up_and_every_evaluations_share(monkeypatch):
    """A walled case costs its walls' set-up once and their share at every evaluation (rk4's 4 a step, contacts
    off): the estimate's arithmetic with the calibration replaced; and the calibration itself, on a floor (the
    images) and a box vessel (the surface method: its LU is the set-up), measures a positive share."""
    from segdrop.run import plan as estimate

    monkeypatch.setattr(estimate, "JOB_SETUP_SECONDS", 0.0)
    text = "name: w\ncase: {N0: 30, Re_d: 10, contact: {enabled: false}, dynamics: overdamped%s}\n" \
           "numerics: {t_end: 0.2, output_every: 0.1, dt: 0.01}\n"
    free = expand(parse_sweep(text % ""))[0]
    box = expand(parse_sweep(text % ", vessel: {shape: box, size: [3, 6, 3]}"))[0]
    floor = expand(parse_sweep(text % ", walls: [{point: [0, -2, 0], normal: [0, 1, 0]}], interaction: stokes"))[0]
    for walled in (box, floor):
        setup, per_evaluation = estimate.wall_seconds(walled)
        assert per_evaluation > 0 and setup >= 0
    assert estimate.wall_seconds(box)[0] > 0 and estimate.wall_seconds(free) == (0.0, 0.0)
    monkeypatch.setattr(estimate, "wall_seconds", lambda case: (2.0, 0.01) if case is box else (0.0, 0.0))
    assert estimate.job_seconds(box) - estimate.job_seconds(free) == pytest.approx(2.0 + 20 * 4 * 0.01)


def test_the_walls_clock_is_planned_as_held_evaluations_and_a_refresh_an_interval():
    """`plan._clocked_share`: the panels' flow at every evaluation plus a refresh's walls' solves once an interval
    (wall_every, or PLAN_WALL_INTERVAL for auto), over the step's evaluations (rk4: 4; inertial: 4 with its rounds)."""
    from segdrop.model.far_field import Clock
    from segdrop.model.wall_clock import WallClock
    from segdrop.run import plan as estimate

    text = "name: w\ncase: {N0: 30, Re_d: 10, dynamics: %s, vessel: {shape: box, size: [3, 6, 3]}}\n" \
           "numerics: {t_end: 0.2, output_every: 0.1, dt: 0.01, integrator: rk4}\n"
    for dynamics, solves in (("overdamped", 1.0), ("inertial", estimate.WALL_REFRESH_SOLVES[True])):
        case = expand(parse_sweep(text % dynamics))[0]
        auto = WallClock("auto", 0.01, 1e-4, Clock())
        share = estimate._clocked_share(1.0, 0.1, auto, case.case, case.numerics)
        assert share == pytest.approx(0.1 + solves / (4 * estimate.PLAN_WALL_INTERVAL))
        every = WallClock(8, 0.01, 1e-4, Clock())
        assert estimate._clocked_share(1.0, 0.1, every, case.case, case.numerics) == pytest.approx(0.1 + solves / 32)
