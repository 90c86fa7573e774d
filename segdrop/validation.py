"""Validation against physics that does not depend on the thesis (`make validation`).

Each case returns plain numbers (ensembles over seeds with their spread); `segdrop validate-physics`
(``make validation``) writes them to docs/validation.md with plots. Tests run smoke versions.
"""
from __future__ import annotations

import numpy as np

from . import theory
from .cases import ResolvedCase
from .config import Case, Numerics
from .dynamics import FluidVelocity, PairSum, gravity_slip
from .integrate import build_scene


def frozen_fall_velocities(case: Case, seed: int, tol: float = 1e-13) -> np.ndarray:
    """Particle velocities (N0, 3) of the initial (frozen) cloud of a case, contacts ignored."""
    scene = build_scene(ResolvedCase(case, Numerics(oseen_skip_tol=0.0), ()), seed)
    fluid = FluidVelocity(PairSum(scene.hydrodynamics), tol, 500)
    slip = gravity_slip(scene.population.settling_speed)
    return fluid(scene.positions, slip) + slip


def cloud_speed_slope(N0: int, eps: float, oseen_velocity: str, seed: int, re_step: float = 0.01) -> dict:
    """Measured and derived dV/dRe_d at Re_d → 0 of one frozen random cloud (uniform particles).

    Measured: Richardson extrapolation of the difference quotients at Re_d = h, 2h against the
    Stokes cloud (error O(h²)); derived: `theory` (uniform O(k) Oseenlet term).
    """
    base = dict(N0=N0, eps=eps, contact={"enabled": False})
    v_stokes = frozen_fall_velocities(Case(interaction="stokes", **base), seed)
    speed0 = -v_stokes[:, 1].mean()
    speeds = [-frozen_fall_velocities(Case(Re_d=m * re_step, oseen_velocity=oseen_velocity, **base), seed)[:, 1].mean()
              for m in (1, 2)]
    q1 = (speeds[0] - speed0) / re_step
    q2 = (speeds[1] - speed0) / (2 * re_step)
    derived = (theory.slip_cloud_speed_slope(N0) if oseen_velocity == "slip"
               else theory.particle_cloud_speed_slope(v_stokes))
    return {"measured": 2 * q1 - q2, "derived": derived, "stokes_speed": speed0,
            "drop": theory.drop_speed_slope(speed0 - 1.0)}
