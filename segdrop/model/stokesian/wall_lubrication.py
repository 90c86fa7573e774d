"""Stokesian dynamics near plane walls (Swan & Brady 2007's construction, with the exact sphere–wall resistance):
the walls in the far-field grand mobility, and each sphere's exact resistance near each wall with the far field's
part subtracted, as one more term of the resistance problem (`solver`; the dense solver only: the images are a
dense matrix).

The far field: M = M∞ + Σ_walls M_wall at the FT level, M_wall the exact surface averages over both spheres of the
image part of Blake's (1971) tensor — translations by Faxén's (1 + a²/6 ∇²) on each side, rotations by ½ ∇×
(`image_grand_mobility`, `kernels.wall_images`, derived by tools/derive_wall_images.py): Swan & Brady's (2007)
Rotne–Prager–Blake tensor, for unequal spheres and with the rotations, whose diagonal is each sphere's own RPB terms.
With the free RPY tensor it is a Gram matrix of the half-space Green's function, positive definite for spheres above
the wall. Why all of it: (i) in M and not as an ambient flow — a force near a wall must reach the other spheres as
the wall lets it, and in the resistance form every force the corrections add is carried by M; with the images outside
M (tried first) the floor's lubrication force on a resting sphere went out as a free Stokeslet, 1.8e-3 of the
velocity already for spheres 10 radii up and 40 apart; (ii) the rotations and finite-size terms — with the point
images of the translations alone M lost positive definiteness: min eigenvalue −0.35 at a φ = 0.5 droplet landing
(t* = 0.1), −1.0 to −1.5 for packed layers on a floor (tests/model/test_wall_lubrication.py).

The near field: for sphere i of radius a at height h above wall k (unit normal e into the liquid), in units of 6πμ,

    Δ_ik = R_wall(h/a) − (S_ik)⁻¹,

S_ik the sphere's self mobility in M with that wall alone (translations (1/a)(1 + the RPB terms), rotations 3/(4a³)),
R_wall the exact 6 × 6 sphere–plane resistance (`wall_series`: Brenner, O'Neill, Dean & O'Neill, Jeffery):

    R_FU = a [f⊥ e e + f∥ (I − e e)],   R_TΩ = (4/3) a³ [g⊥ e e + g∥ (I − e e)],
    R_TU = −a² c [e×],   R_FΩ = R_TUᵀ = a² c [e×],        [e×] v = e × v.

So one sphere near one wall is exact at every gap (to the table's 1e-7): Brenner's normal and Goldman, Cox &
Brenner's parallel values (tests). The coupling's sign: a translating, torque-free sphere turns in the sense of
rolling along the wall, Ω ∝ +e × U (the wall's shear on its near side; Goldman, Cox & Brenner 1967). Δ_ik is
short-ranged in its translations (RPB is exact to (a/h)⁵) and carries the walls' rotational effects ((a/h)³) whole.

Unlike a pair's correction (`solver` module doc), Δ_ik acts on the sphere's own velocity, not on its velocity
relative to the flow it sits in: the wall does not move with that flow. (Tried first, relative to the flow: a sphere
pushed toward the floor by the others' flow then met it at that flow's speed — the lubrication resisted nothing —
and a φ = 0.5 droplet's particles went through the floor.) Far from the walls Δ_ik is small (the far field carries
the walls to (a/h)⁵ in translation), so the cloud's co-translation is not braked as a pair's would be. The pairs'
drive leaves each sphere's own wall terms out of their ū (`others_flow`).

Several walls: the code sums images and corrections over the walls, but runs take one (the schema's rule): two walls'
images superposed are no Gram matrix of any Green's function, and M lost positive definiteness in a corner (a
φ = 0.5 droplet of 40 falling into a floor and a side wall: LAPACK info 231 at the start). A corner, a channel or a
vessel takes the surface method's panels for the far field instead (`layer`), and each sphere near one of their
walls the same sphere–plane resistance on its tangent plane, with its own image in that plane moved out of the
panels' reach (`SurfaceWallLubrication`).
"""
from __future__ import annotations

import numpy as np

from ...kernels.wall_images import pair_blocks, wall_image_mobility
from ...kernels.walls import finite_image_flow
from .wall_series import wall_scalars

