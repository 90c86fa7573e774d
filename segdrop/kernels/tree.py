"""Barycentric Lagrange treecode for the pair sums (*how* they are summed; `kernels.oseen` and
`kernels.oseen_convected` say *what* is summed). Derivation and error control: docs/decisions.md.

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
follows `parameter_error`, and a box that would need more than PARAM_POINTS_MAX is split in that
parameter first (midpoint), so the few sources pushed by a contact, or a second kind, get their
own clusters instead of widening every box. Position splits are at the midpoint of the widest
dimension (adaptive: a long tail is refined where its particles are).

Traversal. All particles are targets (`dual_traversal`, `local_fields`, `evaluate_dual`): for a
pair of clusters (T, S) with r_T + r_S ≤ θ R and a gap larger than every source radius in S (the
close-pair guard never applies to an approximated interaction), the cheapest of PP (direct), PC
(S's proxies at T's targets), CP (S's sources at T's target grid, interpolated to its targets) and
CC (proxies to grid); otherwise the larger cluster is split, and two leaves interact directly with
the exact pair kernels. The proxy charges come from an upward pass (a node's from its children's
proxies, `proxy_charges`) and the grid fields are pushed down to the lowest grids (`push_local_down`);
both are exact at equal degree, so each source enters the charges once and each target
interpolates once. The vorticity at a few particles uses a particle–cluster traversal
(`vorticity_at_targets`). `exact_at_particles` is the direct sum at chosen particles: the check
every treecode evaluation is judged by (`dynamics.TreeSummation`).

Determinism: the tree depends on the positions and parameters only; every output element is
written by one thread that visits clusters and sources in a fixed order, so the result is bitwise
reproducible and independent of the thread count.

Array conventions: SoA ``(3, N)`` float64 for positions, slips, convection, outputs; ``(N,)`` for
radii. Lengths in L, velocities in U.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange
from .oseen import (EXP_FULL, EXP_MEDIUM, EXP_SHORT, TINY_SQUARED_DISTANCE, _pair_velocity, _pair_vorticity,
                    exp_neg_and_one_minus, exp_neg_and_one_minus_in, exp_range_for)
from .oseen_convected import _m_of_in, _pair_velocity_convected, _pair_vorticity_convected, convection_terms
from .oseen_mixed import F32, SOURCE_BLOCK, _exp_neg_and_one_minus32, _pair_fields32, split_positions

STOKES = 0
OSEEN_SLIP = 1
OSEEN_PARTICLE = 2

PP = 0  # direct: the sources of S at every target of T
PC = 1  # the proxies of S at every target of T
CP = 2  # the sources of S at T's target grid, interpolated to T's targets
CC = 3  # the proxies of S at T's target grid

MAX_DEPTH = 60  # midpoint splits of a 10^6 spread between tail and core need ~20 levels beyond log2 N
CHAIN_SIZE = MAX_DEPTH + 2


# ----------------------------------------------------------------------------------------------
# the tree


@jit
def parameter_sensitivity(distance, w_max, nu):
    """κ(R): how strongly the Oseen exponent responds to a change of the source parameter at distance R."""
    if nu <= 0.0:
        return 0.0
    return (distance / nu) / (1.0 + math.sqrt(max(w_max, 0.0) * distance / nu))


@jit
def build_tree(pos, param, use_param, leaf_size, sensitivity, reach, tol):
    """Binary midpoint tree over N sources.

    pos, param: (3, N). A parameter dimension that PARAM_POINTS_MAX points cannot interpolate to
    ``tol`` (`parameter_error`, with ``sensitivity`` κ(R_max) and ``reach``) is split before any
    position dimension.
    Returns (perm (N,), lo, hi, left, right, depth (M,), box_min, box_max, w_min, w_max (3, M)) for M
    nodes; node 0 is the root, children have larger numbers than their parent, left[n] = −1 marks a
    leaf; the sources of node n are perm[lo[n]:hi[n]].
    """
    n = pos.shape[1]
    max_nodes = max(2 * n, 1)
    perm = np.arange(n)
    lo = np.empty(max_nodes, np.int64)
    hi = np.empty(max_nodes, np.int64)
    left = np.full(max_nodes, -1, np.int64)
    right = np.full(max_nodes, -1, np.int64)
    depth = np.zeros(max_nodes, np.int64)
    box_min = np.zeros((3, max_nodes))
    box_max = np.zeros((3, max_nodes))
    w_min = np.zeros((3, max_nodes))
    w_max = np.zeros((3, max_nodes))
    stack = np.empty(2 * MAX_DEPTH + 8, np.int64)
    lo[0] = 0
    hi[0] = n
    count = 1
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        a = lo[node]
        b = hi[node]
        for d in range(3):
            box_min[d, node] = np.inf
            box_max[d, node] = -np.inf
            w_min[d, node] = np.inf
            w_max[d, node] = -np.inf
        for t in range(a, b):
            j = perm[t]
            for d in range(3):
                v = pos[d, j]
                box_min[d, node] = min(box_min[d, node], v)
                box_max[d, node] = max(box_max[d, node], v)
                u = param[d, j]
                w_min[d, node] = min(w_min[d, node], u)
                w_max[d, node] = max(w_max[d, node], u)
        if b - a <= leaf_size or depth[node] >= MAX_DEPTH:
            continue
        split_dim = -1
        split_param = False
        widest = 0.0
        for d in range(3):
            extent = box_max[d, node] - box_min[d, node]
            if extent > widest:
                widest = extent
                split_dim = d
        if use_param:
            worst = tol
            for d in range(3):
                ratio = parameter_error(w_min, w_max, node, d, sensitivity, reach, PARAM_POINTS_MAX)
                if ratio > worst and w_max[d, node] > w_min[d, node]:
                    worst = ratio
                    split_dim = d
                    split_param = True
        if split_dim < 0:
            continue  # every source at one point with one parameter: a leaf of coincident sources
        if split_param:
            mid = 0.5 * (w_min[split_dim, node] + w_max[split_dim, node])
        else:
            mid = 0.5 * (box_min[split_dim, node] + box_max[split_dim, node])
        i = a
        k = b - 1
        while i <= k:  # partition perm[a:b] into values < mid, then ≥ mid
            v = param[split_dim, perm[i]] if split_param else pos[split_dim, perm[i]]
            if v < mid:
                i += 1
            else:
                tmp = perm[i]
                perm[i] = perm[k]
                perm[k] = tmp
                k -= 1
        if i == a or i == b:  # the extent is at the last ulp: no split possible
            continue
        left[node] = count
        right[node] = count + 1
        lo[count] = a
        hi[count] = i
        lo[count + 1] = i
        hi[count + 1] = b
        depth[count] = depth[node] + 1
        depth[count + 1] = depth[node] + 1
        stack[top] = count + 1
        stack[top + 1] = count
        top += 2
        count += 2
    return (perm, lo[:count].copy(), hi[:count].copy(), left[:count].copy(), right[:count].copy(),
            depth[:count].copy(), box_min[:, :count].copy(), box_max[:, :count].copy(), w_min[:, :count].copy(),
            w_max[:, :count].copy())


@jit
def node_geometry(perm, lo, hi, left, right, box_min, box_max, radius):
    """Centre (3, M), radius (half-diagonal of the position box, M), largest source radius (M) and
    parent (M, −1 at the root) of every node."""
    m = lo.shape[0]
    centre = np.empty((3, m))
    node_radius = np.empty(m)
    biggest = np.zeros(m)
    parent = np.full(m, -1, np.int64)
    for node in range(m):
        r2 = 0.0
        for d in range(3):
            centre[d, node] = 0.5 * (box_min[d, node] + box_max[d, node])
            r2 += (0.5 * (box_max[d, node] - box_min[d, node])) ** 2
        node_radius[node] = math.sqrt(r2)
        for t in range(lo[node], hi[node]):
            biggest[node] = max(biggest[node], radius[perm[t]])
        if left[node] >= 0:
            parent[left[node]] = node
            parent[right[node]] = node
    return centre, node_radius, biggest, parent


# ----------------------------------------------------------------------------------------------
# barycentric Lagrange interpolation on Chebyshev points of the second kind


@jit(inline="always")
def _points_in_dim(lo, hi, degree):
    """Number of interpolation points in one box dimension: 1 when the box is flat in it."""
    return 1 if hi <= lo else degree + 1


@jit
def _chebyshev_point(lo, hi, count, i):
    """Chebyshev point (second kind) i of `count` on [lo, hi]; the midpoint when count = 1."""
    if count == 1:
        return 0.5 * (lo + hi)
    return 0.5 * (lo + hi) + 0.5 * (hi - lo) * math.cos(math.pi * i / (count - 1))


@jit(inline="always")
def _weights_at(value, points, count, out):
    """Barycentric Lagrange weights L_i(value), i < count, on the Chebyshev points `points` of one
    box dimension (out[0] = 1 for a flat dimension); a value on a point gets weight 1 there."""
    if count == 1:
        out[0] = 1.0
        return
    total = 0.0
    exact = -1
    for i in range(count):
        diff = value - points[i]
        if diff == 0.0:
            exact = i
        weight = (0.5 if (i == 0 or i == count - 1) else 1.0) * (1.0 if i % 2 == 0 else -1.0) / (diff if diff != 0.0 else 1.0)
        out[i] = weight
        total += weight
    if exact >= 0:
        for i in range(count):
            out[i] = 0.0
        out[exact] = 1.0
        return
    inv = 1.0 / total
    for i in range(count):
        out[i] *= inv


@jit(inline="always")
def _box_points(lows, highs, counts, points):
    """Chebyshev points of every dimension of a box into points (D, width)."""
    for d in range(lows.shape[0]):
        for i in range(counts[d]):
            points[d, i] = _chebyshev_point(lows[d], highs[d], counts[d], i)


# ----------------------------------------------------------------------------------------------
# proxies (source side) and target grids


PARAM_TOL_SHARE = 0.25
PARAM_POINTS_MAX = 5  # most interpolation points in one parameter dimension; wider boxes are split


@jit
def parameter_difficulty(w_min, w_max, node, d, sensitivity, reach):
    """(q, weight) of parameter dimension d in a node's box: n interpolation points leave a relative
    error ≈ weight × qⁿ of the field (`parameter_error`). The parameter enters only the Oseen part beyond the Stokeslet (the linear part is carried exactly by
    the charges); for the box's sources that part is a fraction min(1, |w|_max R_max/ν) of their
    field (``reach`` = R_max/ν: slow sources are nearly Stokeslets), and it changes across the
    half-width h by a relative q ≈ h (κ + (1 − ŵ_d²)/|w|_min) — κ from the exponent, the second term
    from the curvature of |w| across w (ŵ the direction of the box centre: no curvature along w, so
    slips that differ only in magnitude cost nothing extra). Infinite when the box holds w = 0 (the
    field is not smooth in w there)."""
    w_lo = w_min[d, node]
    w_hi = w_max[d, node]
    if w_hi <= w_lo:
        return 0.0, 0.0
    nearest2 = 0.0  # |w|_min over the box: distance of the box from w = 0
    farthest2 = 0.0  # |w|_max over the box: its corner farthest from w = 0
    centre2 = 0.0
    for dim in range(3):
        v = min(max(0.0, w_min[dim, node]), w_max[dim, node])
        nearest2 += v * v
        farthest2 += max(w_min[dim, node] ** 2, w_max[dim, node] ** 2)
        centre2 += (0.5 * (w_min[dim, node] + w_max[dim, node])) ** 2
    if nearest2 == 0.0:
        return np.inf, 1.0
    across = 1.0 - (0.5 * (w_lo + w_hi)) ** 2 / centre2
    weight = min(1.0, math.sqrt(farthest2) * reach)
    return 0.5 * (w_hi - w_lo) * (sensitivity + across / math.sqrt(nearest2)), weight


@jit
def parameter_error(w_min, w_max, node, d, sensitivity, reach, points):
    """Estimated relative error weight × q^points of interpolating dimension d with `points` points."""
    q, weight = parameter_difficulty(w_min, w_max, node, d, sensitivity, reach)
    if q == 0.0:
        return 0.0
    return weight * q**points


@jit
def _param_points(w_min, w_max, node, d, sensitivity, reach, tol):
    """Interpolation points in parameter dimension d: the fewest n with weight × qⁿ ≤ tol (1: the
    midpoint), at most PARAM_POINTS_MAX (the tree splits boxes that need more)."""
    q, weight = parameter_difficulty(w_min, w_max, node, d, sensitivity, reach)
    if q == 0.0 or weight * q <= tol:
        return 1
    if q >= 1.0:
        return PARAM_POINTS_MAX
    return min(PARAM_POINTS_MAX, int(math.ceil(math.log(tol / weight) / math.log(q))))


@jit
def proxy_layout(lo, hi, box_min, box_max, w_min, w_max, degree, use_param, sensitivity, reach, tol):
    """Proxy count (position × parameter grid) of every node and offsets (M + 1,); a node gets
    proxies only if it has more sources than proxies (otherwise it is always summed directly)."""
    m = lo.shape[0]
    count = np.zeros(m, np.int64)
    offset = np.zeros(m + 1, np.int64)
    for node in range(m):
        size = 1
        smooth = True
        for d in range(3):
            size *= _points_in_dim(box_min[d, node], box_max[d, node], degree)
            if use_param:
                size *= _param_points(w_min, w_max, node, d, sensitivity, reach, tol)
                # a box too wide in a parameter for PARAM_POINTS_MAX points gets no proxies (its children do)
                smooth = smooth and parameter_error(w_min, w_max, node, d, sensitivity, reach, PARAM_POINTS_MAX) <= tol
        if size < hi[node] - lo[node] and smooth:
            count[node] = size
        offset[node + 1] = offset[node] + count[node]
    return count, offset


@jit
def charge_levels(used, count, left, right, depth):
    """Nodes whose proxy charges an evaluation needs, deepest level first: a node with proxies that is
    used or lies below a used node (its charges feed its parent's, `proxy_charges`). Returns
    (order (K,), level_start (levels + 1,)): level i is order[level_start[i]:level_start[i + 1]]."""
    m = count.shape[0]
    below_used = np.zeros(m, np.bool_)
    for node in range(m):  # children are numbered after their parent
        if used[node] or below_used[node]:
            if left[node] >= 0:
                below_used[left[node]] = True
                below_used[right[node]] = True
    needed = 0
    deepest = 0
    for node in range(m):
        if count[node] > 0 and (used[node] or below_used[node]):
            needed += 1
            deepest = max(deepest, depth[node])
    per_level = np.zeros(deepest + 2, np.int64)
    for node in range(m):
        if count[node] > 0 and (used[node] or below_used[node]):
            per_level[deepest - depth[node] + 1] += 1
    level_start = np.cumsum(per_level)
    fill = level_start[:-1].copy()
    order = np.empty(needed, np.int64)
    for node in range(m):
        if count[node] > 0 and (used[node] or below_used[node]):
            level = deepest - depth[node]
            order[fill[level]] = node
            fill[level] += 1
    return order, level_start


@jit
def _node_grid(node, box_min, box_max, w_min, w_max, degree, use_param, sensitivity, reach, tol, counts, lows, highs,
               points):
    """A node's interpolation grid: per dimension (3 position, 3 parameter) the box bounds lows,
    highs (6,), the point counts (6,) and the Chebyshev points (6, width)."""
    for d in range(3):
        lows[d] = box_min[d, node]
        highs[d] = box_max[d, node]
        counts[d] = _points_in_dim(lows[d], highs[d], degree)
        lows[3 + d] = w_min[d, node]
        highs[3 + d] = w_max[d, node]
        counts[3 + d] = _param_points(w_min, w_max, node, d, sensitivity, reach, tol) if use_param else 1
    _box_points(lows, highs, counts, points)


@jit(inline="always")
def _add_charges(weights, counts, nw, param_weight, base, strength, c0, c1, c2, d0, d1, d2, proxy_strength,
                 proxy_charge, proxy_doublet):
    """Add one source's (or child proxy's) strength, charge (c0, c1, c2) and doublet (d0, d1, d2) to a
    node's proxies with the tensor weights (position weights (3, width) in weights[0:3], parameter
    weights already multiplied out into param_weight (nw,))."""
    for kw in range(nw):
        param_weight[kw] = (weights[3, kw // (counts[4] * counts[5])] * weights[4, (kw // counts[5]) % counts[4]]
                            * weights[5, kw % counts[5]])
    for i0 in range(counts[0]):
        l0 = weights[0, i0]
        for i1 in range(counts[1]):
            l01 = l0 * weights[1, i1]
            for i2 in range(counts[2]):
                lpos = l01 * weights[2, i2]
                first = base + ((i0 * counts[1] + i1) * counts[2] + i2) * nw
                for kw in range(nw):
                    f = first + kw
                    lw = lpos * param_weight[kw]
                    proxy_strength[f] += lw * strength
                    proxy_charge[0, f] += lw * c0
                    proxy_charge[1, f] += lw * c1
                    proxy_charge[2, f] += lw * c2
                    proxy_doublet[0, f] += lw * d0
                    proxy_doublet[1, f] += lw * d1
                    proxy_doublet[2, f] += lw * d2


@jit
def _charges_from_sources(a, b, pos, param, radius, slip, perm, points, counts, nw, base, weights, param_weight,
                          proxy_strength, proxy_charge, proxy_doublet):
    """Add the sources perm[a:b] to a node's proxies (P2M)."""
    for t in range(a, b):
        j = perm[t]
        for d in range(3):
            _weights_at(pos[d, j], points[d], counts[d], weights[d])
            _weights_at(param[d, j], points[3 + d], counts[3 + d], weights[3 + d])
        r = radius[j]
        r3 = r * r * r
        _add_charges(weights, counts, nw, param_weight, base, r, r * slip[0, j], r * slip[1, j], r * slip[2, j],
                     r3 * slip[0, j], r3 * slip[1, j], r3 * slip[2, j], proxy_strength, proxy_charge, proxy_doublet)


