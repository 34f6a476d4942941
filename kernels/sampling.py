"""Poisson-disk thinning (greedy dart throwing: of a dense sample, and of a cloud by grid cells)
and coordinate-hash sampling."""
import numpy as np
from numba import njit, prange


@njit(cache=True)
def poisson_thin(order, nbr, nbr_d2, r2):
    """Keep points in ``order`` unless a kept point lies within sqrt(r2).

    ``nbr[i]``/``nbr_d2[i]`` list candidate neighbours of point i and their
    squared distances (as many as can lie within the radius; -1 padding).
    Returns a bool mask of kept points.  Sequential by design: the result is
    a pure function of ``order``.
    """
    n = order.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    blocked = np.zeros(n, dtype=np.bool_)
    for t in range(n):
        i = order[t]
        if blocked[i]:
            continue
        keep[i] = True
        for j in range(nbr.shape[1]):
            c = nbr[i, j]
            if c >= 0 and nbr_d2[i, j] < r2:
                blocked[c] = True
    return keep


@njit(cache=True)
def _splitmix(x):
    # every constant uint64: mixed int64/uint64 arithmetic would go through float64
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True)
def _row_hash(bits, i):
    """The splitmix64 hash chain of row ``i``'s three 64-bit words (float64 coordinates viewed
    as uint64; -0.0 counted as +0.0)."""
    neg_zero = np.uint64(0x8000000000000000)
    h = np.uint64(0)
    for a in range(3):
        b = bits[i, a]
        if b == neg_zero:
            b = np.uint64(0)
        h = _splitmix(h ^ b)
    return h


@njit(parallel=True, cache=True)
def hash_below(bits, limit, out):
    """``out[i]``: whether row ``i``'s coordinate hash (:func:`_row_hash`) is below ``limit``."""
    for i in prange(0, bits.shape[0]):
        out[i] = _row_hash(bits, i) < limit


@njit(parallel=True, cache=True)
def row_hashes(bits, out):
    """``out[i]``: row ``i``'s coordinate hash (:func:`_row_hash`)."""
    for i in prange(0, bits.shape[0]):
        out[i] = _row_hash(bits, i)


THIN_CELL_KEEP = 8  # kept points at least r apart in a half-open cube of side r: fewer than 8


@njit(cache=True)
def thin_in_cells(pts, order, cell, r2):
    """Greedy Poisson-disk thinning: points in ``order`` are kept unless a kept point lies
    within sqrt(``r2``).  ``cell`` (n, 3) int64: each point's grid cell of side sqrt(r2)
    (non-negative), so every point within the radius lies in one of the 27 cells around.
    Returns a bool mask of kept points; sequential by design (a pure function of ``order``)."""
    n = pts.shape[0]
    keep = np.zeros(n, np.bool_)
    if n == 0:
        return keep
    ny = cell[:, 1].max() + 3
    nz = cell[:, 2].max() + 3
    key = ((cell[:, 0] + 1) * ny + cell[:, 1] + 1) * nz + cell[:, 2] + 1  # +1: neighbours stay >= 0
    ukey = np.unique(key)
    kept = np.full((ukey.shape[0], THIN_CELL_KEEP), -1, np.int64)  # per cell, its kept points
    slot = np.searchsorted(ukey, key)
    for t in range(n):
        i = order[t]
        if _near_kept(pts, i, key[i], ukey, kept, ny, nz, r2):
            continue
        keep[i] = True
        for m in range(THIN_CELL_KEEP):
            if kept[slot[i], m] < 0:
                kept[slot[i], m] = i
                break
    return keep


@njit(cache=True)
def _near_kept(pts, i, key, ukey, kept, ny, nz, r2):
    """Whether a kept point of the 27 cells around cell ``key`` lies within sqrt(``r2``) of point ``i``."""
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-1, 2):
                kk = key + (dx * ny + dy) * nz + dz
                c = np.searchsorted(ukey, kk)
                if c >= ukey.shape[0] or ukey[c] != kk:
                    continue
                for m in range(THIN_CELL_KEEP):
                    j = kept[c, m]
                    if j < 0:
                        break
                    ex = pts[j, 0] - pts[i, 0]
                    ey = pts[j, 1] - pts[i, 1]
                    ez = pts[j, 2] - pts[i, 2]
                    if ex * ex + ey * ey + ez * ez < r2:
                        return True
    return False
