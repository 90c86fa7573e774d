"""`hydrodynamics: stokesian` through the whole pipeline like any other case: segdrop run, resume from any
frame bit for bit, analyze, export; the far-field runs untouched; bad input."""
import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from segdrop.cli.app import app
from segdrop.inputs.schema import Numerics
from segdrop.model.scene import build_scene

from conftest import resolved, short_experiment_run
from conftest import assert_resumes_bitwise, frames_of

runner = CliRunner()

CONFIG = """name: sd
seeds: 2
case: {N0: 40, eps: 0.2, Re_d: 1.0, chi: 0.4, hydrodynamics: stokesian}
numerics: {t_end: 0.1, output_every: 0.02}
"""


@pytest.mark.parametrize("dynamics,oseen_velocity,solver,stresslets", [
    ("overdamped", "slip", "auto", False), ("overdamped", "particle", "auto", False), ("inertial", "slip", "auto", False),
    ("overdamped", "slip", "iterative", False), ("inertial", "slip", "iterative", False),
    ("overdamped", "slip", "auto", True), ("inertial", "slip", "auto", True), ("overdamped", "slip", "iterative", True),
    ("inertial", "slip", "iterative", True)])
def test_stokesian_resume_from_any_frame_is_bitwise_identical(dynamics, oseen_velocity, solver, stresslets):
    case = resolved(N0=40, eps=0.2, Re_d=1.0 if dynamics == "overdamped" else 50.0, dynamics=dynamics,
                    oseen_velocity=oseen_velocity, hydrodynamics="stokesian", stresslets=stresslets,
                    numerics=Numerics(t_end=0.04, output_every=0.01, dt=0.005, stokesian_solver=solver))
    scene = build_scene(case, 0)
    assert scene.case.N0 * scene.case.eps**3 > 0.3  # a dense droplet
    full = frames_of(scene)
    k = 1  # resumed from a frame mid-run: the three after it must come out the same
    assert_resumes_bitwise(scene, full, k)
    if solver == "iterative":  # the same trajectory as the dense solver's, to GMRES's tolerance
        from segdrop.inputs.sweep import ResolvedCase

        numerics = case.numerics.model_copy(update={"stokesian_solver": "dense"})
        dense = frames_of(build_scene(ResolvedCase(case.case, numerics, ()), 0))
        scale = case.case.eps
        assert max(np.abs(f.x - g.x).max() for f, g in zip(full, dense)) < 1e-7 * scale
    assert all(np.isfinite(f.x).all() for f in full)
    assert max(f.diagnostics["max_overlap"] for f in full) <= 0.01


def test_stokesian_runs_analyzes_and_exports(tmp_path):
    config = tmp_path / "sd.yaml"
    config.write_text(CONFIG)
    runs = tmp_path / "runs"
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    paths = sorted(runs.glob("sd/*/seed-*.nc"))
    assert len(paths) == 2
    with xr.open_dataset(paths[0]) as ds:
        assert "hydrodynamics: stokesian" in ds.attrs["config"]
        assert float(np.nanmax(ds["max_overlap"].values)) <= 0.01
        # the droplet falls, no slower than a rigid sphere of its size (5/6 of eq. 2.9 at t* = 0)
        speed = -float(ds["vy"].values[0].mean()) / (1.2 * 40 * 0.2)
        assert speed > 5 / 6
    again = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    assert again.exit_code == 0 and "2 already done" in again.output
    assert "done=2 running=0 partial=0 pending=0" in runner.invoke(app, ["status", str(runs)]).stdout
    analyzed = runner.invoke(app, ["analyze", str(runs / "sd")])
    assert analyzed.exit_code == 0, analyzed.output
    exported = runner.invoke(app, ["export", str(paths[0]), "--format", "xyz", "-o", str(tmp_path / "csv")])
    assert exported.exit_code == 0, exported.output
    assert any((tmp_path / "csv").iterdir())


def test_the_schema_limit_of_the_size_ratio_is_the_tables():
    from segdrop.inputs.schema import STOKESIAN_SIZE_RATIO_MAX
    from segdrop.model.stokesian.tables import RATIO_MAX

    assert STOKESIAN_SIZE_RATIO_MAX == RATIO_MAX


