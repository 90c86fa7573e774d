"""Every stress scene passes at the small (CI) sizes; `make stress` runs the full sizes."""
import pytest
from typer.testing import CliRunner

from segdrop.cli.app import app
from segdrop.studies.stress_scenes import SCENES, run_scene


@pytest.mark.parametrize("scene", SCENES, ids=[s.name for s in SCENES])
def test_stress_scene_small(scene):
    result = run_scene(scene, full=False)
    assert result.passed, result.note


def test_stress_cli_table_and_bad_scene_name():
    runner = CliRunner()
    result = runner.invoke(app, ["stress", "--only", "n0_1,long_tail"])
    assert result.exit_code == 0 and "| N0=1 | passed" in result.stdout
    bad = runner.invoke(app, ["stress", "--only", "nope"])
    assert bad.exit_code == 2 and "unknown scene" in bad.stderr
