"""Executors: run the jobs of a sweep, skipping finished ones; progress; failure summary.

Layout under the runs directory::

    <runs>/<sweep name>/sweep.yaml                  the resolved sweep (refused if it changes, unless --force)
    <runs>/<sweep name>/<case_id>/config.yaml       resolved case + numerics of that folder
    <runs>/<sweep name>/<case_id>/seed-<k>.nc       one trajectory per seed (complete files only)

A job is *done* when its file is complete and its stored ``config_hash`` equals the case's;
*failed* when a ``.failed.json`` marker is there (re-run with ``--rerun-failed``); otherwise
*pending* (a leftover ``.partial.nc`` is an interrupted run and is redone). Jobs run in a local
process pool (spawned workers, Numba threads per worker set so that jobs × threads ≤ cores);
with one job they run in this process. One failing job never stops the others.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from .cases import Job, ResolvedCase, expand, jobs as sweep_jobs
from .config import Case, Numerics, Sweep
from .errors import ConfigError, SegdropError, StoreError
from .integrate import Frame, build_scene, integrate
from .store import (TrajectoryWriter, config_hash, config_yaml, dataset_from_frames, failure_path, finished_hash,
                    open_resume, partial_path, read_failure, write_failure)


def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        return os.cpu_count() or 1


def sweep_dir(runs_dir: Path, sweep: Sweep) -> Path:
    root = Path(runs_dir).resolve()
    target = (root / sweep.name).resolve()
    if not target.is_relative_to(root) or target == root:
        raise ConfigError(f"name: {sweep.name!r} would write outside the runs directory {root}")
    return target


def job_path(runs_dir: Path, sweep: Sweep, job: Job) -> Path:
    return sweep_dir(runs_dir, sweep) / job.case.case_id / f"seed-{job.seed}.nc"


def sweep_record(sweep: Sweep, cases: list[ResolvedCase]) -> str:
    record = {"name": sweep.name, "seeds": sweep.seed_list, "cases": {c.case_id: c.resolved for c in cases}}
    return config_yaml(record)


@dataclass
class JobState:
    job: Job
    path: Path
    status: str  # done | pending | failed | partial
    error: str | None = None


def job_status(path: Path, digest: str) -> tuple[str, str | None]:
    """(done | failed | partial | pending, failure message) of the job whose output is path and
    whose resolved config hashes to digest."""
    if finished_hash(path) == digest:
        return "done", None
    if (error := read_failure(path)) is not None:
        return "failed", error
    if partial_path(path).exists():
        return "partial", None
    return "pending", None


def job_states(sweep: Sweep, runs_dir: Path) -> list[JobState]:
    states = []
    for job in sweep_jobs(sweep):
        path = job_path(runs_dir, sweep, job)
        status, error = job_status(path, config_hash(job.case))
        states.append(JobState(job, path, status, error))
    return states


def check_sweep_dir(sweep: Sweep, runs_dir: Path, force: bool) -> None:
    """Refuse a runs folder that holds a different sweep definition, unless force."""
    record_path = sweep_dir(runs_dir, sweep) / "sweep.yaml"
    if record_path.is_file() and not force:
        if record_path.read_text() != sweep_record(sweep, expand(sweep)):
            raise ConfigError(f"{record_path.parent}: holds a different configuration of sweep {sweep.name!r}; "
                              "use --force to accept the new one (finished identical cases are kept)")


def write_sweep_records(sweep: Sweep, runs_dir: Path) -> None:
    cases = expand(sweep)
    root = sweep_dir(runs_dir, sweep)
    try:
        root.mkdir(parents=True, exist_ok=True)
        _atomic_write(root / "sweep.yaml", sweep_record(sweep, cases))
        for case in cases:
            (root / case.case_id).mkdir(exist_ok=True)
            _atomic_write(root / case.case_id / "config.yaml", config_yaml(case.resolved))
    except OSError as exc:
        raise StoreError(f"cannot write to runs directory {root}: {exc.strerror or exc}") from None


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- one job


class JobLocked(SegdropError):
    """Another live segdrop process is running this job."""


class JobLock:
    """``seed-<k>.lock`` created with O_EXCL holding the owner's pid: one runner per job at a time.

    A second `segdrop run` on the same sweep skips jobs locked by a live process (they are reported
    as skipped, not failed) and takes over a lock whose process is gone (a killed run).
    """

    def __init__(self, final_path: Path):
        self.path = Path(final_path).with_name(Path(final_path).stem + ".lock")
        self.held = False

    def __enter__(self):
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                if self._owner_alive():
                    raise JobLocked(f"{self.path.parent.name}/{self.path.stem}: running in another process") from None
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as handle:
                handle.write(f"{os.getpid()}\n")
            self.held = True
            return self
        raise JobLocked(f"{self.path}: could not take the lock")

    def _owner_alive(self) -> bool:
        try:
            pid = int(self.path.read_text().split()[0])
        except (OSError, ValueError, IndexError):
            return False
        if pid == os.getpid():
            return False
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def __exit__(self, *exc):
        if self.held:
            self.path.unlink(missing_ok=True)
        return False


def execute_job(job: Job, path: Path, on_progress: Callable[[str, float], None] | None = None) -> Path:
    """Run one (case, seed) and write its trajectory atomically. Failure → marker file, re-raised."""
    with JobLock(path):
        return _execute_locked(job, path, on_progress)


def _execute_locked(job: Job, path: Path, on_progress) -> Path:
    if finished_hash(path) == config_hash(job.case):  # finished by another run meanwhile
        return path
    failure_path(path).unlink(missing_ok=True)
    writer = None
    try:
        scene = build_scene(job.case, job.seed)
        resumed = open_resume(path, job.case, job.seed, scene)
        writer, state = resumed if resumed is not None else (TrajectoryWriter(path, job.case, job.seed, scene), None)
        started = time.perf_counter()

        def sink(frame: Frame):
            if frame.state is not None:
                frame.state["wall_time"] = np.float64(writer.elapsed_before + time.perf_counter() - started)
            writer.write(frame)
            if on_progress is not None:
                on_progress(job.key, frame.t)

        totals = integrate(scene, sink, resume=state)
        return writer.finalize(totals)
    except BaseException as exc:
        if writer is not None:
            if isinstance(exc, Exception):
                writer.abort()
            else:  # interrupted: keep the partial file and checkpoint for a resume
                writer.close()
        if isinstance(exc, Exception):
            message = str(exc).splitlines()[0] if isinstance(exc, SegdropError) else f"{exc.__class__.__name__}: {exc}"
            try:
                write_failure(path, message)
            except OSError:
                pass
        raise


def simulate(case: ResolvedCase | Case, seed: int = 0, numerics: Numerics | None = None):
    """Run one case and seed in memory → xarray.Dataset with the trajectory-file layout."""
    if isinstance(case, Case):
        case = ResolvedCase(case=case, numerics=numerics or Numerics(), swept=())
    elif numerics is not None:
        case = ResolvedCase(case=case.case, numerics=numerics, swept=case.swept)
    scene = build_scene(case, seed)
    frames: list[Frame] = []
    totals = integrate(scene, frames.append)
    return dataset_from_frames(frames, case, seed, scene, totals)


# ----------------------------------------------------------------------------- the pool


def _worker_init(threads: int) -> None:
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def _worker_run(job: Job, path: str, queue) -> str:
    def progress(key, t):
        if queue is not None:
            queue.put((key, t))

    execute_job(job, Path(path), progress)
    return path


@dataclass
class RunSummary:
    done: list[JobState] = field(default_factory=list)
    skipped: list[JobState] = field(default_factory=list)
    failed: list[tuple[JobState, str]] = field(default_factory=list)
    wall_time: float = 0.0


class Progress:
    """Rich progress bar on a TTY; plain periodic log lines otherwise."""

    def __init__(self, total: int, stream=None):
        self.total = total
        self.finished = 0
        self.stream = stream or sys.stderr
        self.running: dict[str, float] = {}
        self.started = time.monotonic()
        self.last_log = 0.0
        self.bar = None
        if self.stream.isatty() and total:
            from rich.progress import BarColumn, Progress as RichProgress, TextColumn, TimeRemainingColumn

            self.bar = RichProgress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total} jobs"),
                                    TimeRemainingColumn(), transient=False)
            self.task = self.bar.add_task("running", total=total)
            self.bar.start()

    def update(self, key: str, t: float) -> None:
        self.running[key] = t
        now = time.monotonic()
        text = ", ".join(f"{k} t*={v:.2f}" for k, v in list(self.running.items())[:3])
        if self.bar is not None:
            self.bar.update(self.task, description=text[:80])
        elif now - self.last_log > 10.0:
            self.last_log = now
            print(f"[{now - self.started:7.1f}s] {self.finished}/{self.total} jobs done; running: {text}", file=self.stream)

    def job_done(self, key: str, ok: bool) -> None:
        self.running.pop(key, None)
        self.finished += 1
        if self.bar is not None:
            self.bar.update(self.task, completed=self.finished)
        else:
            state = "done" if ok else "FAILED"
            print(f"[{time.monotonic() - self.started:7.1f}s] {self.finished}/{self.total} {key} {state}", file=self.stream)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def run_sweep(sweep: Sweep, runs_dir: Path, n_jobs: int | None = None, force: bool = False,
              rerun_failed: bool = False, stream=None, executor: str = "local", scheduler: str | None = None,
              cluster: str | None = None, slurm: dict | None = None) -> RunSummary:
    """Run every job that is not done (local pool or Dask). Raises ConfigError/StoreError before any
    work on bad setup (including a missing Dask extra)."""
    started = time.monotonic()
    check_sweep_dir(sweep, runs_dir, force)
    write_sweep_records(sweep, runs_dir)
    summary = RunSummary()
    todo: list[JobState] = []
    for state in job_states(sweep, runs_dir):
        if state.status == "done" or (state.status == "failed" and not rerun_failed):
            summary.skipped.append(state)
            if state.status == "failed":
                summary.failed.append((state, state.error or "failed"))
        else:
            todo.append(state)
    cores = cpu_count()
    workers = max(1, min(n_jobs or cores, len(todo) or 1))
    threads = max(1, cores // workers)
    client = None
    if executor == "dask" and todo:
        from .cluster import make_client

        client = make_client(workers, threads, scheduler, cluster, slurm)
    progress = Progress(len(todo), stream)
    try:
        if client is not None:
            from .cluster import run_on_dask

            try:
                run_on_dask(todo, summary, progress, client)
            finally:
                owned = client.cluster
                client.close()
                if owned is not None and scheduler is None:
                    owned.close()
        elif workers == 1:
            import numba

            previous = numba.get_num_threads()
            numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
            try:
                for state in todo:
                    _run_one_here(state, summary, progress)
            finally:
                numba.set_num_threads(previous)
        else:
            _run_pool(todo, workers, threads, summary, progress)
    finally:
        progress.close()
    summary.wall_time = time.monotonic() - started
    return summary


def _run_one_here(state: JobState, summary: RunSummary, progress: Progress) -> None:
    try:
        execute_job(state.job, state.path, progress.update)
        summary.done.append(state)
        progress.job_done(state.job.key, True)
    except JobLocked:
        summary.skipped.append(state)
        progress.job_done(state.job.key, True)
    except Exception as exc:  # one failing case never stops the others
        message = str(exc).splitlines()[0] if isinstance(exc, SegdropError) else _short_traceback(exc)
        summary.failed.append((state, message))
        progress.job_done(state.job.key, False)


def _short_traceback(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
    return f"{exc.__class__.__name__}: {exc}{where}"


def _run_pool(todo: list[JobState], workers: int, threads: int, summary: RunSummary, progress: Progress) -> None:
    context = multiprocessing.get_context("spawn")
    manager = context.Manager()
    queue = manager.Queue()
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_init,
                                initargs=(threads,)) as pool:
        futures = {pool.submit(_worker_run, s.job, str(s.path), queue): s for s in todo}
        try:
            pending = set(futures)
            while pending:
                finished, pending = cf.wait(pending, timeout=0.5, return_when=cf.FIRST_COMPLETED)
                while not queue.empty():
                    key, t = queue.get_nowait()
                    progress.update(key, t)
                for future in finished:
                    state = futures[future]
                    try:
                        future.result()
                        summary.done.append(state)
                        progress.job_done(state.job.key, True)
                    except JobLocked:
                        summary.skipped.append(state)
                        progress.job_done(state.job.key, True)
                    except Exception as exc:
                        message = str(exc).splitlines()[0] if isinstance(exc, SegdropError) else _short_traceback(exc)
                        summary.failed.append((state, message))
                        progress.job_done(state.job.key, False)
        except KeyboardInterrupt:
            for future in futures:
                future.cancel()
            raise
    manager.shutdown()


def read_sweep_record(sweep_root: Path) -> dict:
    path = Path(sweep_root) / "sweep.yaml"
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise StoreError(f"{path}: not a segdrop sweep folder ({exc.__class__.__name__})") from None
