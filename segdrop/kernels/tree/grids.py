"""The treecode's interpolation grids (`kernels.tree`): Chebyshev points of the second kind and
barycentric Lagrange weights, the proxies of every source cluster and their charges by an upward
pass (P2M from sources, M2M from children), and the target grids with the downward pass (L2L).
Pure Numba over arrays; the pair fields enter only through the charges' meaning (`kernels.fields`:
the proxy rows).
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import jit, prange
from ..fields import CHARGE, DOUBLET, OSEEN_PARTICLE, PARAMETER, PROXY_POS, SCALAR, STRENGTH
from .build import PARAM_POINTS_MAX, _param_points, parameter_error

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
def _add_charges(weights, counts, nw, param_weight, base, strength, c0, c1, c2, d0, d1, d2, proxies):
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
                    proxies[STRENGTH, f] += lw * strength
                    proxies[CHARGE, f] += lw * c0
                    proxies[CHARGE + 1, f] += lw * c1
                    proxies[CHARGE + 2, f] += lw * c2
                    proxies[DOUBLET, f] += lw * d0
                    proxies[DOUBLET + 1, f] += lw * d1
                    proxies[DOUBLET + 2, f] += lw * d2


@jit
def _charges_from_sources(a, b, pos, param, radius, slip, perm, points, counts, nw, base, weights, param_weight,
                          proxies):
    """Add the sources perm[a:b] to a node's proxies (P2M)."""
    for t in range(a, b):
        j = perm[t]
        for d in range(3):
            _weights_at(pos[d, j], points[d], counts[d], weights[d])
            _weights_at(param[d, j], points[3 + d], counts[3 + d], weights[3 + d])
        r = radius[j]
        r3 = r * r * r
        _add_charges(weights, counts, nw, param_weight, base, r, r * slip[0, j], r * slip[1, j], r * slip[2, j],
                     r3 * slip[0, j], r3 * slip[1, j], r3 * slip[2, j], proxies)


@jit(parallel=True)
def proxy_charges(pos, param, radius, slip, use_param, field, nu, perm, lo, hi, left, right, depth, box_min,
                  box_max, w_min, w_max, degree, sensitivity, reach, tol, count, offset, used, proxies):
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
    parameter (j) points. Output: the float64 proxy rows (PROXY_ROWS, F) of `kernels.fields` — the
    position; PARAMETER = the parameter w (slip Oseen) or its unit vector ŵ (particle Oseen); SCALAR =
    |w| (slip) or k = |w|/2ν (particle); STRENGTH = Σ L a (slip Oseen: the strength of the Oseen part
    beyond the Stokeslet); CHARGE = Σ L a s (the Stokeslet, or the particle Oseen tensor's force);
    DOUBLET = Σ L a³ s. The parameter-free parts are carried on the full grid so that one pass over
    the proxies evaluates everything.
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
                            proxies[PROXY_POS, f] = points[0, i0]
                            proxies[PROXY_POS + 1, f] = points[1, i1]
                            proxies[PROXY_POS + 2, f] = points[2, i2]
                            w0 = points[3, kw // (counts[4] * counts[5])]
                            w1 = points[4, (kw // counts[5]) % counts[4]]
                            w2 = points[5, kw % counts[5]]
                            speed = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
                            if field == OSEEN_PARTICLE:
                                scale = 1.0 / speed if speed > 0.0 else 0.0
                                proxies[PARAMETER, f] = w0 * scale
                                proxies[PARAMETER + 1, f] = w1 * scale
                                proxies[PARAMETER + 2, f] = w2 * scale
                                proxies[SCALAR, f] = speed * 0.5 / nu
                            else:
                                proxies[PARAMETER, f] = w0
                                proxies[PARAMETER + 1, f] = w1
                                proxies[PARAMETER + 2, f] = w2
                                proxies[SCALAR, f] = speed
                            proxies[STRENGTH, f] = 0.0
                            for d in range(3):
                                proxies[CHARGE + d, f] = 0.0
                                proxies[DOUBLET + d, f] = 0.0
            weights = np.empty((6, width))
            param_weight = np.empty(nw)
            if left[node] < 0:
                _charges_from_sources(lo[node], hi[node], pos, param, radius, slip, perm, points, counts, nw, base,
                                      weights, param_weight, proxies)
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
                                          base, weights, param_weight, proxies)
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
                                _add_charges(weights, counts, nw, param_weight, base, proxies[STRENGTH, g],
                                             proxies[CHARGE, g], proxies[CHARGE + 1, g], proxies[CHARGE + 2, g],
                                             proxies[DOUBLET, g], proxies[DOUBLET + 1, g], proxies[DOUBLET + 2, g],
                                             proxies)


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