@jit(parallel=True)
def proxy_charges(pos, param, radius, slip, use_param, kernel, nu, perm, lo, hi, left, right, depth, box_min,
                  box_max, w_min, w_max, degree, sensitivity, reach, tol, count, offset, used, proxy_pos, proxy_dir,
                  proxy_scalar, proxy_strength, proxy_charge, proxy_doublet):
    """Proxy points and charges of every node that has proxies and is marked ``used`` (M,) (the
    traversal knows which proxy sets it evaluates), by an upward pass: a node's charges are its
    children's proxies' charges carried to its grid (M2M), Q_k = Σ_l L_k(ŷ_l, ŵ_l) Q_l, and the
    sources of children without proxies (P2M), Q_k = Σ_j L_k(y_j, w_j) a_j.

    M2M is exact, not a further approximation: L_k is a polynomial of degree n − 1 in each dimension
    of the node's grid, and a child's grid reproduces it wherever the child has at least as many
    points in that dimension, or is flat in it (every child source at its one point). A child whose
    parameter grid is coarser than its parent's passes its sources instead. So the charges equal the
    sums over the sources up to rounding, at a cost of each source once plus each proxy once per
    level (instead of each source once per used ancestor).

    Levels run deepest first (`charge_levels`), the nodes of a level in parallel; every node sums its
    children and sources in a fixed order, so the charges are deterministic.

    Grid index k = ((((i0 n1 + i1) n2 + i2) n3 + j0) n4 + j1) n5 + j2 over position (i) and
    parameter (j) points. Outputs (3, F) unless noted: proxy_pos; proxy_dir = the parameter w (slip
    Oseen) or its unit vector ŵ (particle Oseen); proxy_scalar (F,) = |w| (slip) or k = |w|/2ν
    (particle); proxy_strength (F,) = Σ L a (slip Oseen: the strength of the Oseen part beyond the
    Stokeslet); proxy_charge = Σ L a s (the Stokeslet, or the particle Oseen tensor's force);
    proxy_doublet = Σ L a³ s. The parameter-free parts are carried on the full grid so that one pass
    over the proxies evaluates everything.
    """
    width = max(degree + 1, PARAM_POINTS_MAX)
    order, level_start = charge_levels(used, count, left, right, depth)
    for level in range(level_start.shape[0] - 1):
        for index in prange(level_start[level], level_start[level + 1]):
            node = order[index]
            counts = np.empty(6, np.int64)
            lows = np.empty(6)
            highs = np.empty(6)
            points = np.empty((6, width))
            _node_grid(node, box_min, box_max, w_min, w_max, degree, use_param, sensitivity, reach, tol, counts, lows,
                       highs, points)
            nw = counts[3] * counts[4] * counts[5]
            base = offset[node]
            for i0 in range(counts[0]):
                for i1 in range(counts[1]):
                    for i2 in range(counts[2]):
                        for kw in range(nw):
                            f = base + ((i0 * counts[1] + i1) * counts[2] + i2) * nw + kw
                            proxy_pos[0, f] = points[0, i0]
                            proxy_pos[1, f] = points[1, i1]
                            proxy_pos[2, f] = points[2, i2]
                            w0 = points[3, kw // (counts[4] * counts[5])]
                            w1 = points[4, (kw // counts[5]) % counts[4]]
                            w2 = points[5, kw % counts[5]]
                            speed = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
                            if kernel == OSEEN_PARTICLE:
                                scale = 1.0 / speed if speed > 0.0 else 0.0
                                proxy_dir[0, f] = w0 * scale
                                proxy_dir[1, f] = w1 * scale
                                proxy_dir[2, f] = w2 * scale
                                proxy_scalar[f] = speed * 0.5 / nu
                            else:
                                proxy_dir[0, f] = w0
                                proxy_dir[1, f] = w1
                                proxy_dir[2, f] = w2
                                proxy_scalar[f] = speed
                            proxy_strength[f] = 0.0
                            for d in range(3):
                                proxy_charge[d, f] = 0.0
                                proxy_doublet[d, f] = 0.0
            weights = np.empty((6, width))
            param_weight = np.empty(nw)
            if left[node] < 0:
                _charges_from_sources(lo[node], hi[node], pos, param, radius, slip, perm, points, counts, nw, base,
                                      weights, param_weight, proxy_strength, proxy_charge, proxy_doublet)
                continue
            child_counts = np.empty(6, np.int64)
            child_lows = np.empty(6)
            child_highs = np.empty(6)
            child_points = np.empty((6, width))
            table = np.empty((6, width, width))  # table[d, l] = this node's weights at the child's point l
            for side in range(2):
                child = left[node] if side == 0 else right[node]
                exact = count[child] > 0
                if exact:
                    _node_grid(child, box_min, box_max, w_min, w_max, degree, use_param, sensitivity, reach, tol,
                               child_counts, child_lows, child_highs, child_points)
                    for d in range(6):
                        if child_highs[d] > child_lows[d] and child_counts[d] < counts[d]:
                            exact = False
                if not exact:
                    _charges_from_sources(lo[child], hi[child], pos, param, radius, slip, perm, points, counts, nw,
                                          base, weights, param_weight, proxy_strength, proxy_charge, proxy_doublet)
                    continue
                for d in range(6):
                    for l in range(child_counts[d]):
                        _weights_at(child_points[d, l], points[d], counts[d], table[d, l])
                child_nw = child_counts[3] * child_counts[4] * child_counts[5]
                child_base = offset[child]
                for l0 in range(child_counts[0]):
                    for l1 in range(child_counts[1]):
                        for l2 in range(child_counts[2]):
                            for kw in range(child_nw):
                                g = child_base + ((l0 * child_counts[1] + l1) * child_counts[2] + l2) * child_nw + kw
                                grid = (l0, l1, l2, kw // (child_counts[4] * child_counts[5]),
                                        (kw // child_counts[5]) % child_counts[4], kw % child_counts[5])
                                for d in range(6):
                                    for i in range(counts[d]):
                                        weights[d, i] = table[d, grid[d], i]
                                _add_charges(weights, counts, nw, param_weight, base, proxy_strength[g],
                                             proxy_charge[0, g], proxy_charge[1, g], proxy_charge[2, g],
                                             proxy_doublet[0, g], proxy_doublet[1, g], proxy_doublet[2, g],
                                             proxy_strength, proxy_charge, proxy_doublet)


@jit
def target_grid_layout(lo, hi, box_min, box_max, degree):
    """Target interpolation grid of every node (Chebyshev in its position box, 1 point in a flat
    dimension); only nodes with more targets than grid points get one. Returns (count, offset (M + 1,))."""
    m = lo.shape[0]
    count = np.zeros(m, np.int64)
    offset = np.zeros(m + 1, np.int64)
    for node in range(m):
        size = 1
        for d in range(3):
            size *= _points_in_dim(box_min[d, node], box_max[d, node], degree)
        if size < hi[node] - lo[node]:
            count[node] = size
        offset[node + 1] = offset[node] + count[node]
    return count, offset


# ----------------------------------------------------------------------------------------------
# far-field kernels (no close-pair guard: a far cluster is farther than any of its sources' radii)


@jit(inline="always")
def _far_velocity(rx, ry, rz, f, kernel, proxy_dir, proxy_scalar, proxy_strength, proxy_charge, proxy_doublet, nu,
                  inv_two_nu, exp_range):
    """Velocity at offset r from proxy f (3 floats): `_far_velocity_of` with proxy f's values."""
    return _far_velocity_of(rx, ry, rz, proxy_doublet[0, f], proxy_doublet[1, f], proxy_doublet[2, f],
                            proxy_charge[0, f], proxy_charge[1, f], proxy_charge[2, f], proxy_strength[f],
                            proxy_dir[0, f], proxy_dir[1, f], proxy_dir[2, f], proxy_scalar[f], kernel, nu, inv_two_nu,
                            exp_range)


@jit(inline="always")
def _far_velocity_of(rx, ry, rz, dx, dy, dz, qx, qy, qz, q, wx, wy, wz, scalar, kernel, nu, inv_two_nu, exp_range):
    """Velocity at offset r from a proxy with doublet d, charge Q, strength q, parameter w and scalar
    (|w| or k) (3 floats). ``kernel`` and ``exp_range`` (the slip
    Oseenlet's exponent range, `kernels.oseen.exp_neg_and_one_minus_in`) must be literals at the call
    site (each specialisation vectorises; a run-time switch inside the loop measured 3x slower).

    slip Oseen: the Stokeslet (3/4)(Q + r̂ r̂·Q)/r of Q = Σ L a s plus q = Σ L a times the Oseenlet's
    part beyond the Stokeslet at the proxy slip w (S = |w|, E = exp(−(S r + r·w)/2ν)):
        [(3/2)ν(1 − E)/r² − (3/4)(S E + r̂·w)/r] r̂ − (3/4)((1 − E)/r) w
    (only this O(S r/ν) part depends on the parameter, so its interpolation error is that small);
    particle Oseen: the Oseen tensor of `kernels.oseen_convected` per unit radius on q = Σ L a s;
    Stokes: (3/4)(q + r̂ r̂·q)/r; all plus the doublet (d − 3 r̂ r̂·d)/(4r³), d = Σ L a³ s.
    """
    r2 = max(rx * rx + ry * ry + rz * rz, TINY_SQUARED_DISTANCE)
    inv_r = 1.0 / math.sqrt(r2)
    r = r2 * inv_r
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    inv_r3 = inv_r * inv_r * inv_r
    rd = 3.0 * (hx * dx + hy * dy + hz * dz)
    ux = 0.25 * inv_r3 * (dx - rd * hx)
    uy = 0.25 * inv_r3 * (dy - rd * hy)
    uz = 0.25 * inv_r3 * (dz - rd * hz)
    rq = hx * qx + hy * qy + hz * qz
    if kernel == OSEEN_SLIP:  # Stokeslet of Σ L a s + q × (Oseenlet − Stokeslet)(w)
        speed = scalar
        rw = rx * wx + ry * wy + rz * wz
        e, one_minus_e = exp_neg_and_one_minus_in((speed * r + rw) * inv_two_nu, exp_range)
        radial = q * inv_r * (1.5 * nu * one_minus_e * inv_r - 0.75 * (speed * e + rw * inv_r)) + 0.75 * inv_r * rq
        iso = 0.75 * inv_r
        wq = q * one_minus_e
        return (ux + radial * hx + iso * (qx - wq * wx), uy + radial * hy + iso * (qy - wq * wy),
                uz + radial * hz + iso * (qz - wq * wz))
    if kernel == OSEEN_PARTICLE:
        k = scalar
        x = k * (r + rx * wx + ry * wy + rz * wz)
        e, one_minus_e = exp_neg_and_one_minus_in(x, exp_range)
        m = _m_of_in(x, e, one_minus_e, exp_range)
        h = e - x * m
        px = hx + wx
        py = hy + wy
        pz = hz + wz
        wake = -0.75 * k * m * (px * qx + py * qy + pz * qz)
        iso = inv_r * (1.5 * e - 0.75 * h)
        radial = 0.75 * inv_r * h * rq
        return (ux + iso * qx + radial * hx + wake * px, uy + iso * qy + radial * hy + wake * py,
                uz + iso * qz + radial * hz + wake * pz)
    return ux + 0.75 * inv_r * (qx + rq * hx), uy + 0.75 * inv_r * (qy + rq * hy), uz + 0.75 * inv_r * (qz + rq * hz)


@jit(inline="always")
def _far_vorticity(rx, ry, rz, f, kernel, proxy_dir, proxy_scalar, proxy_strength, proxy_charge, nu, inv_two_nu):
    """Vorticity at offset r from proxy f (the doublet is irrotational): Stokes (3/2r²) Q × r̂;
    slip: that plus q (3/4r²)[(2 + S r/ν) E − 2] (w × r̂); particle: (3/2)(E/r²) Q × [r̂(1 + kr) + kr ŵ]."""
    r2 = max(rx * rx + ry * ry + rz * rz, TINY_SQUARED_DISTANCE)
    inv_r = 1.0 / math.sqrt(r2)
    r = r2 * inv_r
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    if kernel == OSEEN_SLIP:
        wx = proxy_dir[0, f]
        wy = proxy_dir[1, f]
        wz = proxy_dir[2, f]
        speed = proxy_scalar[f]
        e, one_minus_e = exp_neg_and_one_minus((speed * r + rx * wx + ry * wy + rz * wz) * inv_two_nu)
        coef = proxy_strength[f] * 0.75 * inv_r * inv_r * (2.0 * speed * r * inv_two_nu * e - 2.0 * one_minus_e)
        stokes = 1.5 * inv_r * inv_r
        qx = proxy_charge[0, f]
        qy = proxy_charge[1, f]
        qz = proxy_charge[2, f]
        return (coef * (wy * hz - wz * hy) + stokes * (qy * hz - qz * hy),
                coef * (wz * hx - wx * hz) + stokes * (qz * hx - qx * hz),
                coef * (wx * hy - wy * hx) + stokes * (qx * hy - qy * hx))
    qx = proxy_charge[0, f]
    qy = proxy_charge[1, f]
    qz = proxy_charge[2, f]
    if kernel == OSEEN_PARTICLE:
        wx = proxy_dir[0, f]
        wy = proxy_dir[1, f]
        wz = proxy_dir[2, f]
        kr = proxy_scalar[f] * r
        e, _ = exp_neg_and_one_minus(kr * (1.0 + hx * wx + hy * wy + hz * wz))
        coef = 1.5 * inv_r * inv_r * e
        bx = hx * (1.0 + kr) + kr * wx
        by = hy * (1.0 + kr) + kr * wy
        bz = hz * (1.0 + kr) + kr * wz
        return coef * (qy * bz - qz * by), coef * (qz * bx - qx * bz), coef * (qx * by - qy * bx)
    coef = 1.5 * inv_r * inv_r
    return coef * (qy * hz - qz * hy), coef * (qz * hx - qx * hz), coef * (qx * hy - qy * hx)


@jit(inline="always")
def _exact(rx, ry, rz, t, kernel, vorticity, radius, inv_radius, slip, direction, speed, k, nu, inv_two_nu,
           exp_range=EXP_FULL):
    """The exact pair field (with its close-pair guard) of source t at offset r (3 floats), from
    `kernels.oseen` / `kernels.oseen_convected` — the same functions the direct sum uses."""
    if kernel == OSEEN_PARTICLE:
        if vorticity:
            return _pair_vorticity_convected(rx, ry, rz, radius[t], inv_radius[t], slip[0, t], slip[1, t], slip[2, t],
                                             direction[0, t], direction[1, t], direction[2, t], k[t])
        return _pair_velocity_convected(rx, ry, rz, radius[t], inv_radius[t], slip[0, t], slip[1, t], slip[2, t],
                                        direction[0, t], direction[1, t], direction[2, t], k[t], exp_range)
    if vorticity:
        return _pair_vorticity(rx, ry, rz, radius[t], inv_radius[t], slip[0, t], slip[1, t], slip[2, t], speed[t], nu,
                               inv_two_nu, kernel == OSEEN_SLIP)
    return _pair_velocity(rx, ry, rz, radius[t], inv_radius[t], slip[0, t], slip[1, t], slip[2, t], speed[t], nu,
                          inv_two_nu, kernel == OSEEN_SLIP, exp_range)


@jit(inline="always")
def _exact_velocity_of(rx, ry, rz, a, inv_a, s0, s1, s2, e0, e1, e2, sp, kk, kernel, nu, inv_two_nu, exp_range):
    """`_exact` velocity from a source's values (radius, 1/radius, slip s, direction e, |s|, k)."""
    if kernel == OSEEN_PARTICLE:
        return _pair_velocity_convected(rx, ry, rz, a, inv_a, s0, s1, s2, e0, e1, e2, kk, exp_range)
    return _pair_velocity(rx, ry, rz, a, inv_a, s0, s1, s2, sp, nu, inv_two_nu, kernel == OSEEN_SLIP, exp_range)


# ----------------------------------------------------------------------------------------------
# inner loops: two targets per pass (each source or proxy loaded once for both), kernel literal


@jit(inline="always")
def _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, kernel, proxy_pos, proxy_dir, proxy_scalar, proxy_strength, proxy_charge,
               proxy_doublet, nu, inv_two_nu, exp_range):
    # One-dimensional views indexed from 0, not range(f0, f1) on the whole arrays: LLVM cannot prove
    # f0 ≥ 0, keeps Numba's wraparound of negative indices and then left this loop scalar (measured:
    # no vector instruction in it) — the same cause as the gathers of `_direct_loop2`.
    y0 = proxy_pos[0, f0:f1]
    y1 = proxy_pos[1, f0:f1]
    y2 = proxy_pos[2, f0:f1]
    d0 = proxy_doublet[0, f0:f1]
    d1 = proxy_doublet[1, f0:f1]
    d2 = proxy_doublet[2, f0:f1]
    c0 = proxy_charge[0, f0:f1]
    c1 = proxy_charge[1, f0:f1]
    c2 = proxy_charge[2, f0:f1]
    strength = proxy_strength[f0:f1]
    w0s = proxy_dir[0, f0:f1]
    w1s = proxy_dir[1, f0:f1]
    w2s = proxy_dir[2, f0:f1]
    scalar = proxy_scalar[f0:f1]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    for f in range(f1 - f0):
        yx = y0[f]
        yy = y1[f]
        yz = y2[f]
        dx = d0[f]
        dy = d1[f]
        dz = d2[f]
        qx = c0[f]
        qy = c1[f]
        qz = c2[f]
        q = strength[f]
        wx = w0s[f]
        wy = w1s[f]
        wz = w2s[f]
        sc = scalar[f]
        w0, w1, w2 = _far_velocity_of(p1x - yx, p1y - yy, p1z - yz, dx, dy, dz, qx, qy, qz, q, wx, wy, wz, sc, kernel,
                                      nu, inv_two_nu, exp_range)
        v0, v1, v2 = _far_velocity_of(p2x - yx, p2y - yy, p2z - yz, dx, dy, dz, qx, qy, qz, q, wx, wy, wz, sc, kernel,
                                      nu, inv_two_nu, exp_range)
        a0 += w0
        a1 += w1
        a2 += w2
        b0 += v0
        b1 += v1
        b2 += v2
    return a0, a1, a2, b0, b1, b2


# Float32 pair terms (`Treecode.single`): the near- and far-field loops on float32 copies of the
# tree-ordered sources (SRC32 rows) and proxies (PROXY32 rows), positions as float32 pairs hi + lo so
# that offsets keep float32 relative accuracy (kernels/oseen_mixed.py); each range summed in float32
# (≤ a few hundred terms), the totals in float64. 16 lanes per 512-bit vector instead of 8.
SRC32_ROWS = 12  # hi (3), lo (3), radius, 1/radius, slip (3), |slip|
LANES = 16  # float32 lanes of a 512-bit vector: the float32 loops run in blocks of LANES
PROXY32_ROWS = 17  # hi (3), lo (3), doublet (3), charge (3), strength, parameter w (3), scalar
_F32_ZERO = F32(0.0)
_F32_ONE = F32(1.0)
_F32_QUARTER = F32(0.25)
_F32_THREE_QUARTERS = F32(0.75)
_F32_THREE_HALVES = F32(1.5)
_F32_THREE = F32(3.0)
_F32_TINY = F32(1e-30)


@jit(inline="always")
def _split_point(px, py, pz):
    """A target point (float64) as float32 hi (3) and lo (3), hi + lo = p (as the sources' SRC32 rows)."""
    hx = F32(px)
    hy = F32(py)
    hz = F32(pz)
    return hx, hy, hz, F32(px - np.float64(hx)), F32(py - np.float64(hy)), F32(pz - np.float64(hz))


@jit(inline="always")
def _far_velocity_of32(rx, ry, rz, dx, dy, dz, qx, qy, qz, q, wx, wy, wz, scalar, kernel, nu, inv_two_nu, exp_range):
    """`_far_velocity_of` in float32 (slip Oseen and Stokes; every argument float32)."""
    r2 = max(rx * rx + ry * ry + rz * rz, _F32_TINY)
    inv_r = _F32_ONE / math.sqrt(r2)
    r = r2 * inv_r
    hx = rx * inv_r
    hy = ry * inv_r
    hz = rz * inv_r
    inv_r3 = inv_r * inv_r * inv_r
    rd = _F32_THREE * (hx * dx + hy * dy + hz * dz)
    ux = _F32_QUARTER * inv_r3 * (dx - rd * hx)
    uy = _F32_QUARTER * inv_r3 * (dy - rd * hy)
    uz = _F32_QUARTER * inv_r3 * (dz - rd * hz)
    rq = hx * qx + hy * qy + hz * qz
    iso = _F32_THREE_QUARTERS * inv_r
    if kernel == OSEEN_SLIP:
        rw = rx * wx + ry * wy + rz * wz
        e, one_minus_e = _exp_neg_and_one_minus32((scalar * r + rw) * inv_two_nu, exp_range)
        radial = (q * inv_r * (_F32_THREE_HALVES * nu * one_minus_e * inv_r - _F32_THREE_QUARTERS * (scalar * e + rw * inv_r))
                  + iso * rq)
        wq = q * one_minus_e
        return (ux + radial * hx + iso * (qx - wq * wx), uy + radial * hy + iso * (qy - wq * wy),
                uz + radial * hz + iso * (qz - wq * wz))
    return ux + iso * (qx + rq * hx), uy + iso * (qy + rq * hy), uz + iso * (qz + rq * hz)


@jit(inline="always")
def _far_loop2_32(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, kernel, proxy32, nu, inv_two_nu, exp_range):
    """`_far_loop2` on the float32 proxies (PROXY32 rows) (6 floats)."""
    h1x, h1y, h1z, l1x, l1y, l1z = _split_point(p1x, p1y, p1z)
    h2x, h2y, h2z, l2x, l2y, l2z = _split_point(p2x, p2y, p2z)
    y0 = proxy32[0, f0:f1]
    y1 = proxy32[1, f0:f1]
    y2 = proxy32[2, f0:f1]
    z0 = proxy32[3, f0:f1]
    z1 = proxy32[4, f0:f1]
    z2 = proxy32[5, f0:f1]
    d0 = proxy32[6, f0:f1]
    d1 = proxy32[7, f0:f1]
    d2 = proxy32[8, f0:f1]
    c0 = proxy32[9, f0:f1]
    c1 = proxy32[10, f0:f1]
    c2 = proxy32[11, f0:f1]
    strength = proxy32[12, f0:f1]
    w0s = proxy32[13, f0:f1]
    w1s = proxy32[14, f0:f1]
    w2s = proxy32[15, f0:f1]
    scalar = proxy32[16, f0:f1]
    nu32 = F32(nu)
    itn = F32(inv_two_nu)
    a0 = a1 = a2 = b0 = b1 = b2 = _F32_ZERO
    for f in range(f1 - f0):
        yx = y0[f]
        yy = y1[f]
        yz = y2[f]
        zx = z0[f]
        zy = z1[f]
        zz = z2[f]
        dx = d0[f]
        dy = d1[f]
        dz = d2[f]
        qx = c0[f]
        qy = c1[f]
        qz = c2[f]
        q = strength[f]
        wx = w0s[f]
        wy = w1s[f]
        wz = w2s[f]
        sc = scalar[f]
        w0, w1, w2 = _far_velocity_of32((h1x - yx) + (l1x - zx), (h1y - yy) + (l1y - zy), (h1z - yz) + (l1z - zz),
                                        dx, dy, dz, qx, qy, qz, q, wx, wy, wz, sc, kernel, nu32, itn, exp_range)
        v0, v1, v2 = _far_velocity_of32((h2x - yx) + (l2x - zx), (h2y - yy) + (l2y - zy), (h2z - yz) + (l2z - zz),
                                        dx, dy, dz, qx, qy, qz, q, wx, wy, wz, sc, kernel, nu32, itn, exp_range)
        a0 += w0
        a1 += w1
        a2 += w2
        b0 += v0
        b1 += v1
        b2 += v2
    return np.float64(a0), np.float64(a1), np.float64(a2), np.float64(b0), np.float64(b1), np.float64(b2)


@jit  # not inlined: each (kernel, exponent range) loop is compiled once here, not once per call site
def _far_sum2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, kernel, proxy_pos, proxy_dir, proxy_scalar, proxy_strength, proxy_charge,
              proxy_doublet, nu, inv_two_nu, exp_range, single, proxy32):
    """Velocity of the proxies f ∈ [f0, f1) at two points (6 floats); exp_range: the slip Oseenlet's;
    single: float32 terms from proxy32 (PROXY32 rows; slip Oseen and Stokes)."""
    if single and kernel == OSEEN_SLIP:
        if exp_range == EXP_SHORT:
            return _far_loop2_32(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_SLIP, proxy32, nu, inv_two_nu, EXP_SHORT)
        if exp_range == EXP_MEDIUM:
            return _far_loop2_32(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_SLIP, proxy32, nu, inv_two_nu, EXP_MEDIUM)
        return _far_loop2_32(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_SLIP, proxy32, nu, inv_two_nu, EXP_FULL)
    if single and kernel == STOKES:
        return _far_loop2_32(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, STOKES, proxy32, nu, inv_two_nu, EXP_FULL)
    if kernel == OSEEN_SLIP:
        if exp_range == EXP_SHORT:
            return _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_SLIP, proxy_pos, proxy_dir, proxy_scalar,
                              proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu, EXP_SHORT)
        if exp_range == EXP_MEDIUM:
            return _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_SLIP, proxy_pos, proxy_dir, proxy_scalar,
                              proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu, EXP_MEDIUM)
        return _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_SLIP, proxy_pos, proxy_dir, proxy_scalar,
                          proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu, EXP_FULL)
    if kernel == OSEEN_PARTICLE:
        if exp_range == EXP_SHORT:
            return _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_PARTICLE, proxy_pos, proxy_dir, proxy_scalar,
                              proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu, EXP_SHORT)
        if exp_range == EXP_MEDIUM:
            return _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_PARTICLE, proxy_pos, proxy_dir, proxy_scalar,
                              proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu, EXP_MEDIUM)
        return _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, OSEEN_PARTICLE, proxy_pos, proxy_dir, proxy_scalar,
                          proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu, EXP_FULL)
    return _far_loop2(p1x, p1y, p1z, p2x, p2y, p2z, f0, f1, STOKES, proxy_pos, proxy_dir, proxy_scalar, proxy_strength, proxy_charge,
                      proxy_doublet, nu, inv_two_nu, EXP_FULL)


