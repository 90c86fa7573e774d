"""The near field as a layer over the far field (`case.hydrodynamics: stokesian`).

The far-field model gives each particle the fluid velocity u = U_far(x; s) of the other particles'
Oseen (or Stokes) fields driven by their slips s, and moves it with v = u + s (SPEC §4). Stokesian
dynamics replaces the Stokes part of that by the FT resistance problem, with the forces F = a s
(6πμ = 1; a the radius in L), no torques, and the far field's inertial part as an ambient flow

    u'(x) = U_far(x; s, c) − U_Stokes(x; s),     R [U; Ω] = [a s; 0] + (M∞)⁻¹ [u'; 0],    v = U,

U_far the Oseen field the case asks for (slip- or particle-convected), U_Stokes the Stokes field of the
same point forces, both summed by the far-field code; u' = 0 for ``interaction: stokes``. Why u'
enters through the far-field resistance (M∞)⁻¹ only (docs/decisions.md, "Dense droplets"): in the
dilute limit this is v = u' + M∞ a s, the far-field model itself (to the Faxén terms of RPY); near
contact, the singular lubrication forces depend on the two surfaces' relative velocity and not on the
ambient flow, so a pair that u' strains together is resisted like any approaching pair. (Adding u' to
the velocities instead — tried first — lets the cloud-scale Oseen strain close gaps at its own rate,
0.2 d̄ per t* at φ = 0.47, Re_d = 1, through lubrication and into 0.9 d̄ overlaps.) The ambient
vorticity is left out: it is O(Re_d U/L) and its lubrication (the C functions) only logarithmic.

The resistance problem is solved densely (`solver`, LAPACK Cholesky) or iteratively (`iterative`, GMRES on
matrix-free products), as numerics.stokesian_solver says (`resistance_solver`); both give the same velocities
to the iterative solver's tolerance.

Walls (`case.walls`, plane no-slip walls) are the resistance problem's (`wall_lubrication`): the Faxén-averaged
Blake images in its far-field mobility and each sphere's exact sphere–wall resistance, the far field's part
subtracted (one sphere near one wall is exact at every gap — Brenner, O'Neill, Goldman–Cox–Brenner). The Oseen part
u' is reflected too, by the surface method's panels (`boundaries.SurfaceReflection` of u' at their centres): the
walls' own flow is Stokes flow whatever the particles' (docs/decisions.md, "Walls"). Why: at Re_d = 50 u' is of
the order of the droplet's speed, and left unreflected it over-corrected the walls' slowed Stokes part — a droplet
1 L above a floor rose (measured: mean v_y +1.2 at t* = 0.035, N0 = 40, φ = 0.32, inertial).

Anything else — several walls, a vessel, stresslets with a wall, or numerics.wall_method: surface
(`inputs.sweep.wall_method`: ``stokesian_surface``) — takes the surface method's panels for the whole far field:
the reflection of the particles' far field (the case's Oseen or Stokes field of the forces a s) joins u' as the
ambient flow, w = u' + W(U_far), W the panels' flow that cancels U_far on the walls. Why this form: two planes'
images superposed lost the far field's positive definiteness in a corner (docs/decisions.md, "Walls"), and a
reflection that is given, not solved, cannot (it adds a known flow; R is untouched). In the dilute limit it is
v = U_far + W(U_far) + (Faxén terms), the far-field model's own surface walls (tests: one sphere far from the walls
equals `boundaries.SurfaceWalls` to round-off). Near a wall (h < max(5a, 3 panel sizes)) each sphere has its
sphere–wall lubrication (`wall_lubrication.SurfaceWallLubrication`, the walls as the contacts see them, a cylinder's
side by the tangent plane at the foot point): the exact sphere–plane resistance less the free sphere's joins R, and
the sphere's own image in that wall joins the ambient flow at the others and the flow the panels cancel, so that the
panels no longer see the sphere's own flow on its near wall. One sphere near a floor is then exact at every gap up
to h = max(3a, two panel sizes) (Brenner to 1e-7; without it 13 times his mobility at h/a = 1.01, where the panels
cannot resolve a sphere closer to them than their size), and beyond as the reflection (0.08–0.14 (a/h)³, tests).
Before it, a φ = 0.5 droplet at Re_d = 0.69 falling into a corner (N0 = 40, the default step) stopped with a sphere's
centre inside a wall (the contacts act inside each evaluation and relied on lubrication to slow a sphere's last
approach); it lands now (the stress suite's `stokesian_corner`).

The layer has the pair sum's interface (`dynamics.PairSum`): ``u = v − s``, so every integrator
(overdamped RK, the inertial slip solve) runs on it unchanged. In the inertial dynamics the
hydrodynamic force a·(−s) then equals the quasi-steady SD resistance force.
"""
from __future__ import annotations

