"""Compile, once per install, the kernels the jobs of a run can reach — before they start, in parallel
processes, saying what it does (`prepare`). Nothing else depends on it: a kernel it did not foresee is
compiled when first called, in the process that calls it.

Why this is safe for reproducibility: every kernel's helpers are inlined by LLVM (`kernels._jit`),
so the machine code a process compiles and the code another process loads from Numba's on-disk
cache are the same (tests/run/test_warmup.py compares a run on an empty cache with a run on the
filled one, bit for bit). The warm-up exists for the first run's *time*, not for its bits: it
compiles in two processes at once what one job would compile alone, and the pool's workers then
load it instead of each compiling it again.

What a scene reaches is decided by its `profile` (dynamics, fields, precision, summation, contact and
step schemes). Per profile two tasks run side by side: a miniature of the scene (six particles, two
of them touching, through the real integrator: stepping, contacts, spins, solvers) and its pair sums
in all three exponent ranges (`kernels.special`), which a run meets as its cloud spreads. A marker
file beside Numba's cache (keyed by the profile, the kernel sources, Numba, Python and the CPU
features) records a finished warm-up, so later runs skip it; ``SEGDROP_KERNEL_WARMUP=1`` skips it
too (set in the warm-up's own processes).
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

WARMUP_ENV = "SEGDROP_KERNEL_WARMUP"
TASKS = ("scene", "pair sums")

# a six-particle miniature: two touching pairs (contacts and spins), the rest spread out
_POSITIONS = [[0.0, 0.0, 0.0], [0.0, 0.0395, 0.0], [0.03, 0.02, 0.0], [0.2, -0.1, 0.1], [-0.2, 0.1, -0.1],
              [0.1, 0.3, 0.0]]
_DENSITY = [0.5, 1.5, 1.0, 1.0, 0.8, 1.2]
_EXPONENT_NUS = (1e3, 2.0, 1e-3)  # ν* that put the miniature's exponents in the short, medium and full ranges


@dataclass(frozen=True)
class Profile:
    """What decides which kernels a scene compiles (everything else only changes the numbers)."""

    dynamics: str
    interaction: str
    oseen_velocity: str
    precision: str  # the direct sums' (numerics.precision resolved per scene)
    summation: str  # direct or tree
    tree_float32: bool
    contacts: bool
    contact_integrator: str
    spins: bool
    integrator: str
    contact_steps: str
    lagged_fluid: bool
    solver: str
    hydrodynamics: str = "far_field"  # stokesian: the miniature runs the Stokesian layer (its kernels)
    walls: str = "none"  # `inputs.sweep.wall_method`: the walls' kernels (images, the surface method's panels, SD's)

    def describe(self) -> str:
        fields = "Stokes" if self.interaction == "stokes" else f"Oseen {self.oseen_velocity}"
        sums = self.summation + (" float32" if self.summation == "tree" and self.tree_float32 else "")
        contacts = f"contacts {self.contact_integrator}" if self.contacts else "no contacts"
        near = ", Stokesian dynamics" if self.hydrodynamics == "stokesian" else ""
        walls = "" if self.walls == "none" else f", walls: {self.walls.replace('_', ' ')}"
        return f"{self.dynamics}, {fields}, {self.precision} {sums}, {contacts}{near}{walls}"


def profile(resolved) -> Profile:
    """The `Profile` of a resolved case (`cases.ResolvedCase`)."""
    from ..inputs.sweep import wall_method
    from ..model.scene import Scene

    case, numerics = resolved.case, resolved.numerics
    scene = Scene(positions=None, population=_Population(case.N0), case=case, numerics=numerics)
    dynamics = scene.dynamics
    tree_float32 = numerics.tree_tol >= 1e-5 and not (dynamics == "inertial" and case.interaction == "oseen")
    return Profile(dynamics=dynamics, interaction=case.interaction, oseen_velocity=case.oseen_velocity,
                   precision=scene.pair_precision, summation=scene.summation,
                   tree_float32=tree_float32, contacts=case.contact.enabled, contact_integrator=case.contact.integrator,
                   spins=case.contact.enabled and case.contact.friction > 0.0, integrator=numerics.integrator,
                   contact_steps=numerics.contact_steps, lagged_fluid=numerics.fluid_step is not None,
                   solver=numerics.solver, hydrodynamics=case.hydrodynamics,
                   walls=wall_method(case, numerics) or "none")


class _Population:
    """Just enough of a population for `Scene`'s derived properties (size and Σ d³ for φ)."""

    def __init__(self, n: int):
        import numpy as np

        self.size = n
        self.diameter = np.ones(n)


