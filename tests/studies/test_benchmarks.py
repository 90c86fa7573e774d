"""Each bench command runs on a tiny size and prints numbers (no timing assertions)."""
import json

from typer.testing import CliRunner

from segdrop.studies.benchmarks import numpy_pair_sum
from segdrop.cli.app import app

runner = CliRunner()


def test_bench_kernel_json_records():
    result = runner.invoke(app, ["bench", "kernel", "--sizes", "40", "--threads", "1", "--json"])
    assert result.exit_code == 0, result.output
    records = json.loads(result.stdout)
    assert {r["kernel"] for r in records} == {"oseen", "oseen-compact", "stokes", "particle"}
    assert {r["impl"] for r in records} >= {"segdrop", "numpy"}
    for r in records:
        assert r["pairs_per_s"] > 0 and set(r) == {"kernel", "impl", "n", "threads", "pairs_per_s", "rel_err",
                                                   "fraction_of_limit", "vs_pystokes"}
        assert 0 < r["fraction_of_limit"] < 1  # a measured rate above the arithmetic limit would be a wrong limit
        if r["impl"] == "segdrop":
            assert r["rel_err"] < 1e-12


def test_bench_accuracy_and_scaling_tiny(tmp_path):
    result = runner.invoke(app, ["bench", "accuracy", "--seeds", "2", "--t-end", "0.2", "--quick", "--n0", "20",
                                 "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "rk4 dt=0.005 (default)" in result.stdout
    assert (tmp_path / "accuracy.md").is_file() and (tmp_path / "pareto.png").is_file()
    result = runner.invoke(app, ["bench", "scaling", "--sizes", "30,60", "--out", str(tmp_path)])
    assert result.exit_code == 0 and "fitted log-log slope" in result.stdout
    assert (tmp_path / "scaling.png").is_file()


def test_bench_bad_sizes():
    result = runner.invoke(app, ["bench", "kernel", "--sizes", "a,b"])
    assert result.exit_code == 2 and "--sizes" in result.stderr


def test_numpy_implementation_equals_reference(rng):
    from segdrop.kernels import reference

    x = rng.uniform(-0.5, 0.5, (50, 3))
    a = rng.uniform(0.01, 0.03, 50)
    s = rng.normal(size=(50, 3))
    for oseen in (True, False):
        ref = reference.induced_velocity(x, a, s, 0.8, oseen)
        assert abs(numpy_pair_sum(x, a, s, 0.8, oseen, block=16) - ref).max() < 1e-12 * abs(ref).max()


def test_bench_tree_json_records_and_files(tmp_path):
    result = runner.invoke(app, ["bench", "tree", "--sizes", "1500,3000", "--tols", "1e-3,1e-5", "--fields",
                                 "oseen,stokes", "--clouds", "compact,tail", "--targets", "200", "--json",
                                 "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    records = [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]
    assert len(records) == 2 * 2 * 2 * 2
    for r in records:
        assert set(r) >= {"kernel", "n", "tree_tol", "seconds", "direct_seconds", "rms_rel_err"}
        assert r["seconds"] > 0 and r["direct_seconds"] > 0 and r["rms_rel_err"] <= r["tree_tol"]
    for name in ("tree.md", "tree.json", "tree_pareto.png", "tree_scaling.png"):
        assert (tmp_path / name).is_file()
    bad = runner.invoke(app, ["bench", "tree", "--tols", "0.5"])
    assert bad.exit_code == 2 and "--tols" in bad.stderr


def test_bench_tree_ensemble_tiny(tmp_path):
    result = runner.invoke(app, ["bench", "tree-ensemble", "--n0", "40", "--seeds", "2", "--t-end", "0.02",
                                 "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "tree_ensemble.json").read_text())
    assert summary["bitwise_run_to_run"] and summary["bitwise_1_thread_vs_all"]
    assert summary["noise_floor_rms"] == 1.0 and set(summary["tree_vs_direct_over_spread"]) >= {"P", "y_rms", "G_light"}


def test_bench_convection_prints_both_models():
    import json
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "segdrop", "bench", "convection", "--n0", "20", "--t-end", "0.02",
                           "--dynamics", "overdamped"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    for model in ("slip", "particle"):
        assert record[model]["dynamics"] == "overdamped" and record[model]["pair_sums_per_step"] >= 1
    # the particle model converges a fixed point per evaluation: never fewer pair sums than the slip model
    assert record["particle"]["pair_sums_per_step"] >= record["slip"]["pair_sums_per_step"]
    assert record["particle_over_slip"] > 0


def test_bench_stokesian_parts_add_up():
    result = runner.invoke(app, ["bench", "stokesian", "--n0", "20", "--phi", "0.4", "--evaluations", "2"])
    assert result.exit_code == 0, result.output
    assert "LAPACK dpotrf of R" in result.stdout and "pair corrections" in result.stdout
    from segdrop.studies.benchmarks import bench_stokesian

    timed = bench_stokesian(20, 0.4, 2)
    assert timed["pairs"] > 0
    # the parts are disjoint pieces of the solve: together no more than the whole, and most of it
    assert 0.5 * timed["ms_per_evaluation"] < sum(timed["parts_ms"].values()) <= timed["ms_per_evaluation"]


def test_bench_asm_reads_the_vectorised_pair_loop():
    result = runner.invoke(app, ["bench", "asm", "--kernel", "stokes"])
    assert result.exit_code == 0, result.output
    mix = json.loads(result.stdout)
    # the Stokes pair: one square root and one division per pair, in vector instructions of ≥ 128 bits
    assert mix["vector_bits"] >= 128 and mix["pairs_per_iteration"] >= 4
    assert mix["sqrt"] * (mix["vector_bits"] // 64) == mix["pairs_per_iteration"]
    assert mix["mul_fma"] > 0 and mix["divider_cycles_per_inverse_sqrt"] > 0
    bad = runner.invoke(app, ["bench", "asm", "--kernel", "lattice"])
    assert bad.exit_code == 2 and "--kernel" in bad.stderr


def test_bench_multirate_open_loop_error_falls_with_the_extrapolation_order():
    """`segdrop bench multirate`'s replay: on a smooth contact-free trajectory a cubic extrapolation of the far part
    errs less than a linear one over the same interval, and a longer interval errs more; every error is finite and
    positive (the far part does change between refreshes)."""
    from segdrop.studies.benchmark_multirate import bench_multirate, multirate_table

    result = bench_multirate(n0=80, t_end=0.12, near=(3.0,), orders=(1, 3), every=(2, 4))
    error = {(r["order"], r["every"]): r["mean_error"] for r in result["rows"]}
    assert all(0 < e < 1 for e in error.values())
    assert error[3, 2] < error[1, 2] and error[1, 2] < error[1, 4]
    assert "| 3 | 3 | 4 |" in multirate_table(result)


def test_bench_droplet_frame_is_exact_when_every_pair_is_near_and_orders_its_predictions():
    """`segdrop bench multirate --frame`: with a near cut-off that holds every pair of a small droplet every
    prediction is the full sum itself (round-off); with a short one the far part held errs most, and moving the
    targets through the held sources' field does better than holding it; the table prints every row."""
    from segdrop.studies.benchmark_multirate import bench_droplet_frame, droplet_frame_table

    result = bench_droplet_frame(n0=80, t_end=0.06, near=(4.0, 60.0), every=(2,))
    rows = {r["near"]: r for r in result["rows"]}
    everything = rows[60.0]  # 80 spheres of ε = 0.15 in a droplet of 1 L: every pair within 60 d̄
    assert max(everything[k] for k in ("held", "linear", "frozen", "frozen_drift")) < 1e-10
    short = rows[4.0]
    assert short["held"] > short["frozen"] > 0 and short["held"] > short["linear"] > 0
    assert [line.split(" | ")[0] for line in droplet_frame_table(result).splitlines()[-2:]] == ["| 4", "| 60"]
