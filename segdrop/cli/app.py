"""The Typer app: parses arguments, calls the library, maps errors to exit codes. No physics.

Exit codes: 0 all good, 1 some jobs failed, 2 bad input (one line on stderr, no traceback,
nothing written), 130 interrupted.
"""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from ..inputs.sweep import canonical_json, expand, hash_view, load_sweep
from ..inputs.schema import one_line
from ..errors import ConfigError, JobLocked, SegdropError

from .exits import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, fail as _fail

app = typer.Typer(add_completion=False, pretty_exceptions_show_locals=False, no_args_is_help=True,
                  rich_markup_mode=None, context_settings={"help_option_names": ["-h", "--help"]},
                  help="segdrop: Oseen-dynamics simulations of falling suspension droplets.")


def _version(value: bool):
    if value:
        from .._version import __version__

        typer.echo(f"segdrop {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", "-V", callback=_version, is_eager=True,
                                       help="print the version and exit")):
    """segdrop: Oseen-dynamics simulations of falling suspension droplets."""


@app.command()
def validate(file: Path = typer.Argument(..., help="sweep YAML file")):
    """Check a sweep file; print the number of cases and jobs."""
    from ..model.boundaries import check_meshes

    try:
        sweep = load_sweep(file)
        cases = expand(sweep)
        check_meshes(cases)
    except SegdropError as exc:
        _fail(str(exc))
    typer.echo(f"{file}: ok — sweep {sweep.name!r}: {len(cases)} case(s) x {len(sweep.seed_list)} seed(s) = "
               f"{len(cases) * len(sweep.seed_list)} job(s)")
    _experiment_summary(sweep, cases)


def _experiment_summary(sweep, cases) -> None:
    """For a sweep given in physical units: each case's resolved dimensionless parameters."""
    if sweep.experiment is None:
        return
    from ..inputs.schema import with_experiment_values
    from ..inputs.physical import summary

    for case in cases:
        typer.echo(f"case {case.case_id} ({case.label}):")
        values = {k: v for k, v in case.swept if k.startswith("experiment.")}
        typer.echo(summary(with_experiment_values(sweep.experiment, values)))


@app.command()
def plan(file: Path = typer.Argument(..., help="sweep YAML file"),
         runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="runs directory"),
         estimate: bool = typer.Option(True, "--estimate/--no-estimate",
                                       help="estimate each job's wall time (a quick kernel calibration)")):
    """List every case x seed with its id, state, estimated cost and parameters; say whether `run` needs --force."""
    from ..run.plan import human, job_seconds
    from ..run.runner import JOB_STATES, job_states, sweep_change

    try:
        sweep = load_sweep(file)
        states = job_states(sweep, runs_dir)
        change = sweep_change(sweep, runs_dir)
    except SegdropError as exc:
        _fail(str(exc))
    _experiment_summary(sweep, expand(sweep))
    costs = {}
    failed_estimates = []
    typer.echo(f"{'job':<24} {'state':<18} {'est. wall':>10}  parameters")
    for state in states:
        if estimate and state.job.case.case_id not in costs:
            try:
                costs[state.job.case.case_id] = job_seconds(state.job.case)
            except SegdropError as exc:  # a calibration that fails is a line of the listing, not a traceback
                costs[state.job.case.case_id] = float("nan")
                failed_estimates.append(f"{state.job.key}: {exc}")
        value = costs.get(state.job.case.case_id, float("nan"))
        cost = ("?" if np.isnan(value) else human(value)) if estimate else "-"
        typer.echo(f"{state.job.key:<24} {state.label:<18} {cost:>10}  {state.job.case.label}")
    counts = {s: sum(1 for x in states if x.status == s) for s in JOB_STATES}
    typer.echo(" ".join(f"{k}={v}" for k, v in counts.items()))
    if estimate:
        left = sum(costs[s.job.case.case_id] for s in states if s.status not in ("done", "running")
                   and not np.isnan(costs[s.job.case.case_id]))
        typer.echo(f"estimated wall for the jobs left: {human(left)} on one process "
                   "(from a kernel calibration on this machine; `run` spreads jobs over the cores)"
                   + (f"; {len(failed_estimates)} job(s) not estimated (?)" if failed_estimates else ""))
        for line in failed_estimates:
            typer.echo(f"not estimated: {line}")
    if change is not None:
        typer.echo(f"note: `segdrop run` will refuse this sweep without --force: its runs folder holds a different "
                   f"definition ({change})")