import time

import numpy as np

from ..far_field import PairSum, PairSumLayerBase
from ...kernels._jit import numba_threads
from ...kernels.direct import PairSumWorkspace
from ...kernels.fields import STOKES
from .iterative import StokesianIterative
from .solver import StokesianResistance


SURFACE_WALL_REACH = ("the sphere-wall lubrication and the contacts did not hold it (they act inside each evaluation): "
                      "lower numerics.dt, or raise contact.elasticity")
DENSE_MAX_PARTICLES = 800  # auto, where a factorisation is reused (inertial, particle-convected): dense up to here
DENSE_MAX_PARTICLES_ONE_SOLVE = 200  # auto, one solve per configuration (overdamped, slip-convected or Stokes), FT
DENSE_MAX_PARTICLES_ONE_SOLVE_FTS = 120  # the same with stresslets


def resistance_solver(radius: np.ndarray, cutoff: float, xi_min: float, choice: str = "auto", tol: float = 1e-8,
                      stresslets: bool = False, reuses_factorisation: bool = True, walls=(), surface_walls=None):
    """The resistance problem's solver for spheres of radii (N,) (numerics.stokesian_solver): `StokesianResistance`
    (dense) or `StokesianIterative` (GMRES to the relative residual tol), by `solver_kind`'s rule; walls a list
    of plane walls (point (3,), unit normal (3,)) for the sphere–wall lubrication (`wall_lubrication`);
    surface_walls the surface method's walls' lubrication (`wall_lubrication.SurfaceWallLubrication`) or None."""
    if solver_kind(choice, len(radius), stresslets, reuses_factorisation, bool(walls)) == "dense":
        return StokesianResistance(radius, cutoff, xi_min, stresslets, walls, surface_walls)
    return StokesianIterative(radius, cutoff, xi_min, tol, stresslets=stresslets, surface_walls=surface_walls)


def reuses_factorisation(dynamics: str, interaction: str, oseen_velocity: str) -> bool:
    """Whether a run solves several times at each configuration: the inertial dynamics' Krylov iterations
    and the particle-convected fixed point do (the dense solver factorises once for all of them, the
    iterative one reruns GMRES); an overdamped slip-convected or Stokes run solves once per evaluation."""
    return dynamics == "inertial" or (interaction == "oseen" and oseen_velocity == "particle")


def solver_kind(choice: str, n: int, stresslets: bool = False, reuses: bool = True, walls: bool = False) -> str:
    """"dense" or "iterative": what numerics.stokesian_solver ``choice`` means for n spheres (the rule of
    `resistance_solver`, also read by `segdrop plan`'s estimate). auto takes the dense solver up to
    DENSE_MAX_PARTICLES where the run ``reuses`` a factorisation, and up to DENSE_MAX_PARTICLES_ONE_SOLVE(_FTS)
    where it does not; the iterative one past them. Measured whole runs (`segdrop run`, φ = 0.5, Re_d = 0.69,
    2-core Zen 3; wall dense / iterative): overdamped FT N0 = 85 to t* = 1 9.1 / 16.9 s, 156 28.7 / 30.9 s,
    300 to t* = 0.3 37.6 / 23.7 s; FTS 85 22.4 / 24.7 s, 156 61.9 / 45.2 s, 300 80.2 / 36.2 s; inertial FT 156
    to t* = 0.3 4.2 / 18.8 s, 300 14.6 / 51.9 s (FTS 24.3 / 62.7 s); particle-convected 300 FT 50.5 / 64.3 s,
    FTS 82.0 / 82.3 s. Past 800 the dense solver's N³ and three (6N)² matrices lose for every run."""
    if choice not in ("auto", "dense", "iterative"):
        raise ValueError(f"stokesian_solver must be auto, dense or iterative, not {choice!r}")
    if walls:  # the walls' images are a dense matrix (`wall_lubrication`): the dense solver (the schema's rule)
        if choice == "iterative":
            raise ValueError("stokesian_solver: walls take the dense solver")
        return "dense"
    if choice != "auto":
        return choice
    limit = DENSE_MAX_PARTICLES if reuses else (DENSE_MAX_PARTICLES_ONE_SOLVE_FTS if stresslets
                                                 else DENSE_MAX_PARTICLES_ONE_SOLVE)
    return "dense" if n <= limit else "iterative"


