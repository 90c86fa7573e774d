"""The boundary as a layer over the far field (`case.walls`, `case.vessel`): the pair sum's velocities plus the
walls' field, with the pair sum's interface, so that every integrator (overdamped RK, the inertial slip solve)
runs on it unchanged. Two methods (`inputs.sweep.wall_method`):

* ``images`` (`WalledPairSum`): one plane no-slip wall under the Stokes far field (`interaction: stokes`): the
  exact Blake (1971) image system of each particle's point force, and the Rotne–Prager–Blake self mobility of
  Swan & Brady (2007) for each sphere itself (`kernels.walls`; validated against the exact normal mobility of
  Brenner 1961 and Faxén's parallel series, tests/kernels/test_walls.py). Pairs carry the point-force image.
* ``surface`` (`SurfaceWalls`): every model, several walls and vessels. Each wall is cut into flat rectangular
  panels of constant traction q (a first-kind boundary-element single layer; `kernels.surfaces`) whose tractions
  make the total flow vanish at the panels' centres: A q = −u_p(centres), u_p the particles' own field there
  (Stokeslets, or the Oseenlets of either convection: the liquid is at rest relative to the walls, so the walls'
  own forces carry no wake and their flow is Stokes flow, exact in the Stokes limit, docs/decisions.md "Walls").
  A is fixed (the walls do not move): it is LU-factorised once, and every evaluation costs the particles' field
  at the M centres (N·M pairs), one pair of triangular solves ((3M)² each) and the walls' field at the particles
  (N·4M, the 2 × 2 Gauss rule, finer on the panels nearest each particle) — on the walls' own clock
  (``numerics.wall_every``, `model.wall_clock`) the first two only at refreshes, the tractions carried between. The panels are graded:
  ``wall_spacing`` where a wall passes the droplet's column (the vertical line through the droplet's start, from
  above it down the fall's Hadamard–Rybczynski distance), growing by GRADING × the distance from it, a vessel's
  at most its smallest dimension / VESSEL_PANELS. A closed vessel's single layer has the uniform normal traction
  in its null space (it moves no liquid): the matrix carries that direction deflated (A + σ ν̂ν̂ᵀ, ν = n × area),
  which leaves the flow unchanged. Validated against the published wall factors of a point force beside one
  plane (Lorentz 9/8, 9/16), midway between two (Faxén), on the axis of a circular cylinder (Haberman & Sayre's
  2.10444) and of a square duct (1.903), tests/model/test_surface_walls.py and docs/validation-walls.md.

Contacts with a wall are the contact model's (`model.contacts`: the DEM laws against the wall as against an
immovable sphere of infinite radius; a box's faces are planes, a cylinder's curved wall the tangent plane at the
particle's foot point, `contact_surfaces`); without contacts (``contact.enabled: false``) a
particle that reaches the wall stops the run with a SolverError, and with them a particle whose centre comes
within half its radius of the wall does (the contact model failed). Stokesian dynamics carries its walls itself
(`model.stokesian.layer`: one plane exactly, with sphere–wall lubrication; anything else as this module's
`SurfaceReflection` of its far field, an ambient flow), not through this layer. Not yet (issue #42): the image's
finite-size terms for pairs.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from ..kernels.walls import wall_image_velocity
from .far_field import PairSumLayerBase
from .wall_clock import ClockedReflection, WallClock, solve_in_rounds

__all__ = ["CylinderSide", "PlaneSurface", "SurfaceMesh", "SurfaceReflection", "SurfaceWalls", "TooManyPanels",
           "WallLayerBase", "WalledPairSum", "boundary_clearance", "boundary_layer", "case_mesh", "check_meshes",
           "check_reach", "contact_surfaces", "surface_mesh"]


class WallLayerBase(PairSumLayerBase):
    """What both wall methods share: the far field's interface for everything else, and the fused velocity and
    vorticity call answered by the walled velocity (the contact model's free spin is the far field's vorticity:
    the walls' own vorticity is left out)."""

    def __getattr__(self, name: str):
        """Everything else the far field's interface has (its skip counters, …) is the far field's."""
        if name == "far":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.far, name)

    def velocity_and_vorticity(self, x, slip, targets, out=None):
        """(`__call__` — the far field *and* the walls —, the far field's vorticity at targets). Without it the far
        field's own fused pass answered through `__getattr__`, and the contact steps' held velocity lost the walls
        whenever friction asks for the spin."""
        return self(x, slip, out), self.far.vorticity_at(targets, x, slip)

    def vorticity_at(self, targets, x, slip, convection=None):
        return self.far.vorticity_at(targets, x, slip, convection)


