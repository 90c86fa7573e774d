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

from .cases import canonical_json, expand, load_sweep
from .config import one_line
from .errors import ConfigError, JobLocked, SegdropError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

app = typer.Typer(add_completion=False, pretty_exceptions_show_locals=False, no_args_is_help=True,
                  rich_markup_mode=None, context_settings={"help_option_names": ["-h", "--help"]},
                  help="segdrop: Oseen-dynamics simulations of falling suspension droplets.")


def _version(value: bool):
    if value:
        from . import __version__

        typer.echo(f"segdrop {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", "-V", callback=_version, is_eager=True,
                                       help="print the version and exit")):
    """segdrop: Oseen-dynamics simulations of falling suspension droplets."""


def _fail(message: str, code: int = EXIT_BAD_INPUT):
    typer.echo(f"error: {one_line(message)}", err=True)
    raise typer.Exit(code)


@app.command()
def validate(file: Path = typer.Argument(..., help="sweep YAML file")):
    """Check a sweep file; print the number of cases and jobs."""
    try:
        sweep = load_sweep(file)
        cases = expand(sweep)
    except SegdropError as exc:
        _fail(str(exc))
    typer.echo(f"{file}: ok — sweep {sweep.name!r}: {len(cases)} case(s) x {len(sweep.seed_list)} seed(s) = "
               f"{len(cases) * len(sweep.seed_list)} job(s)")


@app.command()
def plan(file: Path = typer.Argument(..., help="sweep YAML file"),
         runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="runs directory"),
         estimate: bool = typer.Option(True, "--estimate/--no-estimate",
                                       help="estimate each job's wall time (a quick kernel calibration)")):
    """List every case x seed with its id, state, estimated cost and parameters; say whether `run` needs --force."""
    from .estimate import human, job_seconds
    from .runner import JOB_STATES, job_states, sweep_change

    try:
        sweep = load_sweep(file)
        states = job_states(sweep, runs_dir)
        change = sweep_change(sweep, runs_dir)
    except SegdropError as exc:
        _fail(str(exc))
    costs = {}
    typer.echo(f"{'job':<24} {'state':<18} {'est. wall':>10}  parameters")
    for state in states:
        if estimate and state.job.case.case_id not in costs:
            costs[state.job.case.case_id] = job_seconds(state.job.case)
        cost = human(costs[state.job.case.case_id]) if estimate else "-"
        typer.echo(f"{state.job.key:<24} {state.label:<18} {cost:>10}  {state.job.case.label}")
    counts = {s: sum(1 for x in states if x.status == s) for s in JOB_STATES}
    typer.echo(" ".join(f"{k}={v}" for k, v in counts.items()))
    if estimate:
        left = sum(costs[s.job.case.case_id] for s in states if s.status not in ("done", "running"))
        typer.echo(f"estimated wall for the jobs left: {human(left)} on one process "
                   "(from a kernel calibration on this machine; `run` spreads jobs over the cores)")
    if change is not None:
        typer.echo(f"note: `segdrop run` will refuse this sweep without --force: its runs folder holds a different "
                   f"definition ({change})")


@app.command()
def run(file: Path = typer.Argument(..., help="sweep YAML file"),
        runs_dir: Path = typer.Option(Path("runs"), "--runs-dir", help="runs directory"),
        jobs_n: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, metavar="N", help="parallel jobs (default: cores)"),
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
    from .runner import run_sweep, sweep_dir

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
    from .cases import jobs as sweep_jobs
    from .runner import execute_job, job_path, write_sweep_records
    from .store import config_hash, finished_hash
    from .warmup import prepare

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
    from .cases import jobs as sweep_jobs
    from .cluster import slurm_script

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
    from .runner import JOB_STATES, job_status, read_sweep_record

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
            digest = hashlib.sha256(canonical_json(resolved).encode()).hexdigest()
            for seed in record["seeds"]:
                state, error = job_status(folder / case_id / f"seed-{seed}.nc", digest)
                counts[state] += 1
                if state == "failed":
                    any_failed = True
                    typer.echo(f"  failed {case_id}/seed-{seed}: {error}")
                elif state == "running":
                    typer.echo(f"  running {case_id}/seed-{seed} ({error})")
        typer.echo(f"{folder.name}: " + " ".join(f"{k}={v}" for k, v in counts.items()))
    raise typer.Exit(EXIT_FAILED if any_failed else EXIT_OK)


