"""The boundary as a layer over the far field (`case.walls`): the pair sum's velocities plus the walls' image
field, with the pair sum's interface, so that every integrator (overdamped RK, the inertial slip solve) runs
on it unchanged.

What is built: one plane no-slip wall under the Stokes far field (`interaction: stokes`): the exact Blake
(1971) image system of each particle's point force, and the Rotne–Prager–Blake self mobility of Swan & Brady
(2007) for each sphere itself (`kernels.walls`; validated against the exact normal mobility of Brenner 1961
and Faxén's parallel series, tests/kernels/test_walls.py). Not yet (issue #42): the image's finite-size terms
for pairs, the Oseen fields' walls (no closed-form image: a surface of regularised Stokeslets), several walls
and vessels, Stokesian dynamics' sphere–wall lubrication. Contacts with a wall are the contact model's
(`model.contacts`: the DEM laws against the wall as against an immovable sphere of infinite radius); without
contacts (``contact.enabled: false``) a particle that reaches the wall stops the run with a SolverError, and
with them a particle whose centre comes within half its radius of the plane does (the contact model failed).
"""
from __future__ import annotations

import numpy as np

from ..errors import SolverError
from ..kernels.walls import wall_image_velocity
from .far_field import PairSumLayerBase

__all__ = ["WalledPairSum"]


class WalledPairSum(PairSumLayerBase):
    """A pair sum (`model.far_field.PairSum`) with the walls' image field added to every evaluation.

    Parameters
    ----------
    pair_sum : PairSum
        The unbounded far field.
    walls : list of inputs.schema.Wall
    radius : (N,) array
        The particles' radii in L.
    contacts : bool
        Whether the contact model acts at the walls (then a small overlap is the contact's, not an error).
    """

    def __init__(self, pair_sum, walls, radius: np.ndarray, contacts: bool = False):
        super().__init__(pair_sum)
        self.contacts = contacts  # the contact model holds particles at the wall: a small overlap is allowed
        self.walls = [(np.asarray(w.point, dtype=float), np.asarray(w.unit_normal(), dtype=float)) for w in walls]
        self.radius = np.ascontiguousarray(radius, dtype=float)

    def __getattr__(self, name: str):
        """Everything else the far field's interface has (its skip counters, …) is the far field's."""
        if name == "far":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.far, name)

    def velocity_and_vorticity(self, x, slip, targets, out=None):
        """(`__call__` — the far field *and* the walls' images —, the far field's vorticity at targets). Without it
        the far field's own fused pass answered through `__getattr__`, and the contact steps' held velocity lost
        the walls' images whenever friction asks for the spin."""
        return self(x, slip, out), self.far.vorticity_at(targets, x, slip)

    def vorticity_at(self, targets, x, slip, convection=None):
        """The far field's vorticity (the contact model's free spin); the wall's image vorticity is left out."""
        return self.far.vorticity_at(targets, x, slip, convection)

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None,
                 convection: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) for slips (N, 3): the far field and each wall's image field."""
        u = self.far(x, slip, out, convection=convection)
        image = np.empty_like(u)
        for k, (point, normal) in enumerate(self.walls):
            heights = (x - point) @ normal
            reach = 0.5 * self.radius if self.contacts else self.radius
            inside = np.flatnonzero(heights <= reach)
            if len(inside):
                i = int(inside[0])
                why = ("the contacts did not hold it: raise contact.elasticity or lower numerics.dt" if self.contacts
                       else "contacts are off (contact.enabled: false), so nothing holds it")
                raise SolverError(f"walls[{k}]: particle {i} reached the wall (centre {heights[i]:.3g} L from the plane, "
                                  f"radius {self.radius[i]:.3g} L): {why}")
            wall_image_velocity(np.ascontiguousarray(x), self.radius, np.ascontiguousarray(slip), heights, normal, image)
            u += image
        return u
