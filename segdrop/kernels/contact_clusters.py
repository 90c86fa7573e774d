"""Contact clusters: the overdamped contact sub-stepper run per connected group of touching particles.

Why: the explicit sub-stepper (`contacts.overdamped_substeps`) advances every particle of every
listed pair with one global sub-step, so one stiff pair makes the whole droplet sub-step and each
sub-step costs O(listed pairs + N). Here a fluid step h is split instead:

1. a listed pair is *active* when, moving with the held velocities, its surface gap comes within
   ``margin`` during [0, h] (closest approach of the linear relative motion, so a pair already in
   contact is active);
2. active pairs are grouped into clusters — connected components of the active-pair graph
   (union–find, labelled in particle order so the result is deterministic);
3. each cluster is gathered into its own small arrays and advanced by the very same explicit
   sub-stepper with its *own* stability-limited sub-step, clusters in parallel (each writes only its
   own particles and pairs, so the result does not depend on the thread count);
4. particles in no cluster move straight (v = held: exact, there is no force on them);
5. contact forces move cluster particles off their held paths by at most their measured deviation
   δ_i; a pair left out could only have touched if its held-path closest approach came within
   δ_i + δ_j, and any such pair makes the step start again with it active (a sufficient condition:
   no contact can be missed).

Work per sub-step is O(pairs of that cluster); allocation happens once per cluster per fluid step.
"""
from __future__ import annotations

import math

import numpy as np

from ._jit import jit, prange
from .contacts import overdamped_substeps
from .neighbours import closest_approach_squared


@jit(inline="always")
def _held_gap(x, held, radius, i, j, h):
    """Smallest surface gap of pair (i, j) during [0, h] on the held straight paths x + t·held."""
    return math.sqrt(closest_approach_squared(x, held, i, j, h)) - radius[i] - radius[j]


@jit
def active_pairs(x, held, radius, pairs, h, margin, active):
    """Mark pairs (P, 2) whose gap comes within margin during [0, h] at the held velocities (N, 3)."""
    for p in range(pairs.shape[0]):
        if _held_gap(x, held, radius, pairs[p, 0], pairs[p, 1], h) < margin:
            active[p] = True


@jit(inline="always")
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@jit
def label_clusters(n, pairs, active, cluster):
    """Cluster index (N,) per particle (−1: in no active pair), labelled in order of the smallest
    particle index of each cluster. Returns the number of clusters."""
    parent = np.arange(n)
    touched = np.zeros(n, np.bool_)
    for p in range(pairs.shape[0]):
        if active[p]:
            a = _root(parent, pairs[p, 0])
            b = _root(parent, pairs[p, 1])
            touched[pairs[p, 0]] = True
            touched[pairs[p, 1]] = True
            if a != b:
                parent[max(a, b)] = min(a, b)
    label = -np.ones(n, np.int64)
    count = 0
    for i in range(n):
        cluster[i] = -1
        if touched[i]:
            r = _root(parent, i)
            if label[r] < 0:
                label[r] = count
                count += 1
            cluster[i] = label[r]
    return count