class WalledPairSum(WallLayerBase):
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

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None,
                 convection: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) for slips (N, 3): the far field and each wall's image field."""
        u = self.far(x, slip, out, convection=convection)
        image = np.empty_like(u)
        for k, (point, normal) in enumerate(self.walls):
            heights = (x - point) @ normal
            check_reach(heights, self.radius, self.contacts, f"walls[{k}]")
            wall_image_velocity(np.ascontiguousarray(x), self.radius, np.ascontiguousarray(slip), heights, normal, image)
            u += image
        return u


# ---------------------------------------------------------------------------------------------- surface method

GRADING = 0.3  # a panel grows by this × its distance from the droplet's column (docs/validation-walls.md)
VESSEL_PANELS = 8  # a vessel's panels stay below its smallest dimension over this (its flow's own length scale)
MAX_WALL_PANELS = 3000  # 9000 unknowns: a 650 MB matrix, factorised in about a minute on 2 cores


@dataclass(frozen=True)
class SurfaceMesh:
    """The walls' flat rectangular panels, M of them. centres, normals (M, 3): positions (L) and unit normals
    into the liquid; t1, t2 (M, 3): the panels' in-plane unit axes; h1, h2 (M,): their half-widths along them
    (L); closed: per closed surface (a vessel), its panels' index range."""

    centres: np.ndarray
    normals: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    h1: np.ndarray
    h2: np.ndarray
    closed: tuple[tuple[int, int], ...] = ()

    @property
    def area(self) -> np.ndarray:
        return 4.0 * self.h1 * self.h2

    @property
    def panels(self) -> tuple[np.ndarray, ...]:
        """(centres, t1, t2, h1, h2): the arguments of `kernels.surfaces`."""
        return self.centres, self.t1, self.t2, self.h1, self.h2

    def __len__(self) -> int:
        return len(self.centres)


class _Column:
    """The droplet's column: the vertical segment through its start, from 0.5 L above its centre down the fall's
    distance + 0.5 L. ``spacing(p)`` (K, 3) → (K,): the panel size wanted at p."""

    def __init__(self, fall: float, finest: float, coarsest: float = math.inf):
        self.top, self.bottom, self.finest, self.coarsest = 0.5, -(fall + 0.5), finest, max(coarsest, finest)

    def spacing(self, p: np.ndarray) -> np.ndarray:
        y = np.clip(p[:, 1], self.bottom, self.top)
        distance = np.sqrt(p[:, 0] ** 2 + (p[:, 1] - y) ** 2 + p[:, 2] ** 2)
        return np.minimum(self.coarsest, np.maximum(self.finest, GRADING * np.maximum(distance - 0.5, 0.0)))


class TooManyPanels(ValueError):
    """The mesh would exceed its limit (raised while it is built, before it is)."""


