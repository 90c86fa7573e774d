"""Smoke test: every thesis figure and table1.md build from tiny runs of the shipped thesis sweeps."""
from pathlib import Path

import yaml
from typer.testing import CliRunner

from segdrop.cli.app import app

runner = CliRunner()
THESIS_SWEEPS = ("uniform_re", "beta_sweep", "alpha_sweep", "sigma_sweep", "n0_contrast")
FIGURES = [f"fig{n}.png" for n in range(15, 34)]


def tiny(name: str, tmp_path: Path) -> Path:
    config = yaml.safe_load(Path(f"configs/{name}.yaml").read_text())
    if name != "n0_contrast":
        config["case"]["N0"] = 20
    config["numerics"] = {"t_end": 0.2, "output_every": 0.1}
    config["seeds"] = 2
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_every_thesis_figure_builds_from_tiny_runs(tmp_path):
    runs = tmp_path / "runs"
    for name in THESIS_SWEEPS:
        assert runner.invoke(app, ["run", str(tiny(name, tmp_path)), "--runs-dir", str(runs)]).exit_code == 0
        assert runner.invoke(app, ["analyze", str(runs / name)]).exit_code == 0
    out = tmp_path / "figures"
    result = runner.invoke(app, ["figures", str(runs), "--thesis", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in FIGURES:
        assert (out / name).stat().st_size > 5000, name
    findings = (out / "findings.md").read_text()
    assert "## beta sweep" in findings and "## Uniform droplet" in findings and "| 0.5 |" in findings
    table = (out / "table1.md").read_text()
    assert "| 0.4 | bin5 |" in table and "2.443" in table
