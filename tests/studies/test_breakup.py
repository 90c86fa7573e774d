"""The break-up ladder's rules (`studies.breakup`): friends-of-friends groups equal a brute-force union–find, the
reductions find a break-up, a torus and a flattening where synthetic clouds have them (and not where they have
not), the trend verdict follows its stated rule, and the ladder's cases follow the module's rules."""
from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from segdrop.analysis.observables import linked_clusters
from segdrop.studies import breakup


def _brute_groups(x: np.ndarray, link: float) -> np.ndarray:
    n = len(x)
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if np.linalg.norm(x[i] - x[j]) < link:
                parent[find(i)] = find(j)
    roots = [find(i) for i in range(n)]
    order = {r: k for k, r in enumerate(dict.fromkeys(roots))}
    return np.array([order[r] for r in roots])


@pytest.mark.parametrize("link", [0.05, 0.12, 0.3])
def test_linked_groups_equal_brute_force(rng, link):
    x = rng.uniform(-0.5, 0.5, size=(300, 3)) * np.array([1.0, 0.3, 1.0])
    mine = linked_clusters(x, link)
    brute = _brute_groups(x, link)
    # the same partition (labels may be numbered differently)
    assert len(np.unique(mine)) == len(np.unique(brute))
    for g in np.unique(brute):
        assert len(np.unique(mine[brute == g])) == 1


def _ball(rng, n, centre, radius):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return centre + radius * u * rng.uniform(0, 1, size=(n, 1)) ** (1 / 3)


def _trajectory(frames: list[np.ndarray]) -> xr.Dataset:
    x = np.stack(frames)
    return xr.Dataset({"x": (("time", "particle"), x[..., 0]), "y": (("time", "particle"), x[..., 1]),
                       "z": (("time", "particle"), x[..., 2])},
                      coords={"time": np.arange(len(frames), dtype=float)}, attrs={"wall_time": 3.0})


def test_reductions_find_break_up_torus_and_flattening(rng):
    n = 1000
    sphere = _ball(rng, n, np.zeros(3), 0.5)
    # a flat torus (ring of radius 1 L, tube 0.15 L) 10 L lower; then the ring as four separate blobs 20 L lower
    angle = rng.uniform(0, 2 * math.pi, n)
    tube = _ball(rng, n, np.zeros(3), 0.15)
    ring = np.stack([np.cos(angle), np.zeros(n), np.sin(angle)], axis=1) + tube * np.array([1, 0.5, 1])
    ring[:, 1] -= 10.0
    blobs = np.concatenate([_ball(rng, n // 4, np.array([2.0 * np.cos(k * math.pi / 2), -20.0,
                                                         2.0 * np.sin(k * math.pi / 2)]), 0.2) for k in range(4)])
    series = breakup.reduce_breakup(_trajectory([sphere, ring, blobs]))
    assert series.largest[0] == 1.0 and series.largest[1] == 1.0  # a ring is one linked group
    assert series.largest[2] == pytest.approx(0.25, abs=0.01) and series.droplets[2] == 4
    assert breakup.first_distance(series, "broken") == pytest.approx(2 * 20.0, abs=0.5)  # in R0
    assert breakup.first_distance(series, "torus") == pytest.approx(2 * 10.0, abs=0.5)
    assert breakup.first_distance(series, "flat") == pytest.approx(2 * 10.0, abs=0.5)
    assert series.torus_radius[1] == pytest.approx(2 * 1.0, rel=0.1)  # median distance from the axis, R0
    still = breakup.reduce_breakup(_trajectory([sphere, sphere - np.array([0, 5.0, 0])]))
    assert all(math.isnan(breakup.first_distance(still, rule)) for rule in ("flat", "torus", "broken"))


def test_trend_verdict_follows_its_rule():
    def row(label, re_c, broken, error, count=3):
        return {"model": label, "Re_c": re_c, "broken": broken, "broken_error": error, "broken_count": count,
                "torus": 10.0, "torus_error": 1.0, "torus_count": 3}

    slip, particle = "far-field, slip Oseenlets", "far-field, particle Oseenlets"
    rows = [row(slip, 0.05, 200, 10), row(slip, 1.5, 185, 10),  # falls 15 R0, spread 20: no
            row(particle, 0.05, 200, 10), row(particle, 1.5, 40, 5)]  # falls 160 R0: yes
    verdicts = breakup.trend_verdicts(rows)
    assert verdicts[slip]["verdict"] == "does not reproduce the trend"
    assert verdicts[particle]["verdict"] == "reproduces the trend" and verdicts[particle]["ratio"] == 0.2
    rows[1]["broken_count"] = 0  # no break-up at one rung: judged on the torus instead
    assert breakup.trend_verdicts(rows)[slip]["rule"] == "torus"


