"""The model: a resolved case's particles, the liquid's response to them, and their motion.

* `population` — particle kinds, settling laws, the initial placement (SPEC §3);
* `scene` — the initial state of one run (`Scene`, `build_scene`);
* `far_field` — the pair field summed over the particles (`PairSum`: Stokes, Oseen slip- or
  particle-convected; direct or tree; double or mixed precision) and the fluid velocity (`FluidVelocity`);
* `slip_solve` — the inertial dynamics' implicit slip solve (SPEC §5);
* `contacts` — the contact models behind one interface (`ContactModel`: DEM `ContactState`, Stokesian
  `NormalRepulsion`; SPEC §6);
* `stepping` — time integration, handing `frame.Frame` objects to a writer;
* `stokesian` — the near field (Stokesian dynamics) as a layer over the far field;
* `boundaries` — the walls as a layer over the far field (`WalledPairSum`: Blake's images; `SurfaceWalls`: Stokeslet
  panels for several walls, vessels and the Oseen fields);
* `multirate` — the far field on its own clock, a layer over the pair sum (`MultiRatePairSum`);
* `wall_clock` — the surface method's walls on their own clock (`WallClock`, `solve_in_rounds`);
* `theory` — the analytic limits the simulations are tested against.

Imports `inputs` and `kernels`, never I/O.
"""
from .contacts import ContactModel, ContactState, NormalRepulsion, contact_model
from .far_field import FluidVelocity, PairSum
from .frame import DIAGNOSTICS, Frame
from .population import Population, make_population
from .scene import Scene, build_scene
from .stepping import integrate

__all__ = ["DIAGNOSTICS", "ContactModel", "ContactState", "FluidVelocity", "Frame", "NormalRepulsion", "PairSum",
           "Population", "Scene", "build_scene", "contact_model", "integrate", "make_population"]
