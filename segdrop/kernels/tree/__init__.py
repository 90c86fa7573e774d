"""Barycentric Lagrange treecode for the pair sums (*how* they are summed; `kernels.fields` says
*what* is summed). Derivation and error control: docs/decisions.md.

Why this scheme. The Oseenlet of sphere j depends non-linearly on a *source parameter* w_j — its
slip s_j (``oseen_velocity: slip``: the screening length ν/|s_j|) or its convection velocity c_j
(``particle``) — so no multipole expansion exists. The barycentric Lagrange treecode (Wang, Krasny
& Tlupova 2020) needs only a field smooth in the source's coordinates; here those are its position
y_j *and* its parameter w_j, and the kernel is interpolated in both on tensor Chebyshev points
(second kind) of the cluster's box in (y, w):

    Σ_{j∈C} a_j N(x − y_j; w_j) ≈ Σ_k N(x − ŷ_k; ŵ_k) Q_k,   Q_k = Σ_{j∈C} L_k(y_j, w_j) a_j.

Only the part that needs it is interpolated in w. Every variant is a Stokeslet (3/4)(I + r̂r̂)/r
and a potential doublet (1/4)(I − 3r̂r̂)/r³ acting on a s and a³ s — linear in the slip, carried
exactly as interpolated charges — plus, for the slip field, the Oseen remainder

    N(r; w) = [(3/2)ν(1 − E)/r² − (3/4)(|w| E + r̂·w)/r] r̂ − (3/4)((1 − E)/r) w,  E = e^{−(|w| r + r·w)/2ν},

which is O(|w| r/ν) of the field; the particle-convected field is the Oseen tensor T(r; c) on a s.
A parameter dimension in which every source of a box has the same value gets one point — exact:
every slip of a one-kind overdamped droplet is −U* e_y bit for bit. Elsewhere the number of points
follows `build.parameter_error`, and a box that would need more than PARAM_POINTS_MAX is split in
that parameter first (midpoint), so the few sources pushed by a contact, or a second kind, get their
own clusters instead of widening every box. Position splits are at the midpoint of the widest
dimension (adaptive: a long tail is refined where its particles are).

Traversal. All particles are targets (`build.dual_traversal`, `passes`): for a pair of clusters
(T, S) with r_T + r_S ≤ θ R and a gap larger than every source radius in S (the close-pair guard
never applies to an approximated interaction), the cheapest of PP (direct), PC (S's proxies at T's
targets), CP (S's sources at T's target grid, interpolated to its targets) and CC (proxies to grid);
otherwise the larger cluster is split, and two leaves interact directly with the exact pair kernels.
The proxy charges come from an upward pass (`grids.proxy_charges`) and the grid fields are pushed
down to the lowest grids (`grids.push_local_down`); both are exact at equal degree, so each source
enters the charges once and each target interpolates once. The vorticity at a few particles uses a
particle–cluster traversal. `exact_velocity_at` is the direct sum at chosen particles: the check
every treecode evaluation is judged by (`dynamics.TreeSummation`).

The package, along the passes: `build` (the tree, the parameters' error model, the traversal),
`grids` (interpolation, proxies and their charges, target grids and the downward pass), `passes`
(the evaluation kernels, one per field, precision and exponent range) and this module (the
`Treecode` object that runs them in order).

Determinism: the tree depends on the positions and parameters only; every output element is
written by one thread that visits clusters and sources in a fixed order, so the result is bitwise
reproducible and independent of the thread count.

Array conventions: (N, 3) at this interface; inside, the source and proxy rows of `kernels.fields`
(SoA, tree order). Lengths in L, velocities in U.
"""
from __future__ import annotations

import numpy as np

from ..direct import fill_sources, split_positions, to_float32
from ..fields import (OSEEN_PARTICLE, OSEEN_SLIP, POS, PROXY_POS, PROXY_POS_LO, PROXY_ROWS, RADIUS, INV_RADIUS, SOURCE_ROWS, STOKES, rows_read)
from ..loops import LANES
from ..special import EXP_FULL, exp_range_for
from .build import (CC, CP, PARAM_POINTS_MAX, PARAM_TOL_SHARE, PC, PP, build_tree, dual_traversal, node_geometry, parameter_sensitivity)
from .grids import grid_axes, proxy_charges, proxy_layout, push_local_down, target_grid_layout
from .passes import evaluate_kernel, exact_kernel, local_fields_kernel, vorticity_kernel

