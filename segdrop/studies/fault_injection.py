"""The chaos benchmark (`segdrop stress --chaos`): a sweep of short jobs on a loopback Dask cluster whose
workers are killed at random (SIGKILL, as an out-of-memory kill or a lost node does), against the
same sweep undisturbed. It prints jobs lost (must be 0), jobs rerun (killed mid-job and resumed
elsewhere), the wall-clock overhead, and whether every output equals the undisturbed run's bit for bit.

The cluster lets a task outlive ``ALLOWED_FAILURES`` worker deaths (Dask's default, 3, is meant for
tasks that kill their workers; here the killing is done to them), and each kill waits for a job to
have checkpointed at least once, so that a rerun has something to resume.
"""
from __future__ import annotations

import os
import random
import shutil
import signal
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ALLOWED_FAILURES = 50
SWEEP = """name: chaos
case: {{N0: 40, Re_d: 10, beta: 0.5, population: two_kinds, dynamics: overdamped}}
numerics: {{t_end: {t_end}, output_every: 0.1, dt: 0.01}}
sweep:
  beta: [{betas}]
seeds: {seeds}
"""


def chaos(jobs: int = 24, kills: int = 10, workers: int = 2, t_end: float = 1.5, seed: int = 0,
          folder: Path | None = None, progress=None) -> dict:
    """Run the sweep undisturbed and then with ``kills`` random worker kills; returns the figures."""
    import dask
    from distributed import Client, LocalCluster

    from ..inputs.sweep import parse_sweep
    from ..run.runner import run_sweep

    say = progress or (lambda text: None)
    seeds = 4
    betas = ", ".join(f"{0.1 + 0.6 * k / max(1, jobs // seeds - 1):.3f}" for k in range(max(1, jobs // seeds)))
    sweep = parse_sweep(SWEEP.format(t_end=t_end, betas=betas, seeds=seeds))
    work = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="segdrop-chaos-"))
    rng = random.Random(seed)
    results = {}
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
            for label, n_kills in (("undisturbed", 0), ("chaos", kills)):
                runs = work / label
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
                client = Client(cluster)
                killed: list[str] = []
                stop = threading.Event()

                def killer():
                    while not stop.is_set() and len(killed) < n_kills:
                        time.sleep(rng.uniform(0.5, 2.0))
                        busy = [a for a, keys in client.processing().items() if keys]
                        ready = list(runs.glob("chaos/*/seed-*.checkpoint.npz"))
                        if not busy or not ready:
                            continue
                        try:
                            pids = client.run(os.getpid)
                            victim = rng.choice(busy)
                            os.kill(pids[victim], signal.SIGKILL)
                            killed.append(victim)
                            say(f"killed worker {victim} ({len(killed)}/{n_kills})")
                        except Exception:  # the worker was just restarting: try again later
                            continue

                thread = threading.Thread(target=killer, daemon=True)
                started = time.perf_counter()
                thread.start()
                try:
                    summary = run_sweep(sweep, runs, executor="dask", scheduler=cluster.scheduler_address)
                finally:
                    stop.set()
                    thread.join(timeout=30)
                    client.close()
                    cluster.close()
                results[label] = {"wall_s": time.perf_counter() - started, "kills": len(killed),
                                  "done": len(summary.done), "failed": len(summary.failed), "runs": runs}
                say(f"{label}: {len(summary.done)} done, {len(summary.failed)} failed, {len(killed)} kills, "
                    f"{results[label]['wall_s']:.1f} s")
        calm, wild = results["undisturbed"], results["chaos"]
        finished = sorted(calm["runs"].glob("chaos/*/seed-*.nc"))
        equal = True
        rerun = 0
        import xarray as xr

        for path in finished:
            twin = wild["runs"] / path.relative_to(calm["runs"])
            if not twin.exists():
                equal = False
                continue
            with xr.open_dataset(path) as a, xr.open_dataset(twin) as b:
                equal = equal and all(np.array_equal(a[k].values, b[k].values) for k in ("x", "y", "z", "vx", "vy", "vz"))
                rerun += bool(b.attrs.get("resumed_from", ""))
        lost = len(sweep.seed_list) * len(betas.split(",")) - len(list(wild["runs"].glob("chaos/*/seed-*.nc")))
        return {"jobs": len(finished), "kills": wild["kills"], "jobs_lost": lost, "jobs_rerun": rerun,
                "failed": wild["failed"], "undisturbed_wall_s": calm["wall_s"], "chaos_wall_s": wild["wall_s"],
                "overhead": wild["wall_s"] / calm["wall_s"] - 1.0, "bitwise_equal": equal, "workers": workers}
    finally:
        if folder is None:
            shutil.rmtree(work, ignore_errors=True)


def chaos_table(result: dict) -> str:
    return "\n".join([
        "| jobs | workers | workers killed | jobs lost | jobs rerun (resumed) | failed | undisturbed wall | "
        "chaos wall | overhead | outputs bitwise equal |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {result['jobs']} | {result['workers']} | {result['kills']} | {result['jobs_lost']} | {result['jobs_rerun']} "
        f"| {result['failed']} | {result['undisturbed_wall_s']:.1f} s | {result['chaos_wall_s']:.1f} s | "
        f"{100 * result['overhead']:+.0f}% | {'yes' if result['bitwise_equal'] else 'NO'} |"])


# ------------------------------------------------------------------ one job killed again and again
KILL_SWEEP = """name: kills
case: {N0: 40, Re_d: 10, beta: 0.5, population: two_kinds, dynamics: overdamped}
numerics: {t_end: 2.0, output_every: 0.02, dt: 0.02}
seeds: 1
"""
CRASH_POINTS = ("journal-append", "checkpoint-rename", "checkpoint-done", "consolidate", "finalize-rename")


def kill_and_resume(kills: int = 30, seed: int = 0, folder: Path | None = None, progress=None) -> dict:
    """A write-heavy job (N0 = 40, a frame every step: 101 frames) run undisturbed, then SIGKILLed ``kills``
    times — every third kill at a chosen crash point (`io.faults`: mid frame record, before and after a
    checkpoint's rename, mid consolidation, after the final rename), the others at a random instant of the
    run — and resumed by `segdrop run` each time, then run to the end.

    Returns
    -------
    dict
        kills, the crash points hit, runs that resumed, runs that restarted from t* = 0 although a
        checkpoint was there (must be 0), frames lost (checkpointed before a kill but not kept by the resume
        after it: must be 0), whether the finished trajectory equals the undisturbed one bit for bit, the
        undisturbed and the chaos wall (all processes), and the overhead.
    """
    import subprocess
    import sys

    import netCDF4

    from ..io.faults import FAULT_ENV

    say = progress or (lambda text: None)
    rng = random.Random(seed)
    work = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="segdrop-kills-"))
    (work / "kills.yaml").write_text(KILL_SWEEP)
    env = {k: v for k, v in os.environ.items() if k != FAULT_ENV}

    def start(runs: str, fault: str | None = None):
        extra = {FAULT_ENV: fault} if fault else {}
        return subprocess.Popen([sys.executable, "-m", "segdrop", "run", "kills.yaml", "--runs-dir", runs],
                                cwd=work, env={**env, **extra}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)

    def checkpointed_t(runs: Path) -> float | None:
        found = list(runs.glob("kills/*/seed-0.checkpoint.npz"))
        if not found:
            return None
        try:
            with np.load(found[0]) as data:
                return float(data["t"])
        except (OSError, ValueError, KeyError):
            return None

    try:
        started = time.perf_counter()
        calm = start("calm")
        calm_err = calm.communicate()[1]
        calm_wall = time.perf_counter() - started
        if calm.returncode != 0:
            raise RuntimeError(f"the undisturbed run failed: {calm_err[-500:]}")
        wild = work / "wild"
        calm_file = next((work / "calm").glob("kills/*/seed-0.nc"))
        done_kills, points, resumes, restarts, lost, runs_started, rounds, equal = 0, set(), 0, 0, 0, 0, 0, True
        leftovers: list[str] = []
        started = time.perf_counter()
        while True:
            before = checkpointed_t(wild)
            fault = None
            if done_kills < kills and done_kills % 3 == 2:
                point = CRASH_POINTS[(done_kills // 3) % len(CRASH_POINTS)]
                visits = rng.randint(1, 20) if point.startswith(("journal", "checkpoint")) else 1
                fault = f"{point}:{visits}"
            proc = start("wild", fault)
            runs_started += 1
            killed = False
            if done_kills < kills and fault is None:
                try:
                    proc.wait(timeout=rng.uniform(0.3, 1.0) * calm_wall)
                except subprocess.TimeoutExpired:
                    os.kill(proc.pid, signal.SIGKILL)
                    killed = True
            err = proc.communicate()[1]
            if fault is not None and proc.returncode == -signal.SIGKILL:
                killed = True
                points.add(fault.split(":")[0])
            resumed = [line for line in err.splitlines() if "resumed from t* = " in line]
            after = checkpointed_t(wild)
            finished = list(wild.glob("kills/*/seed-0.nc"))
            if before is not None:  # a checkpoint was there: the run must take it up
                if resumed:
                    resumes += 1
                    lost += max(0, round((before - float(resumed[0].rsplit("= ", 1)[1])) / 0.02))
                elif "rerun from t* = 0" in err or (after is not None and after < before) or finished:
                    restarts += 1  # it started afresh (a run killed before it got to the resume changes nothing)
                    lost += round(before / 0.02)
            if killed:
                done_kills += 1
                say(f"kill {done_kills}/{kills}{' at ' + fault if fault else ''}: checkpoint t* = {after}")
            elif proc.returncode != 0:
                raise RuntimeError(f"a run failed: {err[-500:]}")
            if finished:  # the job got to its end: its trajectory must be the undisturbed one's, bit for bit
                rounds += 1
                equal = equal and _same_frames(calm_file, finished[0])
                if killed:  # after its rename: the next run finds it done and tidies up what the kill left
                    tidy = start("wild")
                    tidy.communicate()
                    runs_started += 1
                leftovers += [p.name for p in wild.glob("kills/*/*") if ".partial" in p.name or "checkpoint" in p.name
                              or p.suffix == ".lock"]
                if done_kills >= kills:
                    break
                shutil.rmtree(wild)  # kills are left to do: the job again, from scratch
        chaos_wall = time.perf_counter() - started
        with netCDF4.Dataset(finished[0]) as b:
            frames = len(b.dimensions["time"])
        return {"kills": done_kills, "crash_points": sorted(points), "runs": runs_started, "rounds": rounds,
                "resumes": resumes,
                "restarts_from_zero": restarts, "frames_lost": lost, "frames": frames, "bitwise_equal": equal,
                "leftovers": leftovers, "undisturbed_wall_s": calm_wall, "chaos_wall_s": chaos_wall,
                "overhead": chaos_wall / calm_wall - 1.0}
    finally:
        if folder is None:
            shutil.rmtree(work, ignore_errors=True)


def _same_frames(a_path: Path, b_path: Path) -> bool:
    import netCDF4

    with netCDF4.Dataset(a_path) as a, netCDF4.Dataset(b_path) as b:
        return all(np.asarray(a[k][:]).tobytes() == np.asarray(b[k][:]).tobytes()
                   for k in ("time", "x", "y", "z", "vx", "vy", "vz", "steps", "min_gap", "contacts"))


def kill_table(result: dict) -> str:
    return "\n".join([
        "| kills | of them at chosen crash points | runs | resumes | restarts from t* = 0 | frames lost | frames | "
        "undisturbed wall | chaos wall (all runs) | trajectory bitwise equal |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| {result['kills']} | {', '.join(result['crash_points'])} | {result['runs']} | {result['resumes']} | "
        f"{result['restarts_from_zero']} | {result['frames_lost']} | {result['frames']} | "
        f"{result['undisturbed_wall_s']:.1f} s | {result['chaos_wall_s']:.1f} s | "
        f"{'yes' if result['bitwise_equal'] else 'NO'} |"])
