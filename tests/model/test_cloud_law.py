"""The O(Re_d) cloud-speed law (segdrop.model.theory): measured slope of a frozen random cloud's mean fall
speed equals the slope derived from the uniform O(k) Oseenlet term, for both convection variants."""
import numpy as np
import pytest

from segdrop.model import theory
from segdrop.studies import validation


@pytest.mark.parametrize("N0", [300, 1000])
@pytest.mark.parametrize("oseen_velocity", ["slip", "particle"])
def test_measured_slope_equals_derived(N0, oseen_velocity):
    results = [validation.cloud_speed_slope(N0, 0.04, oseen_velocity, seed) for seed in range(8)]
    measured = np.array([r["measured"] for r in results])
    derived = np.array([r["derived"] for r in results])
    assert np.all(np.abs(measured / derived - 1) < 0.02)
    assert abs(measured.mean() / derived.mean() - 1) < 0.02
    if oseen_velocity == "slip":
        assert derived[0] == pytest.approx(-5 / 32 * (N0 - 1) / N0)
    else:  # the cloud-scale (macro) inertia: the drop law's size, ⟨|v|⟩ ≈ U_d times the slip one
        speed = np.array([r["stokes_speed"] for r in results]).mean()
        assert measured.mean() == pytest.approx(theory.slip_cloud_speed_slope(N0) * speed, rel=0.03)


def test_validation_smoke_writes_the_report_and_plots(tmp_path):
    """`make validation` at tiny sizes: every case runs, the report has every section, plots exist."""
    from segdrop.studies.validation import run_validation

    doc = run_validation(tmp_path, smoke=True)
    text = doc.read_text()
    for heading in ("## Verdicts", "## (a)", "## (b) Stokes clouds", "## (c)", "## (d, e)", "### Segregation"):
        assert heading in text
    assert "hypothesis: fluid step 0.35, lagged" in text and "hypothesis: t* scaled with U_d" in text
    for name in ("law", "clouds", "regimes"):
        assert (tmp_path / "validation" / f"{name}.png").stat().st_size > 1000
