"""Why the inertial slip solve stalls (issue #44): the spectrum of the linearised system at a cloud.

The inertial step solves s = b − κ⊙U(x; s) (`model.slip_solve`, κ = τ/(h + τ) per particle). Linearised at
a slip s₀ it is (I + K J) δs = r with J = ∂U/∂s (3N × 3N, by central finite differences of the model's own
pair sum in double precision) and K = diag(κ). What decides the solvers:

* the fixed-point / Gauss–Seidel iteration converges only where the spectral radius of K J is below 1;
* GMRES converges on any nonsingular system, as fast as the eigenvalues of I + K J cluster away from 0
  (the smallest real part, the condition number); a real part ≤ 0 makes the system ill-posed;
* the asymmetry ‖J − Jᵀ‖/‖J‖ says how far the model is from a mobility (Stokes, equal spheres: symmetric,
  positive).

`segdrop bench slip-spectrum CONFIG` prints these per far-field model at the config's placed cloud (slip
s₀ = the overdamped gravity slips; particle convection: c held at the overdamped velocity).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

MODELS = (("stokes", "slip"), ("oseen", "slip"), ("oseen", "particle"))


def linearised_system(case, seed: int = 0, relative_step: float = 1e-6):
    """(J (3N, 3N), κ (N,), the pair-sum seconds) of a resolved case's placed cloud, inertial dynamics."""
    from ..model.far_field import PairSum, gravity_slip, relaxation_time
    from ..model.scene import build_scene

    scene = build_scene(case, seed)
    pop = scene.population
    x = np.array(scene.positions)
    n = len(x)
    tau = relaxation_time(scene.params.St, pop.diameter, pop.density, case.case.chi)
    kappa = tau / (case.numerics.dt + tau)
    s0 = gravity_slip(pop.settling_speed)
    pair_sum = PairSum(scene.hydrodynamics, 0.0, scene.summation, scene.numerics.tree_tol, "double", True)
    convection = None
    if case.case.interaction == "oseen" and case.case.oseen_velocity == "particle":
        convection = s0 + pair_sum(x, s0, convection=s0)  # held: the overdamped velocity's first estimate

    def velocity(s_flat):
        return pair_sum(x, s_flat.reshape(n, 3), convection=convection).ravel()

    step = relative_step * max(1.0, float(np.abs(s0).max()))
    started = time.perf_counter()
    jacobian = np.empty((3 * n, 3 * n))
    base = s0.ravel()
    for k in range(3 * n):
        up, down = base.copy(), base.copy()
        up[k] += step
        down[k] -= step
        jacobian[:, k] = (velocity(up) - velocity(down)) / (2.0 * step)
    return jacobian, kappa, time.perf_counter() - started


def slip_spectrum(config: Path, seed: int = 0, models=MODELS) -> list[dict]:
    """One row per far-field model (interaction, oseen_velocity) at the first case of a sweep file, inertial.

    Returns
    -------
    list of dict
        model, N, κ range, the smallest and largest real part of the eigenvalues of I + K J, their largest
        imaginary part, the spectral radius of K J, cond(I + K J), the asymmetry of J, seconds.
    """
    from ..inputs.sweep import ResolvedCase, expand, load_sweep

    base = expand(load_sweep(config))[0]
    rows = []
    for interaction, convection in models:
        case = base.case.model_copy(update={"interaction": interaction, "oseen_velocity": convection,
                                            "dynamics": "inertial", "hydrodynamics": "far_field"})
        resolved = ResolvedCase(case=case, numerics=base.numerics, swept=())
        jacobian, kappa, seconds = linearised_system(resolved, seed)
        scaled = np.repeat(kappa, 3)[:, None] * jacobian
        system = np.eye(len(scaled)) + scaled
        eigenvalues = np.linalg.eigvals(system)
        rows.append({"model": f"{interaction}" + (f" ({convection})" if interaction == "oseen" else ""),
                     "N": len(kappa), "kappa_min": float(kappa.min()), "kappa_max": float(kappa.max()),
                     "min_real": float(eigenvalues.real.min()), "max_real": float(eigenvalues.real.max()),
                     "max_imag": float(np.abs(eigenvalues.imag).max()),
                     "radius_KJ": float(np.abs(eigenvalues - 1.0).max()),
                     "condition": float(np.linalg.cond(system)),
                     "asymmetry": float(np.linalg.norm(jacobian - jacobian.T) / np.linalg.norm(jacobian)),
                     "seconds": seconds})
    return rows


def spectrum_table(rows: list[dict], config: str) -> str:
    lines = [f"{config}, its first case, seed 0, inertial, at the placed cloud (s₀: the gravity slips)", "",
             "| model | N | κ | min Re λ(I+KJ) | max Re λ | max abs Im λ | ρ(KJ) | cond(I+KJ) | asymmetry of J |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['model']} | {r['N']} | {r['kappa_min']:.3f}–{r['kappa_max']:.3f} | {r['min_real']:.3g} | "
                     f"{r['max_real']:.3g} | {r['max_imag']:.3g} | {r['radius_KJ']:.3g} | {r['condition']:.3g} | "
                     f"{r['asymmetry']:.2g} |")
    return "\n".join(lines)
