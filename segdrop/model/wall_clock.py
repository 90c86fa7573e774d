"""The walls on their own clock (``numerics.wall_every``): the surface method's panel tractions q solved only at
refreshes and carried between them, for the far-field models (`boundaries.SurfaceWalls`) and Stokesian dynamics'
reflected far field (`stokesian.layer`) alike.

Why it is right: a refresh costs the particles' flow at the M panel centres (N·M pairs) and two triangular solves
with the walls' factorised (3M)² matrix — memory-bound, 3–8 ms at the thesis vessel's M = 1396 on the 2-core Zen 3,
against 21 µs for the free pair sum of its N = 33 particles (docs/validation-walls.md §4). But q is the walls'
answer to the droplet seen from the walls, at least a few L away: it changes as the droplet moves *relative to
the walls* (L_wall/U_d), not on the step's scale. So between refreshes, at time t::

    q(t) = q_k + D_k (t − t_k)

q_k the exact tractions of the last refresh (t_k), D_k their rate between the last two refreshes (the first
interval holds q: D = 0), and the walls' flow at the particles is the panels' flow of q(t) at the particles'
*current* positions (`SurfaceReflection.velocity`, exact in x; N·4M pairs). Within one held time the walls are an
ambient flow that does not depend on the slips, so the inertial slip solve iterates the far field alone
(Gauss–Seidel on rhs − κ u_walls) and the overdamped particle-convected fixed point reuses the walls' flow.

When a refresh happens, as the far field's multi-rate clock (`model.multirate`): every evaluation at or after the
due time (within a quarter step) is exact, and so is every later evaluation at that same time (an RK stage pair,
the slip solve's iterations), the last of which becomes the reference. ``every`` steps fixed, or ``auto``: after
each refresh the next interval Δ' = Δ min(2, (tol/e)^{1/2}), within [1, MAX_WALL_EVERY] steps, e the measured
error of the interval just ended — the walls' flow at the particles of the tractions carried to the refresh less
the exact ones, relative to the largest particle velocity (a linear extrapolation errs as Δ²). ``every: 1`` is
today's single-rate walls bit for bit.

Everything a resumed run needs is in `state` (references, rate, due time, interval): bitwise resume.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["MAX_WALL_EVERY", "ClockedReflection", "WallClock", "solve_in_rounds"]

MAX_WALL_EVERY = 256  # auto: the longest interval, in steps (a hard ceiling whatever the error says)
MAX_WALL_ROUNDS = 12  # a refresh's slip solve: walls' rounds at most, then the fully coupled solve
DUE_SLACK = 0.25  # a refresh is due from a quarter step before its time (stage times are t + c h)


class WallClock:
    """When the walls' tractions are solved, and what they are between solves (module doc).

    Parameters
    ----------
    every : int or "auto"
        Steps between refreshes (1: every evaluation, single-rate).
    dt : float
        The integrator's step (t*), the unit of ``every``.
    tol : float
        ``auto``: the interval's error allowed, relative to the largest particle velocity.
    clock : model.far_field.Clock
        The integrator's clock (the time of the evaluation about to be made), shared with the far field's.
    """

    def __init__(self, every, dt: float, tol: float, clock):
        self.every = every
        self.auto = every == "auto"
        self.dt = float(dt)
        self.tol = float(tol)
        self.clock = clock
        self.interval = self.dt if self.auto else int(every) * self.dt
        self.reference: tuple[float, np.ndarray] | None = None  # (t_k, q_k) of the last refresh
        self.previous: tuple[float, np.ndarray] | None = None  # the refresh before it
        self.rate: np.ndarray | None = None  # D_k, dq/dt carried over the interval now running (None: held)
        self.carried: np.ndarray | None = None  # the rate the interval that ended at t_k was carried with
        self.due = -math.inf
        self.last_error = 0.0
        self.largest_error = 0.0  # over the run
        self.refreshes = 0
        self.held_evaluations = 0

    @property
    def single_rate(self) -> bool:
        return self.every == 1

    def is_refresh(self, t: float | None = None) -> bool:
        """Whether an evaluation at time t (the clock's by default) solves the walls exactly."""
        if self.single_rate:
            return True
        t = self.clock.t if t is None else t
        ref = self.reference
        return ref is None or t >= self.due - DUE_SLACK * self.dt or t == ref[0]

    def refresh_now(self) -> None:
        """The next evaluations (from the clock's time on) solve the walls exactly, and the interval starts again
        from one step: a held step's slip solve failed (`solve_in_rounds`)."""
        self.due = self.clock.t
        self.interval = self.dt

    def held(self, t: float | None = None) -> np.ndarray:
        """q(t) (M, 3) between refreshes: the last refresh's tractions carried at their rate."""
        t = self.clock.t if t is None else t
        t_k, q_k = self.reference
        self.held_evaluations += 1
        return q_k if self.rate is None else q_k + self.rate * (t - t_k)

    def commit(self, t: float, traction: np.ndarray, error_of) -> None:
        """The exact tractions (M, 3) at time t become the reference (replacing one at the same time).
        ``error_of(dq)`` → the walls' flow of a traction error dq (M, 3) at the particles, relative to the largest
        particle velocity: the interval's measured error, and for auto the next interval."""
        if self.single_rate:
            return
        ref = self.reference
        if ref is None or t != ref[0]:
            self.refreshes += 1
            if ref is not None:
                self.previous, self.carried = ref, self.rate
        if self.previous is not None:
            t_prev, q_prev = self.previous
            span = t - t_prev
            carried = q_prev if self.carried is None else q_prev + self.carried * span
            self.last_error = float(error_of(carried - traction))
            self.largest_error = max(self.largest_error, self.last_error)
            self.rate = (traction - q_prev) / span
            if self.auto:
                grow = 2.0 if self.last_error == 0.0 else min(2.0, math.sqrt(self.tol / self.last_error))
                # the span just ended times the growth, not whole numbers of dt: the steps a frame interval is cut
                # into can be shorter than dt, and a floor to whole dt would then never let the interval grow
                self.interval = min(MAX_WALL_EVERY * self.dt, max(self.dt, span * grow))
        self.reference = (float(t), np.array(traction, dtype=float))
        self.due = t + self.interval

    # ------------------------------------------------------------------ resume

    def state(self) -> dict[str, np.ndarray]:
        """What a resumed run needs to continue bit for bit."""
        if self.single_rate or self.reference is None:
            return {}
        out = {"wall_clock_due": np.float64(self.due), "wall_clock_interval": np.float64(self.interval),
               "wall_clock_error": np.float64(self.last_error), "wall_clock_largest": np.float64(self.largest_error),
               "wall_clock_refreshes": np.int64(self.refreshes), "wall_clock_held": np.int64(self.held_evaluations),
               "wall_clock_t": np.float64(self.reference[0]), "wall_clock_q": self.reference[1].copy()}
        if self.previous is not None:
            out["wall_clock_previous_t"] = np.float64(self.previous[0])
            out["wall_clock_previous_q"] = self.previous[1].copy()
        if self.rate is not None:
            out["wall_clock_rate"] = self.rate.copy()
        if self.carried is not None:
            out["wall_clock_carried"] = self.carried.copy()
        return out

    def restore(self, state) -> None:
        if "wall_clock_t" not in state:
            return
        self.due = float(state["wall_clock_due"])
        self.interval = float(state["wall_clock_interval"])
        self.last_error = float(state["wall_clock_error"])
        self.largest_error = float(state["wall_clock_largest"])
        self.refreshes = int(state["wall_clock_refreshes"])
        self.held_evaluations = int(state["wall_clock_held"])
        self.reference = (float(state["wall_clock_t"]), np.array(state["wall_clock_q"], dtype=float))
        self.previous = None
        if "wall_clock_previous_t" in state:
            self.previous = (float(state["wall_clock_previous_t"]), np.array(state["wall_clock_previous_q"], dtype=float))
        self.rate = np.array(state["wall_clock_rate"], dtype=float) if "wall_clock_rate" in state else None
        self.carried = np.array(state["wall_clock_carried"], dtype=float) if "wall_clock_carried" in state else None

    def totals(self) -> dict[str, float]:
        """For the trajectory's attributes: refreshes, held evaluations, the largest measured interval error."""
        if self.single_rate:
            return {}
        return {"wall_refreshes": float(self.refreshes), "wall_held_evaluations": float(self.held_evaluations),
                "wall_clock_error": float(self.largest_error)}


def solve_in_rounds(layer, x, rhs, kappa, guess, method="auto", tol=1e-8, max_iter=1000, depth=8):
    """The inertial slip system s = rhs − κ⊙U(s) (`slip_solve.solve_slip`) of a layer whose walls keep this clock
    (``layer.walls_reflection``, a `ClockedReflection`; `boundaries.SurfaceWalls`, `stokesian.layer.StokesianPairSum`).
    At a refresh: the walls' tractions are solved at the guess, the system then with them held (``frozen``: the far
    field's own solve, Gauss–Seidel first where it has one), the tractions again at its solution, and so on until a
    round changes the walls' flow by less than the clock's tolerance (wall_tol of the largest velocity — what every
    held step is allowed). Each round is one walls' solve, where the fully coupled Newton–Krylov solve
    makes one per product (26 at the vessel's set 3, 7 ms each); the walls respond to the slips by their wall factor
    (≲ 0.1 a/ℓ), so a round or two. The last round's tractions are the reference, and the step's evaluation at the
    solution reuses them. Single-rate (``wall_every: 1``) or between refreshes: `solve_slip` on the layer."""
    from ..errors import SolverError
    from .slip_solve import SolveReport, solve_slip

    walls = layer.walls_reflection
    if walls is None or walls.clock.single_rate:
        return solve_slip(layer, x, rhs, kappa, guess, method, tol, max_iter, depth)
    if not walls.clock.is_refresh():
        try:
            return solve_slip(layer, x, rhs, kappa, guess, method, tol, max_iter, depth)
        except SolverError:  # held walls can leave the system ill-posed (below): a refresh now, coupled if need be
            walls.clock.refresh_now()
    start = np.array(guess, dtype=float)
    slip, iterations, rounds, last_change = start, 0, 0, math.inf
    layer(x, slip)  # exact tractions at the guess (committed: the reference at this time)
    while True:
        rounds += 1
        held = walls.traction
        walls.frozen = True  # the solve below holds them
        try:
            slip, report = solve_slip(layer, x, rhs, kappa, slip, method, tol, max(max_iter - iterations, 1), depth)
        except SolverError:
            # held, the walls' reflection of the Oseen part no longer answers the slips; where it is what keeps the
            # coupling definite the held system is ill-posed (a φ ≈ 0.3 droplet at Re_d = 50 landing on a floor under
            # Stokesian dynamics stalled at 0.098, tests/integration/test_stokesian_run.py): the coupled solve
            break
        finally:
            walls.frozen = False
        iterations += report.iterations
        layer(x, slip)  # the tractions at its solution
        change = walls.change(x, held)
        if change <= walls.clock.tol:
            return slip, SolveReport(iterations, report.residual, f"{report.method}, {rounds} walls' rounds")
        if rounds >= MAX_WALL_ROUNDS or change > 0.5 * last_change:
            break
        last_change = change
    # the rounds do not contract (spheres near a wall respond to it by O(1): an Oseen droplet at Re_d = 50 landing on a
    # floor, tests/integration/test_stokesian_run.py): the fully coupled solve, from the guess (where the rounds got
    # to can be farther off: Newton–Krylov stalled at 0.098 from there)
    slip, report = solve_slip(layer, x, rhs, kappa, start, method, tol, max(max_iter - iterations, 1), depth)
    return slip, SolveReport(iterations + report.iterations, report.residual,
                             f"{report.method}, coupled after {rounds} walls' rounds")


class ClockedReflection:
    """The surface method's reflection (`boundaries.SurfaceReflection`) on a `WallClock`: the panels' flow at the
    particles, its tractions solved at refreshes (every evaluation single-rate) and carried between them — what both
    layers that keep the walls (`boundaries.SurfaceWalls`, `stokesian.layer.StokesianPairSum`) share.

    ``traction`` (M, 3) is the last tractions used; ``frozen`` holds them through a refresh's slip solve
    (`solve_in_rounds`); ``scale`` is the last refresh's velocity scale."""

    def __init__(self, reflection, clock: WallClock):
        self.reflection, self.clock = reflection, clock
        self.traction = np.zeros((len(reflection.mesh), 3))
        self.frozen = False
        self.scale = 1.0
        self._held: tuple | None = None  # (t, x, flow) of the last held evaluation
        self._exact: tuple | None = None  # (t, x, slip, convection, flow) of the last refresh's evaluation

    @property
    def holds(self) -> bool:
        """Whether an evaluation now takes the carried tractions (between refreshes, or in a refresh's rounds)."""
        return self.frozen or not self.clock.is_refresh()

    def flow(self, x, slip, convection, onto, scale_of) -> np.ndarray:
        """The panels' flow (N, 3) at x (N, 3): at a refresh from the tractions that cancel ``onto()`` (M, 3) at the
        panels' centres, the interval's error measured relative to ``scale_of(flow)``; between refreshes of the
        carried tractions (once per time and positions: the same for any slips)."""
        clock, t = self.clock, self.clock.clock.t
        if self.holds:
            held = self._held
            if held is None or held[0] != t or not np.array_equal(held[1], x):
                self.traction = clock.held(t)
                self._held = held = (t, np.array(x, dtype=float), self.reflection.velocity(x, self.traction))
            return held[2]
        if clock.single_rate:
            self.traction = self.reflection.tractions(onto())
            return self.reflection.velocity(x, self.traction)
        last = self._exact
        if (last is not None and last[0] == t and np.array_equal(last[1], x) and np.array_equal(last[2], slip)
                and (convection is None or np.array_equal(last[3], convection))):
            return last[4]  # the step's evaluation at the slips its refresh solve ended on: solved there already
        self.traction = self.reflection.tractions(onto())
        self._held = None  # a held flow of earlier tractions is stale now
        flow = self.reflection.velocity(x, self.traction)
        self.scale = scale = max(float(scale_of(flow)), 1e-300)
        clock.commit(t, self.traction, lambda dq: float(np.max(np.abs(self.reflection.velocity(x, dq)))) / scale)
        self._exact = (t, np.array(x, dtype=float), np.array(slip, dtype=float),
                       None if convection is None else np.array(convection, dtype=float), flow)
        return flow

    def change(self, x, before) -> float:
        """The panels' flow at x of the tractions' change since ``before`` (M, 3), relative to the last refresh's
        velocity scale."""
        return float(np.max(np.abs(self.reflection.velocity(x, self.traction - before)))) / self.scale