@app.command()
def analyze(runs_dir: Path = typer.Argument(..., help="a sweep folder (or a runs directory of them)"),
            effective_diameter: float = typer.Option(1.25, "--effective-diameter", min=0.01, max=100.0,
                                                     help="droplet diameter for P and the mean-shift centre, units of L"),
            output: Optional[Path] = typer.Option(None, "--output", "-o", help="default: RUNS_DIR/analysis.nc")):
    """Reduce finished trajectories to P, y_ave, v_ave, U_d, y_rms, y_spread, G and Table 1; write analysis.nc."""
    from .analysis import table1_markdown
    from .analyze_runs import analyze as run_analysis, case_label, write_analysis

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
    from .analyze_runs import open_analysis
    from .figures import build_thesis_figures, summary_figure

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


bench_app = typer.Typer(help="Benchmarks: they print numbers and assert nothing.", no_args_is_help=True)
app.add_typer(bench_app, name="bench")


def _int_list(text: str, name: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        _fail(f"{name}: expected comma-separated integers, got {text!r}")
    if not values or any(v < 1 for v in values):
        _fail(f"{name}: values must be >= 1, got {text!r}")
    return values


@bench_app.command("kernel")
def bench_kernel_cmd(sizes: str = typer.Option("300,3000,10000", help="comma-separated N"),
                     threads: str = typer.Option("1,2", help="comma-separated thread counts"),
                     json_out: bool = typer.Option(False, "--json", help="print JSON records instead of a table"),
                     out: Optional[Path] = typer.Option(None, "--out", help="also write the table to this folder")):
    """Pair interactions per second (Oseen, Stokes) vs NumPy and the CPU's arithmetic limit."""
    from .bench import bench_kernel, kernel_table, records_json

    records = bench_kernel(tuple(_int_list(sizes, "--sizes")), tuple(_int_list(threads, "--threads")))
    text = records_json(records) if json_out else kernel_table(records)
    typer.echo(text)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "kernel.md").write_text(kernel_table(records) + "\n")


@bench_app.command("accuracy")
def bench_accuracy_cmd(seeds: int = typer.Option(5, min=2, max=100, help="seeds per setting"),
                       t_end: float = typer.Option(10.0, "--t-end", min=0.1, max=100.0, help="end time t*"),
                       quick: bool = typer.Option(False, "--quick", help="only the first three settings"),
                       n0: int = typer.Option(300, "--n0", min=2, max=20000, help="particles (300: the thesis case)"),
                       out: Path = typer.Option(Path("bench"), "--out", help="folder for accuracy.md/.json and pareto.png")):
    """Run time against error for the thesis case: reference vs a ladder of cheaper settings."""
    import json

    from .bench import accuracy_table, bench_accuracy
    from .figures import pareto_plot

    result = bench_accuracy(seeds=seeds, t_end=t_end, short=min(0.5, t_end), quick=quick, n0=n0)
    table = accuracy_table(result)
    typer.echo(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "accuracy.md").write_text(table + "\n")
    (out / "accuracy.json").write_text(json.dumps(result, indent=1))
    pareto_plot(result, out / "pareto.png")


@bench_app.command("contacts")
def bench_contacts_cmd(seeds: int = typer.Option(5, min=2, max=100, help="seeds per setting"),
                       t_end: float = typer.Option(10.0, "--t-end", min=0.05, max=100.0, help="end time t*"),
                       sizes: str = typer.Option("300,1000", help="comma-separated N0 (explicit settings at N0 = 300 only)"),
                       out: Path = typer.Option(Path("bench"), "--out", help="folder for contacts.md/.json")):
    """Contact integrators: wall time against the pair sums, overlaps, statistics against a fine reference."""
    import json

    from .bench import bench_contacts, contacts_table

    result = bench_contacts(seeds=seeds, t_end=t_end, n0_list=tuple(_int_list(sizes, "--sizes")))
    table = contacts_table(result)
    typer.echo(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "contacts.md").write_text(table + "\n")
    (out / "contacts.json").write_text(json.dumps(result, indent=1))


