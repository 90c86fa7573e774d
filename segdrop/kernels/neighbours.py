"""Neighbour search for the contacts (SPEC §6: contact work only for pairs in or near contact, never an
O(N²) scan): the pairs within r_i + r_j + skin of each other now (`neighbour_pairs`, a cell list) or
at any time of a straight motion over a step (`swept_neighbour_pairs`: sweep-and-prune or a uniform
grid). Positions and radii in L, AoS ``(N, 3)``; pairs ``(P, 2)`` int64, i < j, sorted. The force laws
that use the pairs are `kernels.contacts`.
"""
from __future__ import annotations

import numpy as np

from ._jit import jit, prange


@jit
def neighbour_pairs(x, radius, skin):
    """Pairs (P, 2) int64, i < j, sorted, with |x_i − x_j| < r_i + r_j + skin (cell list, O(N log N)).

    Cells have edge 2 max(r) + skin; the cell key is linearised over the occupied bounding box,
    so a tail stretched over hundreds of L costs nothing extra.
    """
    n = x.shape[0]
    if n < 2:
        return np.empty((0, 2), np.int64)
    cell = 2.0 * radius.max() + skin
    lo0 = x[:, 0].min()
    lo1 = x[:, 1].min()
    lo2 = x[:, 2].min()
    c0 = np.empty(n, np.int64)
    c1 = np.empty(n, np.int64)
    c2 = np.empty(n, np.int64)
    for i in range(n):
        c0[i] = int((x[i, 0] - lo0) / cell)
        c1[i] = int((x[i, 1] - lo1) / cell)
        c2[i] = int((x[i, 2] - lo2) / cell)
    n0 = c0.max() + 3
    n1 = c1.max() + 3
    keys = np.empty(n, np.int64)
    for i in range(n):
        keys[i] = (c0[i] + 1) + n0 * ((c1[i] + 1) + n1 * (c2[i] + 1))
    order = np.argsort(keys, kind="mergesort")
    sorted_keys = keys[order]
    count = 0
    out_i = np.empty(16 * n, np.int64)
    out_j = np.empty(16 * n, np.int64)
    for i in range(n):
        for d2 in range(-1, 2):
            for d1 in range(-1, 2):
                for d0 in range(-1, 2):
                    key = (c0[i] + 1 + d0) + n0 * ((c1[i] + 1 + d1) + n1 * (c2[i] + 1 + d2))
                    start = np.searchsorted(sorted_keys, key, side="left")
                    stop = np.searchsorted(sorted_keys, key, side="right")
                    for k in range(start, stop):
                        j = order[k]
                        if j <= i:
                            continue
                        dx = x[j, 0] - x[i, 0]
                        dy = x[j, 1] - x[i, 1]
                        dz = x[j, 2] - x[i, 2]
                        reach = radius[i] + radius[j] + skin
                        if dx * dx + dy * dy + dz * dz < reach * reach:
                            out_i, out_j = _room_for_one(out_i, out_j, count)
                            out_i[count] = i
                            out_j[count] = j
                            count += 1
    return _sorted_pairs(out_i, out_j, count, n)


@jit(inline="always")
def _sorted_pairs(out_i, out_j, count, n):
    """The first ``count`` (i, j) of the buffers as a (count, 2) int64 array sorted by (i, j)."""
    pairs = np.empty((count, 2), np.int64)
    pair_order = np.argsort(out_i[:count] * n + out_j[:count], kind="mergesort")
    for p in range(count):
        pairs[p, 0] = out_i[pair_order[p]]
        pairs[p, 1] = out_j[pair_order[p]]
    return pairs


@jit(inline="always")
def _room_for_one(out_i, out_j, count):
    """The pair buffers (int64), doubled when full so that index ``count`` can be written."""
    if count < out_i.shape[0]:
        return out_i, out_j
    grown_i = np.empty(2 * out_i.shape[0], np.int64)
    grown_j = np.empty(2 * out_j.shape[0], np.int64)
    grown_i[:count] = out_i[:count]
    grown_j[:count] = out_j[:count]
    return grown_i, grown_j


