"""Contacts (SPEC §6): the two contact models behind one declared interface, `ContactModel`.

* `ContactState` — the far-field model's DEM contacts: the neighbour pairs and spring histories carried
  across fluid steps, the contact sub-steps with the fluid velocity held — overdamped
  (`ContactState.substeps`, with the held-velocity estimates of `HeldVelocityStep`) and inertial
  (`ContactState.inertial_substeps`) — and the per-frame contact diagnostics.
* `NormalRepulsion` — Stokesian dynamics' contacts: the Hertz normal force, evaluated from the
  positions inside every velocity evaluation and solved for with the resistance problem.

`contact_model` picks the one a scene needs; the stepping (`integrate`) talks to either through the
interface only. The pair search and force laws are the Numba kernels of `kernels.contacts` and
`kernels.contact_clusters`; no I/O here. Both models take plane walls, as immovable spheres of infinite radius.

Why one module (a little over 600 lines): the interface and its two implementations are read together — each
method of `ContactModel` is answered by both classes, and the walls' ghost-sphere bookkeeping is shared by name.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from .boundaries import PlaneSurface, contact_surfaces
from .far_field import FluidVelocity
from ..errors import SegdropError, SolverError
from ..kernels import contact_clusters as cluster_kernels
from ..kernels import contacts as contact_kernels
from ..kernels import neighbours
from ..kernels.geometry import smallest_gap
from .scene import Scene

__all__ = ["ContactModel", "ContactState", "HeldVelocityStep", "NormalRepulsion", "contact_model"]


@runtime_checkable
class ContactModel(Protocol):
    """What the stepping asks of a contact model, whichever way its forces enter the dynamics.

    A model either *sub-steps* its contacts (`refresh` lists pairs; the step then sub-cycles them with the
    fluid velocity held through ``evaluate`` / ``substeps`` / ``inertial_substeps``, as `ContactState`
    does) or acts *inside every velocity evaluation* (`evaluation_slip` adds its contact slip F*/d*, as
    `NormalRepulsion` does; its `refresh` lists nothing, so it is never asked to sub-step). Arrays are
    (N, 3) in units of L and U unless said.
    """

    enabled: bool
    force: np.ndarray  # (N, 3) the sub-stepped contact force at the last `evaluate` (zero for the other kind)

    def refresh(self, x: np.ndarray, v: np.ndarray | None = None, h: float = 0.0) -> bool:
        """List the pairs the coming step of length h may bring into contact; True when it must sub-step."""

    def evaluation_slip(self, x: np.ndarray, slip: np.ndarray) -> np.ndarray:
        """The slip of a velocity evaluation at positions x: ``slip`` plus this model's contact slip, or
        ``slip`` itself (the same array) for a model whose contacts are sub-stepped."""

    def touching(self, x: np.ndarray) -> int:
        """Pairs in contact (overlapping) at positions x: the frame diagnostic ``contacts``."""

    def take_diagnostics(self) -> dict[str, float]:
        """max_overlap, substeps, cluster_substeps, contact_steps since the last call (a frame interval), reset."""

    def check_frame(self, overlap: float, t: float) -> None:
        """Stop the run (SolverError) when the frame's largest overlap (d̄) says its contacts went unresolved."""

    def state(self) -> dict[str, np.ndarray]:
        """What a resumed run needs (checkpoint arrays)."""

    def restore(self, state) -> None:
        """Take back `state`'s arrays (keys this model does not know are ignored)."""


WALL_RADIUS_FACTOR = 1e6  # the ghost sphere of a wall contact, in largest particle radii: its curvature changes
# the reduced radius by 1e-6 and its surface departs from the plane by 5e-9 L over 0.01 L of sliding
GHOST_MASS = 1e300  # a wall does not move (finite: m_i M / (m_i + M) = m_i without inf/inf)


def contact_model(scene: Scene, fluid: FluidVelocity) -> ContactModel:
    """The contact model of a scene: `NormalRepulsion` under Stokesian dynamics (lubrication resists
    approach; the contact force is solved with it), `ContactState` otherwise."""
    if scene.case.hydrodynamics == "stokesian":
        case = scene.case
        return NormalRepulsion(scene.hydrodynamics.radius, scene.population.diameter, case.eps, case.contact.elasticity,
                               case.contact.enabled, scene.positions, scene.numerics.dt, scene.params.U_d_HR,
                               contact_surfaces(case))  # a vessel's walls too
    return ContactState(scene, fluid)


