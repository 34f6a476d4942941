"""Neighbour rows: exact float64 distances and an order-independent tie-break.

A kd-tree returns each query's candidates roughly sorted.  These kernels
recompute squared distances in float64 relative to the query point, drop the
query point itself, and sort every row by the key ``(d2, x, y, z, index)`` of
the neighbour.  Equal-distance neighbours are thus ordered by their coordinates,
never by their index, so results do not depend on the input's point order.
"""
import numpy as np
from numba import njit, prange

from .moments import offset, point


@njit(cache=True)
def row_blocks(m):
    """``(blocks, rows per block)``: m rows cut into at most 64 runs of consecutive rows, so a
    parallel loop over the blocks allocates its scratch once a block, not once a row."""
    blocks = min(m, 64)
    return blocks, (m + blocks - 1) // blocks if blocks else 0


@njit(cache=True)
def _key_less(d2a, pa, d2b, pb, pts):
    if d2a != d2b:
        return d2a < d2b
    for c in range(3):
        xa = pts[pa, c]
        xb = pts[pb, c]
        if xa != xb:
            return xa < xb
    # identical points: by index, only so that every path orders them alike
    # (they contribute identically, so no result depends on it)
    return pa < pb


@njit(parallel=True, cache=True)
def prepare_rows(pts, query, cand, width, exhaustive, out_idx, out_d2, out_count, out_open):
    """Clean, sort and truncate candidate rows.

    Parameters
    ----------
    pts : (N, 3) float array
        All points (the array the candidate indices refer to).
    query : (m,) int array
        Index of the query point of each row.
    cand : (m, L) int array
        Candidate neighbour indices per row; entries outside [0, N) are ignored
        (pykdtree marks missing neighbours with N).
    width : int
        Number of neighbours to keep per row.
    exhaustive : bool
        True when the candidate rows hold every point of the cloud (so no row
        can be "open").
    out_idx : (m, width) int32 array
        Sorted neighbour indices (self removed); unused slots are -1.
    out_d2 : (m, width) float64 array
        Their squared distances.
    out_count : (m,) int64 array
        Number of valid entries per row.
    out_open : (m,) bool array
        True where the row was full and its last kept neighbour ties, at a
        non-zero distance, with the last candidate: neighbours beyond the
        candidate list could belong to the tie, so the row must be queried
        again with more candidates to be exact.
    """
    m, L = cand.shape
    npts = pts.shape[0]
    for r in prange(0, m):
        q = query[r]
        px, py, pz = point(pts, q)
        n = 0
        last_d2 = -1.0
        self_seen = False
        for j in range(L):
            c = np.int64(cand[r, j])
            if c < 0 or c >= npts:
                continue
            if c == q and not self_seen:
                self_seen = True
                continue
            dx, dy, dz = offset(pts, c, px, py, pz)
            d2 = dx * dx + dy * dy + dz * dz
            if d2 > last_d2:
                last_d2 = d2
            # insertion into the sorted prefix of length n (capped at width)
            if n < width:
                pos = n
                n += 1
            elif _key_less(d2, c, out_d2[r, width - 1], out_idx[r, width - 1], pts):
                pos = width - 1
            else:
                continue
            while pos > 0 and _key_less(d2, c, out_d2[r, pos - 1], out_idx[r, pos - 1], pts):
                out_idx[r, pos] = out_idx[r, pos - 1]
                out_d2[r, pos] = out_d2[r, pos - 1]
                pos -= 1
            out_idx[r, pos] = c
            out_d2[r, pos] = d2
        for j in range(n, width):
            out_idx[r, j] = -1
            out_d2[r, j] = np.inf
        out_count[r] = n
        out_open[r] = (not exhaustive and n == width and out_d2[r, width - 1] > 0.0
                       and out_d2[r, width - 1] >= last_d2)


@njit(cache=True)
def pack_offsets(idx, count, start, width, limit, delta, out_count, far_pos):
    """Rows as small offsets from their own point (the compact filter rows of
    :class:`fastfeat.rowstore.CompactRows`).

    Row ``r`` (point ``start + r``) keeps its first ``min(count[r], width)``
    entries as ``idx - (start + r)`` in ``delta[r]``; an offset beyond
    ``+-limit`` is stored as 0 and its flat position ``r * width + j`` goes to
    ``far_pos`` (in ascending order).  Unused entries are 0.  Returns the number
    of far positions written.
    """
    nfar = 0
    for r in range(idx.shape[0]):
        own = start + r
        used = min(count[r], width)
        out_count[r] = used
        for j in range(width):
            d = 0
            if j < used:
                d = idx[r, j] - own
                if d > limit or d < -limit:
                    far_pos[nfar] = r * width + j
                    nfar += 1
                    d = 0
            delta[r, j] = d
    return nfar


@njit(cache=True)
def dilate_rows(delta, count, far_keys, far_vals, need, out):
    """One hop of compact rows (:func:`pack_offsets`): ``out[j] = True`` for every entry ``j``
    of every row ``i`` with ``need[i]`` (``out`` starts as the caller's copy of ``need``).
    ``far_keys`` are the far entries' flat positions ``i * width + j``, ``far_vals`` their
    indices; their ``delta`` of 0 marks row ``i`` itself, which ``need`` already holds."""
    width = delta.shape[1]
    for i in range(delta.shape[0]):
        if need[i]:
            for j in range(count[i]):
                out[i + delta[i, j]] = True
    for e in range(far_keys.shape[0]):
        if need[far_keys[e] // width]:
            out[far_vals[e]] = True
