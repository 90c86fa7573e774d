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

__all__ = ["MAX_WALL_EVERY", "WallClock", "solve_in_rounds"]

MAX_WALL_EVERY = 256  # auto: the longest interval, in steps (a hard ceiling whatever the error says)
MAX_WALL_ROUNDS = 20  # a refresh's slip solve: walls' rounds at most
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
    (``layer.wall_clock``; `boundaries.SurfaceWalls`, `stokesian.layer.StokesianPairSum`). At a refresh: the walls'
    tractions are solved at the guess, the system then with them held (``layer._frozen``: the far field's own solve,
    Gauss–Seidel first where it has one), the tractions again at its solution, and so on until a round changes the
    walls' flow by less than the clock's tolerance (wall_tol of the largest velocity — what every held step is
    allowed; ``layer.traction_change``). Each round is one walls' solve, where the fully coupled Newton–Krylov solve
    makes one per product (26 at the vessel's set 3, 7 ms each); the walls respond to the slips by their wall factor
    (≲ 0.1 a/ℓ), so a round or two. The last round's tractions are the reference, and the step's evaluation at the
    solution reuses them. Single-rate (``wall_every: 1``) or between refreshes: `solve_slip` on the layer."""
    from .slip_solve import SolveReport, solve_slip

    clock = layer.wall_clock
    if clock is None or clock.single_rate or not clock.is_refresh():
        return solve_slip(layer, x, rhs, kappa, guess, method, tol, max_iter, depth)
    slip, iterations, rounds = np.array(guess, dtype=float), 0, 0
    layer(x, slip)  # exact tractions at the guess (committed: the reference at this time)
    while True:
        rounds += 1
        held = layer.traction
        layer._frozen = True  # the solve below holds them
        try:
            slip, report = solve_slip(layer, x, rhs, kappa, slip, method, tol, max(max_iter - iterations, 1), depth)
        finally:
            layer._frozen = False
        iterations += report.iterations
        layer(x, slip)  # the tractions at its solution
        if layer.traction_change(x, held) <= clock.tol or rounds >= MAX_WALL_ROUNDS:
            break
    return slip, SolveReport(iterations, report.residual, f"{report.method}, {rounds} walls' rounds")