class StokesianPairSum(PairSumLayerBase):
    """u (N, 3) = U_SD(x; a s, u') − s with u' = far(x; s, c) − Stokes(x; s); the far-field `PairSum` is
    kept for u', the vorticity and the counters (shared through `PairSumLayerBase`)."""

    gauss_seidel = None  # the SD solve is not a pair sum: the inertial solver uses Krylov

    def __init__(self, far: PairSum, cutoff: float, xi_min: float, solver: str = "auto", tol: float = 1e-8,
                 stresslets: bool = False, reuses_factorisation: bool = True, walls=(), contacts: bool = False,
                 mesh=None, clearance=None, surfaces=(), wall_every=1, dt: float = 1.0, wall_tol: float = 1e-4):
        """walls: plane walls (point (3,), normal (3,)) carried exactly — their images in the resistance problem's
        far field, each sphere's exact wall resistance in its near field; mesh: the walls' `boundaries.SurfaceMesh`,
        which reflects u' for those walls, or — with ``clearance`` (x (N, 3) → (N,) each sphere's distance from
        the nearest wall, L) and no ``walls`` — the whole far field for the surface method's walls (module doc);
        surfaces: those walls as the contacts see them (`boundaries.contact_surfaces`), for their sphere–wall
        lubrication (`wall_lubrication.SurfaceWallLubrication`; none without); wall_every, dt, wall_tol: the panels'
        tractions on their own clock (`model.wall_clock`)."""
        super().__init__(far)
        if clearance is not None and (walls or mesh is None):
            raise ValueError("StokesianPairSum: the surface method's walls take a mesh and no exact walls")
        if surfaces and clearance is None:
            raise ValueError("StokesianPairSum: surfaces are the surface method's walls (give a clearance)")
        from .wall_lubrication import SurfaceWallLubrication

        self.surface_walls = None
        if surfaces:  # the reach grows with the panels' finest size (their resolution: `wall_lubrication`)
            panel_size = float(2.0 * np.min(np.maximum(mesh.h1, mesh.h2)))
            self.surface_walls = SurfaceWallLubrication(self.hydro.radius, surfaces, xi_min, panel_size)
        self.walls = [(np.asarray(p, dtype=float), np.asarray(e, dtype=float) / np.linalg.norm(e)) for p, e in walls]
        self.contacts = contacts  # the contact model holds spheres at a wall: a small overlap is allowed
        self.clearance = clearance
        self.resistance = resistance_solver(self.hydro.radius, cutoff, xi_min, solver, tol, stresslets,
                                            reuses_factorisation, self.walls, self.surface_walls)
        self._stokes = PairSumWorkspace(self.hydro.radius, self.hydro.nu, STOKES) if self.hydro.oseen else None
        # the panels reflect u' (exact walls, Oseen) or the whole far field (the surface method's walls)
        self._reflection = self._field = None
        if mesh is not None and (self._stokes is not None or clearance is not None):
            from ...kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP
            from ..boundaries import SurfaceReflection

            self._reflection = SurfaceReflection(mesh)
            field = (STOKES if not self.hydro.oseen else OSEEN_PARTICLE if self.hydro.particle_convected
                     else OSEEN_SLIP)
            self._field = PairSumWorkspace(self.hydro.radius, self.hydro.nu, field)
        from ..far_field import Clock
        from ..wall_clock import ClockedReflection, WallClock

        self.clock = getattr(far, "clock", None) or Clock()  # shared with a far field that keeps time
        self.walls_reflection = None  # the panels' tractions on their own clock (`model.wall_clock`)
        if self._reflection is not None:
            self.walls_reflection = ClockedReflection(self._reflection, WallClock(wall_every, dt, wall_tol, self.clock))
        self._cache_key = None
        self._cache = None
        self._ambient_key = None  # (x, s) of the last evaluation's ambient flow u', and u' (N, 3)
        self._ambient = None

    @property
    def wall_clock(self):
        """The panels' clock (`model.wall_clock`), None without panels."""
        return None if self.walls_reflection is None else self.walls_reflection.clock

    @property
    def linear(self) -> bool:
        """Between the walls' refreshes their flow is given, not a response to s: U(s) is affine there, and the slip
        solve takes differences, not exact products."""
        return self.far.linear and not self.holds_walls

    @property
    def holds_walls(self) -> bool:
        """Whether an evaluation now takes the panels' carried flow (between refreshes, or in a refresh's rounds)."""
        return self.walls_reflection is not None and self.walls_reflection.holds

    def stokesian_velocity(self, x: np.ndarray, slip: np.ndarray, ambient: np.ndarray | None) -> np.ndarray:
        """U_SD (N, 3) for forces a s and ambient flow u'; the last call is remembered (the
        inertial solve and resumed evaluations call again with the same arguments)."""
        key = (x.tobytes(), slip.tobytes(), None if ambient is None else ambient.tobytes())
        if key != self._cache_key:
            velocity, _ = self.resistance.solve(x, self.hydro.radius[:, None] * slip, ambient=ambient)
            self._cache_key, self._cache = key, velocity
        return self._cache

    def __call__(self, x: np.ndarray, slip: np.ndarray, out: np.ndarray | None = None,
                 convection: np.ndarray | None = None) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        slip = np.ascontiguousarray(slip, dtype=float)
        ambient = None
        if self._stokes is None:  # no far-field sum counts this evaluation
            self.far.evaluations += 1
        if self._stokes is not None or self.walls or self._reflection is not None:
            # the far-field sums on the calling thread only: they are ~1% of an evaluation, and a Numba
            # parallel region here leaves its OpenMP threads spin-waiting into the LAPACK calls that
            # follow, on the cores OpenBLAS's threads need (measured at N0 = 156, φ = 0.5: 68 → 51 ms
            # per evaluation; the sums' results do not depend on the thread count)
            ambient = self._ambient_flow(x, slip, convection)
            self._ambient_key, self._ambient = (x.tobytes(), slip.tobytes()), ambient
        started = time.perf_counter()
        u = self.stokesian_velocity(x, slip, ambient) - slip
        self.far.seconds += time.perf_counter() - started
        if out is None:
            return u
        out[...] = u
        return out

    def added_mass_velocity(self, x: np.ndarray, slip: np.ndarray, convection: np.ndarray | None = None) -> np.ndarray:
        """The fluid velocity (N, 3) whose rate the inertial dynamics' added-mass term St c_M χ d² Du/Dt follows:
        the ambient flow of the resistance problem, u' = U_far(x; s, c) − U_Stokes(x; s) (zero for ``interaction:
        stokes``) — the last evaluation's at these (x, s) where there was one (the inertial step asks right after
        its solve), else summed here.

        Why u' and not u = v − s, as for the far-field models (where u is the others' flow at the particle): under
        SD the others' Stokes flows are not an ambient flow but part of the many-body resistance R, and v − s holds
        each sphere's lubrication force (s = F/a, ~1/gap). That force's rate, fed back explicitly into the next
        step's forcing, drove near pairs into each other: at Pignatel et al.'s micro cloud (φ = 0.45, Re_d = 202,
        seed 0, the configured step) the relative velocities grew ×17 in 15 steps and pairs overlapped by 0.34 d̄
        at t* = 0.034 (docs/decisions.md, "Dense droplets"); following the far field U_far instead moved the stop
        to t* = 0.061 (a stalled solve), the term off entirely kept the velocities smooth. Maxey–Riley's term
        belongs to the flow the particles did not make; here that is the Oseen part the resistance problem is
        given as its ambient flow."""
        x = np.ascontiguousarray(x, dtype=float)
        slip = np.ascontiguousarray(slip, dtype=float)
        if self._stokes is None and not self.walls and self._reflection is None:
            return np.zeros_like(x)
        if self._ambient_key == (x.tobytes(), slip.tobytes()):
            return self._ambient.copy()
        return self._ambient_flow(x, slip, convection)

    def _ambient_flow(self, x: np.ndarray, slip: np.ndarray, convection: np.ndarray | None) -> np.ndarray:
        """The ambient flow (N, 3): u' = U_far(x; s, c) − U_Stokes(x; s) (zero under interaction: stokes), with the
        surface method's walls plus the whole far field's reflection W(U_far); all sums on the calling thread (see
        `__call__`). With walls, a SolverError for a sphere that reached one."""
        from ..boundaries import check_reach

        with numba_threads(1):
            if self._stokes is not None:
                flow = self.far(x, slip, convection=convection) - self._stokes.velocity(x, slip)
            else:
                flow = np.zeros_like(x)
            if self.walls:  # the walls' images are in the resistance problem's far field (`wall_lubrication`)
                for k, (point, normal) in enumerate(self.walls):
                    check_reach((x - point) @ normal, self.hydro.radius, self.contacts, f"walls[{k}]")
            if self.clearance is not None:
                check_reach(self.clearance(x), self.hydro.radius, self.contacts, "walls", SURFACE_WALL_REACH)
            if self._reflection is not None:  # the flow the walls must cancel at their panels (module doc)
                force = self.hydro.radius[:, None] * slip
                if self.surface_walls is not None:  # the near spheres' images in their near walls (their lubrication)
                    flow += self.surface_walls.image_flow(x, force)
                flow += self._panels_flow(x, slip, convection, force)
            return flow

    def _panels_flow(self, x, slip, convection, force) -> np.ndarray:
        """The panels' flow (N, 3) at x: their tractions solved for the flow they cancel at their centres at a refresh
        of the walls' clock (every evaluation single-rate), carried between refreshes (`model.wall_clock`); the
        interval's error is measured relative to the spheres' largest slip (their own speed)."""

        def onto():
            centres = self._reflection.mesh.centres
            data = self._field.field_velocity(centres, x, slip, convection)
            if self.walls:  # exact walls: their Stokes part is in R already, only u' is reflected
                data -= self._stokes.field_velocity(centres, x, slip)
            if self.surface_walls is not None:
                data += self.surface_walls.image_flow(x, force, centres)
            return data

        return self.walls_reflection.flow(x, slip, convection, onto, lambda flow: np.max(np.abs(slip)))

    def solve_slip(self, x, rhs, kappa, guess, method="auto", tol=1e-8, max_iter=1000, depth=8):
        """The inertial slip system s = rhs − κ⊙U(s): on the walls' clock, at a refresh, in walls' rounds
        (`wall_clock.solve_in_rounds`); otherwise `slip_solve.solve_slip` on this layer."""
        from ..wall_clock import solve_in_rounds

        return solve_in_rounds(self, x, rhs, kappa, guess, method, tol, max_iter, depth)

    def preconditioner(self, x: np.ndarray, kappa: np.ndarray):
        """For the inertial slip system s = b − κ⊙U(s) (`solvers.solve_slip`'s Newton–Krylov): v (N, 3) ↦ P⁻¹v,
        P the system's Jacobian without the far field's Oseen part and the pairs' background drive (both a few
        per cent), or None with the iterative solver (no matrix to factorise).

        Why: with U(s) = M a s − s (M = [R⁻¹]_UU, the torque-free SD mobility) the Jacobian is
        P = (I − K) + K M a, K = diag(κ). As h/τ → 0, κ → 1 and P → M a, whose spectrum spans the
        lubricated relative motions (mobility ~ ξ, down to ξ_min = 1e-5) to the droplet's collective fall
        (~(6/5) N0 ε) — GMRES stalled on it at Pignatel et al.'s micro cloud (φ = 0.45, h/τ ≈ 0.01). P⁻¹ is
        exact and cheap from one more Cholesky: with F = a s, P = K (M + D) a, D = K⁻¹(I − K)a⁻¹, and by
        Woodbury (M + D)⁻¹ = D⁻¹ − D⁻¹ [(R + diag(D⁻¹, 0))⁻¹]_UU D⁻¹ — R shifted on its translations by
        D⁻¹ = κa/(1 − κ) = aτ/h, each particle's mass over the step (the resistance form of backward Euler)."""
        from .solver import StokesianResistance

        if not isinstance(self.resistance, StokesianResistance):
            return None
        a = self.hydro.radius
        k = np.ascontiguousarray(kappa, dtype=float)
        mass = k * a / (1.0 - k)
        solve = self.resistance.shifted_solver(np.ascontiguousarray(x, dtype=float), mass)
        n = len(a)
        rhs = np.zeros(6 * n)

        def apply(v: np.ndarray) -> np.ndarray:
            drive = mass[:, None] * (np.asarray(v).reshape(n, 3) / k[:, None])
            rhs[:3 * n] = drive.reshape(-1)
            y = solve(rhs)[:3 * n].reshape(n, 3)
            return (drive - mass[:, None] * y) / a[:, None]

        return apply

    def velocity_and_vorticity(self, x, slip, targets, out=None):
        return self(x, slip, out), self.vorticity_at(targets, x, slip)

    def vorticity_at(self, targets, x, slip, convection=None):
        """The far field's vorticity, for the pair-sum interface (diagnostics, the far-field contact
        model's free spin). Stokesian runs do not use it: their contacts are frictionless forces
        (`NormalRepulsion`) and each particle's spin is the SD solution's Ω."""
        return self.far.vorticity_at(targets, x, slip, convection)