def _reindexed(array: np.ndarray, index: np.ndarray, size: int) -> np.ndarray:
    """Per-pair history (P_old, ...) moved to a new list of ``size`` pairs (index: old → new, −1 dropped)."""
    out = np.zeros((size,) + array.shape[1:])
    kept = index >= 0
    out[index[kept]] = array[kept]
    return out


class ContactState:
    """Neighbour pairs and per-pair spring histories carried across fluid steps; forces at a state.

    Pairs within r_i + r_j + skin are listed each fluid step (cell list); springs of pairs that
    persist are carried over, new pairs start at zero, vanished pairs are dropped.
    """

    def __init__(self, scene: Scene, fluid: FluidVelocity):
        case = scene.case
        self.params = case.contact
        surfaces = contact_surfaces(case)  # the plane walls and a vessel's walls
        self.enabled = case.contact.enabled and (scene.population.size > 1 or bool(surfaces))
        self.eps = case.eps
        self.diameter = scene.population.diameter
        self.radius = 0.5 * case.eps * scene.population.diameter
        self.skin = case.contact.skin * case.eps
        self.fluid = fluid
        n = scene.population.size
        self.n = n
        # walls (`boundaries.contact_surfaces`): wall k is the partner index n + k of a listed pair (i, n + k); the
        # kernels see it as a ghost sphere WALL_RADIUS_FACTOR largest radii across, at rest, tangent to the wall at
        # particle i's foot point
        self.walls = surfaces
        self.key_base = n + len(self.walls)  # pair keys i * key_base + j, sorted as the pairs are
        self.wall_radius = WALL_RADIUS_FACTOR * float(self.radius.max()) if n else 0.0
        self.pairs = np.empty((0, 2), np.int64)
        self.spring = np.zeros((0, 3))
        self.twist = np.zeros(0)
        self.force = np.zeros((n, 3))
        self.torque = np.zeros((n, 3))
        self.omega = np.zeros((n, 3))
        self.spins = case.contact.friction > 0.0  # nothing can spin a particle without friction
        self.vorticity_targets = 0
        # per-frame diagnostics (`take_diagnostics`)
        self.cluster_substeps = 0  # clustered integrator: sub-steps summed over clusters since the last frame
        self.substeps_taken = 0
        self.contact_steps = 0
        self.max_overlap = 0.0

    def refresh(self, x: np.ndarray, v: np.ndarray | None = None, h: float = 0.0) -> bool:
        """Rebuild the pair list: pairs within r_i + r_j + skin at x, or — given velocities v (N, 3)
        and a step h — at any time of the straight motion x + t v, t ∈ [0, h] (swept, per pair).
        Springs of pairs that persist are carried over. True when any pair is listed."""
        if not self.enabled:
            return False
        if v is None or h == 0.0:
            pairs = neighbours.neighbour_pairs(x, self.radius, self.skin)
        else:
            pairs = neighbours.swept_neighbour_pairs(x, np.ascontiguousarray(v), self.radius, h, self.skin)
        pairs = self._with_wall_pairs(pairs, x, v, h)
        self._adopt(pairs)
        if not len(pairs):
            self.force[:] = 0.0
            self.torque[:] = 0.0
        return bool(len(pairs))

    def cover(self, x: np.ndarray, held: np.ndarray, h: float, *histories: np.ndarray) -> tuple[np.ndarray, ...]:
        """Add to the list every pair that comes within reach on the straight motion x + t·held over h
        (a later pass of the same step may move particles differently from the velocities the list was
        built with; no pair may pass through another unseen). Returns the spring/twist arrays given in
        ``histories`` re-indexed to the extended list (new pairs start at zero)."""
        extra = neighbours.swept_neighbour_pairs(x, np.ascontiguousarray(held), self.radius, h, self.skin)
        extra = self._with_wall_pairs(extra, x, held, h)
        n = self.key_base
        keys = np.union1d(self.pairs[:, 0] * n + self.pairs[:, 1], extra[:, 0] * n + extra[:, 1])
        if len(keys) == len(self.pairs):
            return histories
        union = np.stack([keys // n, keys % n], axis=1).astype(np.int64)
        index = self._adopt(union)
        return tuple(_reindexed(array, index, len(union)) for array in histories)

    def _adopt(self, pairs: np.ndarray) -> np.ndarray:
        """Make ``pairs`` (sorted) the list, carrying springs of persisting pairs. Returns, per old pair,
        its index in the new list (−1: dropped)."""
        n = self.key_base
        spring = np.zeros((len(pairs), 3))
        twist = np.zeros(len(pairs))
        index = -np.ones(len(self.pairs), np.int64)
        if len(self.pairs) and len(pairs):
            old = self.pairs[:, 0] * n + self.pairs[:, 1]
            new = pairs[:, 0] * n + pairs[:, 1]
            where = np.minimum(np.searchsorted(new, old), len(new) - 1)
            kept = new[where] == old
            index[kept] = where[kept]
            spring[where[kept]] = self.spring[kept]
            twist[where[kept]] = self.twist[kept]
        self.pairs, self.spring, self.twist = pairs, spring, twist
        return index

    def spin_targets(self, x: np.ndarray, held: np.ndarray, h: float) -> np.ndarray:
        """Particles whose spin can matter in this step: those of listed pairs (explicit integrator),
        or of pairs that come within contact.cluster_margin during h at the held velocities (clustered:
        no other pair can touch, `kernels.contact_clusters`)."""
        if self.params.integrator != "clustered":
            return self._particles(self.pairs)
        active = np.zeros(len(self.pairs), np.bool_)
        ghosts = self._ghosts(x, self.pairs)
        cluster_kernels.active_pairs(ghosts.x, ghosts.pad(np.ascontiguousarray(held), 0.0), ghosts.radius, ghosts.pairs,
                                     h, self.params.cluster_margin * self.eps, active)
        return self._particles(self.pairs[active])

    def fluid_spin(self, x: np.ndarray, slip: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
        """ω/2 at the particles (N, 3): only at targets (default: every listed particle) and only when
        friction can spin them."""
        spin = np.zeros_like(x)
        if not self.spins or not len(self.pairs):
            return spin
        targets = self._particles(self.pairs) if targets is None else targets  # only particles that can touch
        if not len(targets):
            return spin
        spin[targets] = 0.5 * self.fluid.vorticity_at(targets, x, slip)
        self.vorticity_targets += len(targets)
        return spin

    def fluid_spin_from(self, x: np.ndarray, slip: np.ndarray, spin: np.ndarray, done: np.ndarray,
                        targets: np.ndarray) -> np.ndarray:
        """`fluid_spin` at targets, given ``spin`` (N, 3) already evaluated at the same state at the
        particles ``done``: only targets not in done are summed (each target's sum is its own, so the
        result equals a full evaluation)."""
        known = np.isin(targets, done)
        out = self.fluid_spin(x, slip, targets[~known])
        out[targets[known]] = spin[targets[known]]
        return out

    def evaluate(self, x: np.ndarray, v: np.ndarray, mass: np.ndarray) -> tuple[int, float, float]:
        """Forces/torques at (x, v) with the current springs (no history update)."""
        g = self._ghosts(x, self.pairs)
        force, torque, omega = g.pad(self.force, 0.0), g.pad(self.torque, 0.0), g.pad(self.omega, 0.0)
        result = contact_kernels.contact_forces(g.x, g.pad(v, 0.0), omega, g.radius, g.pad(mass, GHOST_MASS), g.pairs,
                                                self.spring, self.twist, self.eps, self.params.elasticity,
                                                self.params.poisson, self.params.friction, self.params.twisting,
                                                self.params.damping_ratio, 0.0, force, torque)
        self.force[...], self.torque[...] = force[:self.n], torque[:self.n]
        return result

    def substeps(self, x: np.ndarray, held: np.ndarray, spin: np.ndarray, h: float, spring: np.ndarray,
                 twist: np.ndarray, t: float) -> tuple[np.ndarray, int, float]:
        """Overdamped contact sub-steps over h from x with the fluid velocity held; springs updated in
        place. ``contact.integrator``: ``explicit`` (one global sub-step, `kernels.contacts`) or
        ``clustered`` (per contact cluster, `kernels.contact_clusters`). Returns (x_new, sub-steps, overlap)."""
        held = np.ascontiguousarray(held)
        spin = np.ascontiguousarray(spin)
        p = self.params
        if p.integrator == "clustered":
            return self._clustered_substeps(x, held, spin, h, spring, twist, t)
        g = self._ghosts(x, self.pairs)
        x_new = np.array(g.x, dtype=float, copy=True)
        force, torque, omega = g.pad(self.force, 0.0), g.pad(self.torque, 0.0), g.pad(self.omega, 0.0)
        steps, _, worst = contact_kernels.overdamped_substeps(
            x_new, g.pad(held, 0.0), g.pad(self.diameter, np.inf), g.radius, g.pad(spin, 0.0), g.pairs,
            spring, twist, self.eps, p.elasticity, p.poisson, p.friction, p.twisting, h, p.substep_safety,
            p.max_substeps, force, torque, omega)
        self._keep(force, torque, omega)
        self._check_substeps(steps, worst, t)
        return x_new[:self.n], steps, worst

    def _clustered_substeps(self, x, held, spin, h, spring, twist, t):
        p = self.params
        g = self._ghosts(x, self.pairs)
        force, torque, omega = g.pad(self.force, 0.0), g.pad(self.torque, 0.0), g.pad(self.omega, 0.0)
        x_new, most, total, overlap, _ = cluster_kernels.clustered_substeps(
            g.x, g.pad(held, 0.0), g.pad(self.diameter, np.inf), g.radius, g.pad(spin, 0.0), g.pairs, spring, twist,
            self.eps, p.elasticity, p.poisson, p.friction, p.twisting, h, p.substep_safety, p.max_substeps,
            p.cluster_margin * self.eps, force, torque, omega)
        self._keep(force, torque, omega)
        self._check_substeps(most, overlap, t)
        self.cluster_substeps += total
        return x_new[:self.n], most, overlap

    def inertial_substeps(self, x: np.ndarray, v: np.ndarray, held: np.ndarray, tau: np.ndarray, mass: np.ndarray,
                          spin: np.ndarray, h: float, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inertial contact sub-steps over h of the particles in listed pairs (`kernels.contacts.
        inertial_substeps`) with the fluid velocity ``held`` (N, 3); tau, mass (N,). Returns (x, v) (N, 3)
        after the step — right for the listed particles only — and those particles (M,)."""
        members = self._particles(self.pairs)
        g = self._ghosts(x, self.pairs)
        x_sub, v_sub = g.x.copy(), np.array(g.pad(v, 0.0), copy=True)  # the kernel moves them: never the caller's
        force, torque, omega = g.pad(self.force, 0.0), g.pad(self.torque, 0.0), g.pad(self.omega, 0.0)
        p = self.params
        steps, _, worst = contact_kernels.inertial_substeps(
            x_sub, v_sub, g.pad(held, 0.0), g.pad(tau, np.inf), g.pad(self.diameter, np.inf), g.radius,
            g.pad(mass, GHOST_MASS), g.pad(spin, 0.0), g.pairs, self.spring, self.twist, self.eps, p.elasticity,
            p.poisson, p.friction, p.twisting, p.damping_ratio, h, p.substep_safety, p.max_substeps, force, torque,
            omega)
        self._keep(force, torque, omega)
        self._check_substeps(steps, worst, t)
        self.record(steps, worst)
        return x_sub[:self.n], v_sub[:self.n], members

    def record(self, steps: int, worst: float) -> None:
        """Count a fluid step's contact work: its sub-steps and largest overlap."""
        self.substeps_taken += steps
        self.contact_steps += 1
        self.max_overlap = max(self.max_overlap, worst)

    def take_diagnostics(self) -> dict[str, float]:
        """The contact diagnostics since the last call (a frame interval's), reset."""
        out = {"max_overlap": self.max_overlap, "substeps": self.substeps_taken, "cluster_substeps": self.cluster_substeps,
               "contact_steps": self.contact_steps}
        self.substeps_taken = self.contact_steps = self.cluster_substeps = 0
        self.max_overlap = 0.0
        return out

    def evaluation_slip(self, x: np.ndarray, slip: np.ndarray) -> np.ndarray:
        """``slip`` itself: these contacts act in the sub-steps, not inside a velocity evaluation."""
        return slip

    def touching(self, x: np.ndarray) -> int:
        """Listed pairs (walls included) whose spheres overlap at x."""
        if not len(self.pairs):
            return 0
        g = self._ghosts(x, self.pairs)
        return int(np.sum(g.radius[g.pairs[:, 0]] + g.radius[g.pairs[:, 1]]
                          > np.linalg.norm(g.x[g.pairs[:, 1]] - g.x[g.pairs[:, 0]], axis=1)))

    # ------------------------------------------------------------------ walls

    def _particles(self, pairs: np.ndarray) -> np.ndarray:
        """The particles (sorted, unique) of ``pairs``, walls left out."""
        members = np.unique(pairs)
        return members[members < self.n]

    def _with_wall_pairs(self, pairs: np.ndarray, x: np.ndarray, v: np.ndarray | None, h: float) -> np.ndarray:
        """``pairs`` and (i, n + k) for every particle whose surface comes within the skin of wall k on x + t v,
        t in [0, h] (at x when v is None), sorted by (i, j)."""
        if not self.walls:
            return pairs
        rows = [pairs]
        for k, wall in enumerate(self.walls):
            if v is not None and h > 0.0:
                height = wall.lowest(x, np.asarray(v), h)  # the lowest point of the path
            else:
                height = wall.heights(x)
            near = np.flatnonzero(height < self.radius + self.skin)
            rows.append(np.column_stack([near, np.full(len(near), self.n + k)]).astype(np.int64))
        listed = np.concatenate(rows)
        keys = listed[:, 0] * self.key_base + listed[:, 1]
        return listed[np.argsort(keys, kind="stable")]

    def _ghosts(self, x: np.ndarray, pairs: np.ndarray) -> "_Ghosts":
        """The kernels' view of ``pairs`` at x: each wall pair's partner a ghost sphere (radius wall_radius, at
        rest, never moved: infinite diameter and mass) tangent to its wall under the particle."""
        return _Ghosts(self, x, pairs)

    def _keep(self, force, torque, omega) -> None:
        self.force[...], self.torque[...], self.omega[...] = force[:self.n], torque[:self.n], omega[:self.n]

    def check_frame(self, overlap: float, t: float) -> None:
        """Nothing: the sub-steps resolve every contact they list (`_check_substeps` stops them otherwise)."""

    def state(self) -> dict[str, np.ndarray]:
        """The contact state a resumed run needs (pair list, springs, twists, spins)."""
        return {"pairs": self.pairs.copy(), "spring": self.spring.copy(), "twist": self.twist.copy(),
                "omega": self.omega.copy()}

    def restore(self, state) -> None:
        self.pairs = np.asarray(state["pairs"], dtype=np.int64).reshape(-1, 2)
        self.spring = np.array(state["spring"], dtype=float).reshape(-1, 3)
        self.twist = np.array(state["twist"], dtype=float).reshape(-1)
        self.omega[...] = state["omega"]

    def _check_substeps(self, steps, worst, t):
        p = self.params
        if steps < 0:
            raise SegdropError(f"contacts: more than contact.max_substeps={p.max_substeps} sub-steps in one fluid step "
                               f"at t*={t:.6g} (overlap {worst:.3g} d_bar); lower contact.elasticity or numerics.dt")


class _Ghosts:
    """Positions, pairs and radii extended by one ghost sphere per wall pair (`ContactState._ghosts`): the wall
    as a sphere of radius R = wall_radius tangent to the plane at the particle's foot point, so that every
    contact law of `kernels.contacts` applies unchanged, with the reduced radius a R/(a + R) = a (1 − 1e-6),
    a wall's own. ``pad(array, value)``: a per-particle array extended by the ghosts' value."""

    def __init__(self, state: ContactState, x: np.ndarray, pairs: np.ndarray):
        n = state.n
        rows = np.flatnonzero(pairs[:, 1] >= n) if len(pairs) else np.empty(0, np.int64)
        self.count = len(rows)
        if not self.count:
            self.x, self.pairs, self.radius = np.ascontiguousarray(x, dtype=float), pairs, state.radius
            return
        ghost = np.empty((self.count, 3))
        owner = pairs[rows, 0]
        for k, wall in enumerate(state.walls):
            mine = pairs[rows, 1] == n + k
            at = x[owner[mine]]
            ghost[mine] = at - (wall.heights(at) + state.wall_radius)[:, None] * wall.normals(at)
        self.x = np.ascontiguousarray(np.concatenate([x, ghost]))
        self.pairs = pairs.copy()
        self.pairs[rows, 1] = n + np.arange(self.count)
        self.radius = np.concatenate([state.radius, np.full(self.count, state.wall_radius)])

    def pad(self, array: np.ndarray, value: float) -> np.ndarray:
        array = np.ascontiguousarray(array, dtype=float)
        if not self.count:
            return array
        return np.ascontiguousarray(np.concatenate([array, np.full((self.count,) + array.shape[1:], value)]))


class HeldVelocityStep:
    """One overdamped step with sub-cycled contacts over h: the fluid velocity (and the fluid spin ω/2) is
    held during the contact sub-steps (`ContactState.substeps`) at a second-order estimate of its mean
    over the step — ``numerics.contact_steps``: ``heun`` (a predictor pass with sub-steps, then the mean
    of both ends: two pair sums) or ``ab2`` (Adams–Bashforth extrapolation from this and the previous
    contact step: one pair sum; the first step, and one after a contact-free step, is Heun).

    The memory of the previous contact step (ab2) is part of the run's state (`state`/`restore`)."""

    def __init__(self, contact: ContactState, fluid: FluidVelocity, gravity: np.ndarray, diameter: np.ndarray,
                 scheme: str):
        self.contact = contact
        self.fluid = fluid
        self.gravity = gravity  # (N, 3) the gravity slips −U_n* e_y
        self.diameter = diameter[:, None]  # (N, 1) d*
        self.scheme = scheme
        self.history: list = []  # ab2: (u, h, spin, targets) of the last contact step

    def forget(self) -> None:
        """A contact-free step was taken: the next contact step starts afresh (Heun)."""
        self.history.clear()

    def __call__(self, x: np.ndarray, h: float, t: float, exact_end: bool, v_hint: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Returns (x_new, v): v at x_new when ``exact_end`` (a frame, or the first stage of a contact-free
        step, needs it), else the step's mean motion (x_new − x)/h — only the next step's swept contact
        list uses it, and its later passes are covered by `ContactState.cover`.

        The spin at x is summed in the pass that sums u0, at the targets predicted from ``v_hint``
        (the velocity or last motion, (N, 3)); targets the held motion adds are summed after."""
        contact, fluid, gravity = self.contact, self.fluid, self.gravity
        fluid.clock.t = t  # the pair sums at x, then at the step's end
        contact.evaluate(x, np.zeros_like(x), np.zeros(len(x)))
        slip0 = gravity + contact.force / self.diameter
        if contact.spins:
            predicted = contact.spin_targets(x, v_hint, h)
            u0, omega = fluid.velocity_and_vorticity(x, slip0, predicted)
            known = np.zeros_like(x)
            known[predicted] = 0.5 * omega

            def start_spin(targets):
                return contact.fluid_spin_from(x, slip0, known, predicted, targets)
        else:
            u0 = fluid(x, slip0)

            def start_spin(targets):
                return contact.fluid_spin(x, slip0, targets)
        estimate = self._ab2 if self.history else self._heun
        held, spin, spin0, targets, spring0, twist0 = estimate(x, h, t, slip0, u0, start_spin)
        if self.scheme == "ab2":
            self.history[:] = [u0, h, spin0, targets]
        spring, twist = spring0.copy(), twist0.copy()
        x_new, steps, worst = contact.substeps(x, held, spin, h, spring, twist, t)
        contact.spring, contact.twist = spring, twist
        contact.record(steps, worst)
        if not exact_end:
            return x_new, (x_new - x) / h
        slip = gravity + contact.force / self.diameter
        fluid.clock.t = t + h
        return x_new, fluid(x_new, slip) + slip

    def _heun(self, x, h, t, slip0, u0, start_spin):
        """Heun's held velocity: a predictor pass of sub-steps at u0, then the mean of both ends (one
        more pair sum). ``start_spin(targets)``: the spin at x (N, 3) at those targets. Returns (held
        (N, 3), spin, spin at x, spin targets, springs, twists), the springs/twists re-indexed to the
        list that covers the held motion."""
        contact, gravity = self.contact, self.gravity
        spring0, twist0 = contact.cover(x, u0 + gravity, h, contact.spring, contact.twist)
        targets0 = contact.spin_targets(x, u0 + gravity, h) if contact.spins else None
        spin0 = start_spin(targets0)
        x_pred, steps, worst = contact.substeps(x, u0 + gravity, spin0, h, spring0.copy(), twist0.copy(), t)
        contact.substeps_taken += steps
        contact.max_overlap = max(contact.max_overlap, worst)
        slip1 = gravity + contact.force / self.diameter
        self.fluid.clock.t = t + h
        u1 = self.fluid(x_pred, slip1)
        held = 0.5 * (u0 + u1) + gravity
        spring0, twist0 = contact.cover(x, held, h, spring0, twist0)
        targets = contact.spin_targets(x, held, h) if contact.spins else None
        spin1 = contact.fluid_spin(x_pred, slip1, targets)
        if contact.spins and not np.array_equal(targets, targets0):  # the corrector touches other particles
            spin0 = contact.fluid_spin_from(x, slip0, spin0, targets0, targets)
        return held, 0.5 * (spin0 + spin1), spin0, targets, spring0, twist0

    def _ab2(self, x, h, t, slip0, u0, start_spin):
        """Adams–Bashforth's held velocity u0 + (h/2h_prev)(u0 − u_prev) from the previous contact
        step (no further pair sum), the spin likewise at particles that were targets then too.
        Returns as `_heun`."""
        contact = self.contact
        u_prev, h_prev, spin_prev, targets_prev = self.history
        extrapolate = 0.5 * h / h_prev
        held = u0 + extrapolate * (u0 - u_prev) + self.gravity
        spring0, twist0 = contact.cover(x, held, h, contact.spring, contact.twist)
        targets = contact.spin_targets(x, held, h) if contact.spins else None
        spin0 = start_spin(targets)
        spin = spin0.copy()
        if contact.spins and targets_prev is not None:
            known = targets[np.isin(targets, targets_prev)]
            spin[known] += extrapolate * (spin0[known] - spin_prev[known])
        return held, spin, spin0, targets, spring0, twist0

    def state(self) -> dict:
        """The ab2 contact steps' memory of the previous step as checkpoint arrays (empty: none)."""
        if not self.history:
            return {}
        u_prev, h_prev, spin_prev, targets_prev = self.history
        return {"ab2_u": u_prev, "ab2_h": np.float64(h_prev), "ab2_spin": spin_prev,
                "ab2_targets": np.empty(0, np.int64) if targets_prev is None else targets_prev}

    def restore(self, state) -> None:
        if "ab2_u" not in state:
            self.history = []
            return
        self.history = [np.array(state["ab2_u"]), float(state["ab2_h"]), np.array(state["ab2_spin"]),
                        np.array(state["ab2_targets"], dtype=np.int64) if self.contact.spins else None]


OVERLAP_LIMIT = 0.05  # d̄: a Stokesian run whose particles overlap more stops (`check_resolved_contacts`)


def check_resolved_contacts(overlap: float, t: float, dt: float, droplet_speed: float, placed: float = 0.0) -> None:
    """SolverError when the largest overlap (in d̄) since the last frame exceeds OVERLAP_LIMIT beyond the initial
    state's own overlap ``placed`` (a given configuration may start overlapping; SD's placement does not). Lubrication
    and the contact force keep resolved Stokesian runs at ≤ 0.01 d̄ (measured: thesis sets 1–3, Pignatel's
    cloud, the φ = 0.5 droplets of 156 and 600: 0.0002–0.0125 d̄); past a few per cent the step has carried
    particles through each other's gap in one go — at φ = 0.5, N0 = 1600 and dt = 0.005 (the droplet
    strains by 1.3 per step) into 0.95 d̄ overlaps within two frames — and the trajectory is not SD's.
    Stopping names the lever instead of writing such frames, with the step at which the droplet moves 0.1 L at
    its speed scale ``droplet_speed`` ((6/5) N0 ε U; the resolved runs above move 0.05–0.14 L per step)."""
    if overlap > placed + OVERLAP_LIMIT:
        travel = dt * droplet_speed
        if travel > 0.1:
            lever = (f"reduce numerics.dt (now {dt:g}, the droplet moving {travel:.2g} L per step at (6/5) N0 ε U) to "
                     f"about {0.1 / droplet_speed:.2g} or less (0.1 L per step)")
        else:  # the step already resolves the droplet's own motion: say so rather than suggest a longer one
            lever = (f"the step already moves the droplet only {travel:.2g} L (dt = {dt:g}); something faster than "
                     f"the droplet's motion (particle inertia, contacts) is not resolved: try numerics.dt = {dt / 4:.2g}")
        raise SolverError(f"stokesian: particles overlap by {overlap:.3g} d̄ at t* = {t:.4g} (the limit: "
                          f"{placed + OVERLAP_LIMIT:.3g} d̄): the step carries them through their gaps; {lever}")




class NormalRepulsion:
    """Contacts under Stokesian dynamics: the Hertz normal force of overlapping pairs, evaluated from
    the positions inside every velocity evaluation and solved for with the resistance problem.

    Why not the far-field model's contact sub-steps: they move a particle by its contact force with
    the isolated mobility while the fluid velocity is held, but under lubrication the same force moves
    a touching pair ~1/ξ_min times less — holding that inconsistency let overlaps grow by a constant
    increment every step (measured: 0.85% d̄ after t* = 0.5 at φ = 0.47). Solved together with the
    resistance, the spring is no longer stiff (its rate is the lubricated mobility × the stiffness), an
    explicit step integrates it. Friction and twisting springs are not modelled here: tangential
    motion of a near pair is resisted by the Y lubrication functions instead (docs/decisions.md). A wall
    (``walls``: `boundaries.contact_surfaces`): the same Hertz law, reduced radius a_i, along its normal at the
    sphere's foot point."""

    def __init__(self, radius: np.ndarray, diameter: np.ndarray, eps: float, elasticity: float, enabled: bool,
                 placed: np.ndarray, dt: float, droplet_speed: float, walls=()):
        self.radius = np.ascontiguousarray(radius, dtype=float)
        self.diameter = np.ascontiguousarray(diameter, dtype=float)
        self.eps = float(eps)
        self.elasticity = float(elasticity)
        # `boundaries.contact_surfaces` (a plane may also come as (point, normal))
        self.walls = [PlaneSurface(w[0], np.asarray(w[1], dtype=float) / np.linalg.norm(w[1])) if isinstance(w, tuple)
                      else w for w in walls]
        self.enabled = enabled and (len(radius) > 1 or bool(self.walls))
        self.force = np.zeros((len(radius), 3))  # no sub-stepped force: the repulsion is in the evaluations
        self.repulsion = np.zeros((len(radius), 3))  # (N, 3) the Hertz forces at the last `slip`
        self.contacts = 0
        self.max_overlap = 0.0
        self.dt = float(dt)
        self.droplet_speed = float(droplet_speed)
        # the placed state's own overlap (d̄): the frame check watches what the steps add to it
        self.placed_overlap = 0.0
        if len(radius) > 1:
            self.placed_overlap = max(0.0, -smallest_gap(np.asarray(placed, dtype=float), self.radius) / self.eps)

    def slip(self, x: np.ndarray) -> np.ndarray:
        """The contact slip F*/d* (N, 3) at positions x (N, 3)."""
        if not self.enabled:
            return np.zeros_like(x)
        pairs = neighbours.neighbour_pairs(np.ascontiguousarray(x), self.radius, 0.0)
        self.contacts, worst = contact_kernels.normal_contact_forces(np.ascontiguousarray(x), self.radius, pairs,
                                                                     self.eps, self.elasticity, self.repulsion)
        for wall in self.walls:
            touching, deepest = contact_kernels.wall_normal_forces(x, self.radius, wall.heights(x), wall.normals(x),
                                                                   self.eps, self.elasticity, self.repulsion)
            self.contacts += touching
            worst = max(worst, deepest)
        self.max_overlap = max(self.max_overlap, worst)
        return self.repulsion / self.diameter[:, None]

    def refresh(self, x: np.ndarray, v: np.ndarray | None = None, h: float = 0.0) -> bool:
        """False: nothing is sub-stepped (the repulsion acts inside each evaluation)."""
        return False

    def evaluation_slip(self, x: np.ndarray, slip: np.ndarray) -> np.ndarray:
        """``slip`` plus the contact slip at x."""
        return slip + self.slip(x)

    def touching(self, x: np.ndarray) -> int:
        """Overlapping pairs at x (evaluates the repulsion there, which also updates ``max_overlap``)."""
        self.slip(x)
        return self.contacts

    def check_frame(self, overlap: float, t: float) -> None:
        """`check_resolved_contacts` on the frame's largest overlap, beyond the placed state's own."""
        check_resolved_contacts(overlap, t, self.dt, self.droplet_speed, self.placed_overlap)

    def state(self) -> dict[str, np.ndarray]:
        """Nothing: the repulsion is a function of the positions alone."""
        return {}

    def restore(self, state) -> None:
        """Nothing to restore (`state`)."""

    def take_diagnostics(self) -> dict[str, float]:
        out = {"max_overlap": self.max_overlap, "substeps": 0, "cluster_substeps": 0, "contact_steps": 0}
        self.max_overlap = 0.0
        return out
