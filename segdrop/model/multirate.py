"""The far field on its own clock (``numerics.far_field_every``): multiple time stepping for the pair sums,
in the spirit of r-RESPA (Tuckerman, Berne & Martyna 1992), as a layer with the pair sum's interface.

Why it is right: a particle's velocity u_i = Σ_j u^(j)(x_i − x_j) is dominated in cost by the far pairs,
whose terms change on the droplet's own time scale (L/U_d: the droplet's internal circulation), while
the near pairs' terms change on the step's (a pair's relative motion over its distance). So a full sum
(`PairSum`, any field, summation and precision) is made only at *refreshes*; between them, at time t and
positions x::

    u(x, t) = u_k + D_k (t − t_k) + Δ_near(x; x_k)

u_k the full sum at the last refresh (t_k, x_k, slips s_k, convection c_k), Δ_near the change since then
of the terms of every pair now within the near cut-off (`kernels.near_change`, switched smoothly to zero
between ``far_field_near`` and one more largest diameter), and D_k the far part's drift: the change of
the full sum between the last two refreshes less the near pairs' share, over their interval. So the near
part is exact at every evaluation and the far part is extrapolated linearly in time (the first interval
holds it: D = 0). The inertial slip solve and the particle-convected fixed point iterate the near part
only between refreshes; at a refresh they run on full sums, as single-rate.

When a refresh happens: the integrator sets ``clock.t`` before each evaluation (the stage's time);
every evaluation at or after the refresh due time (within a quarter step) is a full sum, and so is
every later evaluation at that same time (an RK stage pair, the fixed point's iterations), the last of
which becomes the reference. ``every`` steps fixed, or ``auto``: after each refresh the next interval
Δ' = Δ (tol / e)^{1/2} from the measured extrapolation error e = max_i |u_k − predicted_i| relative to
the largest |u| (linear extrapolation errs as Δ²), at most doubling, within [1, MAX_EVERY] steps.

Everything a resumed run needs is in `state` (references, drift, due time, interval): bitwise resume.
"""
from __future__ import annotations

import math

import numpy as np

from ..kernels.direct import fill_sources
from ..kernels.fields import SOURCE_ROWS
from ..kernels.near_change import both_ways, near_change_kernel
from ..kernels.neighbours import neighbour_pairs
from .far_field import Clock, PairSum, PairSumLayerBase

EXTRAPOLATION_ORDER = 1  # the far part's extrapolation: a polynomial through the last (order + 1) refreshes
MAX_EVERY = 64  # auto: the longest interval, in steps (a hard ceiling whatever the error says)
DUE_SLACK = 0.25  # a refresh is due from a quarter step before its time (stage times are t + c h)


class _Reference:
    """A full sum's state: its time, positions, slips, convection (N, 3), velocity u (N, 3), float64 sources."""

    __slots__ = ("t", "x", "slip", "convection", "u", "sources")

    def __init__(self, t, x, slip, convection, u, sources):
        self.t, self.x, self.slip, self.convection, self.u, self.sources = t, x, slip, convection, u, sources


