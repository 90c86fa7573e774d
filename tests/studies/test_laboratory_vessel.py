"""`segdrop experiments --vessel` (`studies.laboratory_vessel`): the duct factors' limits, the paired vessel effect,
and the whole build on a shortened set (both default models, the vessel simulated) into a page."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from segdrop.studies import laboratory, laboratory_vessel
from segdrop.studies.laboratory import DUCT_K, LabSeries


def test_the_duct_factors_are_the_rigid_sphere_and_the_drop_at_their_own_speeds():
    """A body at 5/6 of eq. 2.9 (a rigid sphere's speed under the drop's force) has the rigid sphere's factor; one at
    eq. 2.9's speed the drop's; the first reflection is the same for both."""
    k = 0.0456
    assert laboratory_vessel.duct_factors(k, 5 / 6)["own"] == pytest.approx(1 - DUCT_K * k, rel=1e-12)
    assert laboratory_vessel.duct_factors(k, 1.0)["own"] == pytest.approx(1 - (5 / 6) * DUCT_K * k, rel=1e-12)
    factors = laboratory_vessel.duct_factors(k, 1.0)
    assert factors["rigid"] < factors["drop"] < 1


def _series(ratio: float, n: int = 50) -> LabSeries:
    t = np.linspace(0.0, 1.0, n)
    return LabSeries(t=t, ratio=np.full(n, ratio), tail=np.zeros((n, 2)), ahead=np.zeros((n, 2)), kind_labels=("a", "b"),
                     P=np.full(n, 100.0))


def test_the_vessel_effect_is_the_seed_pairs_quotient():
    effect = laboratory_vessel.vessel_effect([_series(1.0), _series(0.8)], [_series(0.9), _series(0.76)])
    assert effect["effect"] == pytest.approx([0.9, 0.95])
    assert effect["mean"] == pytest.approx(0.925)
    assert effect["sem"] == pytest.approx(np.std([0.9, 0.95], ddof=1) / np.sqrt(2))


def test_the_vessel_build_runs_both_models_in_the_vessel_and_writes_the_page(tmp_path, monkeypatch):
    """Set 1 shortened (40 particles, 0.3 s): Stokesian dynamics and the thesis's model, unbounded and inside the
    simulated vessel, one seed; the page holds both models' rows, and the vessel slows each droplet (the walls 11 L
    away: a few per cent), never speeds it up by more than its seed's noise."""
    source = Path(__file__).resolve().parents[2] / "configs" / "experiments" / "faletra_set1.yaml"
    text = source.read_text().replace("count: 156 ± 18", "count: '40'").replace("duration: 4.3 s", "duration: 0.3 s")
    short = tmp_path / "faletra_set1.yaml"
    short.write_text(text)
    monkeypatch.setattr(laboratory, "SETS", {"faletra_set1": laboratory.SETS["faletra_set1"]})
    monkeypatch.setattr(laboratory, "config_path", lambda name, folder="experiments": short)
    page = laboratory_vessel.build_vessel(tmp_path, tmp_path / "runs", seeds=1, say=lambda line: None)
    text = page.read_text()
    assert "cannot run" not in text
    for model in laboratory.VESSEL_MODELS:
        (row,) = [line for line in text.splitlines() if line.startswith(f"| 1 | 0.0456 | {model} |")]
        effect = float(row.split("|")[6].split("±")[0])
        assert 0.8 < effect < 1.0, row  # slowed by the walls, by about Haberman–Sayre's 10%
    assert len(list((tmp_path / "runs").glob("*-vessel"))) == len(laboratory.VESSEL_MODELS)