def _graded_rectangle(l1: float, l2: float, spacing_at, limit: float = math.inf, coarsest: float = math.inf):
    """Cells of the rectangle [0, l1) × [0, l2), split in four until each is no larger than ``spacing_at`` its
    centre ((K, 2) → (K,)): (centres (K, 2), half-widths (K, 2)), in a fixed order. TooManyPanels as soon as
    more than ``limit`` cells are certain. The first cells are squares of the shorter side, or of ``coarsest``
    (the largest spacing asked anywhere) where that is smaller: halving a square that is just above it would
    make every far panel half its size and four times as many — a 9 × 28 × 9 cm vessel around a 4.1 mm droplet
    (22 × 68 × 22 L, panels ≤ 2.75 L) needed more than 3000 panels that way, 928 this way."""
    side = min(l1, l2)
    n1, n2 = max(1, round(l1 / side)), max(1, round(l2 / side))
    if math.isfinite(coarsest):
        n1, n2 = max(n1, math.ceil(l1 / coarsest - 1e-9)), max(n2, math.ceil(l2 / coarsest - 1e-9))
    cells = np.array([(i * l1 / n1, j * l2 / n2, l1 / n1, l2 / n2) for j in range(n2) for i in range(n1)])
    centres, halves = [], []
    while len(cells):
        mid = cells[:, :2] + 0.5 * cells[:, 2:]
        split = np.maximum(cells[:, 2], cells[:, 3]) > spacing_at(mid) * (1 + 1e-9)
        centres.append(mid[~split])
        halves.append(0.5 * cells[~split, 2:])
        if sum(len(c) for c in centres) + 4 * int(split.sum()) > limit:
            raise TooManyPanels(f"more than {limit:.0f} panels")
        cells = np.array([(a + da * p, b + db * q, 0.5 * da, 0.5 * db)
                          for a, b, da, db in cells[split] for q in (0.0, 0.5) for p in (0.0, 0.5)]).reshape(-1, 4)
    return np.concatenate(centres), np.concatenate(halves)


def _in_plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane of ``normal`` (fixed choice: the axis least along the normal first)."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(normal, e1)


class _Panels:
    """The mesh under construction: panels appended face by face."""

    def __init__(self, limit: float = math.inf):
        self.parts: list[tuple[np.ndarray, ...]] = []
        self.limit = limit  # TooManyPanels beyond it

    def add(self, centres, normals, t1, t2, h1, h2):
        count = len(centres)
        if len(self) + count > self.limit:
            raise TooManyPanels(f"more than {self.limit:.0f} panels")
        self.parts.append(tuple(np.broadcast_to(np.asarray(a, dtype=float), shape).copy()
                                for a, shape in ((centres, (count, 3)), (normals, (count, 3)), (t1, (count, 3)),
                                                 (t2, (count, 3)), (h1, (count,)), (h2, (count,)))))

    def __len__(self) -> int:
        return sum(len(part[0]) for part in self.parts)

    def flat(self, origin, e1, e2, l1: float, l2: float, normal, column: _Column):
        """A rectangle origin + u e1 + v e2, u < l1, v < l2."""
        origin, e1, e2 = (np.asarray(v, dtype=float) for v in (origin, e1, e2))
        mid, half = _graded_rectangle(l1, l2, lambda uv: column.spacing(origin + uv[:, :1] * e1 + uv[:, 1:] * e2),
                                      self.limit - len(self), column.coarsest)
        self.add(origin + mid[:, :1] * e1 + mid[:, 1:] * e2, normal, e1, e2, half[:, 0], half[:, 1])


def surface_mesh(walls, vessel, spacing: float, extent: float, fall: float, limit: float = math.inf) -> SurfaceMesh:
    """The panels of the plane walls (each a square of half-width ``extent`` around the foot of the droplet's
    centre) and of the vessel (inputs.schema.Vessel or None), graded from ``spacing`` (L) where they pass the
    droplet's column (its fall ``fall`` L below its start); a vessel's panels stay below its smallest dimension
    over VESSEL_PANELS. TooManyPanels as soon as more than ``limit`` are certain."""
    column = _Column(fall, spacing)
    mesh = _Panels(limit)
    closed = []
    for wall in walls:
        normal = np.asarray(wall.unit_normal(), dtype=float)
        point = np.asarray(wall.point, dtype=float)
        foot = (point @ normal) * normal  # the origin's projection onto the plane
        e1, e2 = _in_plane_basis(normal)
        mesh.flat(foot - extent * (e1 + e2), e1, e2, 2 * extent, 2 * extent, normal, column)
    if vessel is not None:
        first = len(mesh)
        centre = np.asarray(vessel.centre, dtype=float)
        smallest = min(vessel.size) if vessel.shape == "box" else min(2 * vessel.radius, vessel.height)
        column = _Column(fall, spacing, smallest / VESSEL_PANELS)
        if vessel.shape == "box":
            size = np.asarray(vessel.size, dtype=float)
            for face in vessel.planes():
                normal = np.asarray(face.normal, dtype=float)
                axis = int(np.argmax(np.abs(normal)))
                a, b = [k for k in range(3) if k != axis]
                e1, e2 = np.eye(3)[a], np.eye(3)[b]
                corner = np.asarray(face.point, dtype=float) - 0.5 * size[a] * e1 - 0.5 * size[b] * e2
                mesh.flat(corner, e1, e2, size[a], size[b], normal, column)
        else:
            _cylinder(mesh, centre, float(vessel.radius), float(vessel.height), column)
        closed.append((first, len(mesh)))
    if not len(mesh):
        raise ValueError("surface_mesh: no walls")
    parts = [np.ascontiguousarray(np.concatenate([part[k] for part in mesh.parts])) for k in range(6)]
    return SurfaceMesh(*parts, closed=tuple(closed))