@jit(inline="always")
def closest_approach_squared(x, v, i, j, h):
    """Smallest |x_j − x_i + t (v_j − v_i)|² for t ∈ [0, h] (straight relative motion); x, v (N, 3)."""
    r0 = x[j, 0] - x[i, 0]
    r1 = x[j, 1] - x[i, 1]
    r2 = x[j, 2] - x[i, 2]
    d0 = v[j, 0] - v[i, 0]
    d1 = v[j, 1] - v[i, 1]
    d2 = v[j, 2] - v[i, 2]
    dd = d0 * d0 + d1 * d1 + d2 * d2
    s = 0.0
    if dd > 0.0:
        s = min(max(-(r0 * d0 + r1 * d1 + r2 * d2) / dd, 0.0), h)
    c0 = r0 + s * d0
    c1 = r1 + s * d1
    c2 = r2 + s * d2
    return c0 * c0 + c1 * c1 + c2 * c2


# A swept box spanning more cells than this is tested against every box instead of being binned (a
# particle crossing the droplet in one step would otherwise fill a slab of cells).
SWEPT_BIN_MAX_CELLS = 64
# Sweep and prune while it scans at most this many candidates per particle, else the grid.
SWEEP_MAX_CANDIDATES = 32
SWEPT_AUTO, SWEPT_SWEEP, SWEPT_GRID = 0, 1, 2


def swept_neighbour_pairs(x, v, radius, h, skin, method=SWEPT_AUTO):
    """Pairs (P, 2) int64, i < j, sorted, whose distance comes below r_i + r_j + skin at some time in
    [0, h] when every particle moves on x + t v (v (N, 3), any common frame: only differences count).

    Continuous-collision broad phase on swept boxes — each particle's segment grown by r + skin/2 —
    in the frame of the mean velocity (a falling droplet's common motion would stretch every box along
    the fall), then the exact test (closest approach of the linear relative motion, original v).
    Two broad phases, the same pairs (``method``; auto picks by the sweep's measured cost):

    * sweep and prune: boxes sorted by their lower end on the axis of largest spread, each scanned
      against the boxes that start before it ends — O(N log N) and cheapest while that scan is short
      (small droplets, tails); it grows as N^{5/3} in a compact droplet (every particle scans a slab);
    * grid (when the sweep would scan more than SWEEP_MAX_CANDIDATES per particle): boxes binned
      into the uniform cells they overlap, tested per cell, a pair only in the cell of the low corner
      of the two boxes' intersection — O(N); boxes over SWEPT_BIN_MAX_CELLS cells are tested against all.

    A Python function over compiled parts, because the grid and the scan run in parallel: a cached jit
    function that calls a parallel one segfaulted when loaded from Numba's cache in a new process (Numba
    0.68, seen in tests/run/test_locks.py).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    v = np.ascontiguousarray(v, dtype=np.float64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    n = x.shape[0]
    if n < 2:
        return np.empty((0, 2), np.int64)
    lo, hi, travel, axis, order = _swept_boxes(x, v, radius, h, skin)
    scans = _sweep_scans(lo, hi, order, axis)
    if method == SWEPT_AUTO:
        method = SWEPT_SWEEP if int(scans.sum()) <= SWEEP_MAX_CANDIDATES * n else SWEPT_GRID
    if method == SWEPT_SWEEP:
        out_i, out_j, count = _sweep_and_prune(x, v, radius, h, skin, lo, hi, order, axis)
    else:
        out_i, out_j, count = _grid_pairs(x, v, radius, h, skin, lo, hi, travel / n)
    return _sorted_pairs_of(out_i, out_j, count, n)


@jit
def _swept_boxes(x, v, radius, h, skin):
    """The swept boxes (lo, hi (N, 3)) in the frame of the mean velocity, the summed longest travel, the axis of
    largest spread and the boxes' order by lower end on it."""
    n = x.shape[0]
    mean = np.zeros(3)
    for i in range(n):
        for k in range(3):
            mean[k] += v[i, k]
    for k in range(3):
        mean[k] /= n
    lo = np.empty((n, 3))
    hi = np.empty((n, 3))
    travel = 0.0
    for i in range(n):
        # the guard keeps the boxes conservative against the rounding of the frame change
        grow = (radius[i] + 0.5 * skin) * (1.0 + 1e-9)
        longest = 0.0
        for k in range(3):
            a = x[i, k]
            b = x[i, k] + h * (v[i, k] - mean[k])
            longest = max(longest, abs(b - a))
            lo[i, k] = min(a, b) - grow
            hi[i, k] = max(a, b) + grow
        travel += longest
    axis = 0
    widest = -1.0
    for k in range(3):
        spread = hi[:, k].max() - lo[:, k].min()
        if spread > widest:
            widest = spread
            axis = k
    order = np.argsort(lo[:, axis], kind="mergesort")
    return lo, hi, travel, axis, order