def test_far_field_case_ids_do_not_see_the_new_fields():
    from segdrop.inputs.sweep import ResolvedCase, hash_view
    from segdrop.inputs.schema import Case

    plain = ResolvedCase(Case(), Numerics(), ())
    view = hash_view(plain.resolved)
    assert "hydrodynamics" not in view["case"] and "lubrication_cutoff" not in view["numerics"]
    assert "stokesian_solver" not in view["numerics"]
    assert ResolvedCase(Case(), Numerics(stokesian_solver="iterative"), ()).case_id != plain.case_id
    dense = ResolvedCase(Case(hydrodynamics="stokesian"), Numerics(), ())
    assert dense.case_id != plain.case_id
    fts = ResolvedCase(Case(hydrodynamics="stokesian", stresslets=True), Numerics(), ())
    assert fts.case_id != dense.case_id  # FT Stokesian runs keep their ids; FTS ones get their own


@pytest.mark.parametrize("case,field", [
    ("{N0: 300, eps: 0.12}", "case.N0"),  # phi = 0.52 with far_field: names stokesian
    ("{N0: 300, eps: 0.14, hydrodynamics: stokesian}", "case.N0"),  # phi = 0.82: beyond random close packing
    ("{N0: 30, eps: 0.2, hydrodynamics: stokesian, dense_far_field: true}", "case.dense_far_field"),
    ("{N0: 30, eps: 0.1, hydrodynamics: lubricated}", "case.hydrodynamics"),
    ("{N0: 30, eps: 0.1, hydrodynamics: stokesian, alpha: 0.7, population: two_kinds}", "case.alpha"),  # ratio 99
    ("{N0: 30, eps: 0.1, stresslets: true}", "case.stresslets"),  # the far-field model has no stresslets
])
def test_bad_dense_input_is_one_line_exit_2(tmp_path, case, field):
    config = tmp_path / "bad.yaml"
    config.write_text(f"name: bad\ncase: {case}\n")
    result = runner.invoke(app, ["validate", str(config)])
    assert result.exit_code == 2
    message = result.output.strip().splitlines()
    assert len(message) == 1 and field.split(".")[-1] in message[0], result.output
    if "eps: 0.12" in case:
        assert "stokesian" in message[0]


def test_validation_dense_smoke(tmp_path):
    from segdrop.studies.validation_dense import run

    path = run(tmp_path, smoke=True)
    text = path.read_text()
    assert "| 40 | 0.5 |" in text and "Krieger" in text and "| 20 |" in text


def test_the_warm_up_compiles_the_stokesian_layer(monkeypatch):
    """A Stokesian case has its own warm-up profile, whose miniature runs through the Stokesian layer
    (so the first run compiles its kernels before the jobs, in parallel and with progress)."""
    from segdrop.run import warmup
    from segdrop.model.stepping import integrate
    from segdrop.model.stokesian.layer import StokesianPairSum

    prof = warmup.profile(resolved(N0=40, eps=0.2, Re_d=1.0, hydrodynamics="stokesian"))
    assert prof.hydrodynamics == "stokesian" and "Stokesian" in prof.describe()
    assert prof != warmup.profile(resolved(N0=40, eps=0.2, Re_d=1.0, dense_far_field=True))
    scene = build_scene(warmup._miniature(prof), 0)
    assert scene.case.hydrodynamics == "stokesian"
    seen = []
    original = StokesianPairSum.__call__

    def spy(self, *args, **kwargs):
        seen.append(1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(StokesianPairSum, "__call__", spy)
    integrate(scene, lambda frame: None)
    assert seen  # the miniature's evaluations went through the Stokesian solve


def test_stokesian_jobs_never_outnumber_their_blas_threads():
    """Each Stokesian job factorises on exactly BLAS_THREADS threads (for the same bits in any pool), so a
    sweep runs at most cores // BLAS_THREADS of them at once; far-field sweeps keep one job per core."""
    from segdrop.run.runner import worker_cap
    from segdrop.model.stokesian import BLAS_THREADS

    dense = resolved(N0=40, eps=0.2, hydrodynamics="stokesian")
    far = resolved(N0=40, eps=0.05)
    for cores in (1, 2, 4, 16):
        assert worker_cap([far, far], cores) == cores
        assert worker_cap([far, dense], cores) == max(1, cores // BLAS_THREADS)
        assert worker_cap([dense], cores) * BLAS_THREADS <= max(cores, BLAS_THREADS)


def test_inertial_stokesian_keeps_a_two_kind_dense_droplet_apart(tmp_path):
    """Thesis set 3 under SD, inertial (St = 0.004, h/τ ≈ 0.5), heavy particles 7.6× faster than light: the
    position update carried the old velocity over a step (the isolated particle's relaxation), which lubrication
    does not allow a near pair — 0.06 d̄ overlaps after 13 steps, 0.9 d̄ after 24 (integrate, `_run_inertial`).
    Now 35 steps keep every pair within the resolved runs' 1% d̄."""
    from segdrop.io.trajectory import read_trajectory

    _, trajectory = short_experiment_run(tmp_path, "faletra_set3", {
        "seeds: 8": "seeds: [0]", "duration: 1.74 s": "duration: 0.05 s", "frame_interval: 0.02 s": "frame_interval: 0.01 s",
        "case:\n  dense_far_field: true": "case:\n  hydrodynamics: stokesian"})
    ds = read_trajectory(trajectory)
    assert ds.attrs["dynamics"] == "inertial" and "hydrodynamics: stokesian" in ds.attrs["config"]
    assert int(ds["steps"].values[-1]) >= 30
    assert float(np.nanmax(ds["max_overlap"].values)) <= 0.01


def test_a_stokesian_step_too_long_for_its_droplet_stops_with_the_lever(tmp_path):
    """A φ = 0.5 droplet stepped 1 L per step: the run stops with a one-line error that names numerics.dt
    and a step that resolves it, and writes no finished trajectory."""
    from segdrop.errors import SolverError
    from segdrop.model.stepping import integrate

    case = resolved(N0=50, eps=0.2154, Re_d=1.0, hydrodynamics="stokesian",
                    numerics=Numerics(t_end=0.4, output_every=0.08, dt=0.08))
    with pytest.raises(SolverError, match=r"overlap by .* reduce numerics\.dt \(now 0\.08, the droplet moving 1 L"):
        integrate(build_scene(case, 0), lambda frame: None)
    config = tmp_path / "long.yaml"
    config.write_text("name: long\nseeds: 1\ncase: {N0: 50, eps: 0.2154, Re_d: 1.0, hydrodynamics: stokesian}\n"
                      "numerics: {t_end: 0.4, output_every: 0.08, dt: 0.08}\n")
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(tmp_path / "runs"), "--jobs", "1"])
    assert "1 failed" in result.output and "reduce numerics.dt" in result.output
    assert not list((tmp_path / "runs").rglob("seed-0.nc"))


