"""`segdrop bench …`: the benchmark sub-commands of the Typer app (`cli`). They print numbers and
assert nothing; the work is in `bench` and `bench_tree`."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import SegdropError
from .exits import fail as _fail

bench_app = typer.Typer(help="Benchmarks: they print numbers and assert nothing.", no_args_is_help=True)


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
    from ..studies.benchmarks import bench_kernel, kernel_table, records_json

    records = bench_kernel(tuple(_int_list(sizes, "--sizes")), tuple(_int_list(threads, "--threads")))
    text = records_json(records) if json_out else kernel_table(records)
    typer.echo(text)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "kernel.md").write_text(kernel_table(records) + "\n")


@bench_app.command("stokesian")
def bench_stokesian_cmd(n0: int = typer.Option(156, "--n0", min=2, max=20000, help="particles (the dense solver "
                                                 "needs three (6 N0)² matrices: at most 2000 with it)"),
                        phi: float = typer.Option(0.5, "--phi", min=1e-3, max=0.64, help="volume fraction"),
                        evaluations: int = typer.Option(40, "--evaluations", min=1, max=10000, help="solves timed"),
                        solver: str = typer.Option("dense", "--solver", help="dense or iterative "
                                                   "(numerics.stokesian_solver)")):
    """The parts of one Stokesian-dynamics solve (dense: RPY mobility, LAPACK, pair corrections; iterative:
    pair corrections, preconditioner, GMRES), ms each."""
    from ..studies.benchmarks import bench_stokesian, stokesian_table

    if solver not in ("dense", "iterative"):
        raise typer.BadParameter("--solver: dense or iterative")
    if solver == "dense" and n0 > 2000:
        raise typer.BadParameter("--n0: at most 2000 with --solver dense (three (6 N0)² matrices)")
    typer.echo(stokesian_table(bench_stokesian(n0, phi, evaluations, solver=solver)))


@bench_app.command("slip-spectrum")
def bench_slip_spectrum_cmd(config: Path = typer.Argument(..., help="a sweep file: its first case's placed cloud"),
                            seed: int = typer.Option(0, "--seed", min=0, help="placement seed")):
    """The spectrum of the inertial slip system's linearisation (I + K J) per far-field model: why the
    fixed point or GMRES converge or stall at a dense cloud (segdrop/studies/slip_spectrum.py)."""
    from ..inputs.shipped import configs_dir
    from ..studies.slip_spectrum import slip_spectrum, spectrum_table

    if not config.is_file():
        _fail(f"config: {config} does not exist")
    try:
        rows = slip_spectrum(config, seed)
    except SegdropError as exc:
        _fail(str(exc))
    shown = config.resolve().relative_to(configs_dir().resolve().parent) if config.resolve().is_relative_to(
        configs_dir().resolve().parent) else config
    typer.echo(spectrum_table(rows, str(shown)))


@bench_app.command("asm")
def bench_asm_cmd(kernel: str = typer.Option("stokes", help="stokes, oseen or particle"),
                  exp_range: str = typer.Option("full", "--range", help="the exponential's range: short, medium, full"),
                  precision: str = typer.Option("float64", help="float64 or float32 (numerics.precision: mixed)")):
    """What LLVM emits for a pair loop (instructions per pair) and the divider's cycles per 1/sqrt.
    Another x86 target: set NUMBA_CPU_NAME (and NUMBA_CPU_FEATURES); the loop is compiled, not run."""
    import json
    import os

    from ..studies.benchmark_asm import FIELDS, RANGES, divider_cycles, inner_loop_mix

    if kernel not in FIELDS:
        _fail(f"--kernel: one of {', '.join(FIELDS)}, got {kernel!r}")
    if exp_range not in RANGES:
        _fail(f"--range: one of {', '.join(RANGES)}, got {exp_range!r}")
    if precision not in ("float64", "float32"):
        _fail(f"--precision: float64 or float32, got {precision!r}")
    result = {"target": os.environ.get("NUMBA_CPU_NAME", "host"), **inner_loop_mix(kernel, exp_range, precision)}
    if "NUMBA_CPU_NAME" not in os.environ:
        result["divider_cycles_per_inverse_sqrt"] = round(divider_cycles(), 2)
    typer.echo(json.dumps(result, indent=1))


@bench_app.command("accuracy")
def bench_accuracy_cmd(seeds: int = typer.Option(5, min=2, max=100, help="seeds per setting"),
                       t_end: float = typer.Option(10.0, "--t-end", min=0.1, max=100.0, help="end time t*"),
                       quick: bool = typer.Option(False, "--quick", help="only the first three settings"),
                       n0: int = typer.Option(300, "--n0", min=2, max=20000, help="particles (300: the thesis case)"),
                       out: Path = typer.Option(Path("bench"), "--out", help="folder for accuracy.md/.json and pareto.png")):
    """Run time against error for the thesis case: reference vs a ladder of cheaper settings."""
    import json

    from ..studies.benchmarks import accuracy_table, bench_accuracy
    from ..analysis.figures import pareto_plot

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

    from ..studies.benchmarks import bench_contacts, contacts_table

    result = bench_contacts(seeds=seeds, t_end=t_end, n0_list=tuple(_int_list(sizes, "--sizes")))
    table = contacts_table(result)
    typer.echo(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "contacts.md").write_text(table + "\n")
    (out / "contacts.json").write_text(json.dumps(result, indent=1))


@bench_app.command("integrators")
def bench_integrators_cmd(n0: int = typer.Option(3000, "--n0", min=10, max=100000, help="particles (ε = 12/N0)"),
                          t_end: float = typer.Option(1.0, "--t-end", min=0.01, max=100.0, help="end time t*"),
                          seeds: int = typer.Option(2, min=1, max=20, help="seeds per setting"),
                          dt: float = typer.Option(0.005, "--dt", min=1e-5, max=0.1, help="the default step (rows at dt, dt/2, 2 dt)")):
    """The contact-free integrators (rk4, heun, ab2, ab3; `bench.INTEGRATOR_SETTINGS`) against rk4 at dt/4 on
    the 10^5 droplet's family at N0."""
    from ..studies.benchmarks import bench_integrators, integrators_table

    typer.echo(integrators_table(bench_integrators(n0=n0, t_end=t_end, seeds=seeds, dt=dt)))