@jit
def _sorted_pairs_of(out_i, out_j, count, n):
    return _sorted_pairs(out_i, out_j, count, n)


@jit(parallel=True)
def _sweep_scans(lo, hi, order, axis):
    """Per row a of sweep and prune: how many boxes start after box order[a] and before it ends (n,)."""
    n = order.shape[0]
    starts = np.empty(n)
    for a in range(n):
        starts[a] = lo[order[a], axis]
    scans = np.empty(n, np.int64)
    for a in prange(n):
        scans[a] = np.searchsorted(starts, hi[order[a], axis], side="right") - a - 1
    return scans


@jit
def _sweep_and_prune(x, v, radius, h, skin, lo, hi, order, axis):
    """Candidate pairs of `swept_neighbour_pairs` by sweep and prune on ``axis`` (order: boxes by
    lower end); returns the pair buffers and their count. Serial: sweep and prune is picked where every
    row's scan is short, and a parallel version (rows in parallel, each into its own region) measured 2x
    slower on one thread and no faster on two (N0 = 10^4 droplet state, forced sweep)."""
    n = x.shape[0]
    count = 0
    out_i = np.empty(16 * n, np.int64)
    out_j = np.empty(16 * n, np.int64)
    for a in range(n):
        i = order[a]
        for b in range(a + 1, n):
            j = order[b]
            if lo[j, axis] > hi[i, axis]:
                break
            # the box and reach tests are written out in each loop: as inlined boolean helpers the
            # loops measured ~10x slower (Numba 0.68)
            if (lo[j, 0] > hi[i, 0] or lo[i, 0] > hi[j, 0] or lo[j, 1] > hi[i, 1] or lo[i, 1] > hi[j, 1]
                    or lo[j, 2] > hi[i, 2] or lo[i, 2] > hi[j, 2]):
                continue
            reach = radius[i] + radius[j] + skin
            if closest_approach_squared(x, v, i, j, h) < reach * reach:
                out_i, out_j = _room_for_one(out_i, out_j, count)
                out_i[count] = min(i, j)
                out_j[count] = max(i, j)
                count += 1
    return out_i, out_j, count


