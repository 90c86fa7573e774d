import numpy as np
import pytest

from segdrop.inputs.sweep import ResolvedCase
from segdrop.inputs.schema import Case, Numerics


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def resolved(numerics=None, **case):
    """A ResolvedCase from keyword case parameters (test helper)."""
    return ResolvedCase(case=Case(**case), numerics=numerics or Numerics(), swept=())


def short_experiment_run(tmp_path, name: str, replacements: dict[str, str]):
    """Run configs/experiments/<name>.yaml with its text edited by ``replacements`` (old → new) in tmp_path;
    (the sweep file's path, seed 0's trajectory path)."""
    from pathlib import Path

    from segdrop.inputs.sweep import load_sweep
    from segdrop.run.runner import run_sweep

    text = (Path(__file__).resolve().parents[1] / "configs" / "experiments" / f"{name}.yaml").read_text()
    for old, new in replacements.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "s.yaml"
    path.write_text(text)
    run_sweep(load_sweep(path), tmp_path / "runs")
    (trajectory,) = sorted((tmp_path / "runs").rglob("seed-0.nc"))
    return path, trajectory
