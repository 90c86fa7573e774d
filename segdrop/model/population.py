"""Particle kinds, settling laws and the initial placement (SPEC §3).

Conventions (dimensionless): d* = d/d̄, ρ* = ρ/ρ̄; positions in units of L; the droplet is the
sphere of diameter 1 centred at the origin. After sampling, every population but ``kinds`` has
exactly mean ρ* = 1 and RMS d* = 1 (the nominal particle of eq. 4.2).

Populations:
- uniform: d* = ρ* = 1, one group ``all``.
- two_kinds: particles 0..N0/2−1 are kind 0 (light and/or small), N0/2..N0−1 kind 1 (heavy
  and/or large); ρ* = 1 ∓ β, d* = √(1 − α²) ∓ α. With β and α both > 0 the light kind is also
  the small kind (the thesis's experiment set 3). N0 must be even (checked by the schema).
- distribution: ρ* and d* drawn independently from N(1, σ²); draws ≤ ``DRAW_FLOOR`` are drawn
  again; then ρ* /= mean, d* /= RMS. Particles are ranked by U_n* and split into ``bins``
  equal-count bins, bin 1 slowest (ties broken by particle index). N0 % bins == 0 (schema).
- kinds (a measured mixture, `segdrop.inputs.physical`): per kind, its share of the particles
  (`kind_counts`) with d* and ρ* drawn from that kind's N(mean, sd²). **Decision:** *not* rescaled
  after sampling — d̄ and ρ̄ are the mixture's (the experiment's) nominal values, and each seed is one
  realisation of it, as each laboratory droplet is; rescaling each sample would change the physical
  particles with the sample's noise. With ``N0_sd`` the count itself varies over seeds
  (`particle_count`).

Settling laws (isolated terminal speed U_n*, units of U):
- nominal: U_n* = ρ* d*² (reduced gravity (1 − χ)g on each particle's mass; the thesis's law).
- archimedes: U_n* = d*² (ρ* − χ)/(1 − χ) (per-particle buoyancy, eq. 3.4); U_n* < 0 rises.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..inputs.schema import Case
from ..errors import PlacementError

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


def make_population(case: Case, rng: np.random.Generator, n: int | None = None) -> Population:
    """Draw the population of one case (deterministic given ``rng``).

    Parameters
    ----------
    case : Case
    rng : numpy.random.Generator
        The case's population generator (`model.population.initial_state` derives it from the seed).
    n : int, optional
        Particles to draw (default N0).

    Returns
    -------
    Population
        Per particle (N,): diameter d* and density ρ* (units of the mean), settling speed U_n* (units of U),
        kind index; the kinds' labels and values.
    """
    n = case.N0 if n is None else int(n)
    kind_name = case.resolved_population
    initial = case.initial
    if kind_name == "kinds":
        counts = kind_counts(n, [k.fraction for k in case.kinds])
        diameter = np.concatenate([_truncated_normal(rng, c, k.diameter_sd, k.diameter)
                                   for k, c in zip(case.kinds, counts)])
        density = np.concatenate([_truncated_normal(rng, c, k.density_sd, k.density) for k, c in zip(case.kinds, counts)])
        kind = np.repeat(np.arange(len(counts), dtype=np.int32), counts)
        labels = tuple(k.label for k in case.kinds)
        values = tuple(range(len(counts)))
    elif kind_name == "two_kinds":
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


def _truncated_normal(rng: np.random.Generator, n: int, sigma: float, mean: float = 1.0) -> np.ndarray:
    """n draws from N(mean, σ²); draws ≤ DRAW_FLOOR × mean (not a physical size or density) are drawn
    again."""
    values = rng.normal(mean, sigma, n)
    bad = values <= DRAW_FLOOR * mean
    while np.any(bad):
        values[bad] = rng.normal(mean, sigma, int(bad.sum()))
        bad = values <= DRAW_FLOOR * mean
    return values


def kind_counts(n: int, fractions: list[float]) -> np.ndarray:
    """Particles per kind for n particles and the kinds' fractions: floor(n f), the remainder to the
    kinds with the largest fractional parts (ties to the earlier kind) — the documented rule for
    counts that do not divide evenly."""
    exact = np.asarray(fractions, dtype=float) * n
    counts = np.floor(exact).astype(np.int64)
    order = np.argsort(-(exact - counts), kind="stable")
    counts[order[: n - int(counts.sum())]] += 1
    return counts


def particle_count(case: Case, rng: np.random.Generator) -> int:
    """N0 for one seed: N0 itself, or with ``N0_sd`` > 0 a draw round(N(N0, N0_sd²)) (at least 2; even
    for two kinds, which need equal halves)."""
    if case.N0_sd <= 0:
        return case.N0
    n = max(2, int(round(rng.normal(case.N0, case.N0_sd))))
    if case.resolved_population == "two_kinds":
        n = max(2, 2 * int(round(n / 2)))
    return n


RSA_PHI_MAX = 0.25  # random sequential addition slows down sharply above this (it jams near 0.38)
RELAX_ITERATIONS = 20_000
RELAX_STALL_PASSES = 1_000  # the relaxation gives up when the worst overlap has not halved over this many passes


STOKESIAN_PLACEMENT_GAP = 0.01  # d̄: the smallest initial surface gap of a `hydrodynamics: stokesian` droplet


def place_particles(diameter: np.ndarray, eps: float, rng: np.random.Generator, gap: float = 0.0) -> np.ndarray:
    """Centres (N, 3) random in the unit-diameter sphere, no two spheres overlapping, every surface gap
    at least ``gap`` (units of d̄; the spheres are placed with diameters d + gap).

    Up to φ = RSA_PHI_MAX by random sequential addition (`_sequential_placement`: uniform and
    independent); denser droplets, where addition jams, by relaxing random centres apart
    (`_relaxed_placement`). Raises PlacementError when neither can place them."""
    if gap > 0.0:
        diameter = diameter + gap
    phi = float(np.sum(diameter**3) * eps**3)
    if phi <= RSA_PHI_MAX:
        return _sequential_placement(diameter, eps, rng)
    return _relaxed_placement(diameter, eps, rng)


def _relaxed_placement(diameter: np.ndarray, eps: float, rng: np.random.Generator) -> np.ndarray:
    """Dense random packing of the centres in the sphere of diameter 1: centres drawn uniformly in it,
    then every overlapping pair pushed apart along its line of centres by its overlap (half each,
    a 1e-6 d̄ margin) and centres outside the sphere pulled back onto it, repeated until no pair
    overlaps — the relaxation ("overlap removal") that packs to about the random close packing of
    the container. Deterministic given rng; raises PlacementError when it does not converge."""
    from ..kernels.neighbours import neighbour_pairs

    n = diameter.shape[0]
    radius = 0.5 * eps * diameter
    positions = np.empty((n, 3))
    filled = 0
    while filled < n:
        candidates = rng.uniform(-0.5, 0.5, (2 * (n - filled) + 8, 3))
        inside = candidates[np.einsum("ij,ij->i", candidates, candidates) <= 0.25][: n - filled]
        positions[filled:filled + len(inside)] = inside
        filled += len(inside)
    margin = 1e-6 * eps
    worst_before = np.inf
    for iteration in range(RELAX_ITERATIONS):
        pairs = neighbour_pairs(positions, radius, 0.0)
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            offset = positions[j] - positions[i]
            distance = np.sqrt(np.einsum("ij,ij->i", offset, offset))
            overlap = radius[i] + radius[j] - distance
            pairs, offset, distance, overlap = pairs[overlap > 0], offset[overlap > 0], distance[overlap > 0], \
                overlap[overlap > 0]
        if not len(pairs):
            return positions
        if iteration % RELAX_STALL_PASSES == 0:  # beyond jamming the worst overlap stops shrinking: say so early
            worst = float(overlap.max())
            if iteration and worst > 0.5 * worst_before:
                break
            worst_before = worst
        normal = offset / np.maximum(distance, 1e-300)[:, None]
        push = (0.5 * (overlap + margin))[:, None] * normal
        move = np.zeros_like(positions)
        np.add.at(move, pairs[:, 0], -push)
        np.add.at(move, pairs[:, 1], push)
        positions += move
        norm = np.sqrt(np.einsum("ij,ij->i", positions, positions))
        outside = norm > 0.5
        positions[outside] *= (0.5 / norm[outside])[:, None]
    phi = float(np.sum(diameter**3) * eps**3)
    raise PlacementError(f"case.N0: cannot place {n} particles without overlap at volume fraction phi={phi:.3g} "
                         f"(the relaxation stalled: the droplet is jammed); lower N0 or eps")


def _sequential_placement(diameter: np.ndarray, eps: float, rng: np.random.Generator) -> np.ndarray:
    """Random sequential addition with rejection; candidate centres are drawn uniformly in the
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
    population = make_population(case, population_rng, particle_count(case, population_rng))
    if case.initial is not None:
        positions = np.asarray(case.initial.positions, dtype=float).reshape(-1, 3)
    else:
        # Stokesian dynamics resolves gaps: a droplet starts with none closer than the placement gap,
        # instead of the relaxation's touching pairs (which would start in the lubrication cut-off)
        gap = STOKESIAN_PLACEMENT_GAP if case.hydrodynamics == "stokesian" else 0.0
        positions = place_particles(population.diameter, case.eps, placement_rng, gap)
    return positions, population


def dense_droplet(n: int, phi: float, seed: np.random.SeedSequence, **case) -> tuple[np.ndarray, np.ndarray]:
    """(x (n, 3), radius (n,)) in L: the initial state of a random Stokesian droplet of n spheres at
    volume fraction φ, further case fields as given (`validation_dense.cost_table`, `bench stokesian`)."""
    eps = (phi / n) ** (1.0 / 3.0)
    x, population = initial_state(Case(N0=n, eps=eps, hydrodynamics="stokesian", **case), seed)
    return x, 0.5 * eps * population.diameter