@jit(inline="always")
def _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, kernel, pos, radius, inv_radius, slip, direction,
                  speed, k, nu, inv_two_nu, exp_range):
    # One-dimensional views of the range indexed from 0: with range(a, b) on the whole arrays LLVM
    # cannot prove the index non-negative (Numba wraps negative indices) and gathered every load
    # (vgatherqpd); the mixed-precision kernel measured 1.9x slower that way.
    x0 = pos[0, a:b]
    x1 = pos[1, a:b]
    x2 = pos[2, a:b]
    rad = radius[a:b]
    inv_rad = inv_radius[a:b]
    sl0 = slip[0, a:b]
    sl1 = slip[1, a:b]
    sl2 = slip[2, a:b]
    di0 = direction[0, a:b]
    di1 = direction[1, a:b]
    di2 = direction[2, a:b]
    spd = speed[a:b]
    kk = k[a:b]
    own1 = self1 - a
    own2 = self2 - a
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    b0 = 0.0
    b1 = 0.0
    b2 = 0.0
    for t in range(b - a):
        yx = x0[t]
        yy = x1[t]
        yz = x2[t]
        aj = rad[t]
        ia = inv_rad[t]
        s0 = sl0[t]
        s1 = sl1[t]
        s2 = sl2[t]
        e0 = di0[t]
        e1 = di1[t]
        e2 = di2[t]
        sp = spd[t]
        kt = kk[t]
        w0, w1, w2 = _exact_velocity_of(p1x - yx, p1y - yy, p1z - yz, aj, ia, s0, s1, s2, e0, e1, e2, sp, kt, kernel,
                                        nu, inv_two_nu, exp_range)
        v0, v1, v2 = _exact_velocity_of(p2x - yx, p2y - yy, p2z - yz, aj, ia, s0, s1, s2, e0, e1, e2, sp, kt, kernel,
                                        nu, inv_two_nu, exp_range)
        m1 = 0.0 if t == own1 else 1.0  # masked, not branched: the loop stays vectorisable
        m2 = 0.0 if t == own2 else 1.0
        a0 += m1 * w0
        a1 += m1 * w1
        a2 += m1 * w2
        b0 += m2 * v0
        b1 += m2 * v1
        b2 += m2 * v2
    return a0, a1, a2, b0, b1, b2