def _cylinder(mesh: _Panels, centre: np.ndarray, radius: float, height: float, column: _Column) -> None:
    """A vertical cylinder's side wall (unrolled: arc length along t1, height along t2, each panel flat on the
    tangent plane at its centre) and its floor and lid (rings of sector panels, taken as rectangles of the
    sector's radial width and mean arc)."""
    def wall_point(su):
        theta = su[:, 0] / radius
        return np.stack([centre[0] + radius * np.cos(theta), centre[1] - 0.5 * height + su[:, 1],
                         centre[2] + radius * np.sin(theta)], axis=1)

    mid, half = _graded_rectangle(2 * math.pi * radius, height, lambda su: column.spacing(wall_point(su)),
                                  mesh.limit - len(mesh), column.coarsest)
    theta = mid[:, 0] / radius
    zero = np.zeros_like(theta)
    radial = np.stack([np.cos(theta), zero, np.sin(theta)], axis=1)
    mesh.add(wall_point(mid), -radial, np.stack([-np.sin(theta), zero, np.cos(theta)], axis=1),
             np.array([0.0, 1.0, 0.0]), half[:, 0], half[:, 1])
    for sign in (-1.0, 1.0):
        plane = centre + np.array([0.0, sign * 0.5 * height, 0.0])
        r, ring = 0.0, 0
        while r < radius * (1 - 1e-12):
            width = float(column.spacing((plane + np.array([r, 0.0, 0.0]))[None, :])[0])
            if radius - (r + width) < 0.5 * width:
                width = radius - r
            if r == 0.0:  # the central disc: one square panel of its area
                h = 0.5 * math.sqrt(math.pi) * width
                mesh.add(plane[None, :], np.array([0.0, -sign, 0.0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]),
                         np.array([h]), np.array([h]))
            else:
                mid_r = r + 0.5 * width
                count = max(3, round(2 * math.pi * mid_r / width))
                angle = (np.arange(count) + 0.5 * (ring % 2)) * 2 * math.pi / count
                out = np.stack([np.cos(angle), np.zeros(count), np.sin(angle)], axis=1)
                around = np.stack([-np.sin(angle), np.zeros(count), np.cos(angle)], axis=1)
                mesh.add(plane + mid_r * out, np.array([0.0, -sign, 0.0]), out, around, np.full(count, 0.5 * width),
                         np.full(count, math.pi * mid_r / count))
            r += width
            ring += 1