@jit(parallel=True)
def clustered_overdamped_substeps(x, held, diameter, radius, fluid_spin, pairs, active, spring, twist, eps, elasticity,
                                  poisson, friction, twisting, h, safety, max_substeps, force, torque, omega, cluster,
                                  n_clusters, cluster_steps, cluster_worst, deviation, redo):
    """Advance x (N, 3) over h: clusters by the explicit sub-stepper, everyone else straight.

    pairs (P, 2), active (P,) bool, cluster (N,) int from `label_clusters`. Per-cluster sub-steps
    (−1: max_substeps exceeded) and max overlap / d̄ go to cluster_steps, cluster_worst (n_clusters,).
    Inactive pairs' springs are reset (they are not in contact during the step). force, torque, omega
    (N, 3) hold the final contact forces/torques and spins as the explicit sub-stepper leaves them;
    deviation (N,) each particle's largest distance from its held path (0 outside clusters).
    Only clusters with ``redo`` (n_clusters,) set are advanced; the others keep what x, spring, force …
    already hold (a restart redoes only the clusters that changed).
    """
    n = x.shape[0]
    # CSR layout: members and active pairs of each cluster, in index order
    member_start = np.zeros(n_clusters + 1, np.int64)
    pair_start = np.zeros(n_clusters + 1, np.int64)
    for i in range(n):
        if cluster[i] >= 0:
            member_start[cluster[i] + 1] += 1
    for p in range(pairs.shape[0]):
        if active[p]:
            pair_start[cluster[pairs[p, 0]] + 1] += 1
    for c in range(n_clusters):
        member_start[c + 1] += member_start[c]
        pair_start[c + 1] += pair_start[c]
    members = np.empty(member_start[n_clusters], np.int64)
    local = np.empty(n, np.int64)
    fill = member_start[:-1].copy()
    for i in range(n):
        c = cluster[i]
        if c >= 0:
            local[i] = fill[c] - member_start[c]
            members[fill[c]] = i
            fill[c] += 1
    cluster_pairs = np.empty(pair_start[n_clusters], np.int64)
    fill = pair_start[:-1].copy()
    for p in range(pairs.shape[0]):
        if active[p]:
            c = cluster[pairs[p, 0]]
            cluster_pairs[fill[c]] = p
            fill[c] += 1
        else:
            spring[p, 0] = 0.0
            spring[p, 1] = 0.0
            spring[p, 2] = 0.0
            twist[p] = 0.0
    for i in range(n):
        if cluster[i] < 0:
            for k in range(3):
                x[i, k] += h * held[i, k]
                force[i, k] = 0.0
                torque[i, k] = 0.0
                omega[i, k] = fluid_spin[i, k]
            deviation[i] = 0.0
    for c in prange(n_clusters):
        if not redo[c]:
            continue
        m0 = member_start[c]
        m = member_start[c + 1] - m0
        p0 = pair_start[c]
        q = pair_start[c + 1] - p0
        lx = np.empty((m, 3))
        lheld = np.empty((m, 3))
        lspin = np.empty((m, 3))
        ld = np.empty(m)
        lr = np.empty(m)
        for a in range(m):
            i = members[m0 + a]
            ld[a] = diameter[i]
            lr[a] = radius[i]
            for k in range(3):
                lx[a, k] = x[i, k]
                lheld[a, k] = held[i, k]
                lspin[a, k] = fluid_spin[i, k]
        lpairs = np.empty((q, 2), np.int64)
        lspring = np.empty((q, 3))
        ltwist = np.empty(q)
        for b in range(q):
            p = cluster_pairs[p0 + b]
            lpairs[b, 0] = local[pairs[p, 0]]
            lpairs[b, 1] = local[pairs[p, 1]]
            ltwist[b] = twist[p]
            for k in range(3):
                lspring[b, k] = spring[p, k]
        lforce = np.empty((m, 3))
        ltorque = np.empty((m, 3))
        lomega = np.empty((m, 3))
        ldev = np.empty(m)
        steps, _, worst = overdamped_substeps(lx, lheld, ld, lr, lspin, lpairs, lspring, ltwist, eps, elasticity,
                                              poisson, friction, twisting, h, safety, max_substeps, lforce, ltorque,
                                              lomega, ldev)
        cluster_steps[c] = steps
        cluster_worst[c] = worst
        for a in range(m):
            i = members[m0 + a]
            deviation[i] = ldev[a]
            for k in range(3):
                x[i, k] = lx[a, k]
                force[i, k] = lforce[a, k]
                torque[i, k] = ltorque[a, k]
                omega[i, k] = lomega[a, k]
        for b in range(q):
            p = cluster_pairs[p0 + b]
            twist[p] = ltwist[b]
            for k in range(3):
                spring[p, k] = lspring[b, k]