__all__ = ["STOKES", "OSEEN_SLIP", "OSEEN_PARTICLE", "Treecode", "exact_velocity_at", "settings_for_tolerance",
           "TOLERANCE_SETTINGS", "TREE_FLOAT32_MIN_TOL", "LEAF_SIZE", "PARAM_POINTS_MAX", "build_tree"]

# tree_tol → (θ, position degree): the first row whose tolerance the requested one reaches. Chosen by
# measurement (tests/kernels/test_tree.py's clouds: compact, a 50-diameter tail, σ = 0.4, pushed slips; each
# field): the relative RMS error of every setting stays below its tolerance; the tail sets the rows.
TOLERANCE_SETTINGS = ((1e-3, 0.75, 3), (1e-4, 0.65, 3), (1e-5, 0.6, 4), (1e-6, 0.5, 5), (1e-7, 0.5, 6),
                      (1e-8, 0.4, 7), (0.0, 0.4, 8))
TREE_FLOAT32_MIN_TOL = 1e-5  # from this tree_tol on the pair terms are float32 (`Treecode.single`)
LEAF_SIZE = 32  # sources per leaf (measured: 16–64 change the time by < 10%)


def exact_velocity_at(targets, x, radius, slip, convection, nu: float, kernel: int) -> np.ndarray:
    """Direct-sum velocity (M, 3) at the particles targets (M,) from all others; x, slip,
    convection (N, 3) (convection only for the particle kernel), radius (N,), nu = ν*."""
    nu = float(nu) if kernel != STOKES else 1.0
    sources = _sources(x, radius, slip, convection, nu, kernel)
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    out = np.empty((3, targets.shape[0]))
    exact_kernel(int(kernel))(targets, sources, nu, out)
    return np.ascontiguousarray(out.T)


