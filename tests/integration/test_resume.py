"""Checkpoint/resume inside a case, SIGKILL safety, locks and corrupted outputs (failure safety)."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from segdrop.cli.app import app
from segdrop.model.scene import build_scene

from conftest import assert_resumes_bitwise, frames_of, resolved

runner = CliRunner()
DATA_VARS = ("x", "y", "z", "vx", "vy", "vz", "steps", "rejected_steps", "kernel_evaluations", "solver_iterations",
             "solver_residual", "min_gap", "contacts", "max_overlap", "substeps", "contact_steps")


@pytest.mark.parametrize("dynamics,integrator,oseen_velocity,contact_steps", [
    ("overdamped", "rk4", "slip", "heun"), ("overdamped", "dp45", "slip", "heun"), ("inertial", "rk4", "slip", "heun"),
    ("overdamped", "rk4", "particle", "heun"), ("inertial", "rk4", "particle", "heun"),
    ("overdamped", "rk4", "slip", "ab2")])
def test_resume_from_any_frame_is_bitwise_identical(dynamics, integrator, oseen_velocity, contact_steps):
    """(ab2: the previous contact step's fluid velocity and spin are part of the checkpoint.)"""
    from segdrop.inputs.schema import Numerics

    case = resolved(N0=60, eps=0.06, dynamics=dynamics, oseen_velocity=oseen_velocity,
                    numerics=Numerics(t_end=0.3, output_every=0.05, dt=0.01, integrator=integrator, tol=1e-5,
                                      contact_steps=contact_steps))
    scene = build_scene(case, 0)
    full = frames_of(scene)
    assert sum(f.diagnostics["contact_steps"] for f in full) > 0  # the resume must carry spring histories
    k = 3
    assert ("ab2_u" in full[k].state) == (contact_steps == "ab2")  # the resume starts mid-history
    assert_resumes_bitwise(scene, full, k)


@pytest.mark.parametrize("integrator", ["ab2", "ab3"])
def test_adams_bashforth_integrator_resumes_bitwise_mid_history(integrator):
    """The Adams–Bashforth integrators' previous velocities and steps are part of the checkpoint: a run
    resumed after frame k takes the same step, not a fresh Heun start."""
    from segdrop.inputs.schema import Numerics

    case = resolved(N0=60, eps=0.06, dynamics="overdamped", contact={"enabled": False},
                    numerics=Numerics(t_end=0.3, output_every=0.05, dt=0.01, integrator=integrator))
    scene = build_scene(case, 0)
    full = frames_of(scene)
    k = 3
    assert ("ab_v2" in full[k].state) == (integrator == "ab3") and "ab_v1" in full[k].state
    assert full[-1].diagnostics["kernel_evaluations"] == full[-1].diagnostics["steps"] + 2  # one Heun start only
    assert_resumes_bitwise(scene, full, k)


KILL_CONFIG = """name: kill
case: {N0: 150, eps: 0.05, Re_d: 10, beta: 0.5, population: two_kinds}
numerics: {t_end: 2.0, output_every: 0.02, dt: 0.005}
seeds: 1
"""


def run_cli(config, runs, env=None):
    return subprocess.run([sys.executable, "-m", "segdrop", "run", str(config), "--runs-dir", str(runs), "--jobs", "1"],
                          capture_output=True, text=True, env=env)


def test_sigkill_mid_case_resumes_to_the_same_file(tmp_path):
    config = tmp_path / "kill.yaml"
    config.write_text(KILL_CONFIG)
    reference_runs = tmp_path / "reference"
    assert run_cli(config, reference_runs).returncode == 0  # also warms the JIT cache
    (reference,) = reference_runs.glob("kill/*/seed-0.nc")

    runs = tmp_path / "runs"
    process = subprocess.Popen([sys.executable, "-m", "segdrop", "run", str(config), "--runs-dir", str(runs), "--jobs", "1"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    checkpoint = None
    while time.monotonic() < deadline and process.poll() is None:
        found = list(runs.glob("kill/*/seed-0.checkpoint.npz"))
        if found:
            with np.load(found[0]) as data:
                if int(data["frame_index"]) >= 20:
                    checkpoint = found[0]
                    break
        time.sleep(0.05)
    assert checkpoint is not None, "the run finished or never checkpointed before it could be killed"
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not list(runs.glob("kill/*/seed-0.nc")), "a killed run must not leave a file that looks finished"
    assert list(runs.glob("kill/*/seed-0.partial.journal"))
    status = runner.invoke(app, ["status", str(runs)])
    assert "partial=1" in status.stdout
    assert run_cli(config, runs).returncode == 0
    (resumed,) = runs.glob("kill/*/seed-0.nc")
    with xr.open_dataset(reference) as a, xr.open_dataset(resumed) as b:
        for name in DATA_VARS + ("time",):
            assert np.array_equal(a[name].values, b[name].values), name
    assert not list(runs.rglob("*.checkpoint.npz")) and not list(runs.rglob("*.lock"))


def test_locked_job_is_skipped_and_stale_lock_taken_over(tmp_path):
    config = tmp_path / "s.yaml"
    config.write_text("name: s\ncase: {N0: 10}\nnumerics: {t_end: 0.1, output_every: 0.1}\nseeds: 2\n")
    runs = tmp_path / "runs"
    runner.invoke(app, ["plan", str(config), "--runs-dir", str(runs)])
    from segdrop.inputs.sweep import expand, load_sweep
    from segdrop.run.locks import host_name

    case_id = expand(load_sweep(config))[0].case_id
    folder = runs / "s" / case_id
    folder.mkdir(parents=True)
    # locks in the format of an older segdrop (a pid only, always this host's)
    (folder / "seed-0.lock").write_text(f"{os.getppid()}\n")  # a live process (pytest's parent) holds seed 0
    (folder / "seed-1.lock").write_text("999999999\n")  # a dead one held seed 1
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    assert result.exit_code == 0, result.output
    owner = f"{host_name()} pid {os.getppid()}, heartbeat "
    assert f"1 job(s) run, 0 already done, 1 running in another process ({owner}" in result.stdout
    status = runner.invoke(app, ["status", str(runs)])
    assert "running=1" in status.stdout and f"running {case_id}/seed-0 ({owner}" in status.stdout
    plan = runner.invoke(app, ["plan", str(config), "--runs-dir", str(runs)])
    assert f"running ({owner}" in plan.stdout
    assert not (folder / "seed-0.nc").exists() and (folder / "seed-1.nc").exists()
    (folder / "seed-0.lock").unlink()
    assert "1 job(s) run" in runner.invoke(app, ["run", str(config), "--runs-dir", str(runs)]).stdout


def test_truncated_output_is_redone(tmp_path):
    config = tmp_path / "s.yaml"
    config.write_text("name: s\ncase: {N0: 10}\nnumerics: {t_end: 0.1, output_every: 0.1}\nseeds: 1\n")
    runs = tmp_path / "runs"
    assert runner.invoke(app, ["run", str(config), "--runs-dir", str(runs)]).exit_code == 0
    (path,) = runs.glob("s/*/seed-0.nc")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert "pending=1" in runner.invoke(app, ["status", str(runs)]).stdout
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs)])
    assert "1 job(s) run" in result.stdout
    assert "done=1" in runner.invoke(app, ["status", str(runs)]).stdout


def test_failing_writer_is_a_clear_error_and_leaves_nothing_finished(tmp_path, monkeypatch):
    """A full disk, simulated by a writer whose frame write raises ENOSPC: exit 1 with the file named,
    nothing finished, and the job left resumable — its frame journal is kept, it is not marked failed
    (tests/run/test_locks.py resumes such a job to a clean run's bits)."""
    import errno

    from segdrop.io import trajectory as store

    def full_disk(self, frame):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store.TrajectoryWriter, "_write", full_disk)
    config = tmp_path / "s.yaml"
    config.write_text("name: s\ncase: {N0: 10}\nnumerics: {t_end: 0.1, output_every: 0.1}\nseeds: 1\n")
    runs = tmp_path / "runs"
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(runs), "--jobs", "1"])
    assert result.exit_code == 1
    assert "No space left on device" in result.stderr and "seed-0.partial.journal" in result.stderr
    assert not list(runs.rglob("seed-0.nc")) and list(runs.rglob("*.partial.journal"))
    assert not list(runs.rglob("seed-0.failed.json"))
    assert "partial=1" in runner.invoke(app, ["status", str(runs)]).stdout