__all__ = ["PANEL_REACH", "SURFACE_REACH", "SphereWallCorrections", "SurfaceWallLubrication", "WallBlocksBase",
           "exact_wall_resistance", "free_mobility", "image_grand_mobility", "self_wall_blocks", "wall_frame",
           "wall_switch"]

# The surface method's walls: full sphere–wall lubrication up to h = max(3a, 2 s), none from h = max(5a, 3 s), s the
# panels' finest size, blended between (`SurfaceWallLubrication`). Why there: the reflection alone misses the wall's
# lubrication nearer than a few radii (it errs 0.45% at 3a, 32% at 1.2a, 13-fold at 1.01a: one sphere above a
# floor, panels 0.2 L, a = L/3), and it cannot resolve a sphere closer to the panels than their size whatever a
# (a = 0.01 L, panels 0.2 L: +9.8% at h = s/4, +1.4% at s/2, 1.6e-3 at s, 1.1e-4 at 2s, 2.1e-5 at 3s).
SURFACE_REACH = (3.0, 5.0)  # in sphere radii
PANEL_REACH = (2.0, 3.0)  # in panel sizes


def wall_frame(normal: np.ndarray) -> np.ndarray:
    """(3, 3): a right-handed frame whose rows are two axes along the wall and its unit normal (the third); for
    normals (N, 3), (N, 3, 3), each row's own."""
    e = np.asarray(normal, dtype=float)
    e = e / np.linalg.norm(e, axis=-1, keepdims=True)
    helper = np.eye(3)[np.argmin(np.abs(e), axis=-1)]
    t1 = np.cross(helper, e)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return np.stack([t1, np.cross(e, t1), e], axis=-2)


def image_grand_mobility(x: np.ndarray, radius: np.ndarray, point: np.ndarray, normal: np.ndarray,
                         out: np.ndarray | None = None) -> np.ndarray:
    """The wall's part of the FT grand mobility (6N, 6N) in the [U; Ω] × [F; T] layout (added into ``out`` when
    given): `kernels.wall_images` (Faxén-averaged Blake images, Swan & Brady's RPB for unequal spheres) in the
    wall's frame, turned to the global axes. x (N, 3), radius (N,) in L; normal into the liquid."""
    n = len(radius)
    frame = wall_frame(normal)
    local = np.ascontiguousarray((np.asarray(x, dtype=float) - point) @ frame.T)
    if out is None:
        out = np.zeros((6 * n, 6 * n))
    wall_image_mobility(local, np.ascontiguousarray(radius, dtype=float), frame, out)
    return out