class SurfaceReflection:
    """The surface method's walls for one mesh (module doc): the panel tractions q that cancel a given flow at the
    panels' centres, A q = −u(centres), and their flow at any points. A is LU-factorised once (the walls do not
    move), on BLAS_THREADS threads (the same bits on any machine)."""

    def __init__(self, mesh: SurfaceMesh):
        from scipy.linalg import lu_factor
        from threadpoolctl import ThreadpoolController

        from ..kernels.surfaces import gauss_points, panel_matrix
        from .stokesian.blas import BLAS_THREADS

        if len(mesh) > MAX_WALL_PANELS:
            raise SolverError(f"numerics.wall_spacing: the walls' surface mesh has {len(mesh)} panels, more than "
                              f"{MAX_WALL_PANELS}: raise numerics.wall_spacing or lower numerics.wall_extent")
        self.mesh = mesh
        started = time.perf_counter()
        matrix = panel_matrix(*mesh.panels)
        for first, last in mesh.closed:  # deflate the closed surface's null direction (uniform normal traction)
            nu = np.zeros((len(mesh), 3))
            nu[first:last] = mesh.normals[first:last] * mesh.area[first:last, None]
            nu = nu.ravel() / np.linalg.norm(nu)
            matrix += float(np.mean(np.diag(matrix))) * np.outer(nu, nu)
        self._controller = ThreadpoolController()
        self._blas_threads = BLAS_THREADS
        with self._controller.limit(limits=BLAS_THREADS, user_api="blas"):
            self._lu = lu_factor(matrix, overwrite_a=True, check_finite=False)
        self.factor_seconds = time.perf_counter() - started
        self._rule = gauss_points(*mesh.panels)  # the 2 × 2 rule's points and weights: the mesh's, made once

    def tractions(self, onto: np.ndarray) -> np.ndarray:
        """q (M, 3) for the flow ``onto`` (M, 3) at the panels' centres."""
        from scipy.linalg import lu_solve

        with self._controller.limit(limits=self._blas_threads, user_api="blas"):
            traction = lu_solve(self._lu, -np.ascontiguousarray(onto).ravel(), check_finite=False)
        return traction.reshape(-1, 3)

    def velocity(self, x: np.ndarray, traction: np.ndarray) -> np.ndarray:
        """The flow (N, 3) of the panel tractions (M, 3) at x (N, 3)."""
        from ..kernels.surfaces import panel_velocity

        return panel_velocity(x, *self.mesh.panels, traction, rule=self._rule)


class SurfaceWalls(WallLayerBase):
    """A pair sum with the surface method's walls (module doc): every evaluation adds the flow of the panel
    tractions that cancel the particles' flow at the panels' centres (`SurfaceReflection`).

    Parameters
    ----------
    pair_sum : PairSum (or a layer over one)
    mesh : SurfaceMesh
    radius : (N,) array
        The particles' radii in L.
    clearance : callable
        x (N, 3) → (N,) each particle's distance from the nearest wall (L, positive in the liquid).
    contacts : bool
        Whether the contact model acts at the walls (then a small overlap is the contact's, not an error).
    """

    def __init__(self, pair_sum, mesh: SurfaceMesh, radius: np.ndarray, clearance, contacts: bool = False,
                 every=1, dt: float = 1.0, tol: float = 1e-4):
        from ..kernels.direct import PairSumWorkspace
        from ..kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP, STOKES
        from .far_field import Clock

        super().__init__(pair_sum)
        self.reflection = SurfaceReflection(mesh)
        self.mesh, self.contacts, self.clearance = mesh, contacts, clearance
        self.radius = np.ascontiguousarray(radius, dtype=float)
        hydro = self.hydro
        field = STOKES if not hydro.oseen else OSEEN_PARTICLE if hydro.particle_convected else OSEEN_SLIP
        self._workspace = PairSumWorkspace(self.radius, hydro.nu, field)
        self.factor_seconds = self.reflection.factor_seconds
        self.clock = getattr(pair_sum, "clock", None) or Clock()  # shared with a far field that keeps time
        # `wall_every`: when q is solved (module doc)
        self.walls_reflection = ClockedReflection(self.reflection, WallClock(every, dt, tol, self.clock))

    @property
    def wall_clock(self) -> WallClock:
        """The walls' clock (`model.wall_clock`; its state is what a resumed run needs)."""
        return self.walls_reflection.clock

    @property
    def traction(self) -> np.ndarray:
        """The last evaluation's panel tractions q (M, 3) (force per area / 8πμ)."""
        return self.walls_reflection.traction

    def wall_tractions(self, x: np.ndarray, slip: np.ndarray, convection: np.ndarray | None = None) -> np.ndarray:
        """The panel tractions q (M, 3) that cancel the particles' flow at the panels' centres."""
        return self.reflection.tractions(self._boundary_data(x, slip, convection))

    def _boundary_data(self, x, slip, convection) -> np.ndarray:
        return self._workspace.field_velocity(self.mesh.centres, x, slip, convection)

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None,
                 convection: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) for slips (N, 3): the far field and the walls' field."""
        u = self.far(x, slip, out, convection=convection)
        check_reach(self.clearance(x), self.radius, self.contacts, "walls")
        u += self.walls_reflection.flow(x, slip, convection, lambda: self._boundary_data(x, slip, convection),
                                        lambda flow: np.max(np.abs(u + flow)))
        return u

    @property
    def gauss_seidel(self):
        """Between refreshes the walls are an ambient flow w: the slip system s = rhs − κ(U_far(s) + w) is the far
        field's with rhs − κ w, so its Gauss–Seidel sweep serves (None at a refresh: there the walls respond to s)."""
        sweep = getattr(self.far, "gauss_seidel", None)
        if sweep is None or not self.holds_walls:
            return None
        walls = self.walls_reflection

        def held_sweep(x, slip, rhs, kappa):
            ambient = walls.flow(x, slip, None, None, None)  # held: neither the data nor the scale is asked for
            return sweep(x, slip, rhs - np.asarray(kappa)[:, None] * ambient, kappa)

        return held_sweep

    @property
    def linear(self) -> bool:
        """Between refreshes U(s) = U_far(s) + w is affine, not linear: the slip solve takes differences there."""
        return self.far.linear and not self.holds_walls

    @property
    def holds_walls(self) -> bool:
        """Whether an evaluation now takes the walls' carried flow (between refreshes, or in a refresh's rounds)."""
        return self.walls_reflection.holds

    def solve_slip(self, x, rhs, kappa, guess, method="auto", tol=1e-8, max_iter=1000, depth=8):
        """The inertial slip system s = rhs − κ⊙U(s): on the walls' clock, at a refresh, in walls' rounds
        (`wall_clock.solve_in_rounds`); otherwise `slip_solve.solve_slip` on this layer."""
        return solve_in_rounds(self, x, rhs, kappa, guess, method, tol, max_iter, depth)


