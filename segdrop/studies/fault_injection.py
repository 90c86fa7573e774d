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