@pytest.mark.parametrize("solver", ["dense", "iterative"])
def test_plan_estimates_fts_cases(tmp_path, solver):
    """`segdrop plan` times FTS cases of either solver (its dense calibration once placed uniform random centres,
    whose deep overlaps made the FTS mobility indefinite: a traceback instead of an estimate)."""
    config = tmp_path / "fts.yaml"
    config.write_text("name: fts\ncase: {N0: 60, eps: 0.2, Re_d: 1.0, hydrodynamics: stokesian, stresslets: true}\n"
                      f"numerics: {{t_end: 0.1, output_every: 0.05, stokesian_solver: {solver}}}\n")
    result = runner.invoke(app, ["plan", str(config), "--runs-dir", str(tmp_path / "runs")])
    assert result.exit_code == 0, result.output
    line = next(row for row in result.output.splitlines() if "seed-0" in row)
    assert " s " in line or " min " in line, line
    assert "not estimated" not in result.output


def test_plan_lists_an_estimate_that_fails_as_unknown(tmp_path, monkeypatch):
    """A calibration that raises a SegdropError is a '?' and a 'not estimated' line, exit 0, not a traceback."""
    from segdrop.run import plan as estimate
    from segdrop.errors import SolverError

    def failing(case):
        raise SolverError("stokesian: a calibration that fails")

    monkeypatch.setattr(estimate, "job_seconds", failing)
    config = tmp_path / "sd.yaml"
    config.write_text(CONFIG)
    result = runner.invoke(app, ["plan", str(config), "--runs-dir", str(tmp_path / "runs")])
    assert result.exit_code == 0, result.output
    assert any("seed-0" in row and " ? " in row for row in result.output.splitlines()), result.output
    assert "not estimated:" in result.output and "a calibration that fails" in result.output