@jit(inline="always")
def _direct_loop2_32(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, kernel, src32, nu, inv_two_nu, exp_range):
    """`_direct_loop2` on the float32 sources (SRC32 rows; `kernels.oseen_mixed._pair_fields32`).

    The sources run in blocks of LANES (an inner loop of constant trip count: one full vector, no
    scalar remainder, which in a range of ~50 sources cost as much as its vector part); the last
    block reads past b into the next sources or the LANES padding columns of src32 (finite values)
    and masks them out like the target's own source."""
    h1x, h1y, h1z, l1x, l1y, l1z = _split_point(p1x, p1y, p1z)
    h2x, h2y, h2z, l2x, l2y, l2z = _split_point(p2x, p2y, p2z)
    count = b - a
    blocks = (count + LANES - 1) // LANES
    end = a + blocks * LANES
    x0 = src32[0, a:end]
    x1 = src32[1, a:end]
    x2 = src32[2, a:end]
    y0 = src32[3, a:end]
    y1 = src32[4, a:end]
    y2 = src32[5, a:end]
    rad = src32[6, a:end]
    inv_rad = src32[7, a:end]
    sl0 = src32[8, a:end]
    sl1 = src32[9, a:end]
    sl2 = src32[10, a:end]
    spd = src32[11, a:end]
    own1 = self1 - a
    own2 = self2 - a
    nu32 = F32(nu)
    itn = F32(inv_two_nu)
    oseen = kernel == OSEEN_SLIP
    a0 = a1 = a2 = b0 = b1 = b2 = _F32_ZERO
    for block in range(blocks):
        for lane in range(LANES):
            t = block * LANES + lane
            xx = x0[t]
            xy = x1[t]
            xz = x2[t]
            yx = y0[t]
            yy = y1[t]
            yz = y2[t]
            aj = rad[t]
            ia = inv_rad[t]
            s0 = sl0[t]
            s1 = sl1[t]
            s2 = sl2[t]
            sp = spd[t]
            w0, w1, w2, _, _, _ = _pair_fields32((h1x - xx) + (l1x - yx), (h1y - xy) + (l1y - yy),
                                                 (h1z - xz) + (l1z - yz), aj, ia, s0, s1, s2, sp, nu32, itn, oseen,
                                                 exp_range, False)
            v0, v1, v2, _, _, _ = _pair_fields32((h2x - xx) + (l2x - yx), (h2y - xy) + (l2y - yy),
                                                 (h2z - xz) + (l2z - yz), aj, ia, s0, s1, s2, sp, nu32, itn, oseen,
                                                 exp_range, False)
            m1 = _F32_ZERO if (t == own1 or t >= count) else _F32_ONE
            m2 = _F32_ZERO if (t == own2 or t >= count) else _F32_ONE
            a0 += m1 * w0
            a1 += m1 * w1
            a2 += m1 * w2
            b0 += m2 * v0
            b1 += m2 * v1
            b2 += m2 * v2
    return np.float64(a0), np.float64(a1), np.float64(a2), np.float64(b0), np.float64(b1), np.float64(b2)


