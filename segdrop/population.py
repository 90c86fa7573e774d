"""Particle kinds, settling laws and the initial placement (SPEC §3).

Conventions (dimensionless): d* = d/d̄, ρ* = ρ/ρ̄; positions in units of L; the droplet is the
sphere of diameter 1 centred at the origin. After sampling, every population has exactly
mean ρ* = 1 and RMS d* = 1 (the nominal particle of eq. 4.2).

Populations:
- uniform: d* = ρ* = 1, one group ``all``.
- two_kinds: particles 0..N0/2−1 are kind 0 (light and/or small), N0/2..N0−1 kind 1 (heavy
  and/or large); ρ* = 1 ∓ β, d* = √(1 − α²) ∓ α. With β and α both > 0 the light kind is also
  the small kind (the thesis's experiment set 3). N0 must be even (checked by the schema).
- distribution: ρ* and d* drawn independently from N(1, σ²); draws ≤ ``DRAW_FLOOR`` are drawn
  again; then ρ* /= mean, d* /= RMS. Particles are ranked by U_n* and split into ``bins``
  equal-count bins, bin 1 slowest (ties broken by particle index). N0 % bins == 0 (schema).

Settling laws (isolated terminal speed U_n*, units of U):
- nominal: U_n* = ρ* d*² (reduced gravity (1 − χ)g on each particle's mass; the thesis's law).
- archimedes: U_n* = d*² (ρ* − χ)/(1 − χ) (per-particle buoyancy, eq. 3.4); U_n* < 0 rises.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .config import Case
from .errors import PlacementError

DRAW_FLOOR = 0.05  # d* or ρ* at or below this is not a physical draw; redraw it
PLACEMENT_ATTEMPTS_PER_PARTICLE = 20_000


@dataclass(frozen=True)
class Population:
    """Per-particle properties. All arrays (N,)."""

    diameter: np.ndarray  # d*
    density: np.ndarray  # ρ*
    settling_speed: np.ndarray  # U_n*
    kind: np.ndarray  # int: kind index (two_kinds) or bin number 1..bins (distribution); 0 for uniform
    kind_labels: tuple[str, ...]  # label per kind value in ascending order
    kind_values: tuple[int, ...]

    @property
    def size(self) -> int:
        return self.diameter.shape[0]


def settling_speed(diameter: np.ndarray, density: np.ndarray, chi: float, buoyancy: str) -> np.ndarray:
    """U_n* for d*, ρ* (N,) under the given settling law (see module doc)."""
    if buoyancy == "nominal":
        return density * diameter**2
    if buoyancy == "archimedes":
        return diameter**2 * (density - chi) / (1.0 - chi)
    raise ValueError(f"unknown buoyancy law {buoyancy!r}")


def two_kind_values(case: Case) -> tuple[tuple[float, float], tuple[float, float]]:
    """((d*_small, d*_large), (ρ*_light, ρ*_heavy)) for the two_kinds population."""
    root = math.sqrt(1.0 - case.alpha**2)
    return (root - case.alpha, root + case.alpha), (1.0 - case.beta, 1.0 + case.beta)


def make_population(case: Case, rng: np.random.Generator) -> Population:
    """Draw the population of one case (deterministic given rng)."""
    n = case.N0
    kind_name = case.resolved_population
    initial = case.initial
    if kind_name == "two_kinds":
        (d_small, d_large), (rho_light, rho_heavy) = two_kind_values(case)
        half = n // 2
        diameter = np.concatenate([np.full(half, d_small), np.full(n - half, d_large)])
        density = np.concatenate([np.full(half, rho_light), np.full(n - half, rho_heavy)])
        kind = np.concatenate([np.zeros(half, np.int32), np.ones(n - half, np.int32)])
        if case.beta > 0 and case.alpha > 0:
            labels = ("light_small", "heavy_large")
        elif case.alpha > 0:
            labels = ("small", "large")
        else:
            labels = ("light", "heavy")
        values = (0, 1)
    elif kind_name == "distribution":
        density = _truncated_normal(rng, n, case.sigma)
        diameter = _truncated_normal(rng, n, case.sigma)
        density = density / density.mean()
        diameter = diameter / math.sqrt(np.mean(diameter**2))
        kind = np.zeros(n, np.int32)
        values = tuple(range(1, case.bins + 1))
        labels = tuple(f"bin{b}" for b in values)
    else:
        diameter = np.ones(n)
        density = np.ones(n)
        kind = np.zeros(n, np.int32)
        labels, values = ("all",), (0,)
    if initial is not None and initial.diameter is not None:
        diameter = np.asarray(initial.diameter, dtype=float)
    if initial is not None and initial.density is not None:
        density = np.asarray(initial.density, dtype=float)
    speed = settling_speed(diameter, density, case.chi, case.buoyancy)
    if kind_name == "distribution":
        kind = assign_bins(speed, case.bins)
    if np.any(speed < 0):
        warnings.warn(f"{int(np.sum(speed < 0))} particle(s) are lighter than the fluid under the archimedes law "
                      "and will rise", RuntimeWarning, stacklevel=2)
    return Population(diameter=diameter, density=density, settling_speed=speed, kind=kind,
                      kind_labels=labels, kind_values=values)


def assign_bins(speed: np.ndarray, bins: int) -> np.ndarray:
    """Bin number 1..bins per particle (N,): equal counts by ascending U_n*, ties by index."""
    n = speed.shape[0]
    order = np.argsort(speed, kind="stable")
    kind = np.empty(n, np.int32)
    kind[order] = np.arange(n) // (n // bins) + 1
    return kind


def _truncated_normal(rng: np.random.Generator, n: int, sigma: float) -> np.ndarray:
    values = rng.normal(1.0, sigma, n)
    bad = values <= DRAW_FLOOR
    while np.any(bad):
        values[bad] = rng.normal(1.0, sigma, int(bad.sum()))
        bad = values <= DRAW_FLOOR
    return values


def place_particles(diameter: np.ndarray, eps: float, rng: np.random.Generator) -> np.ndarray:
    """Centres (N, 3) uniformly random in the unit-diameter sphere, no two spheres overlapping.

    Random sequential addition with rejection; candidate centres are drawn uniformly in the
    cube and kept when inside the sphere and clear of every placed neighbour (cell grid of the
    largest diameter). Raises PlacementError when a particle cannot be placed.
    """
    n = diameter.shape[0]
    radius = 0.5 * eps * diameter
    cell = max(2.0 * radius.max(), 1e-12)
    cells: dict[tuple[int, int, int], list[int]] = {}
    positions = np.empty((n, 3))
    # place the largest first: the standard trick that lets polydisperse packs go denser
    order = np.argsort(-diameter, kind="stable")
    for placed, i in enumerate(order):
        for _attempt in range(PLACEMENT_ATTEMPTS_PER_PARTICLE):
            candidate = rng.uniform(-0.5, 0.5, 3)
            if candidate @ candidate > 0.25:
                continue
            key = tuple(np.floor(candidate / cell).astype(int))
            if _clear(candidate, radius[i], key, cells, positions, radius):
                positions[i] = candidate
                cells.setdefault(key, []).append(i)
                break
        else:
            phi = float(np.sum(diameter**3) * eps**3)
            raise PlacementError(f"case.N0: cannot place particle {placed + 1} of {n} without overlap "
                                 f"(volume fraction phi={phi:.3g}); lower N0 or eps")
    return positions


def _clear(candidate, r_new, key, cells, positions, radius) -> bool:
    kx, ky, kz = key
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                for j in cells.get((kx + dx, ky + dy, kz + dz), ()):
                    d = candidate - positions[j]
                    if d @ d < (r_new + radius[j]) ** 2:
                        return False
    return True


def initial_state(case: Case, seed_sequence: np.random.SeedSequence) -> tuple[np.ndarray, Population]:
    """(positions (N, 3), population) for one case and seed; explicit positions win if given."""
    population_rng, placement_rng = (np.random.Generator(np.random.PCG64(s)) for s in seed_sequence.spawn(2))
    population = make_population(case, population_rng)
    if case.initial is not None:
        positions = np.asarray(case.initial.positions, dtype=float).reshape(-1, 3)
    else:
        positions = place_particles(population.diameter, case.eps, placement_rng)
    return positions, population