def _marker_dir() -> Path | None:
    base = os.environ.get("NUMBA_CACHE_DIR")
    folder = Path(base) if base else Path(__file__).resolve().parents[1] / "kernels" / "__pycache__"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return folder if os.access(folder, os.W_OK) else None


def _marker(folder: Path, prof: Profile) -> Path:
    import numba

    from ..kernels._jit import kernel_source_digest

    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256(json.dumps(asdict(prof), sort_keys=True).encode())
    digest.update(f"{kernel_source_digest()} {numba.__version__} {sys.version} {sys.executable} "
                  f"{os.environ.get('NUMBA_CPU_FEATURES', '')}".encode())
    for name in ("model/stepping.py", "model/contacts.py", "model/frame.py", "model/far_field.py", "model/slip_solve.py",
                 "model/boundaries.py", "run/warmup.py"):
        digest.update((package / name).read_bytes())
    return folder / f"segdrop-warm-{digest.hexdigest()[:16]}.ok"


def prepare(cases, stream=None) -> float:
    """Compile the kernels the resolved cases (`cases.ResolvedCase`) can reach and that no earlier
    warm-up compiled, in up to two processes at a time, printing one line per task to ``stream``
    (default stderr). Returns the seconds spent (0 when there was nothing to do)."""
    if os.environ.get(WARMUP_ENV) == "1" or os.environ.get("NUMBA_DISABLE_JIT") == "1":
        return 0.0
    folder = _marker_dir()
    if folder is None:  # no persistent cache: every job compiles what it needs itself
        return 0.0
    stream = sys.stderr if stream is None else stream
    profiles = {}
    for resolved in cases:
        prof = profile(resolved)
        profiles.setdefault(prof, _marker(folder, prof))
    todo = {prof: marker for prof, marker in profiles.items() if not marker.exists()}
    if not todo:
        return 0.0
    import fcntl

    started = time.perf_counter()
    with open(folder / "segdrop-warm.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # a concurrent run on this install waits for this one
        todo = {prof: marker for prof, marker in todo.items() if not marker.exists()}
        if todo:
            _compile(todo, stream, started)
    return time.perf_counter() - started


def _compile(todo: dict, stream, started: float) -> None:
    import concurrent.futures as cf
    import multiprocessing

    workers = max(1, min(2, os.cpu_count() or 1, 2 * len(todo)))
    print(f"compiling the kernels {'this run needs' if len(todo) > 1 else 'this scene needs'}, once per install "
          f"({len(todo) * len(TASKS)} tasks in {workers} processes; later runs load them from Numba's cache)",
          file=stream, flush=True)
    failed = set()
    context = multiprocessing.get_context("spawn")
    env_before = os.environ.get(WARMUP_ENV)
    os.environ[WARMUP_ENV] = "1"  # the spawned processes inherit it: no warm-up inside the warm-up
    try:
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(compile_task, task, asdict(prof)): (prof, task) for prof in todo for task in TASKS}
            for future in cf.as_completed(futures):
                prof, task = futures[future]
                try:
                    seconds, kernels = future.result()
                    note = f"{seconds:.0f} s, {kernels} kernel(s) compiled"
                except Exception as exc:  # the jobs compile what this missed; say so, do not stop
                    failed.add(prof)
                    note = f"not compiled here ({exc.__class__.__name__}: {str(exc).splitlines()[0][:120]})"
                print(f"  {prof.describe()}: {task} — {note} [{time.perf_counter() - started:.0f} s]", file=stream,
                      flush=True)
    finally:
        if env_before is None:
            os.environ.pop(WARMUP_ENV, None)
        else:
            os.environ[WARMUP_ENV] = env_before
    for prof, marker in todo.items():
        if prof not in failed:
            marker.write_text("ok\n")