@jit  # not inlined (see `_far_sum2`)
def _direct_sum2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, kernel, pos, radius, inv_radius, slip, direction,
                 speed, k, nu, inv_two_nu, exp_range, single, src32):
    """Exact velocity of the sources t ∈ [a, b) (tree order) at two points, skipping t == self (6
    floats); single: float32 terms from src32 (SRC32 rows; slip Oseen and Stokes)."""
    if single and kernel == OSEEN_SLIP:
        if exp_range == EXP_SHORT:
            return _direct_loop2_32(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_SLIP, src32, nu,
                                    inv_two_nu, EXP_SHORT)
        if exp_range == EXP_MEDIUM:
            return _direct_loop2_32(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_SLIP, src32, nu,
                                    inv_two_nu, EXP_MEDIUM)
        return _direct_loop2_32(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_SLIP, src32, nu, inv_two_nu,
                                EXP_FULL)
    if single and kernel == STOKES:
        return _direct_loop2_32(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, STOKES, src32, nu, inv_two_nu,
                                EXP_FULL)
    if kernel == OSEEN_SLIP:
        if exp_range == EXP_SHORT:
            return _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_SLIP, pos, radius,
                                 inv_radius, slip, direction, speed, k, nu, inv_two_nu, EXP_SHORT)
        if exp_range == EXP_MEDIUM:
            return _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_SLIP, pos, radius,
                                 inv_radius, slip, direction, speed, k, nu, inv_two_nu, EXP_MEDIUM)
        return _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_SLIP, pos, radius, inv_radius,
                             slip, direction, speed, k, nu, inv_two_nu, EXP_FULL)
    if kernel == OSEEN_PARTICLE:
        if exp_range == EXP_SHORT:
            return _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_PARTICLE, pos, radius,
                                 inv_radius, slip, direction, speed, k, nu, inv_two_nu, EXP_SHORT)
        if exp_range == EXP_MEDIUM:
            return _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_PARTICLE, pos, radius,
                                 inv_radius, slip, direction, speed, k, nu, inv_two_nu, EXP_MEDIUM)
        return _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, OSEEN_PARTICLE, pos, radius,
                             inv_radius, slip, direction, speed, k, nu, inv_two_nu, EXP_FULL)
    return _direct_loop2(p1x, p1y, p1z, self1, p2x, p2y, p2z, self2, a, b, STOKES, pos, radius, inv_radius, slip,
                         direction, speed, k, nu, inv_two_nu, EXP_FULL)


# ----------------------------------------------------------------------------------------------
# the dual tree traversal (all particles as targets)


@jit
def dual_traversal(lo, hi, left, right, centre, node_radius, biggest, proxy_count, grid_count, theta):
    """Interaction lists of the dual tree traversal (targets = sources = the particles).

    A pair of clusters (T, S) is well separated when r_T + r_S ≤ θ R (R the distance of their
    centres) and R − r_T − r_S exceeds every source radius in S; it then gets the cheapest of PP,
    PC, CP, CC available (cost in kernel evaluations: n_T n_S, n_T P_S, G_T n_S, G_T P_S with P the
    proxy and G the target-grid count). Otherwise the larger non-leaf cluster is split; two leaves
    interact directly. Returns, grouped by target node in traversal order, (start (M + 1,),
    source (E,), kind (E,)).
    """
    m = lo.shape[0]
    targets_list = []
    sources_list = []
    kinds_list = []
    stack_t = [0]
    stack_s = [0]
    while len(stack_t) > 0:
        t = stack_t.pop()
        src = stack_s.pop()
        dx = centre[0, t] - centre[0, src]
        dy = centre[1, t] - centre[1, src]
        dz = centre[2, t] - centre[2, src]
        distance = math.sqrt(dx * dx + dy * dy + dz * dz)
        gap = distance - node_radius[t] - node_radius[src]
        n_t = hi[t] - lo[t]
        n_s = hi[src] - lo[src]
        if node_radius[t] + node_radius[src] <= theta * distance and gap > biggest[src]:
            kind = PP
            cost = n_t * n_s
            if proxy_count[src] > 0 and n_t * proxy_count[src] < cost:
                kind = PC
                cost = n_t * proxy_count[src]
            if grid_count[t] > 0 and grid_count[t] * n_s < cost:
                kind = CP
                cost = grid_count[t] * n_s
            if grid_count[t] > 0 and proxy_count[src] > 0 and grid_count[t] * proxy_count[src] < cost:
                kind = CC
            targets_list.append(t)
            sources_list.append(src)
            kinds_list.append(kind)
            continue
        t_leaf = left[t] < 0
        s_leaf = left[src] < 0
        if t_leaf and s_leaf:
            targets_list.append(t)
            sources_list.append(src)
            kinds_list.append(PP)
            continue
        if s_leaf or (not t_leaf and node_radius[t] >= node_radius[src]):
            stack_t.append(right[t])
            stack_s.append(src)
            stack_t.append(left[t])
            stack_s.append(src)
        else:
            stack_t.append(t)
            stack_s.append(right[src])
            stack_t.append(t)
            stack_s.append(left[src])
    e = len(targets_list)
    start = np.zeros(m + 1, np.int64)
    for i in range(e):
        start[targets_list[i] + 1] += 1
    for node in range(m):
        start[node + 1] += start[node]
    fill = start[:m].copy()
    source = np.empty(e, np.int64)
    kind = np.empty(e, np.int64)
    for i in range(e):  # stable counting sort by target node: traversal order within each node
        t = targets_list[i]
        source[fill[t]] = sources_list[i]
        kind[fill[t]] = kinds_list[i]
        fill[t] += 1
    return _merge_direct_ranges(start, source, kind, lo, hi)


