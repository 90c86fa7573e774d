"""Compile every kernel once, in its own process, so that all processes load the same cached code.

Why: Numba's freshly JIT-compiled machine code and the code it later loads from its on-disk cache
can differ in floating-point contraction/reassociation (measured: ~1e-16 relative differences in
the pair sum with the fast-math flags of `kernels._jit`). A run that compiled its kernels itself
would then differ in the last bits from one that loaded them. So the first import of
`segdrop.kernels` in an environment runs this module in a subprocess (under a file lock, once per
source version), and every process — the caller, pool and Dask workers — then loads identical
cached code. Run by `segdrop.kernels._jit.ensure_cached`; not meant to be imported otherwise.
"""
from __future__ import annotations

import warnings


def exercise_every_kernel() -> None:
    """Tiny scenes through every production code path (both dynamics, contacts, solvers, fields)."""
    import numpy as np

    from .cases import ResolvedCase
    from .config import Case, Numerics
    from .dynamics import PairSum, gravity_slip
    from .solvers import solve_slip
    from .integrate import integrate
    from .scene import build_scene
    from .kernels.direct import PairSumWorkspace
    from .kernels.fields import FIELDS, OSEEN_PARTICLE

    positions = [[0.0, 0.0, 0.0], [0.0, 0.0395, 0.0], [0.03, 0.02, 0.0], [0.2, -0.1, 0.1], [-0.2, 0.1, -0.1],
                 [0.1, 0.3, 0.0]]
    density = [0.5, 1.5, 1.0, 1.0, 0.8, 1.2]
    scenes = []
    for dynamics in ("overdamped", "inertial"):
        for interaction in ("oseen", "stokes"):
            for integrator in ("rk4", "dp45"):
                case = Case(N0=6, Re_d=10.0, dynamics=dynamics, interaction=interaction,
                            initial={"positions": positions, "density": density})
                scenes.append(ResolvedCase(case, Numerics(t_end=0.02, output_every=0.01, dt=0.01, integrator=integrator), ()))
    for dynamics in ("overdamped", "inertial"):  # particle-convected Oseenlets
        case = Case(N0=6, Re_d=10.0, dynamics=dynamics, oseen_velocity="particle",
                    initial={"positions": positions, "density": density})
        scenes.append(ResolvedCase(case, Numerics(t_end=0.02, output_every=0.01, dt=0.01), ()))
    for resolved in scenes:
        integrate(build_scene(resolved, 0), lambda frame: None)
    scene = build_scene(scenes[0], 0)
    hydro = scene.hydrodynamics
    for use_oseen in (True, False):
        pair_sum = PairSum(hydro.__class__(radius=hydro.radius, nu=hydro.nu, oseen=use_oseen))
        v = gravity_slip(scene.population.settling_speed)
        for method in ("gauss_seidel", "anderson", "newton_krylov"):
            try:
                solve_slip(pair_sum, scene.positions, v, np.ones(6), v, method=method, tol=1e-10, max_iter=50)
            except Exception:  # only compilation matters here
                pass
    for field in FIELDS:  # every field, precision and exponent range of the direct sums
        for precision in ("float32", "float64") if field != OSEEN_PARTICLE else ("float64",):
            for nu in (1e3, 2.0, 1e-3):  # short, medium, full exponent ranges
                ws = PairSumWorkspace(hydro.radius, nu, field, precision)
                ws.velocity_and_vorticity(scene.positions, v, np.arange(2), 2 * v)
                ws.vorticity_at(np.arange(3), scene.positions, v, 2 * v)
        PairSumWorkspace(hydro.radius, hydro.nu, field).field_velocity(np.zeros((4, 3)), scene.positions, v, 2 * v)
    exercise_treecode()


def exercise_treecode() -> None:
    """Every treecode kernel (velocity, vorticity, exact check) for the three fields, with proxies."""
    import numpy as np

    from .kernels import tree

    rng = np.random.default_rng(0)
    n = 400
    x = rng.normal(size=(n, 3))
    radius = np.full(n, 0.01)
    slip = np.zeros((n, 3))
    slip[:, 1] = -1.0 - 0.1 * rng.random(n)
    convection = slip + rng.normal(size=(n, 3))
    for kernel in (tree.STOKES, tree.OSEEN_SLIP, tree.OSEEN_PARTICLE):
        for nu in (1e3, 2.0, 1e-3):  # short, medium, full exponent ranges
            for tol in (1e-5, 1e-6):  # float32 and float64 pair terms
                code = tree.Treecode(radius, nu, kernel, theta=0.8, degree=2, leaf_size=16, tol=tol)
                code.velocity(x, slip, convection)
        code.vorticity_at(np.arange(8), x, slip, convection)
        tree.exact_velocity_at(np.arange(8), x, radius, slip, convection, 2.0, kernel)


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    exercise_every_kernel()
