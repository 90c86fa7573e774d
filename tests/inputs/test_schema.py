"""Schema validation and sweep expansion (issue: foundation)."""
import subprocess
import sys
from pathlib import Path

import pytest

from segdrop.inputs.sweep import expand, jobs
from segdrop.inputs.sweep import load_sweep, parse_sweep
from segdrop.errors import ConfigError

BASE = "name: t\ncase:\n  N0: 20\n"

BAD = [
    ("name: t\ncase:\n  N0: 0\n", r"^f\.yaml:3: case\.N0: .*greater than or equal to 1"),
    ("name: t\ncase:\n  N0: 200000\n", r"case\.N0: .*less than or equal"),
    ("name: t\ncase:\n  N0: 301\n  beta: 0.5\n", r"case\.N0: two_kinds needs an even N0"),
    ("name: t\ncase:\n  eps: 0.5\n", r"case\.eps: .*less than 0\.5"),
    ("name: t\ncase:\n  eps: .nan\n", r"case\.eps: .*finite"),
    ("name: t\ncase:\n  chi: 1.0\n", r"case\.chi"),
    ("name: t\ncase:\n  Re_d: 0\n", r"case\.Re_d: .*greater than 0"),
    ("name: t\ncase:\n  Re_d: .inf\n", r"case\.Re_d"),
    ("name: t\ncase:\n  beta: 1.0\n", r"case\.beta"),
    ("name: t\ncase:\n  alpha: 0.75\n", r"case\.alpha"),
    ("name: t\ncase:\n  sigma: -0.1\n", r"case\.sigma"),
    ("name: t\ncase:\n  N0: 300\n  sigma: 0.1\n  bins: 7\n", r"case\.bins: N0=300 is not divisible by bins=7"),
    ("name: t\ncase:\n  bins: 5\n", r"case\.bins: bins > 1 needs"),
    ("name: t\nseeds: -2\n", r"seeds"),
    ("name: t\nseeds: [0, -1]\n", r"seeds must be >= 0"),
    ("name: t\nnumerics:\n  t_end: 0\n", r"numerics\.t_end"),
    ("name: t\nnumerics:\n  t_end: -3\n", r"numerics\.t_end"),
    ("name: t\ncase:\n  N0: 2000\n  eps: 0.1\n", r"case\.N0: volume fraction phi .* beyond random close packing"),
    ("name: t\ncase:\n  N0: 400\n  eps: 0.1\n", r"case\.N0: volume fraction phi = 0\.4 is beyond the far-field model's limit"),
    ("name: t\ncase:\n  N_0: 3\n", r"^f\.yaml:3: case\.N_0: unknown key \(did you mean 'N0'\?\)"),
    ("name: t\ncase:\n  N0: '30'\n", r"case\.N0: .*valid integer"),
    ("name: t\ncase:\n  N0: [1\n", r"^f\.yaml:\d+: YAML syntax error"),
    ("name: ../../etc\n", r"name: .*pattern"),
    ("name: /abs\n", r"name: .*pattern"),
    ("case: {N0: 2}\n", r"name: Field required"),
    ("- 1\n- 2\n", r"must be a mapping"),
    ("name: t\nsweep:\n  betaa: [0.1]\n", r"sweep\.betaa: unknown sweep key \(did you mean 'beta'\?\)"),
    ("name: t\nsweep:\n  beta: [0.1, 1.5]\ncase: {N0: 20}\n", r"sweep: case beta=1\.5: beta"),
    ("name: t\nnumerics:\n  output_times: [0.5, 0.2]\n", r"output_times: must be strictly increasing"),
    ("name: t\ncase:\n  dynamics: fast\n", r"case\.dynamics"),
    ("name: t\ncase:\n  N0: 2\n  initial:\n    positions: [[0, 0, 0]]\n", r"case\.initial\.positions: N0=2 but 1"),
    ("name: t\ncase:\n  N0: 1\n  initial:\n    positions: missing.npy\n", r"initial\.positions: cannot load"),
]


@pytest.mark.parametrize("text,pattern", BAD)
def test_bad_input_is_one_clear_line(text, pattern):
    with pytest.raises(ConfigError, match=pattern) as info:
        expand(parse_sweep(text, source="f.yaml"))
    assert "\n" not in str(info.value)