class MultiRatePairSum(PairSumLayerBase):
    """The pair sum with its far part refreshed every ``every`` steps (int ≥ 2) or by ``auto`` (module doc).

    Parameters
    ----------
    far : PairSum
        The full pair sum.
    every : int or "auto"
        Steps between full sums.
    dt : float
        The integrator's step (t*), the unit of ``every``.
    near : float
        Near cut-off in largest diameters (pairs within it are updated every evaluation).
    tol : float
        ``auto``: the extrapolation error allowed, relative to the largest particle velocity.
    """

    def __init__(self, far: PairSum, every, dt: float, near: float = 3.0, tol: float = 1e-4,
                 order: int = None):
        super().__init__(far)
        radius = np.ascontiguousarray(far.hydro.radius, dtype=float)
        self.radius = radius
        largest = 2.0 * float(radius.max())
        self.inner = near * largest
        self.outer = self.inner + largest
        self.skin = max(self.outer - 2.0 * float(radius.min()), 0.0)  # neighbour_pairs reaches r_i + r_j + skin
        self.auto = every == "auto"
        self.dt = float(dt)
        self.tol = float(tol)
        self.order = EXTRAPOLATION_ORDER if order is None else int(order)
        self.interval = self.dt if self.auto else int(every) * self.dt  # auto: a slope first, then the controller
        self.clock = Clock()
        self.reference: _Reference | None = None
        self.history: list[_Reference] = []  # the references at earlier times, latest first (at most `order`)
        n = len(radius)
        # the far part's extrapolation u_far(t) − u_far(t_k) = Σ_p coefficients[p − 1] (t − t_k)^p, (order, N, 3)
        self.coefficients = np.zeros((self.order, n, 3))
        self.carried = np.zeros((self.order, n, 3))  # the coefficients the interval just ended was carried with
        self.due = -math.inf
        self.last_error = 0.0  # the last refresh's measured extrapolation error (relative)
        self.interval_error = 0.0  # the largest since the last frame
        self.full_evaluations = 0
        self.carried_evaluations = 0
        self._now = np.zeros((SOURCE_ROWS, n))
        self._change = np.empty((3, n))

    # ------------------------------------------------------------------ evaluations

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None,
                 convection: np.ndarray | None = None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) for slips (N, 3), as the pair sum; ``convection`` (N, 3) for the
        particle-convected field."""
        t = self.clock.t
        ref = self.reference
        if ref is None or t >= self.due - DUE_SLACK * self.dt or t == ref.t:
            u = self.far(x, slip, out, convection=convection)
            self.full_evaluations += 1
            self._commit(t, x, slip, convection, u)
            return u
        change = self._near_change(x, slip, convection, ref)
        u = ref.u + self._far_extrapolation(self.coefficients, t - ref.t) + change
        self.carried_evaluations += 1
        if out is None:
            return u
        out[...] = u
        return out

    def velocity_and_vorticity(self, x, slip, targets, out=None):
        """(`__call__`, the far field's exact vorticity at targets): the spin is not carried."""
        return self(x, slip, out), self.far.vorticity_at(targets, x, slip)

    def vorticity_at(self, targets, x, slip, convection=None):
        return self.far.vorticity_at(targets, x, slip, convection)

    # ------------------------------------------------------------------ the pieces

    def _sources(self, x, slip, convection, out):
        particle = self.hydro.particle_convected
        fill_sources(np.ascontiguousarray(x, dtype=float), self.radius, np.ascontiguousarray(slip, dtype=float),
                     np.ascontiguousarray(x if convection is None else convection, dtype=float),
                     self.hydro.nu if self.hydro.oseen else 1.0, particle, out)
        return out

    def _field(self, x, slip, convection) -> int:
        return self.far._kernel(x, slip, convection)

    def _near_change(self, x, slip, convection, ref: _Reference) -> np.ndarray:
        """Δ_near(x; ref) (N, 3): the change since ``ref`` of the terms of the pairs within the near cut-off now."""
        x = np.ascontiguousarray(x, dtype=float)
        now = self._sources(x, slip, convection, self._now)
        start, neighbour = both_ways(neighbour_pairs(x, self.radius, self.skin), len(x))
        nu = self.hydro.nu if self.hydro.oseen else 1.0
        near_change_kernel(self._field(x, slip, convection))(start, neighbour, now, ref.sources, nu, self.inner,
                                                             self.outer, self._change)
        return self._change.T.copy()

    @staticmethod
    def _far_extrapolation(coefficients, span):
        total = coefficients[0] * span
        for p in range(1, len(coefficients)):
            total = total + coefficients[p] * span ** (p + 1)
        return total

    def _commit(self, t, x, slip, convection, u) -> None:
        """A full sum at (t, x) becomes the reference (replacing one at the same time); the extrapolation's
        coefficients, the measured error and, for auto, the next interval follow from the references before."""
        ref = self.reference
        if ref is not None and t != ref.t:
            self.history = [ref] + self.history[:self.order - 1]
            self.carried = self.coefficients  # what the interval just ended was carried with
        sources = self._sources(x, slip, convection, np.zeros((SOURCE_ROWS, len(self.radius))))
        self.reference = _Reference(float(t), np.array(x, dtype=float), np.array(slip, dtype=float),
                                    None if convection is None else np.array(convection, dtype=float),
                                    np.array(u, dtype=float), sources)
        if not self.history:
            self.due = t + self.interval
            return
        # the far part at each earlier reference relative to now: the full sum's change less the near pairs' share
        # (the pairs near now, at both configurations), at offsets tau < 0
        taus, values = [], []
        for old in self.history:
            taus.append(old.t - t)
            values.append(old.u - self.reference.u + self._near_change(x, slip, convection, old))
        span = -taus[0]
        scale = max(float(np.max(np.abs(self.reference.u))), 1e-300)
        self.last_error = float(np.max(np.abs(-values[0] - self._far_extrapolation(self.carried, span)))) / scale
        self.interval_error = max(self.interval_error, self.last_error)
        m = len(taus)  # a polynomial through (0, 0) and the m earlier points: p(tau) = sum_q c_q tau^q, q = 1..m
        vander = np.array([[tau ** q for q in range(1, m + 1)] for tau in taus])
        inverse = np.linalg.inv(vander)
        coefficients = np.zeros_like(self.coefficients)
        for q in range(m):
            for k in range(m):
                coefficients[q] += inverse[q, k] * values[k]
        self.coefficients = coefficients
        if self.auto:
            exponent = 1.0 / (m + 1)  # an extrapolation through m + 1 points errs as the interval^(m + 1)
            grow = 2.0 if self.last_error == 0.0 else min(2.0, (self.tol / self.last_error) ** exponent)
            self.interval = self.dt * min(MAX_EVERY, max(1.0, math.floor(span / self.dt * grow + 1e-9)))
        self.due = t + self.interval

    # ------------------------------------------------------------------ resume

    def state(self) -> dict[str, np.ndarray]:
        """What a resumed run needs to continue bit for bit (the references, coefficients, due time, interval)."""
        out = {"multirate_due": np.float64(self.due), "multirate_interval": np.float64(self.interval),
               "multirate_coefficients": self.coefficients.copy(), "multirate_carried": self.carried.copy(),
               "multirate_error": np.float64(self.last_error)}
        for k, ref in enumerate([self.reference] + self.history):
            if ref is None:
                continue
            out[f"multirate_ref{k}_t"] = np.float64(ref.t)
            out[f"multirate_ref{k}_x"] = ref.x.copy()
            out[f"multirate_ref{k}_slip"] = ref.slip.copy()
            out[f"multirate_ref{k}_u"] = ref.u.copy()
            if ref.convection is not None:
                out[f"multirate_ref{k}_convection"] = ref.convection.copy()
        return out

    def restore(self, state) -> None:
        if "multirate_due" not in state:
            return
        self.due = float(state["multirate_due"])
        self.interval = float(state["multirate_interval"])
        self.coefficients = np.array(state["multirate_coefficients"], dtype=float)
        self.carried = np.array(state["multirate_carried"], dtype=float)
        self.last_error = float(state["multirate_error"])
        refs = []
        k = 0
        while f"multirate_ref{k}_t" in state:
            x = np.array(state[f"multirate_ref{k}_x"], dtype=float)
            slip = np.array(state[f"multirate_ref{k}_slip"], dtype=float)
            key = f"multirate_ref{k}_convection"
            convection = np.array(state[key], dtype=float) if key in state else None
            sources = self._sources(x, slip, convection, np.zeros((SOURCE_ROWS, len(self.radius))))
            refs.append(_Reference(float(state[f"multirate_ref{k}_t"]), x, slip, convection,
                                   np.array(state[f"multirate_ref{k}_u"], dtype=float), sources))
            k += 1
        self.reference = refs[0] if refs else None
        self.history = refs[1:]

    def take_diagnostics(self) -> dict[str, float]:
        """Per frame interval: the largest measured extrapolation error (relative to the largest |u|)."""
        error, self.interval_error = self.interval_error, 0.0
        return {"far_field_error": error}