def compile_task(task: str, prof: dict) -> tuple[float, int]:
    """Run one warm-up task of a profile in this process: returns (seconds, kernels compiled)."""
    import warnings

    from numba.core import event

    warnings.simplefilter("ignore")
    prof = Profile(**prof)
    compiled = []

    class _Count(event.Listener):  # Numba fires "numba:compile" only on a cache miss
        def on_start(self, ev):
            pass

        def on_end(self, ev):
            compiled.append(ev.data["dispatcher"])

    event.register("numba:compile", _Count())
    started = time.perf_counter()
    (_run_miniature if task == "scene" else _compile_pair_sums)(prof)
    return time.perf_counter() - started, len(compiled)


def _miniature(prof: Profile, **numerics):
    from ..inputs.sweep import ResolvedCase
    from ..inputs.schema import Case, Contact, Numerics

    contact = Contact(enabled=prof.contacts, integrator=prof.contact_integrator,
                      friction=Contact().friction if prof.spins else 0.0)
    case = Case(N0=len(_POSITIONS), Re_d=10.0, dynamics=prof.dynamics, interaction=prof.interaction,
                oseen_velocity=prof.oseen_velocity, contact=contact, hydrodynamics=prof.hydrodynamics,
                initial={"positions": _POSITIONS, "density": _DENSITY})
    settings = dict(t_end=0.02, output_every=0.01, dt=0.01, integrator=prof.integrator, contact_steps=prof.contact_steps,
                    precision="mixed" if prof.precision == "mixed" else "double", pair_sum=prof.summation,
                    tree_tol=1e-5 if prof.tree_float32 else 1e-6, solver=prof.solver,
                    fluid_step=0.01 if prof.lagged_fluid else None)
    settings.update(numerics)
    return ResolvedCase(case, Numerics(**settings), ())


def _run_miniature(prof: Profile) -> None:
    """The scene task: the miniature run, then the walls' kernels (here, not in the pair-sum task, which is the
    longer of the two: measured on the SD floor case, 34 s and 57 s with them there, 32 s and 41 s without)."""
    from ..model.stepping import integrate
    from ..model.scene import build_scene

    scene = build_scene(_miniature(prof), 0)
    integrate(scene, lambda frame: None)
    if prof.walls != "none":
        _compile_walls(prof, scene)


def _compile_pair_sums(prof: Profile) -> None:
    """Every pair-sum specialisation the profile's runs can reach, in each exponent range."""
    from dataclasses import replace

    import numpy as np

    from ..model.far_field import PairSum, gravity_slip
    from ..model.scene import build_scene

    scene = build_scene(_miniature(prof), 0)
    hydro = scene.hydrodynamics
    x = scene.positions
    slip = gravity_slip(scene.population.settling_speed)
    convection = 2.0 * slip + 0.1
    targets = np.arange(3)
    for nu in _EXPONENT_NUS:
        pair_sum = PairSum(replace(hydro, nu=nu), summation=scene.summation, tree_tol=scene.numerics.tree_tol,
                           precision=scene.pair_precision, differentiated=scene.differentiated_pair_sum)
        kwargs = {"convection": convection} if hydro.particle_convected else {}
        pair_sum(x, slip, **kwargs)
        if prof.spins or hydro.particle_convected:
            pair_sum.vorticity_at(targets, x, slip, kwargs.get("convection"))
            if not hydro.particle_convected:
                pair_sum.velocity_and_vorticity(x, slip, targets)
        if prof.dynamics == "inertial" and pair_sum.gauss_seidel is not None and not hydro.particle_convected:
            pair_sum.gauss_seidel(x, slip, slip, np.full(len(x), 0.5))
    if prof.hydrodynamics == "stokesian":  # the miniature takes the dense FT solver; larger droplets the iterative
        from ..model.stokesian.iterative import StokesianIterative  # one, and `case.stresslets` the FTS rows
        from ..model.stokesian.solver import StokesianResistance

        for stresslets in (False, True):
            StokesianIterative(hydro.radius, stresslets=stresslets).solve(x, hydro.radius[:, None] * slip,
                                                                          ambient=0.1 * slip)
        StokesianResistance(hydro.radius, stresslets=True).solve(x, hydro.radius[:, None] * slip, ambient=0.1 * slip)


