"""Walls under Stokesian dynamics: the measurements of docs/validation-walls.md that are Stokesian dynamics' own (its
sphere–wall lubrication, `model.stokesian.wall_lubrication`), beside `validation_walls`' far-field ones. Rules fixed
here before any run: one sphere's normal mobility against Brenner's (1961) series and its torque-free parallel
mobility against O'Neill's (1964) published table at his heights and Faxén's series from h/a = 3; the thesis droplet
onto a floor (`validation_walls.floor_table`, SD_FLOOR_SEEDS seeds from SD_FLOOR_DEPTHS); the cost of one resistance
solve with a floor against without.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..model.theory import brenner_normal_mobility, faxen_parallel_mobility

__all__ = ["ONEILL_TABLE", "SD_FLOOR_DEPTHS", "SD_FLOOR_SEEDS", "stokesian_cost_lines", "stokesian_cost_row",
           "stokesian_floor_lines", "stokesian_measurements", "stokesian_mobility_lines", "stokesian_mobility_table"]

# O'Neill (1964) Tables 1–2 at h/a = cosh α: (force, torque) on the translating and on the rotating sphere (f∥ in
# 6πμaU, the torque in 8πμa²U; the force in 6πμa²Ω, g∥ in 8πμa³Ω) — published values the SD row is judged against
ONEILL_TABLE = {0.08: (4.0223, 3.8494e-1, 5.1326e-1, 2.6793), 0.1: (3.7863, 3.4187e-1, 4.5582e-1, 2.5056),
                0.3: (2.6475, 1.4552e-1, 1.9403e-1, 1.6996), 0.5: (2.1514, 7.3718e-2, 9.8291e-2, 1.3877)}
SD_FLOOR_SEEDS = 3  # Stokesian dynamics onto a floor: ~4 min a run at N0 = 300 (its dense solve each evaluation)
SD_FLOOR_DEPTHS = (2.0,)


def stokesian_mobility_table(heights) -> list[dict]:
    """One sphere near a wall under Stokesian dynamics (`model.stokesian.wall_lubrication`): its normal mobility
    against Brenner's series and its torque-free parallel mobility against O'Neill's published table (μ = 1/(f − c t /
    g)) where it has the height and Faxén's series (its (a/h)⁶ truncation) from h/a = 3; at ``heights`` (h/a) and
    O'Neill's."""
    from ..inputs.schema import Numerics, Wall
    from ..model.boundaries import PlaneSurface, boundary_clearance, surface_mesh
    from ..model.far_field import Hydrodynamics, PairSum
    from ..model.stokesian.layer import StokesianPairSum
    from ..model.stokesian.solver import StokesianResistance

    a = 0.01
    heights = sorted(set(heights) | {math.cosh(alpha) for alpha in ONEILL_TABLE})
    # the same floor by the surface method (`stokesian_surface`: the panels' reflection, and the sphere–wall
    # lubrication on the near wall), the default panels
    floor = [Wall(point=[0.0, 0.0, 0.0], normal=[0.0, 1.0, 0.0])]
    defaults = Numerics()
    surface = StokesianPairSum(PairSum(Hydrodynamics(radius=np.array([a]), nu=1.0, oseen=False)), 8.0, 1e-5, "dense",
                               1e-12, mesh=surface_mesh(floor, None, defaults.wall_spacing, defaults.wall_extent, 0.0),
                               clearance=boundary_clearance(floor, None),
                               surfaces=[PlaneSurface(floor[0].point, floor[0].unit_normal())])
    rows = []
    for h in heights:
        solver = StokesianResistance(np.array([a]), walls=[((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))])
        x = np.array([[0.0, h * a, 0.0]])
        normal = -solver.solve(x, np.array([[0.0, -a, 0.0]]))[0][0, 1]
        parallel = solver.solve(x, np.array([[a, 0.0, 0.0]]))[0][0, 0]
        down, along = np.array([[0.0, -1.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
        surface_normal = -(surface(x, down) + down)[0, 1]
        surface_parallel = (surface(x, along) + along)[0, 0]
        published = next((v for alpha, v in ONEILL_TABLE.items() if abs(math.cosh(alpha) - h) < 1e-12), None)
        if published is not None:
            f, t, c, g = published
            reference, source = 1.0 / (f - c * t / g), "O'Neill 1964"
        elif h >= 3.0:
            reference, source = faxen_parallel_mobility(h), "Faxén"
        else:
            reference, source = math.nan, "–"
        exact = brenner_normal_mobility(h)
        rows.append({"h_over_a": h, "normal": normal, "brenner": exact, "normal_error": normal / exact - 1.0,
                     "parallel": parallel, "reference": reference, "source": source,
                     "parallel_error": parallel / reference - 1.0,
                     "surface_normal_error": surface_normal / exact - 1.0,
                     "surface_parallel_error": surface_parallel / parallel - 1.0})
    return rows


def stokesian_cost_row(sweep_text, n0: int = 300, repeats: int = 5) -> dict:
    """One Stokesian-dynamics resistance solve (assembly, factorisation, solve; the dense solver) of the thesis
    droplet as placed with a floor 3 L below its centre against without, median of ``repeats`` (each at a freshly
    moved configuration, so that nothing is reused); sweep_text(depth, t_end, n0, hydrodynamics=…) its sweep file."""
    from ..inputs.sweep import expand, parse_sweep
    from ..model.scene import build_scene
    from ..model.stokesian.solver import StokesianResistance

    scene = build_scene(expand(parse_sweep(sweep_text(3.0, 0.1, n0, hydrodynamics="stokesian")))[0], 0)
    radius, x = scene.hydrodynamics.radius, scene.positions
    force = np.zeros_like(x)
    force[:, 1] = -radius
    times = {"free": [], "walled": []}
    for k in range(repeats):
        for name, walls in (("free", ()), ("walled", [((0.0, -3.0, 0.0), (0.0, 1.0, 0.0))])):
            solver = StokesianResistance(radius, walls=walls)
            started = time.perf_counter()
            solver.solve(x + 1e-9 * k, force)
            times[name].append(time.perf_counter() - started)
    free, walled = float(np.median(times["free"])), float(np.median(times["walled"]))
    return {"n0": n0, "free_s": free, "walled_s": walled, "ratio": walled / free}


def stokesian_measurements(smoke: bool, stream, floor_table, sweep_text, heights) -> tuple:
    """(mobility rows, floor landings, cost row) for `validation_walls.run` (its floor_table and sweep_text; a
    small version when ``smoke``)."""
    mobility = stokesian_mobility_table(heights)
    if smoke:
        floors = floor_table(seeds=1, n0=40, depths=(2.0,), spread=0.1, stream=stream, interaction="oseen",
                             hydrodynamics="stokesian")
        return mobility, floors, stokesian_cost_row(sweep_text, n0=40, repeats=1)
    floors = floor_table(seeds=SD_FLOOR_SEEDS, depths=SD_FLOOR_DEPTHS, stream=stream, interaction="oseen",
                         hydrodynamics="stokesian")
    return mobility, floors, stokesian_cost_row(sweep_text)


def stokesian_mobility_lines(stokesian: list) -> list[str]:
    """The page's rows for `stokesian_mobility_table`."""
    lines = []
    lines += ["", "**Stokesian dynamics** (`hydrodynamics: stokesian`): the far field with the walls' Faxén-averaged "
              "Blake images (Swan & Brady's Rotne–Prager–Blake tensor, FT, unequal spheres) and each sphere's exact "
              "sphere–wall resistance less the far field's (Brenner; O'Neill; Dean & O'Neill; Jeffery — "
              "`model.stokesian.wall_series`), one sphere, the dense solver: its normal mobility against Brenner's "
              "series, its torque-free parallel mobility against O'Neill's (1964) published table (μ = 1/(f − c t/g), "
              "at his heights cosh α) or Faxén's series from h/a = 3 (to its (a/h)⁶ truncation). The last two columns: "
              "the same floor by the surface method (`numerics.wall_method: surface`, the default panels: the panels' "
              "reflection of the far field, and within 5 radii or 3 panel sizes the sphere–wall lubrication with the "
              "sphere's own image, `wall_lubrication.SurfaceWallLubrication`), against Brenner and against the exact "
              "wall's SD μ∥.",
              "",
              "| h/a | SD μ⊥ | Brenner μ⊥ | SD / Brenner − 1 | SD μ∥ | published μ∥ | source | SD / published − 1 "
              "| surface μ⊥ / Brenner − 1 | surface μ∥ / SD μ∥ − 1 |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in stokesian:
        published = "–" if math.isnan(r["reference"]) else f"{r['reference']:.5f}"
        error = "–" if math.isnan(r["reference"]) else f"{r['parallel_error']:+.1e}"
        lines.append(f"| {r['h_over_a']:.6g} | {r['normal']:.5f} | {r['brenner']:.5f} | {r['normal_error']:+.1e} | "
                     f"{r['parallel']:.5f} | {published} | {r['source']} | {error} | "
                     f"{r['surface_normal_error']:+.1e} | {r['surface_parallel_error']:+.1e} |")
    return lines


def stokesian_floor_lines(stokesian_floors: dict, rows: list[str]) -> list[str]:
    """The page's Stokesian-dynamics landings (rows: `validation_walls._floor_rows` of them)."""
    lines = []
    lines += ["", f"**Stokesian dynamics onto a floor.** The thesis droplet (Oseen, slip convection) under "
              f"`hydrodynamics: stokesian` with its sphere–wall lubrication, the same rules and step, "
              f"{len(next(iter(stokesian_floors.values())))} seeds from {', '.join(f'{d:g}' for d in stokesian_floors)} L "
              "(fewer than the far field's: each run solves the dense resistance problem every evaluation). Where "
              "first contact comes later than in the far-field rows, the likely cause is the lubrication's slowing "
              "of each sphere's last approach (normal mobility ~ its gap), which point particles do not have.", "",
              "| floor below the centre / L | arrival t* (first contact) | HR arrival t* | deposit at the end | deposit "
              "radius / L at the end | tail share at the end | deepest overlap / d̄ | wall s per run | runs stopped "
              "early |", "|---|---|---|---|---|---|---|---|---|"]
    lines += rows
    return lines


def stokesian_cost_lines(c: dict) -> list[str]:
    """The page's sentence for `stokesian_cost_row`."""
    lines = []
    lines += ["", f"Stokesian dynamics: one resistance solve (assembly, Cholesky factorisations, solve; dense) of the "
              f"thesis droplet (N0 = {c['n0']}) as placed, unbounded {c['free_s']:.3f} s, with a floor 3 L below "
              f"{c['walled_s']:.3f} s: {c['ratio']:.2f}× (median of 5; the walls' FT image matrix, (6N)², and "
              "the spheres' 6 × 6 wall blocks; the Oseen part's reflection by the surface method adds a far-field "
              "sum at the panels per evaluation)."]
    return lines
