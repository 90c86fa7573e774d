"""The treecode's evaluation passes (`kernels.tree`), each made per (field, precision, exponent range)
by a memoised factory over the loops of `kernels.loops`:

* `local_fields_kernel`: the velocity on every node's target grid from its CP and CC interactions;
* `evaluate_kernel`: the velocity at every particle from the PP and PC interactions of its leaf's
  ancestors, plus the grid field interpolated from the leaf's holder (after `grids.push_local_down`);
* `vorticity_kernel`: the vorticity at a few particles by a particle–cluster traversal;
* `exact_kernel`: the direct sum at chosen particles (the check every treecode evaluation is judged by).

Float32 pair terms (`Treecode.single`): each target's near sources and proxies are copied into two
contiguous buffers (`gather_interactions`), so that its near and far field are two long loops (the
near one in blocks of LANES, or staged where `loops.runs_staged` says so) instead of one short call per
range (median ≈ 50 sources: the calls and their reductions cost as much as the pairs). Float64 makes one call per
interaction, in list order (gathered float64 buffers outgrow the L2 cache).

Every output element is written by one thread visiting clusters and sources in a fixed order:
bitwise independent of the thread count.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .._jit import jit, prange, specialise
from ..fields import FIELD_NAMES, POS, PROXY_ROWS, arithmetic, rows_read
from ..loops import (LANES, VELOCITY, blocked_far_sum, blocked_near_sum, far_loop, far_pair_loop, near_loop, near_pair_loop, runs_staged)
from ..special import EXP_FULL
from .build import CC, CHAIN_SIZE, CP, MAX_DEPTH, PC, PP
from .grids import _interpolate_local


@jit
def gather_interactions(nodes, count, start, kind, first, last, source, proxy_count, proxy_offset, sources, proxies,
                        rows, direct_kind, proxy_kind, own_first):
    """The sources and proxies that the interactions of nodes[:count] (in that order, list order
    within a node) evaluate, copied into two contiguous buffers of the sources' type.

    direct_kind: the kind whose source range [first, last) is copied (PP at particles, CP at grids);
    proxy_kind: the kind whose source node's proxies are copied (PC, CC); rows: the leading source
    rows the field reads. Returns (near (SOURCE_ROWS, n + LANES), far (PROXY_ROWS, f + LANES), own):
    LANES finite padding columns each (the blocked loops read them and mask them out; the sources'
    own last LANES columns are padding), own = the near buffer's column of source own_first (−LANES − 1
    if no range holds it: then no column is masked)."""
    n = 0
    f = 0
    for i in range(count):
        node = nodes[i]
        for e in range(start[node], start[node + 1]):
            if kind[e] == direct_kind:
                n += last[e] - first[e]
            elif kind[e] == proxy_kind:
                f += proxy_count[source[e]]
    near = np.empty((sources.shape[0], n + LANES), sources.dtype)
    far = np.zeros((PROXY_ROWS, f + LANES), proxies.dtype)
    padding = sources.shape[1] - LANES
    for row in range(rows):
        for lane in range(LANES):
            near[row, n + lane] = sources[row, padding + lane]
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
                for row in range(rows):
                    column = sources[row, a:a + width]
                    target = near[row, n:n + width]
                    for t in range(width):
                        target[t] = column[t]
                n += width
            elif kind[e] == proxy_kind:
                a = proxy_offset[source[e]]
                width = proxy_count[source[e]]
                for row in range(PROXY_ROWS):
                    column = proxies[row, a:a + width]
                    target = far[row, f:f + width]
                    for t in range(width):
                        target[t] = column[t]
                f += width
    return near, far, own


def _key(name, field, precision, exp_range):
    return (name, FIELD_NAMES[field], precision, exp_range)


@functools.cache
def _range_sums(field: int, precision: str, exp_range: int):
    """(near, far, gathered): not inlined, so that each loop is compiled once per specialisation, not
    once per call site. near(p1, own1, p2, own2, sources, a, b, nu, inv_two_nu) and far(p1, p2, proxies,
    f0, f1, nu, inv_two_nu) -> 6 float64: one interaction; gathered(p1, own1, p2, own2, near, far, nu,
    inv_two_nu) -> 6 float64: the buffers of `gather_interactions` (near in LANES blocks, then far)."""
    near_loop2 = near_pair_loop(field, precision, exp_range, VELOCITY)
    far_loop2 = far_pair_loop(field, precision, exp_range)
    # the gathered near field staged where the direct sum is (the full range in float32 on CPUs without AVX-512:
    # measured 1.04-1.05x a whole evaluation, A/B in one process, 2-core Zen 3, N = 3·10^4 and 10^5, ν* = 1.44),
    # else in blocks of LANES
    near_lanes = 0 if runs_staged(field, precision, exp_range, VELOCITY, 0) else LANES
    near_blocked = blocked_near_sum(field, precision, exp_range, VELOCITY, near_lanes)
    far_blocked = blocked_far_sum(field, precision, exp_range)

    @specialise(_key("tree_near_range", field, precision, exp_range))
    def near(p1, own1, p2, own2, sources, a, b, nu, inv_two_nu):
        r = near_loop2(p1, own1 - a, p2, own2 - a, sources, a, b, nu, inv_two_nu)
        return r[0], r[1], r[2], r[3], r[4], r[5]

    @specialise(_key("tree_far_range", field, precision, exp_range))
    def far(p1, p2, proxies, f0, f1, nu, inv_two_nu):
        return far_loop2(p1, p2, proxies, f0, f1, nu, inv_two_nu)

    @specialise(_key("tree_gathered", field, precision, exp_range))
    def gathered(p1, own1, p2, own2, near_buffer, far_buffer, nu, inv_two_nu):
        r = near_blocked(p1, own1, p2, own2, near_buffer, near_buffer.shape[1] - LANES, nu, inv_two_nu)
        return far_blocked((r[0], r[1], r[2], r[3], r[4], r[5]), p1, p2, far_buffer, far_buffer.shape[1] - LANES,
                           nu, inv_two_nu)

    return near, far, gathered


@functools.cache
def local_fields_kernel(field: int, precision: str, exp_range: int):
    """Parallel ``(sources, nu, axis_points, axis_counts, grid_count, grid_offset, start, source, kind,
    first, last, proxy_count, proxy_offset, proxies, local)``: φ_T (3, G), the velocity on every node's
    target grid from its CP and CC interactions (one thread per node, interactions in list order; two
    grid points per pass); the grid is the tensor product of the node's `grids.grid_axes`. sources,
    proxies: tree-ordered, in the precision's type (float32: LANES padding columns)."""
    near, far, gathered = _range_sums(field, precision, exp_range)
    point = arithmetic(precision).point
    single = precision == "float32"
    rows = rows_read(field)

    @specialise(_key("tree_local_fields", field, precision, exp_range), parallel=True)
    def kernel(sources, nu, axis_points, axis_counts, grid_count, grid_offset, start, source, kind, first, last,
               proxy_count, proxy_offset, proxies, local):
        m = grid_count.shape[0]
        inv_two_nu = 0.5 / nu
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
            if single:  # the CP sources and CC proxies in two buffers (`gather_interactions`)
                nodes = np.full(1, node)
                near_buffer, far_buffer, _ = gather_interactions(nodes, 1, start, kind, first, last, source,
                                                                 proxy_count, proxy_offset, sources, proxies, rows,
                                                                 CP, CC, -1)
            for pair in range((g + 1) // 2):
                q1 = 2 * pair
                q2 = min(q1 + 1, g - 1)
                p1 = point(grid[0, q1], grid[1, q1], grid[2, q1])
                p2 = point(grid[0, q2], grid[1, q2], grid[2, q2])
                if single:  # a grid point is no source: no column masked
                    t0, t1, t2, u0, u1, u2 = gathered(p1, -1, p2, -1, near_buffer, far_buffer, nu, inv_two_nu)
                else:  # one call per interaction, in list order
                    t0 = t1 = t2 = u0 = u1 = u2 = 0.0
                    for e in range(start[node], start[node + 1]):
                        kd = kind[e]
                        src = source[e]
                        if kd == CC:
                            fo = proxy_offset[src]
                            a0, a1, a2, b0, b1, b2 = far(p1, p2, proxies, fo, fo + proxy_count[src], nu, inv_two_nu)
                        elif kd == CP:
                            a0, a1, a2, b0, b1, b2 = near(p1, -1, p2, -1, sources, first[e], last[e], nu, inv_two_nu)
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

    return kernel


@functools.cache
def evaluate_kernel(field: int, precision: str, exp_range: int):
    """Parallel ``(positions, sources, nu, lo, hi, parent, leaves, axis_points, axis_counts, degree,
    grid_offset, local, holder, start, source, kind, first, last, proxy_count, proxy_offset, proxies,
    out)``: the velocity at every source (tree order) into out (3, N): for each target the PP and PC
    interactions of its ancestors, evaluated at the target (two targets of a leaf per pass; float32:
    from the leaf's gathered buffers; float64: root first, in list order), and the CP/CC fields of all
    ancestors, interpolated from the grid of the leaf's ``holder`` (`grids.push_local_down`).
    positions (3, N): the tree-ordered float64 positions. One thread per leaf, fixed order."""
    near, far, gathered = _range_sums(field, precision, exp_range)
    point = arithmetic(precision).point
    single = precision == "float32"
    rows = rows_read(field)

    @specialise(_key("tree_evaluate", field, precision, exp_range), parallel=True)
    def kernel(positions, sources, nu, lo, hi, parent, leaves, axis_points, axis_counts, degree, grid_offset, local,
               holder, start, source, kind, first, last, proxy_count, proxy_offset, proxies, out):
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
            if single:  # the chain's direct sources and proxies in two buffers, leaf first
                near_buffer, far_buffer, own = gather_interactions(chain, depth, start, kind, first, last, source,
                                                                   proxy_count, proxy_offset, sources, proxies, rows,
                                                                   PP, PC, lo[leaf])
            for pair in range((count + 1) // 2):
                i1 = lo[leaf] + 2 * pair
                i2 = min(i1 + 1, hi[leaf] - 1)
                p1x = positions[0, i1]
                p1y = positions[1, i1]
                p1z = positions[2, i1]
                p2x = positions[0, i2]
                p2y = positions[1, i2]
                p2z = positions[2, i2]
                p1 = point(p1x, p1y, p1z)
                p2 = point(p2x, p2y, p2z)
                if single:
                    a0, a1, a2, b0, b1, b2 = gathered(p1, own + i1 - lo[leaf], p2, own + i2 - lo[leaf], near_buffer,
                                                      far_buffer, nu, inv_two_nu)
                else:
                    a0 = a1 = a2 = b0 = b1 = b2 = 0.0
                    for level in range(depth - 1, -1, -1):
                        node = chain[level]
                        for e in range(start[node], start[node + 1]):
                            kd = kind[e]
                            src = source[e]
                            if kd == PP:
                                w0, w1, w2, v0, v1, v2 = near(p1, i1, p2, i2, sources, first[e], last[e], nu,
                                                              inv_two_nu)
                            elif kd == PC:
                                fo = proxy_offset[src]
                                w0, w1, w2, v0, v1, v2 = far(p1, p2, proxies, fo, fo + proxy_count[src], nu,
                                                             inv_two_nu)
                            else:
                                continue
                            a0 += w0
                            a1 += w1
                            a2 += w2
                            b0 += v0
                            b1 += v1
                            b2 += v2
                if holder[leaf] >= 0:
                    w0, w1, w2 = _interpolate_local(p1x, p1y, p1z, holder[leaf], axis_points, axis_counts,
                                                    grid_offset, local, weights)
                    v0, v1, v2 = _interpolate_local(p2x, p2y, p2z, holder[leaf], axis_points, axis_counts,
                                                    grid_offset, local, weights)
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

    return kernel


@functools.cache
def vorticity_kernel(field: int):
    """Parallel ``(targets, target_self, sources, nu, theta, lo, hi, left, right, centre, node_radius,
    biggest, proxy_count, proxy_offset, proxies, out)``: the vorticity at the points targets (3, M) into
    out (3, M) by a particle–cluster traversal (a cluster is far when r_C ≤ θ |x − c| and |x − c| − r_C
    exceeds its largest source radius), float64. target_self (M,): the tree-order index of the source
    that is the target itself (excluded)."""
    near = near_loop(field, "float64", EXP_FULL, True, True)
    far = far_loop(field, "float64", EXP_FULL, True)

    @specialise(_key("tree_vorticity", field, "float64", EXP_FULL), parallel=True)
    def kernel(targets, target_self, sources, nu, theta, lo, hi, left, right, centre, node_radius, biggest,
               proxy_count, proxy_offset, proxies, out):
        inv_two_nu = 0.5 / nu
        for m in prange(targets.shape[1]):
            px = targets[0, m]
            py = targets[1, m]
            pz = targets[2, m]
            p = (px, py, pz, 0.0, 0.0, 0.0)
            me = target_self[m]
            stack = np.empty(2 * MAX_DEPTH + 8, np.int64)
            stack[0] = 0
            top = 1
            u = (0.0, 0.0, 0.0)
            while top > 0:
                top -= 1
                node = stack[top]
                dx = px - centre[0, node]
                dy = py - centre[1, node]
                dz = pz - centre[2, node]
                distance = math.sqrt(dx * dx + dy * dy + dz * dz)
                if (proxy_count[node] > 0 and node_radius[node] <= theta * distance
                        and distance - node_radius[node] > biggest[node]):
                    fo = proxy_offset[node]
                    u = far(u, p, proxies, fo, fo + proxy_count[node], nu, inv_two_nu)
                elif left[node] < 0 or proxy_count[node] == 0:
                    u = near(u, p, me - lo[node], sources, lo[node], hi[node], nu, inv_two_nu)
                else:
                    stack[top] = right[node]
                    stack[top + 1] = left[node]
                    top += 2
            out[0, m] = u[0]
            out[1, m] = u[1]
            out[2, m] = u[2]

    return kernel


@functools.cache
def exact_kernel(field: int):
    """Parallel ``(targets, sources, nu, out)``: the direct sum Σ_{j≠i} of the velocity at the particles
    i = targets (M,) into out (3, M), float64 (the reference the treecode is checked against; the
    sources in any order)."""
    loop = near_loop(field, "float64", EXP_FULL, False, True)

    @specialise(_key("tree_exact", field, "float64", EXP_FULL), parallel=True)
    def kernel(targets, sources, nu, out):
        inv_two_nu = 0.5 / nu
        n = sources.shape[1]
        for m in prange(targets.shape[0]):
            i = targets[m]
            u0, u1, u2 = loop((0.0, 0.0, 0.0), (sources[POS, i], sources[POS + 1, i], sources[POS + 2, i], 0.0, 0.0,
                                                0.0), i, sources, 0, n, nu, inv_two_nu)
            out[0, m] = u0
            out[1, m] = u1
            out[2, m] = u2

    return kernel