def test_ladder_cases_follow_the_rules():
    sweep = breakup.ladder_sweep("far-field, particle Oseenlets", 0.7, seeds=2)
    case, numerics = sweep.case, sweep.numerics
    assert case.Re_d == pytest.approx(1.4) and case.oseen_velocity == "particle"
    assert case.N0 * case.eps**3 == pytest.approx(breakup.LADDER_PHI)
    speed = 1.2 * case.N0 * case.eps
    assert numerics.dt * speed == pytest.approx(0.05)  # 0.05 L a step
    assert numerics.t_end * speed == pytest.approx(0.5 * breakup.MAX_FALL_R0)  # L = 2 R0
    assert numerics.t_end / numerics.output_every == pytest.approx(breakup.MAX_FALL_R0 / breakup.FRAME_FALL_R0)
    assert len(sweep.seed_list) == 2


def test_build_writes_the_page_and_figure(tmp_path):
    """The whole pipeline at toy sizes: runs through `run_sweep` (reused on a second build), a row per model and
    rung (Stokes once), the trend lines, the figure."""
    kwargs = dict(seeds=1, n0=60, max_fall_r0=10.0, re_cs=(0.1, 1.0), macro=False)
    page = breakup.build_breakup(tmp_path, tmp_path / "runs", say=lambda _: None, **kwargs)
    text = page.read_text()
    assert page.name == "experiments-breakup.md" and (tmp_path / "experiments" / "breakup_ladder.png").stat().st_size > 0
    rows = [line for line in text.splitlines() if line.startswith("| Stokes") or line.startswith("| far-field")]
    assert len(rows) == 5 and sum(line.startswith("| Stokes") for line in rows) == 1
    assert "Trend" in text and "cannot run" not in text
    runs = sorted(p.stat().st_mtime for p in (tmp_path / "runs").rglob("*.nc"))
    breakup.build_breakup(tmp_path, tmp_path / "runs", say=lambda _: None, **kwargs)
    assert sorted(p.stat().st_mtime for p in (tmp_path / "runs").rglob("*.nc")) == runs  # finished runs reused


def test_the_macro_cloud_is_followed_its_rules_distance_and_reported_per_model():
    """The macro cloud's sweep keeps the config's step and frames and follows MACRO_FALL_R0 at the
    Hadamard–Rybczynski speed (to a whole frame); each model gets a row and a verdict line by the rules (break-up
    distance, leakage against SIGNIFICANT_LEAK), a model that cannot run its error."""
    from segdrop.inputs.sweep import load_sweep
    from segdrop.studies.laboratory import SIGNIFICANT_LEAK, config_path
    from segdrop.studies.laboratory_report import PIGNATEL_MODELS

    config = load_sweep(config_path("pignatel_macro", "pignatel"))
    sweep = breakup._macro_sweep(config, "m", PIGNATEL_MODELS["far-field, particle Oseenlets"])
    assert sweep.case.oseen_velocity == "particle" and sweep.case.N0 == config.case.N0
    assert sweep.numerics.dt == config.numerics.dt and sweep.numerics.output_every == config.numerics.output_every
    speed = 1.2 * sweep.case.N0 * sweep.case.eps
    assert abs(sweep.numerics.t_end * speed / 0.5 - breakup.MACRO_FALL_R0) < 1.0  # R0 fallen, to a frame (≈ 1 R0)
    assert sweep.numerics.t_end / sweep.numerics.output_every == pytest.approx(
        round(sweep.numerics.t_end / sweep.numerics.output_every))
    row = {"seeds": 1, "wall": 10.0, "fallen": 55.0, "aspect": 0.1, "hole": 0.0, "largest": 0.4, "droplets": 3.0,
           "torus_radius": 5.0, "leaked": SIGNIFICANT_LEAK + 1.0, "flat": (1.0, 0.0, 1), "torus": (6.0, 0.0, 1),
           "broken": (41.0, 0.0, 1)}
    calm = {**row, "leaked": 1.0, "broken": (0.0, 0.0, 0)}
    text = breakup.breakup_report([], {}, {}, 1.0, 1000, 3, 400.0, {"A": row, "B": calm, "C": {"error": "stalled"}})
    assert "| A | 55.0 | 1 | 6 | 41 |" in text and "| B | 55.0 | 1 | 6 | > 55 |" in text
    assert "| C | cannot run: stalled |" in text
    assert "* A: flattens, becomes a torus, breaks up (break-up after 41 R0 of fall); leakage" in text
    assert "significant, where Pignatel et al. saw none" in text
    assert "* B: flattens, becomes a torus; leakage 1.0% — not significant" in text
