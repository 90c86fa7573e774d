"""The release: the version comes from one place, CITATION.cff and the CHANGELOG name it, and the wheel
and sdist build, install into a clean virtual environment and run `segdrop --version` and the
quickstart from there — not from the source tree."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest
import yaml

import segdrop

ROOT = Path(__file__).resolve().parents[2]


def test_version_in_one_place_and_cited():
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in pyproject and 'attr = "segdrop._version.__version__"' in pyproject
    assert not re.search(r'^version\s*=\s*"', pyproject, flags=re.M)  # no literal version in [project]
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["cff-version"].startswith("1.2") and citation["version"] == segdrop.__version__
    assert citation["title"] == "segdrop" and citation["authors"]
    assert citation["references"][0]["title"].startswith("Segregation of Particles")
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## [{segdrop.__version__}]" in changelog


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    if shutil.which("git") is None:
        pytest.skip("git needed to copy the tracked tree")
    out = tmp_path_factory.mktemp("dist")
    # build from a copy of the working tree's files (not its build/ or .venv): what a release builds
    source = out / "src"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".venv", "build", "runs", "*.egg-info", "__pycache__",
                                                                ".git", "bench", ".pytest_cache", ".hypothesis"))
    proc = subprocess.run([sys.executable, "-m", "build", "--wheel", "--sdist", "--outdir", str(out / "dist"),
                           str(source)], capture_output=True, text=True)  # isolated, as a release builds
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    wheel = next((out / "dist").glob("segdrop-*.whl"))
    sdist = next((out / "dist").glob("segdrop-*.tar.gz"))
    return wheel, sdist, out


def test_wheel_and_sdist_carry_the_package(built):
    wheel, sdist, _ = built
    assert wheel.name.startswith(f"segdrop-{segdrop.__version__}-")
    names = zipfile.ZipFile(wheel).namelist()
    for module in ("segdrop/__init__.py", "segdrop/cli/app.py", "segdrop/kernels/direct.py", "segdrop/kernels/tree/passes.py",
                   "segdrop/analysis/view.py", "segdrop/inputs/physical.py"):
        assert module in names, module
    assert not [n for n in names if n.startswith(("tests/", "examples/"))]
    assert "segdrop/configs/quickstart.yaml" in names and "segdrop/configs/experiments/faletra_set2.yaml" in names
    with tarfile.open(sdist) as archive:
        members = archive.getnames()
    assert any(m.endswith("CITATION.cff") for m in members) and any(m.endswith("pyproject.toml") for m in members)


def test_the_wheel_installs_clean_and_runs_the_quickstart(built, tmp_path):
    """A fresh virtual environment (no system packages), the wheel installed with its dependencies from
    the package index, then `segdrop --version` and the quickstart, run from an empty folder."""
    wheel, _, _ = built
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    proc = subprocess.run([str(python), "-m", "pip", "install", "--quiet", str(wheel)], capture_output=True, text=True)
    if proc.returncode != 0 and ("Could not find a version" in proc.stderr or "NewConnectionError" in proc.stderr):
        pytest.skip("no package index reachable to install the dependencies")
    assert proc.returncode == 0, proc.stderr[-3000:]
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "NUMBA_CACHE_DIR")}
    version = subprocess.run([str(venv / "bin" / "segdrop"), "--version"], capture_output=True, text=True, cwd=work, env=env)
    assert version.returncode == 0 and segdrop.__version__ in version.stdout
    where = subprocess.run([str(python), "-c", "import segdrop; print(segdrop.__file__)"], capture_output=True, text=True,
                           cwd=work, env=env, check=True).stdout.strip()
    assert str(venv) in where and str(ROOT) not in where  # the installed copy, not the source tree
    # the shipped sweep files come with the wheel: copied out by `segdrop configs`, and found by the laboratory
    copied = subprocess.run([str(venv / "bin" / "segdrop"), "configs", "shipped"], capture_output=True, text=True,
                            cwd=work, env=env)
    assert copied.returncode == 0, copied.stderr[-2000:]
    shipped = sorted(p.relative_to(ROOT / "configs").as_posix() for p in (ROOT / "configs").rglob("*.yaml"))
    assert sorted(p.relative_to(work / "shipped").as_posix() for p in (work / "shipped").rglob("*.yaml")) == shipped
    assert "experiments/faletra_set1.yaml" in shipped and "pignatel/pignatel_micro.yaml" in shipped
    lab = subprocess.run([str(python), "-c", "from segdrop.studies.laboratory import config_path\n"
                          "from segdrop.inputs.sweep import load_sweep\n"
                          "p = config_path('faletra_set1'); print(p); print(load_sweep(p).name)\n"
                          "p = config_path('pignatel_micro', 'pignatel'); print(p); print(load_sweep(p).name)"],
                         capture_output=True, text=True, cwd=work, env=env)
    assert lab.returncode == 0, lab.stderr[-2000:]
    assert all(str(venv) in line for line in lab.stdout.splitlines()[0::2])  # from the wheel, not the source tree
    again = subprocess.run([str(venv / "bin" / "segdrop"), "configs", "shipped"], capture_output=True, text=True,
                           cwd=work, env=env)
    assert again.returncode == 2 and "--force" in again.stderr and "Traceback" not in again.stderr
    text = (work / "shipped" / "quickstart.yaml").read_text()
    (work / "quickstart.yaml").write_text(text)
    run = subprocess.run([str(venv / "bin" / "segdrop"), "run", "quickstart.yaml", "--runs-dir", "runs"],
                         capture_output=True, text=True, cwd=work, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    trajectories = sorted((work / "runs" / "quickstart").rglob("seed-*.nc"))
    assert len(trajectories) == yaml.safe_load(text)["seeds"]
    analyze = subprocess.run([str(venv / "bin" / "segdrop"), "analyze", "runs/quickstart"], capture_output=True,
                             text=True, cwd=work, env=env)
    assert analyze.returncode == 0, analyze.stderr[-2000:]