@bench_app.command("multirate")
def bench_multirate_cmd(n0: int = typer.Option(3000, "--n0", min=10, max=100000, help="particles (ε = 12/N0)"),
                        t_end: float = typer.Option(0.4, "--t-end", min=0.05, max=10.0, help="end time t*"),
                        dt: float = typer.Option(0.005, "--dt", min=1e-5, max=0.1, help="the step (rk4)"),
                        frame: bool = typer.Option(False, "--frame", help="instead: is the far part slow in the "
                                                   "droplet's frame (sources held, targets moved)?")):
    """The multi-rate far field's extrapolation error, open loop, against the near cut-off, the extrapolation
    order and the interval (`studies.benchmark_multirate`); ``--frame``: the same trajectory's far part predicted
    in the droplet's frame, the bound on any spatial carrying of it (`bench_droplet_frame`)."""
    from ..studies.benchmark_multirate import bench_droplet_frame, bench_multirate, droplet_frame_table, multirate_table

    if frame:
        typer.echo(droplet_frame_table(bench_droplet_frame(n0=n0, t_end=t_end, dt=dt)))
    else:
        typer.echo(multirate_table(bench_multirate(n0=n0, t_end=t_end, dt=dt)))


@bench_app.command("wall-clock")
def bench_wall_clock_cmd(fraction: float = typer.Option(0.1, "--fraction", min=0.01, max=1.0,
                                                        help="of each set's filmed duration"),
                         sets: str = typer.Option("1,2,3", help="comma-separated thesis experiment sets"),
                         models: str = typer.Option("far,sd", help="far (slip Oseenlets), sd (Stokesian dynamics)"),
                         tols: str = typer.Option("", help="comma-separated wall_tol values, one clock run each "
                                                  "(default: the schema's)")):
    """The walls' clock (numerics.wall_every) on the thesis sets in their vessel: wall time against unbounded and
    against the walls solved every evaluation, its position error beside the time step's own
    (`studies.benchmark_walls`)."""
    from ..studies.benchmark_walls import WALL_CLOCK_MODELS, bench_wall_clock, wall_clock_table

    chosen = _int_list(sets, "sets")
    if any(k not in (1, 2, 3) for k in chosen):
        _fail(f"sets: the thesis has sets 1, 2 and 3, got {sets!r}")
    names = {"far": WALL_CLOCK_MODELS[0], "sd": WALL_CLOCK_MODELS[1]}
    picked = [m.strip() for m in models.split(",") if m.strip()]
    if not picked or any(m not in names for m in picked):
        _fail(f"models: comma-separated far and/or sd, got {models!r}")
    try:
        tol_values = tuple(float(v) for v in tols.split(",") if v.strip()) or (None,)
    except ValueError:
        _fail(f"tols: expected comma-separated numbers, got {tols!r}")
    if any(t is not None and not 0 < t < 1 for t in tol_values):
        _fail(f"tols: each wall_tol must lie in (0, 1), got {tols!r}")
    rows = bench_wall_clock(fraction, tuple(f"faletra_set{k}" for k in chosen), tuple(names[m] for m in picked),
                            tol_values, say=lambda text: typer.echo(text, err=True))
    typer.echo(wall_clock_table(rows))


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

    from ..studies.benchmarks import end_to_end_rate
    from ..io.provenance import machine_description
    from ..inputs.dimensionless import resolving_dt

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