def self_wall_blocks(radius: np.ndarray, height: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(N, 6, 6): each sphere's own wall terms of `image_grand_mobility` ([U; Ω] × [F; T], global axes)."""
    frame = wall_frame(normal)
    out = np.empty((len(radius), 6, 6))
    blk = np.empty((4, 3, 3))
    for k, (a, h) in enumerate(zip(radius, height)):
        pair_blocks(0.0, 0.0, h, 0.0, 0.0, h, a, a, blk)
        for m, (r, c) in enumerate(((0, 0), (0, 3), (3, 0), (3, 3))):
            out[k, r:r + 3, c:c + 3] = frame.T @ blk[m] @ frame
    return out


def exact_wall_resistance(radius: np.ndarray, xi: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(N, 6, 6): each sphere's exact sphere–plane resistance R_wall ([F; T] ← [U; Ω], units of 6πμ, module doc) at
    gaps ξ = h/a − 1 (N,); normal (3,) one wall's or (N, 3) each sphere's, into the liquid."""
    a = np.asarray(radius, dtype=float)
    e = np.broadcast_to(np.asarray(normal, dtype=float), (len(a), 3))
    f_normal, f_par, coupling, g_par, g_normal = wall_scalars(xi)
    ee = np.einsum("ia,ib->iab", e, e)
    tangential = np.eye(3) - ee
    cross = np.zeros((len(a), 3, 3))  # [e×] per sphere
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -e[:, 2], e[:, 1], -e[:, 0]
    cross -= np.transpose(cross, (0, 2, 1))
    exact = np.zeros((len(a), 6, 6))
    exact[:, :3, :3] = a[:, None, None] * (f_normal[:, None, None] * ee + f_par[:, None, None] * tangential)
    exact[:, 3:, 3:] = (4.0 / 3.0 * a**3)[:, None, None] * (g_normal[:, None, None] * ee
                                                           + g_par[:, None, None] * tangential)
    torque_by_u = -(a**2 * coupling)[:, None, None] * cross  # R_TU
    exact[:, 3:, :3] = torque_by_u
    exact[:, :3, 3:] = np.transpose(torque_by_u, (0, 2, 1))
    return exact


def free_mobility(radius: np.ndarray) -> np.ndarray:
    """(N, 6, 6): each sphere's own mobility in an unbounded liquid, diag((1/a) I, (3/(4a³)) I), units of 6πμ."""
    a = np.asarray(radius, dtype=float)
    out = np.zeros((len(a), 6, 6))
    out[:, :3, :3] = (1.0 / a)[:, None, None] * np.eye(3)
    out[:, 3:, 3:] = (0.75 / a**3)[:, None, None] * np.eye(3)
    return out


class WallBlocksBase:
    """Per-sphere 6 × 6 resistance blocks ``blocks`` (K, 6, 6) of spheres ``sphere`` (K,), in the [U; Ω] unknowns:
    how both kinds of wall correction join the resistance problem (dense: `add_to`; matrix-free: `apply`,
    `sparse_entries` for the preconditioner)."""

    radius: np.ndarray
    sphere: np.ndarray
    blocks: np.ndarray

    def indices(self, n: int) -> np.ndarray:
        """(K, 6): each block's rows in the [U (3N); Ω (3N)] unknowns of n spheres."""
        i = self.sphere[:, None]
        m = np.arange(3)[None, :]
        return np.concatenate([3 * i + m, 3 * n + 3 * i + m], axis=1)

    def add_to(self, R: np.ndarray) -> None:
        """R (6N, 6N) += Σ Δ_ik (both triangles; blocks of the same sphere summed in order)."""
        rows, cols, values = self.sparse_entries()
        np.add.at(R, (rows, cols), values)

    def apply(self, y: np.ndarray, out: np.ndarray) -> None:
        """out (6N,) += Σ Δ_ik y for y = [U; Ω] (6N,)."""
        idx = self.indices(len(self.radius))
        if len(idx):
            np.add.at(out, idx, np.einsum("kab,kb->ka", self.blocks, y[idx]))

    def sparse_entries(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, columns, values) of Σ Δ_ik as a sparse matrix's entries (duplicates summed by the caller)."""
        idx = self.indices(len(self.radius))
        k = len(idx)
        rows = np.broadcast_to(idx[:, :, None], (k, 6, 6)).ravel()
        cols = np.broadcast_to(idx[:, None, :], (k, 6, 6)).ravel()
        return rows, cols, self.blocks.ravel()


class SphereWallCorrections(WallBlocksBase):
    """The spheres' wall corrections Δ_ik (module doc) at a configuration.

    Parameters
    ----------
    radius : (N,) array
        The spheres' radii in L.
    walls : list of (point (3,), unit normal (3,))
        The plane walls, normals into the liquid.
    xi_min : float
        The gap ξ = h/a − 1 below which the lubrication stops growing (as for pairs: contacts take over).
    """

    def __init__(self, radius: np.ndarray, walls, xi_min: float):
        self.radius = np.ascontiguousarray(radius, dtype=float)
        self.walls = [(np.asarray(p, dtype=float), np.asarray(e, dtype=float) / np.linalg.norm(e)) for p, e in walls]
        self.xi_min = float(xi_min)
        self.sphere = np.zeros(0, dtype=np.int64)  # (K,) the sphere of each block
        self.blocks = np.zeros((0, 6, 6))  # (K, 6, 6) Δ in [U; Ω] of that sphere
        self.self_image = np.zeros((len(self.radius), 3, 6))  # each sphere's own wall terms, U ← [F; T] (summed)
        self._x = None

    def factor(self, x: np.ndarray) -> None:
        """The blocks at x (N, 3): one per sphere and wall; and each sphere's own wall terms (N, 3, 6)."""
        x = np.ascontiguousarray(x, dtype=float)
        if self._x is not None and np.array_equal(self._x, x):
            return
        a = self.radius
        n = len(a)
        spheres, blocks = [], []
        self.self_image = np.zeros((n, 3, 6))
        for point, e in self.walls:
            height = (x - point) @ e
            xi = np.maximum(height / a - 1.0, self.xi_min)
            own = self_wall_blocks(a, height, e)  # the far field's own wall terms of each sphere
            self.self_image += own[:, :3, :]
            far_resistance = np.linalg.inv(free_mobility(a) + own)  # what the far field inverts to for that sphere alone
            exact = exact_wall_resistance(a, xi, e)
            block = exact - far_resistance
            block = 0.5 * (block + np.transpose(block, (0, 2, 1)))  # symmetric to rounding (inv's last bits)
            spheres.append(np.arange(n))
            blocks.append(block)
        self.sphere = np.concatenate(spheres) if spheres else np.zeros(0, dtype=np.int64)
        self.blocks = np.concatenate(blocks) if blocks else np.zeros((0, 6, 6))
        self._x = x.copy()

    def add_images(self, x: np.ndarray, M: np.ndarray) -> None:
        """M (6N, 6N) += each wall's `image_grand_mobility` at x."""
        for point, e in self.walls:
            image_grand_mobility(x, self.radius, point, e, M)

    def others_flow(self, mobility_force: np.ndarray, force: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """(M [F; T])_i (N, 3) without each sphere's own wall terms: what `solver`'s pair drive calls the far field
        (it takes the free self term F_i/a_i off itself)."""
        loads = np.concatenate([force, torque], axis=1)
        return mobility_force - np.einsum("iab,ib->ia", self.self_image, loads)


def wall_switch(height: np.ndarray, inner: np.ndarray, outer: np.ndarray) -> np.ndarray:
    """The surface walls' lubrication weight at heights (N,): 1 up to inner, 0 from outer, 1 − 3σ² + 2σ³ between
    (the multi-rate near set's switch): a sphere crossing the reach meets no jump."""
    sigma = np.clip((np.asarray(height, dtype=float) - inner) / (outer - inner), 0.0, 1.0)
    return 1.0 - 3.0 * sigma**2 + 2.0 * sigma**3


class SurfaceWallLubrication(WallBlocksBase):
    """Sphere–wall lubrication at the surface method's walls (several planes, a box or cylinder vessel), where the
    walls' far field is the panels' reflection of the particles' flow, an ambient flow of the resistance problem
    (`layer` module doc), not images in M.

    For sphere i within reach of surface k (h < max(SURFACE_REACH[1] a, PANEL_REACH[1] s); h its centre's distance,
    e the unit normal at its foot point — a curved wall's tangent plane there; s the panels' finest size), with
    weight w = `wall_switch` (1 up to max(SURFACE_REACH[0] a, PANEL_REACH[0] s)):

        R += w (R_wall(h/a) − R_free),

    R_wall the exact sphere–plane resistance (module doc), R_free = diag(a I, (4/3) a³ I); and the sphere's own
    image in that plane, of strength w F_i (the Faxén-averaged Blake image, `kernels.walls.finite_image_flow`),
    joins the ambient flow at every other sphere and the flow the panels must cancel. With its free field it
    vanishes on the plane, so the panels no longer see sphere i's own flow on its near wall (which they could not
    resolve at gaps below their spacing: the reflection alone gave one sphere at h/a = 1.01 above a floor 13 times
    Brenner's mobility) and the others get its image in closed form. For one sphere near one wall (w = 1) the
    problem is R_wall U = F, exact at every gap; R_wall − R_free is positive semi-definite (a wall only adds
    dissipation), so R stays positive definite. The other walls stay the panels': their boundary data holds the
    sphere's free field plus its image, so they cancel what the image leaves on them, and the near wall's panels
    what the others' flow leaves there (the method of reflections, the panels doing all but the first). Where
    w < 1 the two forms blend (they meet to 1e-4 there); beyond the reach the panels carry the wall alone, which
    they resolve there (module constants). The correction acts on the sphere's own
    velocity (the wall is at rest: `SphereWallCorrections`). Left out: the wall's lubrication force is not in
    the reflected flow (the panels and the image reflect the given forces F, not F less that force), so while a
    sphere is being slowed by a wall the others feel its image as if it were not — once it rests, its contact
    force has taken the load and F = 0 for both.

    Parameters
    ----------
    radius : (N,) array
        The spheres' radii in L.
    surfaces : list
        The walls as the contacts see them (`model.boundaries.contact_surfaces`: ``heights(x)``, ``normals(x)``).
    xi_min : float
        The gap ξ = h/a − 1 below which the lubrication stops growing (as for pairs: contacts take over).
    panel_size : float
        The panels' finest size s (L): the reach grows with it (module constants).
    """

    def __init__(self, radius: np.ndarray, surfaces, xi_min: float, panel_size: float = 0.0):
        self.radius = np.ascontiguousarray(radius, dtype=float)
        self.surfaces = list(surfaces)
        self.xi_min = float(xi_min)
        self.inner = np.maximum(SURFACE_REACH[0] * self.radius, PANEL_REACH[0] * panel_size)  # (N,) heights, L
        self.outer = np.maximum(SURFACE_REACH[1] * self.radius, PANEL_REACH[1] * panel_size)
        self.sphere = np.zeros(0, dtype=np.int64)
        self.blocks = np.zeros((0, 6, 6))
        self.weight = np.zeros(0)  # (K,) each block's w
        self.foot = np.zeros((0, 3))  # (K, 3) each block's foot point on its wall
        self.frames = np.zeros((0, 3, 3))  # (K, 3, 3) the tangent plane's frame there (`wall_frame`)
        self._x = None

    def factor(self, x: np.ndarray) -> None:
        """The blocks at x (N, 3): one per sphere and surface within reach; kept until x changes."""
        x = np.ascontiguousarray(x, dtype=float)
        if self._x is not None and np.array_equal(self._x, x):
            return
        a = self.radius
        spheres, blocks, weights, feet, frames = [], [], [], [], []
        for surface in self.surfaces:
            height = surface.heights(x)
            near = np.flatnonzero(height < self.outer)
            if not len(near):
                continue
            b, h = a[near], height[near]
            e = np.ascontiguousarray(surface.normals(x)[near])
            weight = wall_switch(h, self.inner[near], self.outer[near])
            xi = np.maximum(h / b - 1.0, self.xi_min)
            block = exact_wall_resistance(b, xi, e)
            block[:, :3, :3] -= b[:, None, None] * np.eye(3)  # less R_free = diag(a I, (4/3) a³ I)
            block[:, 3:, 3:] -= (4.0 / 3.0 * b**3)[:, None, None] * np.eye(3)
            block *= weight[:, None, None]
            spheres.append(near)
            blocks.append(0.5 * (block + np.transpose(block, (0, 2, 1))))
            weights.append(weight)
            feet.append(x[near] - h[:, None] * e)
            frames.append(wall_frame(e))
        self.sphere = np.concatenate(spheres) if spheres else np.zeros(0, dtype=np.int64)
        self.blocks = np.concatenate(blocks) if blocks else np.zeros((0, 6, 6))
        self.weight = np.concatenate(weights) if weights else np.zeros(0)
        self.foot = np.concatenate(feet) if feet else np.zeros((0, 3))
        self.frames = np.concatenate(frames) if frames else np.zeros((0, 3, 3))
        self._x = x.copy()

    def image_flow(self, x: np.ndarray, force: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
        """The near spheres' images (class doc) for forces (N, 3) at x (N, 3): their flow (N, 3) at the spheres
        (each without its own images), or (M, 3) at ``points`` (M, 3; bare points, e.g. the panels' centres)."""
        self.factor(x)
        at_spheres = points is None
        targets = x if at_spheres else np.ascontiguousarray(points, dtype=float)
        out = np.zeros((len(targets), 3))
        if len(self.sphere):
            k = self.sphere
            finite_image_flow(targets, self.radius if at_spheres else np.zeros(len(targets)),
                              np.arange(len(targets)) if at_spheres else np.full(len(targets), -1),
                              np.ascontiguousarray(self._x[k]), np.ascontiguousarray(self.radius[k]),
                              np.ascontiguousarray(k), np.ascontiguousarray(self.weight[:, None] * force[k]),
                              self.foot, self.frames, out)
        return out
