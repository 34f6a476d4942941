"""Feature lines from feature points: a projection onto local line fits, a spanning forest of
the thinned points, spur pruning and polyline tracing (see :mod:`fastfeat.lines`)."""
import math

import numpy as np
from numba import njit, prange

from .eig3 import eigvalsh3, smallest_eigvec3
from .moments import about_mean, add_offset, offset


@njit(parallel=True, cache=True)
def line_projection(pts, nbr, dist, radius, out):
    """Move each point onto the principal line of itself and its neighbours within ``radius``.

    Parameters
    ----------
    pts : (m, 3) float64 array
    nbr : (m, k) int array
        Sorted neighbour rows (self excluded).
    dist : (m, k) float array
        Their distances.
    radius : float
        Neighbours farther than this are left out (input units).
    out : (m, 3) float64 array
        The foot of each point on the line through its neighbourhood's mean along the
        neighbourhood's largest principal axis (the point itself where it has no neighbour
        within ``radius``).
    """
    for r in prange(0, pts.shape[0]):
        px, py, pz = pts[r, 0], pts[r, 1], pts[r, 2]
        n = 1.0
        s00 = s01 = s02 = s11 = s12 = s22 = sx = sy = sz = 0.0
        for j in range(nbr.shape[1]):
            if dist[r, j] > radius:
                break
            dx, dy, dz = offset(pts, nbr[r, j], px, py, pz)
            s00, s01, s02, s11, s12, s22, sx, sy, sz = add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz,
                                                                  dx, dy, dz)
            n += 1.0
        if n < 2.0:
            out[r, 0], out[r, 1], out[r, 2] = px, py, pz
            continue
        # mean relative to p, and the scatter about it
        mx, my, mz, m00, m01, m02, m11, m12, m22 = about_mean(s00, s01, s02, s11, s12, s22, sx, sy, sz, n)
        a, b, c = eigvalsh3(m00, m01, m02, m11, m12, m22)
        # the largest axis of M is the smallest of -M
        ux, uy, uz = smallest_eigvec3(-m00, -m01, -m02, -m11, -m12, -m22, -c)
        t = -(mx * ux + my * uy + mz * uz)  # p's coordinate along the line through the mean
        out[r, 0] = px + mx + t * ux
        out[r, 1] = py + my + t * uy
        out[r, 2] = pz + mz + t * uz


@njit(cache=True)
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True)
def spanning_forest(n, u, v, keep):
    """Kruskal's minimum spanning forest of ``n`` nodes over candidate edges ``(u[e], v[e])``
    given shortest first: ``keep[e]`` is set for the edges of the forest."""
    parent = np.arange(n)
    for e in range(u.shape[0]):
        a = _root(parent, u[e])
        b = _root(parent, v[e])
        keep[e] = a != b
        if a != b:
            parent[max(a, b)] = min(a, b)


@njit(cache=True)
def _csr(n, u, v, alive):
    deg = np.zeros(n, np.int64)
    for e in range(u.shape[0]):
        if alive[e]:
            deg[u[e]] += 1
            deg[v[e]] += 1
    start = np.zeros(n + 1, np.int64)
    for i in range(n):
        start[i + 1] = start[i] + deg[i]
    fill = start[:-1].copy()
    adj = np.empty(start[n], np.int64)  # edge ids
    for e in range(u.shape[0]):
        if alive[e]:
            adj[fill[u[e]]] = e
            fill[u[e]] += 1
            adj[fill[v[e]]] = e
            fill[v[e]] += 1
    return start, adj, deg


@njit(cache=True)
def _next_edge(start, adj, ok, node, prev):
    """The first edge at ``node`` other than ``prev`` with ``ok[e]`` set, or -1."""
    for a in range(start[node], start[node + 1]):
        e = adj[a]
        if ok[e] and e != prev:
            return e
    return -1


@njit(cache=True)
def prune_spurs(n, u, v, length, min_length, alive):
    """Remove, once, every branch from a leaf to the first junction (a node of degree 3 or
    more) shorter than ``min_length``: the side twigs a band of feature points leaves on its
    spanning tree.  ``alive`` (per edge) is cleared for the removed edges."""
    start, adj, deg = _csr(n, u, v, alive)
    cut = np.zeros(u.shape[0], np.bool_)
    for leaf in range(n):
        if deg[leaf] != 1:
            continue
        node, prev, total = leaf, np.int64(-1), 0.0  # not a literal -1: see fastfeat.kernels
        while True:
            nxt = _next_edge(start, adj, alive, node, prev)
            if nxt < 0:  # walked a whole chain to another leaf: not a spur
                total = math.inf
                break
            total += length[nxt]
            node = v[nxt] if u[nxt] == node else u[nxt]
            prev = nxt
            if deg[node] >= 3 or total >= min_length:
                break
        if total < min_length:  # cut the spur's edges, walking it again
            node, prev = leaf, np.int64(-1)
            while deg[node] < 3 or node == leaf:
                nxt = _next_edge(start, adj, alive, node, prev)
                if nxt < 0:
                    break
                cut[nxt] = True
                node = v[nxt] if u[nxt] == node else u[nxt]
                prev = nxt
    for e in range(u.shape[0]):
        if cut[e]:
            alive[e] = False


@njit(cache=True)
def trace_polylines(n, u, v, alive):
    """Split the forest of the ``alive`` edges into polylines between nodes whose degree is
    not 2.  Returns ``(nodes, offsets)``: polyline ``i`` is ``nodes[offsets[i]:offsets[i+1]]``."""
    start, adj, deg = _csr(n, u, v, alive)
    free = alive.copy()
    nodes = np.empty(2 * u.shape[0] + 1, np.int64)
    offsets = np.zeros(u.shape[0] + 1, np.int64)
    m = 0
    p = 0
    for s in range(n):
        if deg[s] == 0 or deg[s] == 2:
            continue
        for a in range(start[s], start[s + 1]):
            e = adj[a]
            if not free[e]:
                continue
            nodes[m] = s
            m += 1
            node = s
            while True:
                free[e] = False
                node = v[e] if u[e] == node else u[e]
                nodes[m] = node
                m += 1
                if deg[node] != 2:
                    break
                e = _next_edge(start, adj, free, node, e)
                if e < 0:
                    break
            p += 1
            offsets[p] = m
    return nodes[:m], offsets[:p + 1]