@app.command()
def run(file: Path = typer.Argument(..., help="sweep YAML file"),
        runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="runs directory"),
        jobs_n: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, metavar="N", help="parallel jobs (default: cores; at most cores // 2 while Stokesian jobs run, whose LAPACK calls use 2 threads each)"),
        force: bool = typer.Option(False, "--force", help="accept a changed sweep in an existing folder"),
        rerun_failed: bool = typer.Option(False, "--rerun-failed", help="run failed jobs again"),
        executor: str = typer.Option("local", "--executor", help="local (process pool) or dask"),
        scheduler: Optional[str] = typer.Option(None, "--scheduler", help="dask: address of an existing scheduler"),
        cluster: Optional[str] = typer.Option(None, "--cluster", help="dask: 'slurm' to start a dask-jobqueue SLURMCluster"),
        slurm_queue: Optional[str] = typer.Option(None, "--slurm-queue", help="slurm: partition (queue) for the worker jobs"),
        slurm_cores: int = typer.Option(2, "--slurm-cores", min=1, metavar="N", help="slurm: cores per worker job"),
        slurm_memory: str = typer.Option("4GB", "--slurm-memory", help="slurm: memory per worker job, e.g. 4GB"),
        slurm_walltime: str = typer.Option("02:00:00", "--slurm-walltime", help="slurm: wall-time limit per worker job, HH:MM:SS"),
        slurm_jobs: int = typer.Option(1, "--slurm-jobs", min=1, metavar="N", help="slurm: SLURM jobs (each one Dask worker)")):
    """Run every job of a sweep that is not finished; write NetCDF trajectories."""
    from ..run.runner import run_sweep, sweep_dir

    if executor not in ("local", "dask"):
        _fail(f"--executor: must be 'local' or 'dask', got {executor!r}")
    if (scheduler or cluster) and executor != "dask":
        _fail("--scheduler/--cluster: need --executor dask")
    if cluster not in (None, "slurm"):
        _fail(f"--cluster: only 'slurm' is supported, got {cluster!r}")
    slurm = {"queue": slurm_queue, "cores": slurm_cores, "memory": slurm_memory, "walltime": slurm_walltime,
             "jobs": slurm_jobs, "processes": 1}
    try:
        sweep = load_sweep(file)
        expand(sweep)
        summary = run_sweep(sweep, runs_dir, jobs_n, force=force, rerun_failed=rerun_failed, executor=executor,
                            scheduler=scheduler, cluster=cluster, slurm=slurm)
    except SegdropError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        typer.echo("interrupted: finished jobs are kept; run again to resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED)
    root = sweep_dir(runs_dir, sweep)
    head, *hints = summary.lines()
    typer.echo(f"{head}, {summary.wall_time:.1f} s -> {root}")
    for line in hints:
        typer.echo(line)
    for state in summary.running:
        typer.echo(f"{state.job.key:<24} running ({state.error})")
    failures = summary.failed + [(s, f"{s.error} (earlier run)") for s in summary.failed_before]
    if failures:
        typer.echo(f"{'failed job':<24} error", err=True)
        for state, message in failures:
            typer.echo(f"{state.job.key:<24} {message}", err=True)
        raise typer.Exit(EXIT_FAILED)


@app.command("run-case")
def run_case(file: Path = typer.Argument(..., help="sweep YAML file"),
             index: int = typer.Option(..., "--index", min=0, help="job index in `segdrop plan` order (SLURM_ARRAY_TASK_ID)"),
             runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="runs directory")):
    """Run one job of a sweep by its index (skipped if finished): the entry point of export-slurm scripts."""
    from ..inputs.sweep import jobs as sweep_jobs
    from ..run.runner import execute_job, job_path, write_sweep_records
    from ..io.trajectory import config_hash, finished_hash
    from ..run.warmup import prepare

    try:
        sweep = load_sweep(file)
        all_jobs = sweep_jobs(sweep)
        if index >= len(all_jobs):
            _fail(f"--index: {index} is out of range, the sweep has {len(all_jobs)} jobs")
        job = all_jobs[index]
        path = job_path(runs_dir, sweep, job)
        if finished_hash(path) == config_hash(job.case):
            typer.echo(f"{job.key}: already done")
            raise typer.Exit(EXIT_OK)
        write_sweep_records(sweep, runs_dir)
        prepare([job.case])
        execute_job(job, path)
    except SegdropError as exc:
        if isinstance(exc, JobLocked):
            typer.echo(f"{job.key}: running elsewhere, skipped")
            raise typer.Exit(EXIT_OK)
        if isinstance(exc, ConfigError):
            _fail(str(exc))
        typer.echo(f"error: {one_line(str(exc))}", err=True)
        raise typer.Exit(EXIT_FAILED)
    typer.echo(f"{job.key}: done -> {path}")


