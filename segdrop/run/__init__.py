"""Orchestration: running the jobs of a sweep and never redoing finished work.

* `runner` — local executor, skip / resume, failure summary, `simulate` (one case in memory);
* `dask_executor` — the same jobs on Dask workers, SLURM job arrays;
* `locks` — job locks that hold across hosts on a shared filesystem;
* `warmup` — compile once per install what the jobs can reach, before they start;
* `plan` — cost estimates before a run (`segdrop plan`);
* `progress` — the progress display.

Imports `io`, `model` and `inputs`; not `analysis`.
"""
from .locks import JobLock
from .plan import job_seconds
from .progress import Progress
from .runner import execute_job, job_states, run_sweep, simulate

__all__ = ["JobLock", "Progress", "execute_job", "job_seconds", "job_states", "run_sweep", "simulate"]
