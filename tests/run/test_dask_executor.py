"""Dask executor (loopback LocalCluster), SLURM export, run-case and the missing-extra message."""
import sys

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from segdrop.cli.app import app

runner = CliRunner()
SWEEP = """name: dsk
case: {N0: 16, Re_d: 10, beta: 0.5, population: two_kinds, dynamics: overdamped}
numerics: {t_end: 0.3, output_every: 0.1, dt: 0.01}
sweep:
  beta: [0.25, 0.5]
seeds: 2
"""

distributed = pytest.importorskip("distributed")


def write(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def datasets(runs):
    return {p.relative_to(runs): xr.open_dataset(p).load() for p in sorted(runs.glob("dsk/*/seed-*.nc"))}


def test_local_cluster_equals_local_executor_bitwise(tmp_path):
    config = write(tmp_path, SWEEP)
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert runner.invoke(app, ["run", str(config), "--runs-dir", str(local), "--jobs", "1"]).exit_code == 0
    result = runner.invoke(app, ["run", str(config), "--runs-dir", str(dask), "--executor", "dask", "--jobs", "2"])
    assert result.exit_code == 0, result.output
    a, b = datasets(local), datasets(dask)
    assert a.keys() == b.keys() and len(a) == 4
    for key in a:
        for name in ("x", "y", "z", "vx", "vy", "vz", "kernel_evaluations"):
            assert np.array_equal(a[key][name].values, b[key][name].values), (key, name)


def test_failing_case_reported_others_finish(tmp_path):
    text = SWEEP.replace(
        "numerics: {t_end: 0.3, output_every: 0.1, dt: 0.01}",
        "numerics: {t_end: 0.1, output_every: 0.1, dt: 0.01, solver: gauss_seidel, solver_max_iter: 1, solver_tol: 1.0e-14}")
    text = text.replace("  beta: [0.25, 0.5]", "  dynamics: [overdamped, inertial]")
    runs = tmp_path / "runs"
    result = runner.invoke(app, ["run", str(write(tmp_path, text)), "--runs-dir", str(runs), "--executor", "dask", "--jobs", "2"])
    assert result.exit_code == 1 and "did not reach" in result.stderr
    assert len(list(runs.glob("dsk/*/seed-*.nc"))) == 2


def test_killed_worker_job_resumes_elsewhere_from_its_checkpoint(tmp_path, monkeypatch):
    """The worker running a job is killed (SIGKILL) half-way through writing its 6th frame (a chosen crash
    point, `io.faults`, not a timing: the first worker to get there dies, once): Dask reruns the job on
    another worker, which takes over the dead process's lock, resumes from the checkpoint of its 5th frame
    (recorded in the file's ``resumed_from``) and finishes with data equal to an undisturbed run."""
    from distributed import Client, LocalCluster

    from segdrop.inputs.sweep import load_sweep
    from segdrop.run.runner import run_sweep

    config = write(tmp_path, SWEEP.replace("t_end: 0.3", "t_end: 3.0").replace("seeds: 2", "seeds: 1"))
    runs = tmp_path / "runs"
    once = tmp_path / "killed-once"
    monkeypatch.setenv("SEGDROP_FAULT", f"journal-append:6:{once}")  # the workers inherit it
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None)
    client = Client(cluster)
    try:
        summary = run_sweep(load_sweep(config), runs, executor="dask", scheduler=cluster.scheduler_address)
    finally:
        client.close()
        cluster.close()
    monkeypatch.delenv("SEGDROP_FAULT")
    assert once.exists(), "no worker reached the crash point"
    assert not summary.failed and len(summary.done) == 2
    finished = sorted(runs.glob("dsk/*/seed-0.nc"))
    assert len(finished) == 2 and not list(runs.glob("dsk/*/*.lock*")) and not list(runs.glob("dsk/*/*.partial.*"))
    resumed = [xr.open_dataset(f).attrs["resumed_from"] for f in finished]
    assert sorted(resumed) == ["", "0.4"]  # the killed job went on from its 5th frame (t* = 0.4), not from t* = 0
    clean = tmp_path / "clean"
    run_sweep(load_sweep(config), clean, n_jobs=1)
    for path in finished:
        with xr.open_dataset(path) as a, xr.open_dataset(clean / path.relative_to(runs)) as b:
            assert all(np.array_equal(a[k].values, b[k].values) for k in ("x", "y", "z", "vx", "vy", "vz"))


def test_missing_extra_message(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    result = runner.invoke(app, ["run", str(write(tmp_path, SWEEP)), "--runs-dir", str(tmp_path / "r"), "--executor", "dask"])
    assert result.exit_code == 2 and "pip install 'segdrop[cluster]'" in result.stderr


def test_export_slurm_and_run_case(tmp_path):
    config = write(tmp_path, SWEEP)
    script = tmp_path / "job.sh"
    result = runner.invoke(app, ["export-slurm", str(config), "--runs-dir", str(tmp_path / "runs"), "-o", str(script)])
    assert result.exit_code == 0
    lines = script.read_text().splitlines()
    assert lines[0] == "#!/bin/bash"
    directives = dict(line[len("#SBATCH --"):].split("=", 1) for line in lines if line.startswith("#SBATCH --"))
    assert directives["array"] == "0-3"  # 2 cases x 2 seeds
    command = [line for line in lines if line.startswith("segdrop run-case")]
    assert len(command) == 1 and '--index "$SLURM_ARRAY_TASK_ID"' in command[0]
    import shlex

    argv = shlex.split(command[0].replace('"$SLURM_ARRAY_TASK_ID"', "2"))
    runs = tmp_path / "runs"
    assert runner.invoke(app, argv[1:]).exit_code == 0
    assert len(list(runs.glob("dsk/*/seed-*.nc"))) == 1
    assert "already done" in runner.invoke(app, argv[1:]).stdout
    assert runner.invoke(app, ["run-case", str(config), "--index", "9", "--runs-dir", str(runs)]).exit_code == 2


def test_chaos_benchmark_loses_nothing(tmp_path):
    """A small `segdrop stress --chaos`: workers killed at random while the sweep runs; no job lost,
    every output bitwise equal to the undisturbed run."""
    from segdrop.studies.fault_injection import chaos

    result = chaos(jobs=8, kills=2, t_end=1.0, folder=tmp_path)
    assert result["jobs"] == 8 and result["kills"] == 2
    assert result["jobs_lost"] == 0 and result["failed"] == 0 and result["bitwise_equal"]