@app.command("export-slurm")
def export_slurm(file: Path = typer.Argument(..., help="sweep YAML file"),
                 runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="runs directory the tasks write to"),
                 output: Optional[Path] = typer.Option(None, "-o", "--output", help="script path (default: stdout)"),
                 partition: Optional[str] = typer.Option(None, "--partition", help="SLURM partition (#SBATCH --partition)"),
                 time_limit: str = typer.Option("02:00:00", "--time", help="wall-time limit per task, HH:MM:SS"),
                 cpus: int = typer.Option(2, "--cpus", min=1, metavar="N", help="cores per task (Numba threads)"),
                 memory: str = typer.Option("4G", "--mem", help="memory per task, e.g. 4G")):
    """Write a SLURM job-array script with one task per job (`segdrop run-case ... --index k`)."""
    from ..inputs.sweep import jobs as sweep_jobs
    from ..run.dask_executor import slurm_script

    try:
        sweep = load_sweep(file)
        n = len(sweep_jobs(sweep))
    except SegdropError as exc:
        _fail(str(exc))
    script = slurm_script(file.resolve(), runs_dir.resolve(), n, sweep.name, partition, time_limit, cpus, memory)
    if output is None:
        typer.echo(script, nl=False)
    else:
        output.write_text(script)
        typer.echo(f"{n} array task(s) -> {output}")


@app.command()
def status(runs_dir: Path = typer.Argument(Path("runs"), help="runs directory or one sweep folder in it")):
    """Show done/pending/failed jobs of every sweep folder in RUNS_DIR."""
    from ..run.runner import JOB_STATES, job_status, read_sweep_record

    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        _fail(f"runs_dir: {runs_dir} is not a directory")
    folders = [runs_dir] if (runs_dir / "sweep.yaml").is_file() else sorted(p.parent for p in runs_dir.glob("*/sweep.yaml"))
    if not folders:
        _fail(f"runs_dir: no sweep folders (with sweep.yaml) in {runs_dir}")
    any_failed = False
    for folder in folders:
        try:
            record = read_sweep_record(folder)
        except SegdropError as exc:
            _fail(str(exc))
        counts = {state: 0 for state in JOB_STATES}
        for case_id, resolved in record["cases"].items():
            digest = hashlib.sha256(canonical_json(hash_view(resolved)).encode()).hexdigest()
            for seed in record["seeds"]:
                state, error = job_status(folder / case_id / f"seed-{seed}.nc", digest)
                counts[state] += 1
                if state == "failed":
                    any_failed = True
                    typer.echo(f"  failed {case_id}/seed-{seed}: {error}")
                elif state == "running":
                    typer.echo(f"  running {case_id}/seed-{seed} ({error})")
                elif error:  # a stale lock: the owner is gone
                    typer.echo(f"  {state} {case_id}/seed-{seed} ({error}; `segdrop run` takes it over, "
                               f"`segdrop unlock` removes it)")
        typer.echo(f"{folder.name}: " + " ".join(f"{k}={v}" for k, v in counts.items()))
    raise typer.Exit(EXIT_FAILED if any_failed else EXIT_OK)