def _sources(x, radius, slip, convection, nu, kernel) -> np.ndarray:
    """The float64 source rows (SOURCE_ROWS, N) of x, slip, convection (N, 3), radius (N,)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    sources = np.zeros((SOURCE_ROWS, x.shape[0]))
    particle = kernel == OSEEN_PARTICLE
    fill_sources(x, np.ascontiguousarray(radius, dtype=np.float64), np.ascontiguousarray(slip, dtype=np.float64),
                 np.ascontiguousarray(convection, dtype=np.float64) if particle else x, nu, particle, sources)
    return sources


def _float32_copies(sources: np.ndarray, proxies: np.ndarray, field: int) -> tuple[np.ndarray, np.ndarray]:
    """Float32 copies of the tree-ordered sources (SOURCE_ROWS, N + LANES: LANES padding columns, finite,
    read and masked out by the blocked loops) and proxies (PROXY_ROWS, F)."""
    n = sources.shape[1]
    sources32 = np.zeros((SOURCE_ROWS, n + LANES), np.float32)
    to_float32(sources, sources32, rows_read(field))
    sources32[RADIUS:INV_RADIUS + 1, n:] = 1.0
    proxies32 = np.empty((PROXY_ROWS, proxies.shape[1]), np.float32)
    with np.errstate(over="ignore", invalid="ignore"):  # unused proxies hold uninitialised values
        split_positions(proxies[PROXY_POS:PROXY_POS + 3], proxies32[PROXY_POS:PROXY_POS + 3],
                        proxies32[PROXY_POS_LO:PROXY_POS_LO + 3])
        proxies32[PROXY_POS_LO + 3:] = proxies[PROXY_POS_LO + 3:]
    return sources32, proxies32


def settings_for_tolerance(tol: float) -> tuple[float, int]:
    """(θ, degree) for a requested relative RMS error `tol`."""
    for bound, theta, degree in TOLERANCE_SETTINGS:
        if tol >= bound:
            return theta, degree
    return TOLERANCE_SETTINGS[-1][1], TOLERANCE_SETTINGS[-1][2]


class Treecode:
    """Treecode pair sums over one set of spheres (radii fixed); the tree is rebuilt on every call
    (positions and parameters change every evaluation; building costs a few % of the sum).

    radius (N,) in L; nu = ν*; kernel STOKES, OSEEN_SLIP or OSEEN_PARTICLE; theta: acceptance ratio;
    degree: Chebyshev degree per position dimension (parameter dimensions get what `tol` needs); leaf_size: most
    sources in a leaf. After each call `stats` holds the node, proxy and interaction counts.
    """

    def __init__(self, radius, nu: float, kernel: int, theta: float = 0.7, degree: int = 4,
                 leaf_size: int = LEAF_SIZE, tol: float = 1e-5):
        self.radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
        self.nu = float(nu) if kernel != STOKES else 1.0
        self.kernel = int(kernel)
        self.theta = float(theta)
        self.degree = int(degree)
        self.leaf_size = int(leaf_size)
        self.tol = float(tol)
        # the parameter interpolation's share of the error budget (its estimate, `parameter_error`, is
        # rougher than the position interpolation's: measured 1.2x tol at σ = 0.4, N = 10^5 with the
        # whole budget)
        self.param_tol = PARAM_TOL_SHARE * self.tol
        # float32 pair terms (near and far field; every field) where their rounding (~1e-7 relative;
        # the particle field's ≤ 7e-7, tests/kernels/test_mixed_precision.py) is at most 1% of the error asked for
        self.single = self.tol >= TREE_FLOAT32_MIN_TOL
        self.stats: dict[str, int] = {}

    @classmethod
    def for_tolerance(cls, radius, nu: float, kernel: int, tol: float) -> "Treecode":
        theta, degree = settings_for_tolerance(tol)
        return cls(radius, nu, kernel, theta=theta, degree=degree, tol=tol)

    @property
    def precision(self) -> str:
        return "float32" if self.single else "float64"

    def _build(self, x, slip, convection, degree=None):
        """Tree, proxies and tree-ordered source arrays for positions, slips, convection (N, 3)."""
        degree = self.degree if degree is None else degree
        pos = np.ascontiguousarray(np.asarray(x, dtype=np.float64).T)
        slip_soa = np.ascontiguousarray(np.asarray(slip, dtype=np.float64).T)
        n = pos.shape[1]
        if self.kernel == OSEEN_PARTICLE:
            if convection is None:
                raise ValueError("the particle-convected treecode needs the convection velocities")
            param = np.ascontiguousarray(np.asarray(convection, dtype=np.float64).T)
        elif self.kernel == OSEEN_SLIP:
            param = slip_soa
        else:
            param = np.zeros((3, n))
        use_param = self.kernel != STOKES
        extent = float(np.sqrt(np.sum((pos.max(axis=1) - pos.min(axis=1)) ** 2))) if n else 0.0
        w_max = float(np.sqrt(np.max(np.sum(param**2, axis=0)))) if n else 0.0
        sensitivity = parameter_sensitivity(extent, w_max, self.nu) if use_param else 0.0
        reach = extent / self.nu  # R_max/ν: |w| R_max/ν is a source's Oseen exponent across the system
        perm, lo, hi, left, right, depth, bmin, bmax, wmin, wmax = build_tree(pos, param, use_param, self.leaf_size,
                                                                          sensitivity, reach, self.param_tol)
        proxy_count, proxy_offset = proxy_layout(lo, hi, bmin, bmax, wmin, wmax, degree, use_param, sensitivity,
                                                 reach, self.param_tol)
        proxies = np.empty((PROXY_ROWS, int(proxy_offset[-1])))

        def fill_proxies(used):
            """Proxy points and charges of the nodes marked used (M,) bool."""
            proxy_charges(pos, param, self.radius, slip_soa, use_param, self.kernel, self.nu, perm, lo, hi, left, right,
                          depth, bmin, bmax, wmin, wmax, degree, sensitivity, reach, self.param_tol, proxy_count,
                          proxy_offset, used, proxies)

        centre, node_radius, biggest, parent = node_geometry(perm, lo, hi, left, right, bmin, bmax, self.radius)
        sources = _sources(pos[:, perm].T, self.radius[perm], slip_soa[:, perm].T,
                           None if convection is None else param[:, perm].T, self.nu, self.kernel)
        inverse = np.empty(n, np.int64)
        inverse[perm] = np.arange(n)
        self.stats = dict(nodes=int(lo.shape[0]), proxies=int(proxies.shape[1]))
        exp_range = EXP_FULL
        if self.kernel != STOKES and n:
            # every exponent, (|w| r + r·w)/2ν at a particle's or proxy's slip w or |c|(r + r·ĉ)/2ν at its
            # convection c, is at most |w|_box r/ν: |w|_box bounds every point of the parameters' bounding
            # box (the proxies' parameters lie in it), r the larger of the cloud's diagonal and a radius
            # (the close-pair guard evaluates at r ≥ a)
            w_box = float(np.sqrt(np.sum(np.maximum(np.abs(param.min(axis=1)), np.abs(param.max(axis=1))) ** 2)))
            exp_range = exp_range_for(w_box * max(extent, float(self.radius.max())) / self.nu)
        return dict(exp_range=exp_range, sources=sources, positions=np.ascontiguousarray(sources[POS:POS + 3]),
                    perm=perm, inverse=inverse, lo=lo, hi=hi, left=left, right=right, parent=parent, depth=depth,
                    bmin=bmin, bmax=bmax, wmin=wmin, wmax=wmax, sensitivity=sensitivity, reach=reach, degree=degree,
                    centre=centre, node_radius=node_radius, biggest=biggest, proxy_count=proxy_count,
                    proxy_offset=proxy_offset, proxies=proxies, fill_proxies=fill_proxies)

    def velocity(self, x, slip, convection=None, out=None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) from all others, driven by slip (N, 3) (and, for the
        particle kernel, convected by convection (N, 3))."""
        b = self._build(x, slip, convection)
        n = b["sources"].shape[1]
        lo, hi = b["lo"], b["hi"]
        grid_count, grid_offset = target_grid_layout(lo, hi, b["bmin"], b["bmax"], self.degree)
        start, source, kind, first, last = dual_traversal(lo, hi, b["left"], b["right"], b["centre"], b["node_radius"],
                                                          b["biggest"], b["proxy_count"], grid_count, self.theta)
        owner = np.repeat(np.arange(lo.shape[0]), np.diff(start))
        has_local = np.zeros(lo.shape[0], np.bool_)
        has_local[owner[(kind == CP) | (kind == CC)]] = True
        used = np.zeros(lo.shape[0], np.bool_)  # proxies only where the traversal evaluates them
        used[source[(kind == PC) | (kind == CC)]] = True
        b["fill_proxies"](used)
        local = np.zeros((3, int(grid_offset[-1])))
        if self.single:
            sources, proxies = _float32_copies(b["sources"], b["proxies"], self.kernel)
        else:
            sources, proxies = b["sources"], b["proxies"]
        traversal = (start, source, kind, first, last, b["proxy_count"], b["proxy_offset"], proxies)
        axis_points, axis_counts = grid_axes(b["bmin"], b["bmax"], self.degree)
        local_fields_kernel(self.kernel, self.precision, b["exp_range"])(
            sources, self.nu, axis_points, axis_counts, grid_count, grid_offset, *traversal, local)
        holder = push_local_down(b["parent"], b["depth"], grid_count, grid_offset, has_local, axis_points, axis_counts,
                                 self.degree, local)
        result = np.empty((3, n))
        evaluate_kernel(self.kernel, self.precision, b["exp_range"])(
            b["positions"], sources, self.nu, lo, hi, b["parent"], np.flatnonzero(b["left"] < 0), axis_points,
            axis_counts, self.degree, grid_offset, local, holder, *traversal, result)
        counts = np.bincount(kind, minlength=4)
        self.stats.update(pp=int(counts[PP]), pc=int(counts[PC]), cp=int(counts[CP]), cc=int(counts[CC]))
        u = result[:, b["inverse"]].T
        if out is None:
            return np.ascontiguousarray(u)
        out[...] = u
        return out

    def vorticity_at(self, targets, x, slip, convection=None) -> np.ndarray:
        """ω (M, 3) at the particles with indices targets (M,) from all other particles.

        The vorticity at a particle is a near-field quantity (1/r² and cancelling far contributions),
        so the particle–cluster traversal uses θ/2 and degree + 1 (measured: the velocity's settings
        give 100x its error for ω, these give less than the velocity's)."""
        theta = 0.5 * self.theta
        b = self._build(x, slip, convection, degree=self.degree + 1)
        b["fill_proxies"](b["proxy_count"] > 0)
        targets = np.ascontiguousarray(targets, dtype=np.int64)
        target_self = np.ascontiguousarray(b["inverse"][targets])
        points = np.ascontiguousarray(b["positions"][:, target_self])
        out = np.empty((3, targets.shape[0]))
        vorticity_kernel(self.kernel)(points, target_self, b["sources"], self.nu, theta, b["lo"], b["hi"], b["left"],
                                      b["right"], b["centre"], b["node_radius"], b["biggest"], b["proxy_count"],
                                      b["proxy_offset"], b["proxies"], out)
        return np.ascontiguousarray(out.T)
