"""The treecode's tree (`kernels.tree`): a binary midpoint tree over the sources in position *and*
source parameter, the geometry of its nodes, and the dual tree traversal that lists which pairs of
clusters interact and how (PP, PC, CP, CC). Pure Numba over arrays; no pair field is evaluated here.

How the parameter enters (docs/decisions.md): the Oseenlet depends non-linearly on its source's
parameter w (slip or convection velocity), so a box is interpolated in w too; `parameter_error`
estimates that interpolation's error, and a box whose parameter spread PARAM_POINTS_MAX points
cannot cover to the tolerance is split in that parameter before any position dimension.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import jit

PP = 0  # direct: the sources of S at every target of T
PC = 1  # the proxies of S at every target of T
CP = 2  # the sources of S at T's target grid, interpolated to T's targets
CC = 3  # the proxies of S at T's target grid

MAX_DEPTH = 60  # midpoint splits of a 10^6 spread between tail and core need ~20 levels beyond log2 N
CHAIN_SIZE = MAX_DEPTH + 2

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

