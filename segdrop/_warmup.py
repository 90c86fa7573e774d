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
    from .dynamics import PairSum, gravity_slip, solve_slip
    from .integrate import build_scene, integrate
    from .kernels import oseen, oseen_convected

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
    for use_oseen in (True, False):
        hydro = scene.hydrodynamics.__class__(radius=scene.hydrodynamics.radius, nu=scene.hydrodynamics.nu, oseen=use_oseen)
        pair_sum = PairSum(hydro)
        v = gravity_slip(scene.population.settling_speed)
        for method in ("gauss_seidel", "anderson", "newton_krylov"):
            try:
                solve_slip(pair_sum, scene.positions, v, np.ones(6), v, method=method, tol=1e-10, max_iter=50)
            except Exception:  # only compilation matters here
                pass
        oseen.induced_vorticity(scene.positions, hydro.radius, v, hydro.nu, use_oseen)
        oseen.field_velocity(np.zeros((4, 3)), scene.positions, hydro.radius, v, hydro.nu, use_oseen)
    oseen_convected.field_velocity(np.zeros((4, 3)), scene.positions, hydro.radius, v, 2 * v, hydro.nu)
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
        code = tree.Treecode(radius, 2.0, kernel, theta=0.8, degree=2, leaf_size=16)
        code.velocity(x, slip, convection)
        code.vorticity_at(np.arange(8), x, slip, convection)
        tree.exact_velocity_at(np.arange(8), x, radius, slip, convection, 2.0, kernel)


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    exercise_every_kernel()