@app.command()
def configs(destination: Path = typer.Argument(Path("configs"), help="folder to copy them into"),
            force: bool = typer.Option(False, "--force", help="overwrite files that exist there")):
    """Copy the sweep files that ship with segdrop (quickstart, the thesis's sweeps, the large droplets, the
    experiments, Pignatel's clouds, the dense droplet) into a folder, e.g. to run them from a wheel install."""
    from ..inputs.shipped import configs_dir, copy_configs

    try:
        written = copy_configs(destination, overwrite=force)
    except SegdropError as exc:
        _fail(str(exc))
    for path in written:
        typer.echo(f"  {path}")
    typer.echo(f"{len(written)} sweep files copied from {configs_dir()} to {destination}")


@app.command()
def unlock(runs_dir: Path = typer.Argument(..., help="a sweep folder (or a runs directory of them)"),
           job: Optional[str] = typer.Option(None, "--job", help="only this job, <case_id>/seed-<k>"),
           force: bool = typer.Option(False, "--force", help="also remove locks whose owner looks alive "
                                      "(it stops at its next heartbeat; its job resumes on the next run)")):
    """Remove job locks by hand: stale ones (owner gone, or heartbeat older than SEGDROP_LOCK_TIMEOUT),
    or with --force every lock. Prints each lock removed with its owner."""
    from ..run.locks import lock_timeout, read_lock, release

    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        _fail(f"runs_dir: {runs_dir} is not a directory")
    try:
        timeout = lock_timeout()
    except SegdropError as exc:
        _fail(str(exc))
    removed = kept = 0
    for path in sorted(runs_dir.glob("**/seed-*.lock")):
        key = f"{path.parent.name}/{path.stem}"
        if job is not None and key != job:
            continue
        info = read_lock(path)
        if info is None:
            continue
        if info.is_live(timeout) and not force:
            typer.echo(f"  kept {key}: {info.describe()} (live; --force removes it)")
            kept += 1
        elif release(path, info.token):
            typer.echo(f"  removed {key}: {info.describe()}")
            removed += 1
    typer.echo(f"{removed} lock(s) removed, {kept} live lock(s) kept")


@app.command()
def analyze(runs_dir: Path = typer.Argument(..., help="a sweep folder (or a runs directory of them)"),
            effective_diameter: float = typer.Option(1.25, "--effective-diameter", min=0.01, max=100.0,
                                                     help="droplet diameter for P and the mean-shift centre, units of L"),
            output: Optional[Path] = typer.Option(None, "--output", "-o", help="default: RUNS_DIR/analysis.nc")):
    """Reduce finished trajectories to P, y_ave, v_ave, U_d, y_rms, y_spread, G and Table 1; write analysis.nc."""
    from ..analysis.observables import table1_markdown
    from ..analysis.collect import analyze as run_analysis, case_label, write_analysis

    if not Path(runs_dir).is_dir():
        _fail(f"runs_dir: {runs_dir} is not a directory")
    try:
        ds, stats = run_analysis(runs_dir, effective_diameter)
        path = write_analysis(ds, output or Path(runs_dir) / "analysis.nc")
    except SegdropError as exc:
        _fail(str(exc))
    typer.echo(f"{stats.cases} case(s): {stats.reduced} trajectory(ies) reduced, {stats.cached} from cache -> {path}")
    typer.echo(f"{'case':<14} {'parameters':<34} {'n_seeds':>7} {'t_end':>6}  P at t_end per group (mean over seeds)")
    for case in ds["case"].values:
        final = ds["P_mean"].sel(case=case).dropna("time", how="all").isel(time=-1)
        groups = " ".join(f"{g}={float(v):.1f}%" for g, v in zip(ds["group"].values, final.values) if not np.isnan(v))
        typer.echo(f"{case:<14} {case_label(ds, case):<34} {int(ds['n_seeds'].sel(case=case)):>7} "
                   f"{float(ds['t_end'].sel(case=case)):>6g}  {groups}")
    table = table1_markdown(ds)
    if table:
        typer.echo("\nTable 1 (mean U_n* per bin):\n" + table)