@bench_app.command("large")
def bench_large_cmd(n0: int = typer.Option(10000, "--n0", min=2, max=100000, help="particles"),
                    eps: float = typer.Option(0.02, "--eps", min=1e-4, max=0.2, help="ε = d̄/L"),
                    t_end: float = typer.Option(1.0, "--t-end", min=1e-6, max=100.0, help="end time t*"),
                    dt: Optional[float] = typer.Option(None, "--dt", min=1e-7, max=1.0,
                                                       help="fluid step (default: 0.005 × 14.4/U_d,HR, the thesis case's "
                                                            "resolution of L/U_d, at most 0.005)"),
                    contact_steps: str = typer.Option("heun", "--contact-steps",
                                                      help="numerics.contact_steps: heun or ab2"),
                    precision: str = typer.Option("double", "--precision", help="numerics.precision: double or mixed"),
                    elasticity: Optional[float] = typer.Option(None, "--elasticity", min=1.0, max=1e12,
                                                               help="contact.elasticity (default: the case default)")):
    """One large droplet (thesis parameters, contacts on) end to end: wall, pair sums, overlaps."""
    import json

    from .bench import end_to_end_rate, machine_description
    from .params import resolving_dt

    dt = dt or resolving_dt(n0, eps)
    steps = max(1, round(t_end / dt))
    if contact_steps not in ("heun", "ab2"):
        raise typer.BadParameter("--contact-steps: heun or ab2")
    if precision not in ("double", "mixed"):
        raise typer.BadParameter("--precision: double or mixed")
    result = end_to_end_rate(n0, steps, eps, progress=True, dt=dt, contact_steps=contact_steps, precision=precision,
                             elasticity=elasticity)
    result.update(n0=n0, t_end=steps * dt, dt=dt, machine=machine_description())
    typer.echo(json.dumps(result, indent=1))


@bench_app.command("tree")
def bench_tree_cmd(sizes: str = typer.Option("10000,30000,100000", help="comma-separated N"),
                   tols: str = typer.Option("1e-3,1e-4,1e-5,1e-6", help="comma-separated tree_tol values"),
                   fields: str = typer.Option("oseen", "--fields", help="comma-separated: oseen, stokes, oseen_particle"),
                   clouds: str = typer.Option("compact", help="comma-separated: compact, tail (10% of the particles "
                                              "strung out to 1000 diameters)"),
                   sigmas: str = typer.Option("0", help="comma-separated lognormal size spreads σ"),
                   eps: float = typer.Option(0.005, min=1e-5, max=0.2, help="ε = d̄/L of the random cloud"),
                   targets: int = typer.Option(2000, min=10, help="random particles at which the error is measured"),
                   direct_max: int = typer.Option(30000, "--direct-max", min=1,
                                                  help="largest N whose direct sum is timed (above: extrapolated)"),
                   as_json: bool = typer.Option(False, "--json", help="print one JSON record per measurement"),
                   out: Path = typer.Option(Path("bench"), "--out", help="folder for tree.md, tree.json and figures")):
    """Treecode against the direct sum: seconds, error and speed-up per N and tree_tol; Pareto and scaling plots."""
    import json

    from .bench import machine_description
    from .bench_tree import bench_tree, tree_fit, tree_table
    from .figures import tree_plots

    try:
        tol_values = [float(v) for v in tols.split(",") if v.strip()]
        sigma_values = [float(v) for v in sigmas.split(",") if v.strip()]
    except ValueError:
        _fail(f"--tols/--sigmas: expected comma-separated numbers, got {tols!r} / {sigmas!r}")
    if not tol_values or any(not 1e-12 <= t <= 1e-2 for t in tol_values):
        _fail(f"--tols: values must lie in [1e-12, 1e-2], got {tols!r}")
    if any(not 0 <= s_ <= 2 for s_ in sigma_values):
        _fail(f"--sigmas: values must lie in [0, 2], got {sigmas!r}")
    field_list = [f.strip() for f in fields.split(",") if f.strip()]
    cloud_list = [c.strip() for c in clouds.split(",") if c.strip()]
    for name in field_list:
        if name not in ("oseen", "stokes", "oseen_particle"):
            _fail(f"--fields: unknown field {name!r} (oseen, stokes, oseen_particle)")
    for name in cloud_list:
        if name not in ("compact", "tail"):
            _fail(f"--clouds: unknown cloud {name!r} (compact, tail)")

    def report(record):
        if as_json:
            typer.echo(json.dumps({k: record[k] for k in ("kernel", "n", "tree_tol", "seconds", "direct_seconds",
                                                          "rms_rel_err", "cloud", "sigma", "direct_measured")}))
        else:
            typer.echo(f"{record['kernel']} {record['cloud']} σ={record['sigma']:g} N={record['n']} "
                       f"tol={record['tree_tol']:g}: {record['seconds']:.3g} s (direct {record['direct_seconds']:.3g} s), "
                       f"error {record['rms_rel_err']:.2e}", err=True)

    records = bench_tree(tuple(_int_list(sizes, "--sizes")), tuple(tol_values), tuple(field_list), tuple(cloud_list),
                         tuple(sigma_values), targets, direct_max, eps, progress=report)
    out.mkdir(parents=True, exist_ok=True)
    table = tree_table(records)
    (out / "tree.md").write_text(f"Machine: {machine_description()}\n\n{table}\n")
    (out / "tree.json").write_text(json.dumps({"machine": machine_description(), "records": records,
                                               **tree_fit(records)}, indent=1))
    tree_plots(records, out)
    if not as_json:
        typer.echo(table)


