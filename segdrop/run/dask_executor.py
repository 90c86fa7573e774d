"""Dask executor and SLURM export: run a sweep's jobs on Dask distributed workers.

Outputs go straight from the workers to the runs directory, which must therefore be on a
filesystem every worker sees (a laptop, a cluster's shared home/scratch); the same atomic rename,
per-job lock and checkpoint/resume as the local pool apply, so a retried job (worker lost) resumes
from its last checkpoint and a job is never written by two workers. Dask is optional:
``pip install 'segdrop[cluster]'`` (distributed, dask-jobqueue).
"""
from __future__ import annotations

import shlex
from pathlib import Path

from ..errors import ConfigError, JobLocked, SegdropError

MISSING_EXTRA = ("the dask executor needs the optional 'cluster' extra: pip install 'segdrop[cluster]' "
                 "(distributed, dask-jobqueue)")
RETRIES = 2


def _require(module: str):
    try:
        return __import__(module)
    except ImportError:
        raise ConfigError(f"--executor dask: {MISSING_EXTRA}") from None


def _set_numba_threads(threads: int) -> int:
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    return numba.get_num_threads()


def _dask_job(job, path: str, execute) -> str:
    """One job on a worker: ``execute(job, path)`` (`runner.execute_job`, passed in so that this module
    needs nothing of the runner's)."""
    try:
        execute(job, Path(path))
    except JobLocked as exc:
        return "locked", exc.pid
    return "done", None


def make_client(workers: int, threads: int, scheduler: str | None = None, cluster: str | None = None,
                slurm: dict | None = None):
    """A distributed.Client: an existing scheduler, a SLURMCluster, or a loopback LocalCluster."""
    _require("distributed")
    from distributed import Client, LocalCluster

    env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1"}  # set before Numba loads in workers
    if scheduler:
        client = Client(scheduler, timeout="30s")
    elif cluster == "slurm":
        _require("dask_jobqueue")
        from dask_jobqueue import SLURMCluster

        options = dict(slurm or {})
        jobs = int(options.pop("jobs", 1))
        slurm_cluster = SLURMCluster(job_script_prologue=[f"export {k}={v}" for k, v in env.items()], **options)
        slurm_cluster.scale(jobs=jobs)
        client = Client(slurm_cluster)
    else:
        local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                             dashboard_address=None, env=env)
        client = Client(local)
    client.run(_set_numba_threads, threads)
    return client


def run_on_dask(todo, summary, progress, client, execute) -> None:
    """Submit every job (retried up to RETRIES times if a worker dies) and collect as they finish;
    ``execute(job, path)`` runs one job on a worker (`runner.execute_job`)."""
    from distributed import as_completed

    futures = {client.submit(_dask_job, state.job, str(state.path), execute, key=f"segdrop-{state.job.key}", pure=False,
                             retries=RETRIES): state for state in todo}
    for future in as_completed(futures):
        state = futures[future]
        try:
            outcome, pid = future.result()
            if outcome == "locked":
                summary.locked(state, pid)
            else:
                summary.done.append(state)
            progress.job_done(state.job.key, True)
        except Exception as exc:  # a failing case is reported; the others go on
            message = str(exc).splitlines()[0] if isinstance(exc, SegdropError) else f"{exc.__class__.__name__}: {exc}"
            summary.failed.append((state, message))
            progress.job_done(state.job.key, False)


def slurm_script(sweep_file: Path, runs_dir: Path, n_jobs: int, name: str, partition: str | None = None,
                 time_limit: str = "02:00:00", cpus: int = 2, memory: str = "4G") -> str:
    """A SLURM job-array script: task k runs job k of the expanded sweep (finished jobs are skipped)."""
    lines = ["#!/bin/bash", f"#SBATCH --job-name=segdrop-{name}", f"#SBATCH --array=0-{n_jobs - 1}",
             f"#SBATCH --cpus-per-task={cpus}", f"#SBATCH --mem={memory}", f"#SBATCH --time={time_limit}",
             f"#SBATCH --output={shlex.quote(str(runs_dir))}/{name}/slurm-%A_%a.out"]
    if partition:
        lines.append(f"#SBATCH --partition={partition}")
    lines += ["set -euo pipefail", f"export NUMBA_NUM_THREADS={cpus}",
              f"segdrop run-case {shlex.quote(str(sweep_file))} --index \"$SLURM_ARRAY_TASK_ID\" "
              f"--runs-dir {shlex.quote(str(runs_dir))}", ""]
    return "\n".join(lines)