@bench_app.command("convection")
def bench_convection_cmd(n0: int = typer.Option(300, "--n0", min=2, max=100000, help="particles"),
                         t_end: float = typer.Option(10.0, "--t-end", min=1e-6, max=100.0, help="end time t*"),
                         dynamics: str = typer.Option("auto", "--dynamics", help="auto, overdamped or inertial"),
                         convection_tol: Optional[float] = typer.Option(None, "--convection-tol", min=1e-12, max=0.5,
                                                                        help="numerics.convection_tol (default: its rule)")):
    """Slip against particle convection on one droplet (thesis parameters β = 0.5, Re_d = 10, seed 0, whole
    simulate calls, after a warm-up): wall, pair-sum time, pair sums per step, and the particle/slip ratio."""
    import json
    import time

    from ..run.runner import simulate
    from ..io.provenance import machine_description
    from ..inputs.schema import Case, Numerics

    if dynamics not in ("auto", "overdamped", "inertial"):
        raise typer.BadParameter("--dynamics: auto, overdamped or inertial")
    numerics = Numerics(t_end=t_end, output_every=t_end, convection_tol=convection_tol)
    result = {"n0": n0, "t_end": t_end, "machine": machine_description()}
    for convection in ("slip", "particle"):
        case = Case(N0=n0, beta=0.5, Re_d=10.0, dynamics=dynamics, oseen_velocity=convection)
        simulate(case, 0, Numerics(t_end=min(t_end, 0.01), output_every=min(t_end, 0.01)))  # load the kernels
        started = time.perf_counter()
        ds = simulate(case, 0, numerics)
        steps = max(int(ds["steps"][-1]), 1)
        result[convection] = {"wall_s": round(time.perf_counter() - started, 3),
                              "pair_sum_s": round(float(ds.attrs["pair_sum_time"]), 3),
                              "pair_sums_per_step": round(float(ds["kernel_evaluations"][-1]) / steps, 3),
                              "dynamics": ds.attrs["dynamics"]}
    result["particle_over_slip"] = round(result["particle"]["wall_s"] / result["slip"]["wall_s"], 3)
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

    from ..io.provenance import machine_description
    from ..studies.benchmark_tree import bench_tree, tree_fit, tree_table
    from ..analysis.figures import tree_plots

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

    from ..studies.benchmark_tree import bench_tree_ensemble

    result = bench_tree_ensemble(n0, seeds, t_end, tree_tol, progress=lambda line: typer.echo(line, err=True))
    out.mkdir(parents=True, exist_ok=True)
    (out / "tree_ensemble.json").write_text(json.dumps(result, indent=1))
    typer.echo(json.dumps(result, indent=1))


@bench_app.command("scaling")
def bench_scaling_cmd(sizes: str = typer.Option("300,1000,3000,10000,20000", help="comma-separated N"),
                      out: Path = typer.Option(Path("bench"), "--out", help="folder for scaling.md and scaling.png")):
    """Seconds per kernel evaluation and per unit t* against N, with the fitted log-log slope."""
    from ..studies.benchmarks import bench_scaling, scaling_table
    from ..analysis.figures import scaling_plot

    result = bench_scaling(tuple(_int_list(sizes, "--sizes")))
    table = scaling_table(result)
    typer.echo(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scaling.md").write_text(table + "\n")
    scaling_plot(result, out / "scaling.png")