@pytest.mark.parametrize("dynamics,interaction", [("overdamped", "oseen"), ("inertial", "oseen"), ("overdamped", "stokes")])
def test_a_stokesian_droplet_lands_on_a_floor_and_resumes_bitwise(dynamics, interaction):
    """A dense droplet falling onto a floor (Stokesian dynamics' sphere–wall lubrication, `wall_lubrication`): it
    lands (its lowest particle comes within 0.2 radii of the floor, from 1.8) without going through it, overdamped
    it slows to under half its fall, and a run resumed mid-landing gives the same bits."""
    from segdrop.inputs.schema import Wall

    case = resolved(N0=40, eps=0.2, Re_d=1.0 if dynamics == "overdamped" else 50.0, dynamics=dynamics,
                    interaction=interaction, hydrodynamics="stokesian",
                    walls=[Wall(point=[0.0, -0.75, 0.0], normal=[0.0, 1.0, 0.0])],
                    numerics=Numerics(t_end=0.16, output_every=0.04, dt=0.005))
    scene = build_scene(case, 0)
    full = frames_of(scene)
    radius = scene.hydrodynamics.radius
    gaps = [((f.x[:, 1] + 0.75) / radius - 1.0).min() for f in full]
    assert min(gaps) > -0.01  # held by lubrication and contacts, at most the contacts' small overlap
    assert gaps[0] > 1.5 and gaps[-1] < 0.2  # landed
    assert all(-f.v[:, 1].mean() > 0 for f in full[1:])  # falling, never lifted (the walls' reflection of u')
    if dynamics == "overdamped":
        assert -full[-1].v[:, 1].mean() < 0.5 * -full[0].v[:, 1].mean()
    assert_resumes_bitwise(scene, full, 2)


def test_a_stokesian_floor_run_analyzes_and_exports(tmp_path):
    config = tmp_path / "sdw.yaml"
    config.write_text(CONFIG.replace("name: sd", "name: sdw").replace(
        "hydrodynamics: stokesian}", "hydrodynamics: stokesian, walls: [{point: [0, -0.8, 0], normal: [0, 1, 0]}]}"))
    runs = tmp_path / "runs"
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    paths = sorted(runs.glob("sdw/*/seed-*.nc"))
    assert len(paths) == 2
    assert runner.invoke(app, ["analyze", str(runs / "sdw")]).exit_code == 0
    exported = runner.invoke(app, ["export", str(paths[0]), "--format", "vtk", "-o", str(tmp_path / "vtk")])
    assert exported.exit_code == 0, exported.output


def test_the_walls_particle_limit_is_the_dense_solvers():
    from segdrop.inputs.sweep import STOKESIAN_WALLS_MAX_PARTICLES
    from segdrop.model.stokesian.layer import DENSE_MAX_PARTICLES

    assert STOKESIAN_WALLS_MAX_PARTICLES == DENSE_MAX_PARTICLES


@pytest.mark.parametrize("walls,method", [
    ({"walls": [{"point": [0, -2, 0], "normal": [0, 1, 0]}], "interaction": "stokes"}, "images"),
    ({"vessel": {"shape": "box", "size": [3, 6, 3]}}, "surface"),
    ({"walls": [{"point": [0, -2, 0], "normal": [0, 1, 0]}], "hydrodynamics": "stokesian"}, "stokesian"),
    ({"vessel": {"shape": "box", "size": [3, 6, 3]}, "hydrodynamics": "stokesian"}, "stokesian_surface"),
])
def test_the_warm_up_compiles_the_walls_kernels(monkeypatch, walls, method):
    """A walled case has its own warm-up profile (the wall method), and its scene task runs the walls' kernels:
    the images, the surface method's panels, Stokesian dynamics' exact wall or its surface walls' lubrication."""
    from segdrop.model import boundaries
    from segdrop.model.stokesian import solver as sd_solver
    from segdrop.model.stokesian import wall_lubrication
    from segdrop.run import warmup

    case = {"N0": 40, "eps": 0.2, "Re_d": 1.0, **walls}
    if case.get("hydrodynamics") != "stokesian":
        case["dense_far_field"] = True
    prof = warmup.profile(resolved(**case))
    assert prof.walls == method and "walls" in prof.describe()
    called = []
    for owner, name in ((boundaries.WalledPairSum, "__call__"), (boundaries.SurfaceReflection, "velocity"),
                        (sd_solver.StokesianResistance, "solve"), (wall_lubrication.SurfaceWallLubrication, "image_flow")):
        original = getattr(owner, name)
        monkeypatch.setattr(owner, name, lambda self, *a, _o=original, _n=name, **k: called.append(_n) or _o(self, *a, **k))
    warmup._run_miniature(prof)
    assert ("__call__" in called) == (method == "images")
    assert ("velocity" in called) == (method != "images")
    if method == "stokesian":
        assert "solve" in called
    assert (called.count("image_flow") == 2) == (method == "stokesian_surface")  # at the spheres and at the panels