def _compile_walls(prof: Profile, scene) -> None:
    """The kernels of the profile's walls (`inputs.sweep.wall_method`), on a floor 3 L under the miniature ``scene``:
    Blake's images (`kernels.walls`); the surface method's panels (`kernels.surfaces`: the matrix, the tractions, the
    panels' flow) and the particles' fields at their centres, which Stokesian dynamics' walls use too; and Stokesian
    dynamics' exact wall (`kernels.wall_images`, the sphere–wall series' table) or its surface walls' lubrication
    (`kernels.wall_image_flow`: the near spheres' images, 2 s to compile). Before, a first run with a floor
    compiled them inside its job, after the warm-up: measured on an SD floor case (N0 = 40, t* = 0.16) from an empty
    cache, 70.0 s then, 59.2 s with them here, 49.1 s without a floor."""
    from ..inputs.schema import Wall
    from ..kernels.direct import PairSumWorkspace
    from ..kernels.fields import OSEEN_PARTICLE, OSEEN_SLIP, STOKES
    from ..model import boundaries
    from ..model.far_field import PairSum, gravity_slip

    hydro, x = scene.hydrodynamics, scene.positions
    slip = gravity_slip(scene.population.settling_speed)
    convection = 2.0 * slip + 0.1 if hydro.particle_convected else None
    floor = [Wall(point=[0.0, -3.0, 0.0], normal=[0.0, 1.0, 0.0])]
    if prof.walls == "images":
        boundaries.WalledPairSum(PairSum(hydro, precision=scene.pair_precision), floor, hydro.radius)(x, slip)
        return
    reflection = boundaries.SurfaceReflection(boundaries.surface_mesh(floor, None, 2.0, 4.0, 0.0))
    centres = reflection.mesh.centres
    fields = {STOKES} | ({OSEEN_PARTICLE if hydro.particle_convected else OSEEN_SLIP} if hydro.oseen else set())
    for field in sorted(fields):
        onto = PairSumWorkspace(hydro.radius, hydro.nu, field).field_velocity(centres, x, slip, convection)
        reflection.velocity(x, reflection.tractions(onto))
    if prof.walls == "stokesian":
        from ..model.stokesian.solver import StokesianResistance

        solver = StokesianResistance(hydro.radius, walls=[(w.point, w.unit_normal()) for w in floor])
        solver.solve(x, hydro.radius[:, None] * slip, ambient=0.1 * slip)
    if prof.walls == "stokesian_surface":  # the surface walls' lubrication: a floor just under the lowest sphere
        import numpy as np

        from ..model.stokesian.wall_lubrication import SurfaceWallLubrication

        lowest = int(np.argmin(x[:, 1]))
        under = boundaries.PlaneSurface([0.0, x[lowest, 1] - 1.5 * hydro.radius[lowest], 0.0], [0.0, 1.0, 0.0])
        lubrication = SurfaceWallLubrication(hydro.radius, [under], 1e-5)
        force = hydro.radius[:, None] * slip
        lubrication.image_flow(x, force)
        lubrication.image_flow(x, force, centres)
