"""Thesis-case contact checks (slow: `make test-slow`). Numbers are printed for the closing notes."""
import numpy as np
import pytest

import segdrop
from segdrop.analysis.observables import reduce
from segdrop.inputs.schema import Case, Numerics

pytestmark = pytest.mark.slow
SEEDS = range(5)


def thesis_case(elasticity):
    return Case(N0=300, Re_d=10, beta=0.5, population="two_kinds", contact={"elasticity": elasticity})


def run(elasticity, seed):
    return segdrop.simulate(thesis_case(elasticity), seed, Numerics(t_end=10, output_every=0.1))


def test_default_stiffness_overlap_and_stiffness_independence():
    default = Case().contact.elasticity
    runs = {e: [run(e, s) for s in SEEDS] for e in (default, 10 * default)}
    worst = max(float(ds["max_overlap"].max()) for ds in runs[default])
    print(f"\nmax overlap / d at default elasticity {default:g}: {worst:.4f}")
    assert worst < 0.01
    p = {e: np.stack([reduce(ds)["P"].sel(group="all").values for ds in dss]) for e, dss in runs.items()}
    spread = p[default].std(axis=0, ddof=1)  # seed-to-seed spread of P(t)
    change = np.abs(p[10 * default].mean(axis=0) - p[default].mean(axis=0))
    print(f"P(t): max |mean change| for x10 stiffness = {change.max():.2f} points; "
          f"median seed-to-seed std = {np.median(spread[1:]):.2f} points; "
          f"fraction of frames with change < std: {np.mean(change[1:] < spread[1:]):.2f}")
    # the criterion: the change is below the seed-to-seed spread (in at least 90% of frames)
    assert np.mean(change[1:] < spread[1:] + 1e-9) > 0.9