@app.command()
def figures(runs_dir: Path = typer.Argument(..., help="a sweep folder holding analysis.nc, or with --thesis the runs root"),
            out: Optional[Path] = typer.Option(None, "--out", help="output folder (default: RUNS_DIR/figures; --thesis: figures)"),
            thesis: bool = typer.Option(False, "--thesis", help="the thesis figures 15-33 and table1.md from the five thesis sweeps")):
    """Figures from analysis.nc: a summary figure, or (--thesis) every figure of thesis Ch. 4."""
    from ..analysis.collect import open_analysis
    from ..analysis.figures import build_thesis_figures, summary_figure

    if thesis:
        if not Path(runs_dir).is_dir():
            _fail(f"runs_dir: {runs_dir} is not a directory")
        written, missing = build_thesis_figures(Path(runs_dir), out or Path("figures"))
        for path in written:
            typer.echo(f"figure -> {path}")
        for item in missing:
            typer.echo(f"missing: {item}", err=True)
        raise typer.Exit(EXIT_OK if not missing else EXIT_FAILED)
    source = Path(runs_dir) / "analysis.nc"
    if not source.is_file():
        _fail(f"runs_dir: {source} not found; run `segdrop analyze {runs_dir}` first")
    try:
        path = summary_figure(open_analysis(source), (out or Path(runs_dir) / "figures") / "summary.png")
    except OSError as exc:
        _fail(f"--out: cannot write figure ({exc.strerror or exc})")
    typer.echo(f"figure -> {path}")


from .bench import bench_app  # noqa: E402  (the `segdrop bench` sub-commands)

app.add_typer(bench_app, name="bench")


@app.command()
def export(run_file: Path = typer.Argument(..., help="a trajectory file seed-<k>.nc"),
           fmt: str = typer.Option("xyz", "--format", "-f", help="xyz (extended XYZ: OVITO, ASE) or vtu (ParaView; alias vtk)"),
           frames: str = typer.Option("all", "--frames", help="'all', 'start:stop[:step]' or comma-separated frame indices"),
           out: Optional[Path] = typer.Option(None, "--out", "-o", help="output folder (default: beside RUN_FILE, <stem>-<format>/)"),
           units: str = typer.Option("scaled", "--units", help="scaled (lengths / L, time t*) or physical (mm, mm/s, s: "
                                     "cases given as an experiment)")):
    """Write a trajectory's particles (size, density, kind, velocity, droplet membership) for ParaView or OVITO."""
    from ..analysis.export import FORMAT_ALIASES, export as write_export

    if not run_file.is_file():
        _fail(f"run_file: {run_file} does not exist")
    name = FORMAT_ALIASES.get(fmt, fmt)
    try:
        written = write_export(run_file, fmt, out or run_file.with_name(f"{run_file.stem}-{name}"), frames, units)
    except SegdropError as exc:
        _fail(str(exc))
    typer.echo(f"{len(written)} file(s) -> {written[0].parent}" + (f" (ParaView: open {written[-1].name})"
                                                                     if name == "vtu" else ""))


@app.command()
def movie(run_file: Path = typer.Argument(..., help="a trajectory file seed-<k>.nc"),
          out: Optional[Path] = typer.Option(None, "--out", "-o", help="droplet.mp4 or droplet.gif (default: <stem>.mp4 beside "
                                             "RUN_FILE); droplet.png: the selected frames side by side as one still"),
          fps: int = typer.Option(12, "--fps", min=1, max=120, help="frames per second"),
          frames: str = typer.Option("all", "--frames", help="'all', 'start:stop[:step]' or comma-separated frame indices"),
          width: float = typer.Option(3.0, "--width", min=0.1, max=1000.0, help="view width in L around the droplet")):
    """Render the droplet in its co-moving frame (side and top views) to an MP4 (or GIF without ffmpeg), or a PNG still."""
    from ..analysis.export import Snapshot, parse_frames
    from ..analysis.movie import droplet_movie, droplet_still
    from ..io.trajectory import read_trajectory

    if not run_file.is_file():
        _fail(f"run_file: {run_file} does not exist")
    target = out or run_file.with_suffix(".mp4")
    if target.suffix.lower() not in (".mp4", ".gif", ".png"):
        _fail(f"--out: must end in .mp4, .gif or .png, got {target.name!r}")
    try:
        snap = Snapshot(read_trajectory(run_file))
        indices = parse_frames(frames, len(snap.time))
    except (SegdropError, OSError, ValueError) as exc:
        _fail(str(exc))
    if target.suffix.lower() == ".png":
        if len(indices) > 8:
            _fail(f"--frames: a still shows at most 8 frames, got {len(indices)} (e.g. --frames 0,5,10)")
        typer.echo(f"still -> {droplet_still(snap, target, indices, width_L=width)}")
        return
    path, note = droplet_movie(snap, target, fps=fps, frames=indices, progress=sys.stderr.isatty(), width_L=width)
    if note:
        typer.echo(note, err=True)
    typer.echo(f"movie -> {path}")


