"""`segdrop bench wall-clock`: what the walls' clock (`model.wall_clock`, ``numerics.wall_every``) costs and errs,
closed loop, on the thesis's experiment sets inside their vessel (docs/experiments-vessel.md's runs, cut to a
fraction of their filmed duration). Per set and model, four runs of one seed: unbounded; in the vessel with the
walls solved every evaluation (``wall_every: 1``) at the set's step and at half of it; in the vessel with the
clock (``auto``, the default). The clock's error is its final positions against the single-rate run's, beside the
time step's own (the half-step run's against the single-rate run's) — the accuracy ladder's rule (issue #45)."""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

__all__ = ["bench_wall_clock", "wall_clock_table"]

WALL_CLOCK_MODELS = ("far-field, slip Oseenlets", "Stokesian dynamics")


def _run(sweep, runs_dir: Path):
    from ..inputs.sweep import jobs
    from ..io.trajectory import read_trajectory
    from ..run.runner import job_path, run_sweep

    summary = run_sweep(sweep, runs_dir, n_jobs=1, force=True)
    if summary.failed or summary.failed_before:
        raise RuntimeError(f"{sweep.name}: a job failed")
    with read_trajectory(job_path(runs_dir, sweep, jobs(sweep)[0])) as ds:
        x = np.stack([ds.x.values[-1], ds.y.values[-1], ds.z.values[-1]], -1)
        fall = float(ds.y.values[0].mean() - ds.y.values[-1].mean())
        return {"x": x, "fall": fall, "wall": float(ds.attrs["wall_time"]), "steps": int(ds.steps.values[-1]),
                "refreshes": ds.attrs.get("wall_refreshes")}


def bench_wall_clock(fraction: float = 0.1, sets=("faletra_set1", "faletra_set2", "faletra_set3"),
                     models=WALL_CLOCK_MODELS, tols=(None,), runs_dir: Path | None = None, say=print) -> list[dict]:
    """Rows (set, model, wall_tol, wall seconds of the runs, the clock's and the step's position errors in L, the
    fall in L, refreshes and steps) over ``fraction`` of each set's filmed duration, seed 0; one clock run per
    wall_tol in ``tols`` (None: the default)."""
    from ..inputs.physical import parse_quantity
    from ..inputs.sweep import expand, load_sweep
    from .laboratory import MODELS, VESSEL_FIELDS, config_path
    from .laboratory_report import _slug, _variant

    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(runs_dir) if runs_dir is not None else Path(scratch)
        for name in sets:
            sweep = load_sweep(config_path(name))
            seconds = parse_quantity(sweep.experiment.duration, "time", "experiment.duration")[0] * fraction
            sweep = sweep.model_copy(update={"experiment": sweep.experiment.model_copy(
                update={"duration": f"{seconds!r} s"})})
            dt = expand(_variant(sweep, "probe", MODELS[models[0]], 1))[0].numerics.dt
            for model in models:
                tag = f"{name}-{_slug(model)}-{fraction:g}"
                runs = {}
                plan = [("free", None, None), ("single", VESSEL_FIELDS, {"wall_every": 1}),
                        ("half", VESSEL_FIELDS, {"wall_every": 1, "dt": dt / 2})]
                plan += [(f"clock{k}", VESSEL_FIELDS, None if tol is None else {"wall_tol": tol})
                         for k, tol in enumerate(tols)]
                for key, vessel, numerics in plan:
                    say(f"{name}, {model}: {key}")
                    runs[key] = _run(_variant(sweep, f"wallclock-{tag}-{key}", MODELS[model], 1, vessel=vessel,
                                              numerics_overrides=numerics), root)
                single = runs["single"]["x"]
                for k, tol in enumerate(tols):
                    clock = runs[f"clock{k}"]
                    rows.append({"set": name, "model": model, "fraction": fraction, "tol": tol,
                                 "wall_free": runs["free"]["wall"], "wall_single": runs["single"]["wall"],
                                 "wall_half": runs["half"]["wall"], "wall_clock": clock["wall"],
                                 "clock_error": float(np.max(np.abs(clock["x"] - single))),
                                 "step_error": float(np.max(np.abs(runs["half"]["x"] - single))),
                                 "fall": runs["single"]["fall"], "steps": clock["steps"],
                                 "refreshes": clock["refreshes"]})
    return rows


def wall_clock_table(rows: list[dict]) -> str:
    from ..io.provenance import machine_description

    lines = [f"The walls' clock on the thesis sets in their vessel ({machine_description()}; seed 0, "
             f"{rows[0]['fraction']:g} of each set's filmed duration; wall seconds are each run's own):", "",
             "| set | model | wall_tol | fall / L | unbounded s | vessel, every evaluation s | vessel, clock s | "
             "clock / unbounded | refreshes / steps | clock's error / L | the step's own (dt/2) / L | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        refreshes = "—" if r["refreshes"] is None else f"{int(r['refreshes'])} / {r['steps']}"
        ratio = r["step_error"] / r["clock_error"] if r["clock_error"] > 0 else float("inf")
        tol = "1e-4 (default)" if r["tol"] is None else f"{r['tol']:g}"
        lines.append(f"| {r['set'][-1]} | {r['model']} | {tol} | {r['fall']:.2f} | {r['wall_free']:.1f} | {r['wall_single']:.1f} | "
                     f"{r['wall_clock']:.1f} | {r['wall_clock'] / r['wall_free']:.2f} | {refreshes} | "
                     f"{r['clock_error']:.2e} | {r['step_error']:.2e} | {ratio:.0f} |")
    return "\n".join(lines)