@jit
def _merge_direct_ranges(start, source, kind, lo, hi):
    """Per target node: its direct (PP) interactions as source-index ranges, sorted and with
    touching ranges merged (sibling leaves are contiguous in tree order), so that the direct loops
    run long (measured: 1.3x faster than leaf by leaf); the other interactions follow in list order.
    Returns (start (M + 1,), source, kind, first, last (E',)): [first, last) is the source range of a
    PP entry (and of a CP entry: S's sources), source the node of a PC, CP or CC entry."""
    m = start.shape[0] - 1
    out_start = np.zeros(m + 1, np.int64)
    out_source = np.empty(source.shape[0], np.int64)
    out_kind = np.empty(source.shape[0], np.int64)
    out_first = np.empty(source.shape[0], np.int64)
    out_last = np.empty(source.shape[0], np.int64)
    e = 0
    for node in range(m):
        a = start[node]
        b = start[node + 1]
        firsts = np.empty(b - a, np.int64)
        lasts = np.empty(b - a, np.int64)
        count = 0
        for i in range(a, b):
            if kind[i] == PP:
                firsts[count] = lo[source[i]]
                lasts[count] = hi[source[i]]
                count += 1
        order = np.argsort(firsts[:count], kind="mergesort")
        i = 0
        while i < count:
            first = firsts[order[i]]
            last = lasts[order[i]]
            i += 1
            while i < count and firsts[order[i]] == last:
                last = lasts[order[i]]
                i += 1
            out_source[e] = -1
            out_kind[e] = PP
            out_first[e] = first
            out_last[e] = last
            e += 1
        for i in range(a, b):
            if kind[i] != PP:
                out_source[e] = source[i]
                out_kind[e] = kind[i]
                out_first[e] = lo[source[i]]
                out_last[e] = hi[source[i]]
                e += 1
        out_start[node + 1] = e
    return out_start, out_source[:e].copy(), out_kind[:e].copy(), out_first[:e].copy(), out_last[:e].copy()


@jit
def _gather_interactions(nodes, count, start, kind, first, last, source, proxy_count, proxy_offset, src32, proxy32,
                         direct_kind, proxy_kind, own_first):
    """The float32 sources and proxies that the interactions of nodes[:count] (in that order, list
    order within a node) evaluate, copied into two contiguous buffers, so that a target's near and
    far field are two long loops instead of one short call per range (median ≈ 50 sources: the calls
    and their reductions cost as much as the pairs).

    direct_kind: the kind whose source range [first, last) is copied (PP at particles, CP at grids);
    proxy_kind: the kind whose source node's proxies are copied (PC, CC). Returns (near
    (SRC32_ROWS, n + LANES), far (PROXY32_ROWS, f + LANES), own): LANES finite padding columns each
    (the blocked loops read them and mask them out), own = the near buffer's column of source
    own_first (−LANES − 1 if no range holds it: then no column is masked)."""
    n = 0
    f = 0
    for i in range(count):
        node = nodes[i]
        for e in range(start[node], start[node + 1]):
            if kind[e] == direct_kind:
                n += last[e] - first[e]
            elif kind[e] == proxy_kind:
                f += proxy_count[source[e]]
    near = np.empty((SRC32_ROWS, n + LANES), F32)
    far = np.zeros((PROXY32_ROWS, f + LANES), F32)
    padding = src32.shape[1] - LANES
    for row in range(SRC32_ROWS):
        for lane in range(LANES):
            near[row, n + lane] = src32[row, padding + lane]
    own = -LANES - 1
    n = 0
    f = 0
    for i in range(count):
        node = nodes[i]
        for e in range(start[node], start[node + 1]):
            if kind[e] == direct_kind:
                a = first[e]
                width = last[e] - a
                if a <= own_first < a + width:
                    own = n + own_first - a
                for row in range(SRC32_ROWS):
                    column = src32[row, a:a + width]
                    target = near[row, n:n + width]
                    for t in range(width):
                        target[t] = column[t]
                n += width
            elif kind[e] == proxy_kind:
                a = proxy_offset[source[e]]
                width = proxy_count[source[e]]
                for row in range(PROXY32_ROWS):
                    column = proxy32[row, a:a + width]
                    target = far[row, f:f + width]
                    for t in range(width):
                        target[t] = column[t]
                f += width
    return near, far, own


@jit
def _gathered_sum2(p1x, p1y, p1z, own1, p2x, p2y, p2z, own2, kernel, pos, radius, inv_radius, slip, direction, speed, k,
                   proxy_pos, proxy_dir, proxy_scalar, proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu,
                   exp_range, near, far):
    """Velocity at two points from the float32 buffers of `_gather_interactions`: the near field
    (exact pair kernels; own1/own2 the points' own columns, skipped) and the far field (proxies), in
    blocks of SOURCE_BLOCK (float32 sums per block, float64 totals). The double arrays only type
    the calls. Returns 6 floats."""
    t0 = t1 = t2 = u0 = u1 = u2 = 0.0
    n = near.shape[1] - LANES
    for block in range(0, n, SOURCE_BLOCK):
        a0, a1, a2, b0, b1, b2 = _direct_sum2(p1x, p1y, p1z, own1, p2x, p2y, p2z, own2, block,
                                              min(block + SOURCE_BLOCK, n), kernel, pos, radius, inv_radius, slip,
                                              direction, speed, k, nu, inv_two_nu, exp_range, True, near)
        t0 += a0
        t1 += a1
        t2 += a2
        u0 += b0
        u1 += b1
        u2 += b2
    f = far.shape[1] - LANES
    for block in range(0, f, SOURCE_BLOCK):
        a0, a1, a2, b0, b1, b2 = _far_sum2(p1x, p1y, p1z, p2x, p2y, p2z, block, min(block + SOURCE_BLOCK, f), kernel,
                                           proxy_pos, proxy_dir, proxy_scalar, proxy_strength, proxy_charge,
                                           proxy_doublet, nu, inv_two_nu, exp_range, True, far)
        t0 += a0
        t1 += a1
        t2 += a2
        u0 += b0
        u1 += b1
        u2 += b2
    return t0, t1, t2, u0, u1, u2