@jit(inline="always")
def _grid_cell(x, v, radius, h, skin, lo, hi, keys, owner, order, start, stop, cells, origin, cell, out_i, out_j, at):
    """The grid's cell of the sorted entries [start, stop): its box pairs whose intersection's low corner lies
    in it and that pass the exact test, stored from index ``at``. Returns their count."""
    key = keys[order[start]]
    c0 = key % cells[0]
    c1 = (key // cells[0]) % cells[1]
    c2 = key // (cells[0] * cells[1])
    count = 0
    for a in range(start, stop):
        i = owner[order[a]]
        for b in range(a + 1, stop):
            j = owner[order[b]]
            if (lo[j, 0] > hi[i, 0] or lo[i, 0] > hi[j, 0] or lo[j, 1] > hi[i, 1] or lo[i, 1] > hi[j, 1]
                    or lo[j, 2] > hi[i, 2] or lo[i, 2] > hi[j, 2]):
                continue
            # report the pair only in the cell of the intersection's low corner
            if (int((max(lo[i, 0], lo[j, 0]) - origin[0]) / cell) != c0
                    or int((max(lo[i, 1], lo[j, 1]) - origin[1]) / cell) != c1
                    or int((max(lo[i, 2], lo[j, 2]) - origin[2]) / cell) != c2):
                continue
            reach = radius[i] + radius[j] + skin
            if closest_approach_squared(x, v, i, j, h) < reach * reach:
                out_i[at + count] = min(i, j)
                out_j[at + count] = max(i, j)
                count += 1
    return count


@jit(parallel=True)
def _grid_pairs(x, v, radius, h, skin, lo, hi, mean_travel):
    """Candidate pairs of `swept_neighbour_pairs` on a uniform grid; returns the pair buffers and
    their count."""
    n = x.shape[0]
    widest_grow = 0.0
    for i in range(n):
        widest_grow = max(widest_grow, radius[i] + 0.5 * skin)
    # cells as wide as a resting box plus the mean travel: most boxes span 1–2 cells per axis
    cell = 2.0 * widest_grow + mean_travel
    if not cell > 0.0:  # points that do not move: any cell size is right
        cell = 1.0
    origin = np.empty(3)
    cells = np.empty(3, np.int64)
    for k in range(3):
        origin[k] = lo[:, k].min()
        cell = max(cell, (hi[:, k].max() - origin[k]) / 2.0**20)  # ≤ 2^20 cells per axis: the key fits 63 bits
    for k in range(3):
        cells[k] = int((hi[:, k].max() - origin[k]) / cell) + 1
    first = np.empty((n, 3), np.int64)
    last = np.empty((n, 3), np.int64)
    binned = np.zeros(n, np.bool_)
    entries = 0
    for i in range(n):
        span = 1
        for k in range(3):
            first[i, k] = int((lo[i, k] - origin[k]) / cell)
            last[i, k] = min(int((hi[i, k] - origin[k]) / cell), cells[k] - 1)
            span *= last[i, k] - first[i, k] + 1
        if span <= SWEPT_BIN_MAX_CELLS:
            binned[i] = True
            entries += span
    keys = np.empty(entries, np.int64)
    owner = np.empty(entries, np.int64)
    e = 0
    for i in range(n):
        if not binned[i]:
            continue
        for c2 in range(first[i, 2], last[i, 2] + 1):
            for c1 in range(first[i, 1], last[i, 1] + 1):
                for c0 in range(first[i, 0], last[i, 0] + 1):
                    keys[e] = c0 + cells[0] * (c1 + cells[1] * c2)
                    owner[e] = i
                    e += 1
    order = _argsort_keys(keys, cells[0] * cells[1] * cells[2])
    # the runs of equal keys (one cell each)
    runs = np.empty(entries + 1, np.int64)
    n_runs = 0
    for e in range(entries):
        if e == 0 or keys[order[e]] != keys[order[e - 1]]:
            runs[n_runs] = e
            n_runs += 1
    runs[n_runs] = entries
    # one pass over the cells in parallel, each writing into its own region (room for all its candidate pairs),
    # then the regions packed in cell order: the same buffers whatever the thread count
    room = np.zeros(n_runs + 1, np.int64)
    for r in range(n_runs):
        m = runs[r + 1] - runs[r]
        room[r + 1] = room[r] + m * (m - 1) // 2
    region_i = np.empty(max(room[n_runs], 1), np.int64)
    region_j = np.empty(max(room[n_runs], 1), np.int64)
    found = np.zeros(n_runs, np.int64)
    for r in prange(n_runs):
        found[r] = _grid_cell(x, v, radius, h, skin, lo, hi, keys, owner, order, runs[r], runs[r + 1], cells, origin,
                              cell, region_i, region_j, room[r])
    count = 0
    for r in range(n_runs):
        count += found[r]
    out_i = np.empty(max(16 * n, count + 1), np.int64)
    out_j = np.empty(max(16 * n, count + 1), np.int64)
    count = 0
    for r in range(n_runs):
        for q in range(room[r], room[r] + found[r]):
            out_i[count] = region_i[q]
            out_j[count] = region_j[q]
            count += 1
    for i in range(n):
        if binned[i]:
            continue
        for j in range(n):
            if j == i or (not binned[j] and j < i):
                continue
            if (lo[j, 0] > hi[i, 0] or lo[i, 0] > hi[j, 0] or lo[j, 1] > hi[i, 1] or lo[i, 1] > hi[j, 1]
                    or lo[j, 2] > hi[i, 2] or lo[i, 2] > hi[j, 2]):
                continue
            reach = radius[i] + radius[j] + skin
            if closest_approach_squared(x, v, i, j, h) < reach * reach:
                out_i, out_j = _room_for_one(out_i, out_j, count)
                out_i[count] = min(i, j)
                out_j[count] = max(i, j)
                count += 1
    return out_i, out_j, count


@jit
def _argsort_keys(keys, bound):
    """Stable argsort of non-negative int64 keys < bound: LSD radix sort, 8 bits per pass, as many
    passes as bound has bytes (Numba's argsort costs ~45 ns per key at a few thousand keys)."""
    m = keys.shape[0]
    order = np.arange(m)
    scratch = np.empty(m, np.int64)
    counts = np.empty(257, np.int64)
    shift = 0
    while shift < 63 and (bound - 1) >> shift > 0:
        counts[:] = 0
        for e in range(m):
            counts[((keys[order[e]] >> shift) & 255) + 1] += 1
        for d in range(256):
            counts[d + 1] += counts[d]
        for e in range(m):
            digit = (keys[order[e]] >> shift) & 255
            scratch[counts[digit]] = order[e]
            counts[digit] += 1
        order, scratch = scratch, order
        shift += 8
    return order