@app.command()
def view(run_file: Path = typer.Argument(..., help="a trajectory file seed-<k>.nc"),
         out: Optional[Path] = typer.Option(None, "--out", "-o", help="the HTML page (default: <stem>.html beside RUN_FILE)"),
         frames: Optional[str] = typer.Option(None, "--frames", help="'all', 'start:stop[:step]' or comma-separated frame "
                                              "indices (default: at most 400, evenly spaced)"),
         colour: str = typer.Option("kind", "--colour", help="kind or density"),
         units: str = typer.Option("scaled", "--units", help="scaled (L, t*) or physical (mm, s: cases given as an experiment)"),
         width: float = typer.Option(3.0, "--width", min=0.1, max=1000.0, help="box shown, in L around the droplet")):
    """Write an interactive 3D view (time slider, particles sized and coloured, the droplet sphere) as one
    self-contained HTML page to open in any browser or share."""
    from ..analysis.view import write_html

    target = out or run_file.with_suffix(".html")
    if target.suffix.lower() not in (".html", ".htm"):
        _fail(f"--out: must end in .html, got {target.name!r}")
    try:
        path = write_html(run_file, target, frames=frames, colour=colour, units=units, width_L=width)
    except (SegdropError, OSError, ValueError) as exc:
        _fail(str(exc))
    typer.echo(f"view -> {path}")


@app.command()
def experiments(out: Path = typer.Option(Path("."), "--out", help="folder that receives docs/experiments.md and "
                                          "experiments/*.png"),
                runs_dir: Path = typer.Option(Path("runs") / "experiments", "--runs-dir", help="where the runs go"),
                seeds: Optional[int] = typer.Option(None, "--seeds", min=1, max=100, help="seeds per set and model "
                                                    "(default: the configs' 8)"),
                pignatel: bool = typer.Option(False, "--pignatel", help="Pignatel et al. (2011)'s two clouds instead "
                                              "→ docs/experiments-pignatel.md (the macro cloud, N0 = 16000, is long)"),
                skip_macro: bool = typer.Option(False, "--skip-macro", help="with --pignatel: the micro cloud only"),
                breakup: bool = typer.Option(False, "--breakup", help="the break-up ladder over Re_c instead "
                                             "(segdrop/studies/breakup.py) → docs/experiments-breakup.md"),
                vessel: bool = typer.Option(False, "--vessel", help="the three sets inside their 9 x 9 cm vessel "
                                            "beside their unbounded twins (segdrop/studies/laboratory_vessel.py) → "
                                            "docs/experiments-vessel.md")):
    """The thesis's experiments (Chapter 5) simulated with every model and compared with the measurements
    (segdrop/studies/laboratory.py: the rules) → docs/experiments.md and experiments/*.png."""
    from ..studies.laboratory_report import build, build_pignatel

    say = lambda line: typer.echo(line, err=True)  # noqa: E731
    try:
        if vessel:
            from ..studies.laboratory_vessel import build_vessel

            path = build_vessel(out, runs_dir, seeds, say=say)
        elif breakup:
            from ..studies.breakup import LADDER_SEEDS, build_breakup

            path = build_breakup(out, runs_dir, say=say, seeds=seeds or LADDER_SEEDS)
        elif pignatel:
            path = build_pignatel(out, runs_dir, say=say, macro=not skip_macro)
        else:
            path = build(out, runs_dir, seeds, say=say)
    except SegdropError as exc:
        _fail(str(exc))
    typer.echo(f"report -> {path}")


@app.command()
def validation(out: Path = typer.Option(Path("."), "--out", help="folder that receives docs/validation.md and validation/*.png"),
               smoke: bool = typer.Option(False, "--smoke", help="tiny sizes (seconds): what CI runs")):
    """Validate against physics that does not depend on the thesis; write docs/validation.md with plots."""
    from ..studies.validation import run_validation

    typer.echo(f"wrote {run_validation(out, smoke=smoke)}")