@jit(parallel=True)
def local_fields(pos, radius, inv_radius, slip, direction, speed, k, nu, kernel, exp_range, single, src32, axis_points,
                 axis_counts, grid_count, grid_offset, start, source, kind, first, last, proxy_count, proxy_offset,
                 proxy_pos, proxy_dir, proxy_scalar, proxy_strength, proxy_charge, proxy_doublet, proxy32, local):
    """φ_T (3, G): the velocity on every node's target grid from its CP and CC interactions (one
    thread per node, interactions in list order; two grid points per pass); the grid is the tensor
    product of the node's `grid_axes`."""
    m = grid_count.shape[0]
    inv_two_nu = 0.5 / nu
    no_self = np.int64(-1)  # a grid point is no source (typed like a particle index: one `_direct_sum2` compile)
    for node in prange(m):
        g = grid_count[node]
        if g == 0:
            continue
        go = grid_offset[node]
        grid = np.empty((3, g))
        q = 0
        for i0 in range(axis_counts[0, node]):
            for i1 in range(axis_counts[1, node]):
                for i2 in range(axis_counts[2, node]):
                    grid[0, q] = axis_points[0, i0, node]
                    grid[1, q] = axis_points[1, i1, node]
                    grid[2, q] = axis_points[2, i2, node]
                    q += 1
        for q in range(g):
            for d in range(3):
                local[d, go + q] = 0.0
        if single:  # the CP sources and CC proxies in two buffers (`_gather_interactions`)
            nodes = np.full(1, node)
            near, far, _ = _gather_interactions(nodes, 1, start, kind, first, last, source, proxy_count,
                                                proxy_offset, src32, proxy32, CP, CC, -1)
        for pair in range((g + 1) // 2):
            q1 = 2 * pair
            q2 = min(q1 + 1, g - 1)
            if single:
                t0, t1, t2, u0, u1, u2 = _gathered_sum2(grid[0, q1], grid[1, q1], grid[2, q1], no_self, grid[0, q2],
                                                        grid[1, q2], grid[2, q2], no_self, kernel, pos, radius,
                                                        inv_radius, slip, direction, speed, k, proxy_pos, proxy_dir,
                                                        proxy_scalar, proxy_strength, proxy_charge, proxy_doublet, nu,
                                                        inv_two_nu, exp_range, near, far)
            else:  # double: one call per interaction, in list order
                t0 = t1 = t2 = u0 = u1 = u2 = 0.0
                for e in range(start[node], start[node + 1]):
                    kd = kind[e]
                    src = source[e]
                    if kd == CC:
                        fo = proxy_offset[src]
                        a0, a1, a2, b0, b1, b2 = _far_sum2(grid[0, q1], grid[1, q1], grid[2, q1], grid[0, q2],
                                                           grid[1, q2], grid[2, q2], fo, fo + proxy_count[src], kernel,
                                                           proxy_pos, proxy_dir, proxy_scalar, proxy_strength,
                                                           proxy_charge, proxy_doublet, nu, inv_two_nu, exp_range,
                                                           single, proxy32)
                    elif kd == CP:
                        a0, a1, a2, b0, b1, b2 = _direct_sum2(grid[0, q1], grid[1, q1], grid[2, q1], no_self,
                                                              grid[0, q2], grid[1, q2], grid[2, q2], no_self, first[e],
                                                              last[e], kernel, pos, radius, inv_radius, slip,
                                                              direction, speed, k, nu, inv_two_nu, exp_range, single,
                                                              src32)
                    else:
                        continue
                    t0 += a0
                    t1 += a1
                    t2 += a2
                    u0 += b0
                    u1 += b1
                    u2 += b2
            local[0, go + q1] += t0
            local[1, go + q1] += t1
            local[2, go + q1] += t2
            if q2 != q1:
                local[0, go + q2] += u0
                local[1, go + q2] += u1
                local[2, go + q2] += u2


@jit
def grid_axes(box_min, box_max, degree):
    """Chebyshev points of every node's target grid per dimension: points (3, degree + 1, M) and
    counts (3, M) (1 in a flat dimension), computed once so that interpolation needs no cosines."""
    m = box_min.shape[1]
    points = np.zeros((3, degree + 1, m))
    counts = np.empty((3, m), np.int64)
    for node in range(m):
        for d in range(3):
            counts[d, node] = _points_in_dim(box_min[d, node], box_max[d, node], degree)
            for q in range(counts[d, node]):
                points[d, q, node] = _chebyshev_point(box_min[d, node], box_max[d, node], counts[d, node], q)
    return points, counts


@jit(inline="always")
def _interpolate_local(px, py, pz, node, axis_points, axis_counts, grid_offset, local, weights):
    """Σ_k L_k(p) φ_node[k]: the node's target-grid field interpolated to p (3 floats)."""
    for d in range(3):
        _weights_at(px if d == 0 else (py if d == 1 else pz), axis_points[d, :, node], axis_counts[d, node],
                    weights[d])
    go = grid_offset[node]
    q = 0
    u0 = 0.0
    u1 = 0.0
    u2 = 0.0
    for i0 in range(axis_counts[0, node]):
        for i1 in range(axis_counts[1, node]):
            l01 = weights[0, i0] * weights[1, i1]
            for i2 in range(axis_counts[2, node]):
                w = l01 * weights[2, i2]
                u0 += w * local[0, go + q]
                u1 += w * local[1, go + q]
                u2 += w * local[2, go + q]
                q += 1
    return u0, u1, u2


@jit(parallel=True)
def push_local_down(parent, depth, grid_count, grid_offset, has_local, axis_points, axis_counts, degree, local):
    """Downward pass (L2L): add every node's target-grid field, interpolated, to the grids of the nodes
    below it, so that a target interpolates once, from its lowest ancestor with a grid, instead of
    once per ancestor with a field. Exact, not a further approximation: an ancestor's interpolant is a
    polynomial of degree ≤ `degree` in each dimension, which a descendant's grid of the same degree
    reproduces (and a grid flat in a dimension holds its targets' one coordinate there).

    Levels top down, the nodes of a level in parallel (each writes only its own grid). Returns
    holder (M,): the node whose grid holds the field of `node` and all its ancestors (−1: none)."""
    m = parent.shape[0]
    holder = np.full(m, -1, np.int64)
    for level in range(depth.max() + 1 if m else 0):
        for node in prange(m):
            if depth[node] != level:
                continue
            above = holder[parent[node]] if parent[node] >= 0 else -1
            if grid_count[node] == 0 or (above < 0 and not has_local[node]):
                holder[node] = above
                continue
            holder[node] = node
            if above < 0:
                continue
            weights = np.empty((3, degree + 1))
            go = grid_offset[node]
            q = 0
            for i0 in range(axis_counts[0, node]):
                for i1 in range(axis_counts[1, node]):
                    for i2 in range(axis_counts[2, node]):
                        u0, u1, u2 = _interpolate_local(axis_points[0, i0, node], axis_points[1, i1, node],
                                                        axis_points[2, i2, node], above, axis_points, axis_counts,
                                                        grid_offset, local, weights)
                        local[0, go + q] += u0
                        local[1, go + q] += u1
                        local[2, go + q] += u2
                        q += 1
    return holder


@jit(parallel=True)
def evaluate_dual(pos, radius, inv_radius, slip, direction, speed, k, nu, kernel, exp_range, single, src32, lo, hi,
                  parent, leaves, axis_points, axis_counts, degree, grid_offset, local, holder, start, source, kind,
                  first, last, proxy_count, proxy_offset, proxy_pos, proxy_dir, proxy_scalar, proxy_strength,
                  proxy_charge, proxy_doublet, proxy32, out):
    """Velocity at every source (tree order) into out (3, N): for each target the PP and PC
    interactions of its ancestors, evaluated at the target (two targets of a leaf per pass; float32:
    from the leaf's gathered buffers, `_gathered_sum2`; double: root first, in list order), and the
    CP/CC fields of all ancestors, interpolated from the grid of the leaf's ``holder``
    (`push_local_down`). One thread per leaf, fixed order: bitwise independent of the
    thread count."""
    inv_two_nu = 0.5 / nu
    for index in prange(leaves.shape[0]):
        leaf = leaves[index]
        chain = np.empty(CHAIN_SIZE, np.int64)
        depth = 0
        node = leaf
        while node >= 0:
            chain[depth] = node
            depth += 1
            node = parent[node]
        weights = np.empty((3, degree + 1))
        count = hi[leaf] - lo[leaf]
        if single:  # the chain's direct sources and proxies in two buffers, leaf first (`_gather_interactions`)
            near, far, own = _gather_interactions(chain, depth, start, kind, first, last, source, proxy_count,
                                                  proxy_offset, src32, proxy32, PP, PC, lo[leaf])
        for pair in range((count + 1) // 2):
            i1 = lo[leaf] + 2 * pair
            i2 = min(i1 + 1, hi[leaf] - 1)
            p1x = pos[0, i1]
            p1y = pos[1, i1]
            p1z = pos[2, i1]
            p2x = pos[0, i2]
            p2y = pos[1, i2]
            p2z = pos[2, i2]
            if single:
                a0, a1, a2, b0, b1, b2 = _gathered_sum2(p1x, p1y, p1z, own + i1 - lo[leaf], p2x, p2y, p2z,
                                                        own + i2 - lo[leaf], kernel, pos, radius, inv_radius, slip,
                                                        direction, speed, k, proxy_pos, proxy_dir, proxy_scalar,
                                                        proxy_strength, proxy_charge, proxy_doublet, nu, inv_two_nu,
                                                        exp_range, near, far)
            else:  # double: one call per source range and proxy set (gathered buffers outgrow the L2 cache)
                a0 = a1 = a2 = b0 = b1 = b2 = 0.0
                for level in range(depth - 1, -1, -1):
                    node = chain[level]
                    for e in range(start[node], start[node + 1]):
                        kd = kind[e]
                        src = source[e]
                        if kd == PP:
                            w0, w1, w2, v0, v1, v2 = _direct_sum2(p1x, p1y, p1z, i1, p2x, p2y, p2z, i2, first[e],
                                                                  last[e], kernel, pos, radius, inv_radius, slip,
                                                                  direction, speed, k, nu, inv_two_nu, exp_range,
                                                                  single, src32)
                        elif kd == PC:
                            fo = proxy_offset[src]
                            w0, w1, w2, v0, v1, v2 = _far_sum2(p1x, p1y, p1z, p2x, p2y, p2z, fo,
                                                               fo + proxy_count[src], kernel, proxy_pos, proxy_dir,
                                                               proxy_scalar, proxy_strength, proxy_charge,
                                                               proxy_doublet, nu, inv_two_nu, exp_range, single,
                                                               proxy32)
                        else:
                            continue
                        a0 += w0
                        a1 += w1
                        a2 += w2
                        b0 += v0
                        b1 += v1
                        b2 += v2
            if holder[leaf] >= 0:
                w0, w1, w2 = _interpolate_local(p1x, p1y, p1z, holder[leaf], axis_points, axis_counts, grid_offset,
                                                local, weights)
                v0, v1, v2 = _interpolate_local(p2x, p2y, p2z, holder[leaf], axis_points, axis_counts, grid_offset,
                                                local, weights)
                a0 += w0
                a1 += w1
                a2 += w2
                b0 += v0
                b1 += v1
                b2 += v2
            out[0, i1] = a0
            out[1, i1] = a1
            out[2, i1] = a2
            out[0, i2] = b0
            out[1, i2] = b1
            out[2, i2] = b2


# ----------------------------------------------------------------------------------------------
# particle–cluster traversal (a few targets, e.g. the vorticity where rotation needs it)


@jit(parallel=True)
def vorticity_at_targets(targets, target_self, pos, radius, inv_radius, slip, direction, speed, k, nu, kernel, theta,
                         lo, hi, left, right, centre, node_radius, biggest, proxy_count, proxy_offset, proxy_pos,
                         proxy_dir, proxy_scalar, proxy_strength, proxy_charge, out):
    """Vorticity at the points targets (3, M) into out (3, M) by a particle–cluster traversal (a
    cluster is far when r_C ≤ θ |x − c| and |x − c| − r_C exceeds its largest source radius).
    target_self (M,): the tree-order index of the source that is the target itself (excluded)."""
    inv_two_nu = 0.5 / nu
    for m in prange(targets.shape[1]):
        px = targets[0, m]
        py = targets[1, m]
        pz = targets[2, m]
        me = target_self[m]
        stack = np.empty(2 * MAX_DEPTH + 8, np.int64)
        stack[0] = 0
        top = 1
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        while top > 0:
            top -= 1
            node = stack[top]
            dx = px - centre[0, node]
            dy = py - centre[1, node]
            dz = pz - centre[2, node]
            distance = math.sqrt(dx * dx + dy * dy + dz * dz)
            if (proxy_count[node] > 0 and node_radius[node] <= theta * distance
                    and distance - node_radius[node] > biggest[node]):
                for f in range(proxy_offset[node], proxy_offset[node] + proxy_count[node]):
                    w0, w1, w2 = _far_vorticity(px - proxy_pos[0, f], py - proxy_pos[1, f], pz - proxy_pos[2, f], f,
                                                kernel, proxy_dir, proxy_scalar, proxy_strength, proxy_charge, nu,
                                                inv_two_nu)
                    u0 += w0
                    u1 += w1
                    u2 += w2
            elif left[node] < 0 or proxy_count[node] == 0:
                for t in range(lo[node], hi[node]):
                    w0, w1, w2 = _exact(px - pos[0, t], py - pos[1, t], pz - pos[2, t], t, kernel, True, radius,
                                        inv_radius, slip, direction, speed, k, nu, inv_two_nu)
                    mask = 0.0 if t == me else 1.0
                    u0 += mask * w0
                    u1 += mask * w1
                    u2 += mask * w2
            else:
                stack[top] = right[node]
                stack[top + 1] = left[node]
                top += 2
        out[0, m] = u0
        out[1, m] = u1
        out[2, m] = u2


@jit(inline="always")
def _exact_loop(px, py, pz, me, kernel, pos, radius, inv_radius, slip, direction, speed, k, nu, inv_two_nu):
    u0 = 0.0
    u1 = 0.0
    u2 = 0.0
    for t in range(pos.shape[1]):
        w0, w1, w2 = _exact(px - pos[0, t], py - pos[1, t], pz - pos[2, t], t, kernel, False, radius, inv_radius, slip,
                            direction, speed, k, nu, inv_two_nu)
        mask = 0.0 if t == me else 1.0
        u0 += mask * w0
        u1 += mask * w1
        u2 += mask * w2
    return u0, u1, u2


@jit(parallel=True)
def exact_at_particles(targets, pos, radius, inv_radius, slip, direction, speed, k, nu, kernel, out):
    """The direct sum Σ_{j≠i} at the particles i = targets (M,) into out (3, M) (the reference the
    treecode is checked against; arrays as `evaluate_dual`, in any order)."""
    inv_two_nu = 0.5 / nu
    for m in prange(targets.shape[0]):
        i = targets[m]
        if kernel == OSEEN_SLIP:
            u0, u1, u2 = _exact_loop(pos[0, i], pos[1, i], pos[2, i], i, OSEEN_SLIP, pos, radius, inv_radius, slip,
                                     direction, speed, k, nu, inv_two_nu)
        elif kernel == OSEEN_PARTICLE:
            u0, u1, u2 = _exact_loop(pos[0, i], pos[1, i], pos[2, i], i, OSEEN_PARTICLE, pos, radius, inv_radius, slip,
                                     direction, speed, k, nu, inv_two_nu)
        else:
            u0, u1, u2 = _exact_loop(pos[0, i], pos[1, i], pos[2, i], i, STOKES, pos, radius, inv_radius, slip,
                                     direction, speed, k, nu, inv_two_nu)
        out[0, m] = u0
        out[1, m] = u1
        out[2, m] = u2


def _source_arrays(x, radius, slip, convection, nu, kernel):
    """SoA source arrays (pos, radius, 1/radius, slip, unit convection, |slip|, k) in the given order."""
    pos = np.ascontiguousarray(np.asarray(x, dtype=np.float64).T)
    slip_soa = np.ascontiguousarray(np.asarray(slip, dtype=np.float64).T)
    radius = np.ascontiguousarray(radius, dtype=np.float64).reshape(-1)
    n = pos.shape[1]
    direction = np.zeros((3, n))
    k = np.zeros(n)
    if kernel == OSEEN_PARTICLE:
        convection_terms(np.ascontiguousarray(np.asarray(convection, dtype=np.float64).T), nu, direction, k)
    return pos, radius, 1.0 / radius, slip_soa, direction, np.sqrt(np.sum(slip_soa**2, axis=0)), k


def exact_velocity_at(targets, x, radius, slip, convection, nu: float, kernel: int) -> np.ndarray:
    """Direct-sum velocity (M, 3) at the particles targets (M,) from all others; x, slip,
    convection (N, 3) (convection only for the particle kernel), radius (N,), nu = ν*."""
    nu = float(nu) if kernel != STOKES else 1.0
    arrays = _source_arrays(x, radius, slip, convection, nu, kernel)
    targets = np.ascontiguousarray(targets, dtype=np.int64)
    out = np.empty((3, targets.shape[0]))
    exact_at_particles(targets, *arrays, nu, int(kernel), out)
    return np.ascontiguousarray(out.T)


# ----------------------------------------------------------------------------------------------
# Python interface

# tree_tol → (θ, position degree): the first row whose tolerance the requested one reaches. Chosen by
# measurement (tests/test_tree.py's clouds: compact, a 50-diameter tail, σ = 0.4, pushed slips; each
# field): the relative RMS error of every setting stays below its tolerance; the tail sets the rows.
TOLERANCE_SETTINGS = ((1e-3, 0.75, 3), (1e-4, 0.65, 3), (1e-5, 0.6, 4), (1e-6, 0.5, 5), (1e-7, 0.5, 6),
                      (1e-8, 0.4, 7), (0.0, 0.4, 8))
TREE_FLOAT32_MIN_TOL = 1e-5  # from this tree_tol on the pair terms are float32 (`Treecode.single`)
LEAF_SIZE = 32  # sources per leaf (measured: 16–64 change the time by < 10%)


_NO_FLOAT32 = np.empty((SRC32_ROWS, 0), F32)  # (the float32 arrays' type when the tree sums in double)


def _float32_copies(s: dict, p: dict) -> tuple[np.ndarray, np.ndarray]:
    """(SRC32_ROWS, N) and (PROXY32_ROWS, F) float32 copies of the tree-ordered sources and proxies."""
    n = s["pos"].shape[1]
    src32 = np.zeros((SRC32_ROWS, n + LANES), F32)  # LANES padding columns: finite, read and masked out
    split_positions(s["pos"], src32[0:3, :n], src32[3:6, :n])
    src32[6, :n] = s["radius"]
    src32[7, :n] = s["inv_radius"]
    src32[6:8, n:] = 1.0
    src32[8:11, :n] = s["slip"]
    src32[11, :n] = s["speed"]
    proxy32 = np.empty((PROXY32_ROWS, p["pos"].shape[1]), F32)
    with np.errstate(over="ignore", invalid="ignore"):  # unused proxies hold uninitialised values
        split_positions(p["pos"], proxy32[0:3], proxy32[3:6])
        proxy32[6:9] = p["doublet"]
        proxy32[9:12] = p["charge"]
        proxy32[12] = p["strength"]
        proxy32[13:16] = p["dir"]
        proxy32[16] = p["scalar"]
    return src32, proxy32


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
        # float32 pair terms (near and far field; slip Oseen and Stokes) where their rounding (~1e-7
        # relative) is at most 1% of the error asked for
        self.single = self.kernel != OSEEN_PARTICLE and self.tol >= TREE_FLOAT32_MIN_TOL
        self.stats: dict[str, int] = {}

    @classmethod
    def for_tolerance(cls, radius, nu: float, kernel: int, tol: float) -> "Treecode":
        theta, degree = settings_for_tolerance(tol)
        return cls(radius, nu, kernel, theta=theta, degree=degree, tol=tol)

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
        f = int(proxy_offset[-1])
        proxies = dict(pos=np.empty((3, f)), dir=np.empty((3, f)), scalar=np.empty(f), strength=np.empty(f),
                       charge=np.empty((3, f)), doublet=np.empty((3, f)))

        def fill_proxies(used):
            """Proxy points and charges of the nodes marked used (M,) bool."""
            proxy_charges(pos, param, self.radius, slip_soa, use_param, self.kernel, self.nu, perm, lo, hi, left, right,
                          depth, bmin, bmax, wmin, wmax, degree, sensitivity, reach, self.param_tol, proxy_count,
                          proxy_offset, used, proxies["pos"], proxies["dir"], proxies["scalar"], proxies["strength"],
                          proxies["charge"], proxies["doublet"])

        centre, node_radius, biggest, parent = node_geometry(perm, lo, hi, left, right, bmin, bmax, self.radius)
        ordered = _source_arrays(pos[:, perm].T, self.radius[perm], slip_soa[:, perm].T,
                                 None if convection is None else param[:, perm].T, self.nu, self.kernel)
        src = dict(zip(("pos", "radius", "inv_radius", "slip", "direction", "speed", "k"), ordered))
        inverse = np.empty(n, np.int64)
        inverse[perm] = np.arange(n)
        self.stats = dict(nodes=int(lo.shape[0]), proxies=f)
        exp_range = EXP_FULL
        if self.kernel != STOKES and n:
            # every exponent, (|w| r + r·w)/2ν at a particle's or proxy's slip w or |c|(r + r·ĉ)/2ν at its
            # convection c, is at most |w|_box r/ν: |w|_box bounds every point of the parameters' bounding
            # box (the proxies' parameters lie in it), r the larger of the cloud's diagonal and a radius
            # (the close-pair guard evaluates at r ≥ a)
            w_box = float(np.sqrt(np.sum(np.maximum(np.abs(param.min(axis=1)), np.abs(param.max(axis=1))) ** 2)))
            exp_range = exp_range_for(w_box * max(extent, float(self.radius.max())) / self.nu)
        return dict(exp_range=exp_range, src=src, perm=perm, inverse=inverse, lo=lo, hi=hi, left=left, right=right,
                    parent=parent, depth=depth, bmin=bmin, bmax=bmax, wmin=wmin, wmax=wmax, sensitivity=sensitivity,
                    reach=reach, degree=degree, centre=centre, node_radius=node_radius, biggest=biggest, proxy_count=proxy_count,
                    proxy_offset=proxy_offset, proxies=proxies, fill_proxies=fill_proxies)

    def velocity(self, x, slip, convection=None, out=None) -> np.ndarray:
        """u (N, 3) at the particles x (N, 3) from all others, driven by slip (N, 3) (and, for the
        particle kernel, convected by convection (N, 3))."""
        b = self._build(x, slip, convection)
        s, p = b["src"], b["proxies"]
        n = s["pos"].shape[1]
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
        src32, proxy32 = _float32_copies(s, p) if self.single else (_NO_FLOAT32, _NO_FLOAT32)
        args = (s["pos"], s["radius"], s["inv_radius"], s["slip"], s["direction"], s["speed"], s["k"], self.nu,
                self.kernel, b["exp_range"], self.single, src32)
        proxy_args = (b["proxy_count"], b["proxy_offset"], p["pos"], p["dir"], p["scalar"], p["strength"], p["charge"],
                      p["doublet"], proxy32)
        axis_points, axis_counts = grid_axes(b["bmin"], b["bmax"], self.degree)
        local_fields(*args, axis_points, axis_counts, grid_count, grid_offset, start, source, kind, first,
                     last, *proxy_args, local)
        holder = push_local_down(b["parent"], b["depth"], grid_count, grid_offset, has_local, axis_points, axis_counts,
                                 self.degree, local)
        result = np.empty((3, n))
        evaluate_dual(*args, lo, hi, b["parent"], np.flatnonzero(b["left"] < 0), axis_points, axis_counts, self.degree,
                      grid_offset, local, holder, start, source, kind, first, last, *proxy_args, result)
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
        s, p = b["src"], b["proxies"]
        targets = np.ascontiguousarray(targets, dtype=np.int64)
        target_self = np.ascontiguousarray(b["inverse"][targets])
        points = np.ascontiguousarray(s["pos"][:, target_self])
        out = np.empty((3, targets.shape[0]))
        vorticity_at_targets(points, target_self, s["pos"], s["radius"], s["inv_radius"], s["slip"], s["direction"],
                             s["speed"], s["k"], self.nu, self.kernel, theta, b["lo"], b["hi"], b["left"],
                             b["right"], b["centre"], b["node_radius"], b["biggest"], b["proxy_count"],
                             b["proxy_offset"], p["pos"], p["dir"], p["scalar"], p["strength"], p["charge"], out)
        return np.ascontiguousarray(out.T)