@bench_app.command("tree-ensemble")
def bench_tree_ensemble_cmd(n0: int = typer.Option(3000, "--n0", min=10, max=100000, help="particles"),
                            seeds: int = typer.Option(4, min=2, max=100, help="seeds per method"),
                            t_end: float = typer.Option(0.5, "--t-end", min=1e-3, max=100.0, help="end time t*"),
                            tree_tol: float = typer.Option(1e-5, "--tree-tol", min=1e-12, max=1e-2, help="treecode tolerance"),
                            out: Path = typer.Option(Path("bench"), "--out", help="folder for tree_ensemble.json")):
    """Ensemble statistics of a droplet with the treecode against the direct sum, and its bitwise reproducibility."""
    import json

    from .bench_tree import bench_tree_ensemble

    result = bench_tree_ensemble(n0, seeds, t_end, tree_tol, progress=lambda line: typer.echo(line, err=True))
    out.mkdir(parents=True, exist_ok=True)
    (out / "tree_ensemble.json").write_text(json.dumps(result, indent=1))
    typer.echo(json.dumps(result, indent=1))


@bench_app.command("scaling")
def bench_scaling_cmd(sizes: str = typer.Option("300,1000,3000,10000,20000", help="comma-separated N"),
                      out: Path = typer.Option(Path("bench"), "--out", help="folder for scaling.md and scaling.png")):
    """Seconds per kernel evaluation and per unit t* against N, with the fitted log-log slope."""
    from .bench import bench_scaling, scaling_table
    from .figures import scaling_plot

    result = bench_scaling(tuple(_int_list(sizes, "--sizes")))
    table = scaling_table(result)
    typer.echo(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scaling.md").write_text(table + "\n")
    scaling_plot(result, out / "scaling.png")


@app.command()
def export(run_file: Path = typer.Argument(..., help="a trajectory file seed-<k>.nc"),
           fmt: str = typer.Option("xyz", "--format", "-f", help="xyz (extended XYZ: OVITO, ASE) or vtu (ParaView; alias vtk)"),
           frames: str = typer.Option("all", "--frames", help="'all', 'start:stop[:step]' or comma-separated frame indices"),
           out: Optional[Path] = typer.Option(None, "--out", "-o", help="output folder (default: beside RUN_FILE, <stem>-<format>/)")):
    """Write a trajectory's particles (size, density, kind, velocity, droplet membership) for ParaView or OVITO."""
    from .export import FORMAT_ALIASES, export as write_export

    if not run_file.is_file():
        _fail(f"run_file: {run_file} does not exist")
    name = FORMAT_ALIASES.get(fmt, fmt)
    try:
        written = write_export(run_file, fmt, out or run_file.with_name(f"{run_file.stem}-{name}"), frames)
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
    from .export import Snapshot, parse_frames
    from .movie import droplet_movie, droplet_still
    from .store import read_trajectory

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
def validation(out: Path = typer.Option(Path("."), "--out", help="folder that receives docs/validation.md and validation/*.png"),
               smoke: bool = typer.Option(False, "--smoke", help="tiny sizes (seconds): what CI runs")):
    """Validate against physics that does not depend on the thesis; write docs/validation.md with plots."""
    from .validation import run_validation

    typer.echo(f"wrote {run_validation(out, smoke=smoke)}")


@app.command()
def stress(full: bool = typer.Option(False, "--full", help="full sizes (N0 = 300) instead of the small CI sizes"),
           only: Optional[str] = typer.Option(None, "--only", help="comma-separated scene names"),
           out: Optional[Path] = typer.Option(None, "--out", help="also write stress.md to this folder")):
    """Run the stress scenes and print the table; exit 1 if any scene fails."""
    from .stress import SCENES, run_scene, stress_table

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
