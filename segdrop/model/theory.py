"""Analytic limits the simulations are tested against (pure functions, no I/O).

**The O(Re_d) cloud-speed law.** Near a point force f convected with speed C the Oseen field is the
Stokeslet plus, to first order in k = C/(2ν), the degree-0 term −(k/32πμ)(I∇² − ∇∇)(r + r·w)² · f
(w = convection direction). Its part that survives averaging over directions (or summing over a
configuration, where the odd parts cancel pairwise) is the uniform stream

    Δu = −(3 a k / 16) [6 s − 2 w (w·s)]      (f = 6πμ a s; = −(3/4) a k s when w ∥ s)

For a frozen cloud of N0 identical spheres settling with slip s = −e_y (U units, a = ε/2, ν* = ε/Re_p,
Re_p = 5 Re_d/(6 N0)) the mean fall speed V = −⟨v_y⟩ therefore changes at small Re_d by

* slip convection (C = |s| = 1 for every source, w ∥ s):  dV/dRe_d = −(5/32)(N0 − 1)/N0 — exactly,
  since all sources are identical and the odd terms cancel in the mean;
* particle convection (C_j = |v_j|, w_j = v̂_j, at Re_d → 0 the Stokes velocities):
  dV/dRe_d = −(5/(128 N0²)) Σ_j (N0 − 1) |v_j| (6 − 2 w_{j,y}²) ≈ −(5/32)(N0 − 1)/N0 ⟨|v|⟩,
  the uniform term only (the odd terms cancel in expectation by the fore–aft symmetry of Stokes flow).

The second is the O(Re_d) Oseen drag correction of the cloud as a whole: a Hadamard–Rybczynski drop
of viscosity ratio 1 has drag F_HR (1 + (5/32) Re_d) (Taylor & Acrivos 1964), so its speed falls as
U_d,HR (1 − (5/32) Re_d) — the particle variant reproduces it with ⟨|v|⟩ ≈ U_d; the slip variant
is smaller by the factor ⟨|v|⟩ ≈ U_d/U ≈ (6/5) N0 ε because its Oseenlets are convected by the slip.
"""
from __future__ import annotations

import numpy as np

DROP_DRAG_SLOPE = 5.0 / 32.0  # d(F/F_HR)/dRe_d of a drop with viscosity ratio 1 (Taylor & Acrivos 1964)


def slip_cloud_speed_slope(N0: int) -> float:
    """dV/dRe_d at Re_d → 0 for the slip-convected model, identical particles, no contacts."""
    return -DROP_DRAG_SLOPE * (N0 - 1) / N0


def particle_cloud_speed_slope(v_stokes: np.ndarray) -> float:
    """dV/dRe_d at Re_d → 0 for the particle-convected model from the uniform O(k) term, given the
    particles' Stokes-limit velocities v_stokes (N0, 3) (U units; identical particles, slip −e_y)."""
    v = np.asarray(v_stokes, dtype=float)
    n0 = len(v)
    speed = np.linalg.norm(v, axis=1)
    w_y = v[:, 1] / speed
    return -5.0 / (128.0 * n0**2) * (n0 - 1) * float(np.sum(speed * (6.0 - 2.0 * w_y**2)))


def drop_speed_slope(U_d: float) -> float:
    """dU_d/dRe_d = −(5/32) U_d of a Hadamard–Rybczynski drop (viscosity ratio 1) at small Re_d."""
    return -DROP_DRAG_SLOPE * U_d


def brenner_normal_mobility(h_over_a: float) -> float:
    """Brenner's (1961) exact mobility of a sphere translating normal to a plane wall (1/λ), by his series, at
    centre height h over radius a; the terms fall as e^{−2nα} (cosh α = h/a), summed until that is negligible."""
    alpha = float(np.arccosh(h_over_a))
    n = np.arange(1, int(min(4000, max(20, 340 / alpha))) + 1)
    terms = n * (n + 1) / ((2 * n - 1) * (2 * n + 3)) * (
        (2 * np.sinh((2 * n + 1) * alpha) + (2 * n + 1) * np.sinh(2 * alpha))
        / (4 * np.sinh((n + 0.5) * alpha) ** 2 - (2 * n + 1) ** 2 * np.sinh(alpha) ** 2) - 1)
    return float(1.0 / (4.0 / 3.0 * np.sinh(alpha) * terms.sum()))


def faxen_parallel_mobility(h_over_a: float) -> float:
    """Faxén's series for a sphere translating parallel to a plane wall, to (a/h)^5 (it holds for h/a ≳ 2)."""
    q = 1.0 / h_over_a
    return 1 - 9 / 16 * q + q**3 / 8 - 45 / 256 * q**4 - q**5 / 16