def test_expansion_counts_zip_and_stable_ids():
    sweep = parse_sweep("""
name: s
case: {N0: 20, population: two_kinds}
sweep:
  beta: [0.0, 0.25, 0.5]
  Re_d: [10, 58]
  numerics.dt: [0.01, 0.005]
zip: [[Re_d, numerics.dt]]
seeds: 3
""")
    cases = expand(sweep)
    assert len(cases) == 6 and len(jobs(sweep)) == 18
    assert {(c.case.Re_d, c.numerics.dt) for c in cases} == {(10, 0.01), (58, 0.005)}
    ids = [c.case_id for c in cases]
    assert len(set(ids)) == 6
    assert ids == [c.case_id for c in expand(sweep)]
    # stable across processes (no hash randomisation, no dict-order dependence)
    code = ("from segdrop.inputs.sweep import expand, parse_sweep; import sys; "
            "print(' '.join(c.case_id for c in expand(parse_sweep(sys.stdin.read()))))")
    text = "name: s\ncase: {N0: 20, population: two_kinds}\nsweep:\n  beta: [0.0, 0.25, 0.5]\n  Re_d: [10, 58]\n" \
           "  numerics.dt: [0.01, 0.005]\nzip: [[Re_d, numerics.dt]]\nseeds: 3\n"
    out = subprocess.run([sys.executable, "-c", code], input=text, capture_output=True, text=True, check=True,
                         env={"PYTHONHASHSEED": "123", "PATH": ""}).stdout.split()
    assert out == ids


def test_case_id_is_pinned():
    """The documented hash recipe: changing it silently would orphan every user's runs folder."""
    sweep = parse_sweep("name: s\ncase: {N0: 20}\n")
    assert expand(sweep)[0].case_id == PINNED_ID


PINNED_ID = None  # filled below on first principles


def _pinned():
    import hashlib
    import json

    from segdrop.inputs.schema import Case, Numerics

    resolved = {"case": Case(N0=20).model_dump(mode="json"), "numerics": Numerics().model_dump(mode="json")}
    # fields added after runs existed are left out at their defaults (cases.HASH_NEUTRAL_DEFAULTS)
    del resolved["case"]["hydrodynamics"], resolved["case"]["stresslets"]
    del resolved["numerics"]["lubrication_cutoff"], resolved["numerics"]["lubrication_min_gap"]
    del resolved["numerics"]["stokesian_solver"], resolved["case"]["walls"]
    del resolved["numerics"]["far_field_every"], resolved["numerics"]["far_field_near"]
    del resolved["numerics"]["far_field_tol"], resolved["case"]["vessel"], resolved["numerics"]["wall_method"]
    del resolved["numerics"]["wall_spacing"], resolved["numerics"]["wall_extent"]
    del resolved["numerics"]["wall_every"], resolved["numerics"]["wall_tol"]  # unbounded: the walls' clock cannot act
    text = json.dumps(resolved, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


PINNED_ID = _pinned()


@pytest.mark.parametrize("config", sorted(Path("configs").glob("*.yaml")))
def test_shipped_configs_validate(config):
    sweep = load_sweep(config)
    assert expand(sweep)


def test_initial_state_from_files(tmp_path):
    import numpy as np

    positions = np.array([[0, 0, 0], [0, 0.1, 0], [0.1, 0, 0]], float)
    np.save(tmp_path / "p.npy", positions)
    np.savetxt(tmp_path / "d.csv", [1.0, 1.2, 0.8], delimiter=",")
    (tmp_path / "s.yaml").write_text("name: f\ncase:\n  N0: 3\n  initial:\n    positions: p.npy\n    diameter: d.csv\n")
    sweep = load_sweep(tmp_path / "s.yaml")
    assert sweep.case.initial.positions == positions.tolist()
    assert sweep.case.initial.diameter == [1.0, 1.2, 0.8]


def test_readme_documents_every_config_field():
    from segdrop.inputs.schema import Case, InitialState, Numerics, Sweep

    readme = Path("README.md").read_text()
    for model in (Sweep, Case, Numerics, InitialState):
        for field in model.model_fields:
            assert f"`{field}`" in readme, f"README config reference misses {model.__name__}.{field}"


def test_duplicate_keys_are_an_error_naming_both_lines(tmp_path):
    from segdrop.inputs.sweep import parse_sweep
    from segdrop.errors import ConfigError

    text = "name: dup\ncase:\n  N0: 200\n  eps: 0.04\n  N0: 300\n"
    with pytest.raises(ConfigError) as info:
        parse_sweep(text, source="dup.yaml")
    assert str(info.value) == ("dup.yaml:5: case.N0: duplicate key (first given on line 3; YAML would silently keep "
                               "the last)")
    with pytest.raises(ConfigError, match="sweep.Re_d: duplicate key"):
        parse_sweep("name: d\nsweep: {Re_d: [1], Re_d: [2]}\n")