# ------------------------------------------------------------------------------------- what the contacts touch

class PlaneSurface:
    """A plane wall as the contact model sees it: ``heights(x)`` (N,) each centre's signed distance (positive in
    the liquid), ``normals(x)`` (N, 3) the unit normal into the liquid at the foot point, ``lowest(x, v, h)`` (N,)
    the smallest height on the straight path x + t v, t ∈ [0, h]."""

    def __init__(self, point, normal):
        """normal: the unit normal as given (`inputs.schema.Wall.unit_normal`; not normalised again, so that the
        heights keep their bits)."""
        self.point = np.asarray(point, dtype=float)
        self.normal = np.asarray(normal, dtype=float)

    def heights(self, x: np.ndarray) -> np.ndarray:
        return (x - self.point) @ self.normal

    def normals(self, x: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.normal, (len(x), 3))

    def lowest(self, x: np.ndarray, v: np.ndarray, h: float) -> np.ndarray:
        return self.heights(x) + np.minimum(0.0, (v @ self.normal) * h)


class CylinderSide:
    """A vertical cylinder's curved wall (axis along y through ``centre``, the liquid inside ``radius``) as the contact
    model sees it (the interface of `PlaneSurface`): the height is radius − ρ (ρ the distance from the axis), the
    normal −ρ̂ (toward the axis). A particle touches it at its foot point as it would the tangent plane there: the
    wall's concave curvature around the axis raises Hertz's effective radius to a (1 + a/2R) (the geometric mean
    of a R/(R − a) around the axis and a along it), which the plane's law leaves out — the same ghost-sphere
    contact as a plane's, with the normal of the foot point. ρ along a straight path is convex, so the smallest
    height on it is at one of its ends."""

    def __init__(self, centre, radius: float):
        self.centre = np.asarray(centre, dtype=float)
        self.radius = float(radius)

    def _rho(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rel = x - self.centre
        rel = np.stack([rel[:, 0], np.zeros(len(x)), rel[:, 2]], axis=1)
        return rel, np.sqrt(rel[:, 0] ** 2 + rel[:, 2] ** 2)

    def heights(self, x: np.ndarray) -> np.ndarray:
        return self.radius - self._rho(x)[1]

    def normals(self, x: np.ndarray) -> np.ndarray:
        rel, rho = self._rho(x)
        out = np.zeros((len(x), 3))
        out[:, 0] = -1.0  # on the axis (never touching): any horizontal direction
        far = rho > 0.0
        out[far] = -rel[far] / rho[far, None]
        return out

    def lowest(self, x: np.ndarray, v: np.ndarray, h: float) -> np.ndarray:
        return np.minimum(self.heights(x), self.heights(x + v * h))


def contact_surfaces(case) -> list:
    """Every wall surface a case's contacts see, in a fixed order: ``case.walls``, then a box vessel's six faces, or a
    cylinder's floor, lid and curved side."""
    out = [PlaneSurface(w.point, w.unit_normal()) for w in case.planes()]
    vessel = case.vessel
    if vessel is not None and vessel.shape == "cylinder":
        centre = np.asarray(vessel.centre, dtype=float)
        for sign in (-1.0, 1.0):  # floor (normal up), lid (normal down)
            out.append(PlaneSurface(centre + np.array([0.0, sign * 0.5 * vessel.height, 0.0]), [0.0, -sign, 0.0]))
        out.append(CylinderSide(centre, vessel.radius))
    return out


def check_reach(clearance: np.ndarray, radius: np.ndarray, contacts: bool, name: str, why: str | None = None) -> None:
    """SolverError when a particle has reached a wall (its centre within its radius — half of it with contacts);
    ``why`` replaces the message's explanation."""
    reach = 0.5 * radius if contacts else radius
    inside = np.flatnonzero(clearance <= reach)
    if len(inside):
        i = int(inside[0])
        why = why or ("the contacts did not hold it: raise contact.elasticity or lower numerics.dt" if contacts
                      else "contacts are off (contact.enabled: false), so nothing holds it")
        raise SolverError(f"{name}: particle {i} reached the wall (centre {clearance[i]:.3g} L from it, radius "
                          f"{radius[i]:.3g} L): {why}")


def boundary_clearance(walls, vessel):
    """x (N, 3) → (N,): each particle's distance from the nearest of the planes and the vessel's walls (the
    schema's own rules, `Wall.height` and `Vessel.clearance`, on arrays)."""
    def clearance(x: np.ndarray) -> np.ndarray:
        out = np.full(len(x), np.inf)
        for wall in walls:
            out = np.minimum(out, wall.height(x))
        if vessel is not None:
            out = np.minimum(out, vessel.clearance(x))
        return out

    return clearance


def boundary_layer(pair_sum, scene):
    """The pair sum with the scene's walls (``pair_sum`` itself when it has none), by the method
    `inputs.sweep.wall_method` picks."""
    from ..inputs.sweep import wall_method

    case, numerics = scene.case, scene.numerics
    method = wall_method(case, numerics)
    if method is None:
        return pair_sum
    radius = scene.hydrodynamics.radius
    if method == "images":
        return WalledPairSum(pair_sum, case.walls, radius, contacts=case.contact.enabled)
    return SurfaceWalls(pair_sum, case_mesh(case, numerics), radius, boundary_clearance(case.walls, case.vessel),
                        contacts=case.contact.enabled, every=numerics.wall_every, dt=numerics.dt, tol=numerics.wall_tol)


def case_mesh(case, numerics) -> SurfaceMesh:
    """The surface mesh of a case's walls and vessel (the droplet's column over its Hadamard–Rybczynski fall to
    t_end); ConfigError naming numerics.wall_spacing beyond MAX_WALL_PANELS, found while it is built."""
    from ..errors import ConfigError
    from ..inputs.dimensionless import DROPLET_SPEEDUP

    fall = DROPLET_SPEEDUP * case.N0 * case.eps * numerics.t_end
    try:
        return surface_mesh(case.walls, case.vessel, numerics.wall_spacing, numerics.wall_extent, fall, MAX_WALL_PANELS)
    except TooManyPanels:
        raise ConfigError(f"numerics.wall_spacing: the walls' surface mesh needs more than {MAX_WALL_PANELS} panels at "
                          f"wall_spacing {numerics.wall_spacing:g} L and wall_extent {numerics.wall_extent:g} L: raise "
                          "numerics.wall_spacing or lower numerics.wall_extent") from None


def check_meshes(cases) -> None:
    """Before any run: every resolved case's surface mesh can be built (ConfigError otherwise)."""
    from ..inputs.sweep import needs_surface_mesh

    for resolved in cases:
        if needs_surface_mesh(resolved.case, resolved.numerics):
            case_mesh(resolved.case, resolved.numerics)