@jit
def missed_contacts(x, held, radius, pairs, active, h, deviation):
    """Mark inactive pairs that may have touched: held-path closest approach gap < δ_i + δ_j
    (`deviation` (N,)). Returns how many were marked."""
    count = 0
    for p in range(pairs.shape[0]):
        if not active[p]:
            i = pairs[p, 0]
            j = pairs[p, 1]
            slack = deviation[i] + deviation[j]
            if slack > 0.0 and _held_gap(x, held, radius, i, j, h) < slack:
                active[p] = True
                count += 1
    return count


def clustered_substeps(x, held, diameter, radius, fluid_spin, pairs, spring, twist, eps, elasticity, poisson, friction,
                       twisting, h, safety, max_substeps, margin, force, torque, omega):
    """One fluid step of the clustered contact integrator (module doc), restarting with a missed pair
    added until no inactive listed pair overlaps at the end (at most once per pair; usually never).

    Arrays as in `contacts.overdamped_substeps`; spring (P, 3) and twist (P,) are updated in place.
    Returns (x_new (N, 3), most sub-steps of any cluster (−1: max_substeps exceeded), sub-steps summed
    over clusters, max overlap / d̄, restarts).
    """
    n = len(x)
    active = np.zeros(len(pairs), np.bool_)
    active_pairs(x, held, radius, pairs, h, margin, active)
    cluster = np.empty(n, np.int64)
    spring0, twist0 = spring.copy(), twist.copy()
    x_new = np.array(x, dtype=float, copy=True)
    deviation = np.zeros(n)
    n_clusters = label_clusters(n, pairs, active, cluster)
    redo = np.ones(n_clusters, np.bool_)
    steps = np.zeros(n_clusters, np.int64)
    worst = np.zeros(n_clusters)
    restarts = 0
    while True:
        clusters_run = redo.copy()
        clustered_overdamped_substeps(x_new, held, diameter, radius, fluid_spin, pairs, active, spring, twist, eps,
                                      elasticity, poisson, friction, twisting, h, safety, max_substeps, force, torque,
                                      omega, cluster, n_clusters, steps, worst, deviation, clusters_run)
        overlap = float(worst.max()) if n_clusters else 0.0
        if n_clusters and steps.min() < 0:
            return x_new, -1, int(steps[steps > 0].sum()), overlap, restarts
        was_active = active.copy()
        if not missed_contacts(x, held, radius, pairs, active, h, deviation):
            most = int(steps.max()) if n_clusters else 0
            return x_new, most, int(steps.sum()), overlap, restarts
        restarts += 1
        # only the clusters that the newly active pairs touch are redone; the others keep their result
        old_cluster, old_steps, old_worst = cluster.copy(), steps, worst
        n_clusters = label_clusters(n, pairs, active, cluster)
        fresh = pairs[active & ~was_active]
        redo = np.zeros(n_clusters, np.bool_)
        redo[cluster[fresh[:, 0]]] = True
        steps = np.zeros(n_clusters, np.int64)
        worst = np.zeros(n_clusters)
        members = cluster >= 0
        first = np.full(n_clusters, -1, np.int64)  # a member of each cluster, to find its old label
        first[cluster[members][::-1]] = np.nonzero(members)[0][::-1]
        clean = ~redo
        if clean.any():
            steps[clean] = old_steps[old_cluster[first[clean]]]
            worst[clean] = old_worst[old_cluster[first[clean]]]
        reset = ~members | redo[np.maximum(cluster, 0)]
        x_new[reset] = x[reset]  # the kernel moves free particles again and re-integrates dirty clusters
        dirty_pairs = redo[np.maximum(cluster[pairs[:, 0]], 0)] & (cluster[pairs[:, 0]] >= 0)
        spring[dirty_pairs] = spring0[dirty_pairs]
        twist[dirty_pairs] = twist0[dirty_pairs]