@app.command("validation-dense")
def validation_dense(out: Path = typer.Option(Path("."), "--out", help="folder that receives docs/validation-dense.md "
                                              "and validation/dense_evolution.png"),
                     runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="where the φ = 0.5 droplet's runs go"),
                     smoke: bool = typer.Option(False, "--smoke", help="tiny sizes (seconds): what CI runs")):
    """Dense droplets: the far-field model against Stokesian dynamics (fall speed against φ, cost, a φ = 0.5
    droplet to t* = 10); write docs/validation-dense.md."""
    from ..studies.validation_dense import run

    typer.echo(f"wrote {run(out, runs_dir, smoke=smoke, stream=sys.stderr)}")


@app.command("validation-walls")
def validation_walls(out: Path = typer.Option(Path("."), "--out", help="folder that receives docs/validation-walls.md "
                                              "and validation/walls_floor.png"),
                     smoke: bool = typer.Option(False, "--smoke", help="tiny sizes (seconds): what CI runs")):
    """Walls: the far-field model's self mobility against Brenner and Faxén, a far wall against the unbounded run,
    the thesis droplet landing on a floor from 2, 5 and 10 L, the cost of a wall; write docs/validation-walls.md."""
    from ..studies.validation_walls import run

    typer.echo(f"wrote {run(out, smoke=smoke, stream=sys.stderr)}")


@app.command()
def stress(full: bool = typer.Option(False, "--full", help="full sizes (N0 = 300) instead of the small CI sizes"),
           only: Optional[str] = typer.Option(None, "--only", help="comma-separated scene names"),
           out: Optional[Path] = typer.Option(None, "--out", help="also write stress.md to this folder"),
           chaos_run: bool = typer.Option(False, "--chaos", help="instead: the chaos benchmark — a sweep on a loopback "
                                          "Dask cluster whose workers are killed at random, then one write-heavy job SIGKILLed and resumed "
                                          "max(30, 3 x --kills) times (segdrop/studies/fault_injection.py)"),
           jobs: int = typer.Option(24, "--jobs", min=4, max=400, help="--chaos: jobs in the sweep"),
           kills: int = typer.Option(10, "--kills", min=0, max=1000, help="--chaos: workers to kill")):
    """Run the stress scenes and print the table; exit 1 if any scene fails. With --chaos, the chaos
    benchmark: exit 1 if a job is lost or an output differs from the undisturbed run."""
    if chaos_run:
        from ..studies.fault_injection import chaos, chaos_table, kill_and_resume, kill_table

        say = lambda line: typer.echo(line, err=True)  # noqa: E731
        result = chaos(jobs=jobs, kills=kills, progress=say)
        # one write-heavy job SIGKILLed 3x as often, a third of the kills at chosen crash points
        single = kill_and_resume(kills=max(30, 3 * kills), progress=say)
        table = (chaos_table(result) + "\n\nOne write-heavy job killed and resumed (`kill_and_resume`):\n\n"
                 + kill_table(single))
        typer.echo(table)
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            (out / "chaos.md").write_text(table + "\n")
        ok = result["jobs_lost"] == 0 and result["bitwise_equal"] and not result["failed"]
        ok = ok and single["frames_lost"] == 0 and single["restarts_from_zero"] == 0 and single["bitwise_equal"] \
            and not single["leftovers"]
        raise typer.Exit(EXIT_OK if ok else EXIT_FAILED)
    from ..studies.stress_scenes import SCENES, run_scene, stress_table

    names = {s.name for s in SCENES}
    wanted = None if only is None else [n.strip() for n in only.split(",") if n.strip()]
    if wanted and (unknown := sorted(set(wanted) - names)):
        _fail(f"--only: unknown scene(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
    results = [run_scene(s, full) for s in SCENES if wanted is None or s.name in wanted]
    table = stress_table(results)
    typer.echo(table)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "stress.md").write_text(table + "\n")
    raise typer.Exit(EXIT_OK if all(r.passed for r in results) else EXIT_FAILED)


def main():  # console-script entry point
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(EXIT_INTERRUPTED)
