"""What the stepping hands a writer: one output `Frame` (time, positions, velocities, per-frame
diagnostics and the state a resumed run needs), and the diagnostics' names and meanings
(`DIAGNOSTICS`), which the trajectory store writes as variables. Data only: the writers (`io`) read
this module without importing the time stepper.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["DIAGNOSTICS", "Frame", "FrameSink"]

DIAGNOSTICS = {
    "steps": "time steps taken since t* = 0",
    "rejected_steps": "rejected adaptive steps since t* = 0",
    "kernel_evaluations": "pair-sum evaluations since t* = 0",
    "solver_iterations": "implicit fluid-solve and particle-convection iterations in the last frame interval",
    "solver_residual": "largest relative residual of the fluid solve in the last frame interval",
    "min_gap": "smallest surface gap between two particles / d_bar (negative: overlap)",
    "contacts": "pairs in contact at the frame",
    "max_overlap": "largest contact overlap / d_bar in the last frame interval",
    "substeps": "contact sub-steps in the last frame interval (clustered: of the busiest cluster per pass)",
    "cluster_substeps": "contact sub-steps summed over clusters in the last frame interval (the clustered integrator's work)",
    "contact_steps": "fluid steps in the last frame interval that had pairs near contact",
    "tree_error": "treecode: largest sampled relative RMS error of the velocity in the last frame interval (0: direct)",
    "far_field_error": "multi-rate far field: largest extrapolation error of the far part at a refresh in the last "
                       "frame interval, relative to the largest velocity (0: single-rate)",
}


@dataclass
class Frame:
    """One output frame: time, positions (N, 3), velocities (N, 3), diagnostics."""

    t: float
    x: np.ndarray
    v: np.ndarray
    diagnostics: dict[str, float] = field(default_factory=dict)
    state: dict[str, np.ndarray] | None = None  # everything needed to resume after this frame, bit for bit


FrameSink = Callable[[Frame], None]
