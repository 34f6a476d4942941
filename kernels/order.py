"""Spatial ordering: grid cells and Morton (Z-order) codes of 3-D points."""
import numpy as np
from numba import njit, prange


@njit(cache=True)
def _spread21(v):
    # interleave the low 21 bits of v with two zero bits between each.  Every constant is
    # uint64: with int64 literals Numba types the result int64, and an int64 code compared
    # with the uint64 cell codes goes through float64, which is inexact from 2**53 (levels >= 18)
    v = np.uint64(v) & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


@njit(cache=True)
def fine_cell(x, lo, inv):
    """Cell of coordinate ``x`` on the 2**21 grid from ``lo`` with step ``1 / inv`` (clamped)."""
    g = (x - lo) * inv
    top = (1 << 21) - 1
    # clamp in floating point: int() of a NaN or an out-of-range float is undefined
    if not g >= 0.0:
        return 0
    return top if g >= top else int(g)


@njit(parallel=True, cache=True)
def grid_coords(points, lo, cell):
    """Integer cell of every point on a 2**21 grid starting at ``lo`` with step ``cell`` (clamped)."""
    n = points.shape[0]
    out = np.empty((n, 3), dtype=np.int32)  # 21 bits fit; half the memory of int64
    inv = 1.0 / cell
    for i in prange(0, n):
        for d in range(3):
            out[i, d] = fine_cell(np.float64(points[i, d]), lo[d], inv)
    return out


@njit(parallel=True, cache=True)
def morton_codes(grid):
    """63-bit Morton codes of integer grid cells (x in the lowest bit of each triple)."""
    n = grid.shape[0]
    out = np.empty(n, dtype=np.uint64)
    for i in prange(0, n):
        out[i] = (_spread21(np.uint64(grid[i, 0])) | (_spread21(np.uint64(grid[i, 1])) << np.uint64(1))
                  | (_spread21(np.uint64(grid[i, 2])) << np.uint64(2)))
    return out


_RADIX_BITS = 11
_RADIX = 1 << _RADIX_BITS


@njit(cache=True)
def _count_digits(keys, sh, hist, b, lo, hi):
    """Row ``b`` of ``hist``: how many of ``keys[lo:hi]`` have each digit at bit ``sh``."""
    for d in range(_RADIX):
        hist[b, d] = 0
    for i in range(lo, hi):
        hist[b, (keys[i] >> sh) & np.uint64(_RADIX - 1)] += 1


@njit(cache=True)
def _scatter_digits(keys, perm, sh, hist, b, lo, hi, keys2, perm2):
    """Move ``keys[lo:hi]`` and ``perm[lo:hi]`` to the slots ``hist[b]`` gives their digits
    (advancing them): the stable scatter of one radix pass."""
    for i in range(lo, hi):
        d = (keys[i] >> sh) & np.uint64(_RADIX - 1)
        j = hist[b, d]
        hist[b, d] = j + 1
        keys2[j] = keys[i]
        perm2[j] = perm[i]


@njit(parallel=True, cache=True)
def radix_argsort(codes, blocks):
    """Stable argsort of uint64 ``codes`` (least-significant-digit radix sort, 11-bit digits).

    Each pass counts digits per block in parallel, turns the counts into
    block-ordered offsets, and scatters every block in parallel; blocks keep
    their order, so equal codes keep their input order (the result equals
    ``np.argsort(codes, kind="stable")``).  Digits every code shares are skipped.

    Parameters
    ----------
    codes : (N,) uint64 array
    blocks : int
        Parallel blocks per pass (a few per thread).

    Returns
    -------
    perm : (N,) int64
        The permutation.
    sorted_codes : (N,) uint64
        ``codes[perm]``.
    """
    n = codes.shape[0]
    nb = max(1, min(blocks, n))
    keys = codes.copy()
    perm = np.arange(n)
    keys2 = np.empty_like(keys)
    perm2 = np.empty_like(perm)
    hist = np.zeros((nb, _RADIX), dtype=np.int64)
    for shift in range(0, 64, _RADIX_BITS):
        sh = np.uint64(shift)
        for b in prange(0, nb):
            _count_digits(keys, sh, hist, b, b * n // nb, (b + 1) * n // nb)
        total = 0
        same = False
        for d in range(_RADIX):
            col = 0
            for b in range(nb):
                col += hist[b, d]
            if col == n:
                same = True  # every code has this digit: the pass would not move anything
            for b in range(nb):
                c = hist[b, d]
                hist[b, d] = total
                total += c
        if same:
            continue
        for b in prange(0, nb):
            _scatter_digits(keys, perm, sh, hist, b, b * n // nb, (b + 1) * n // nb, keys2, perm2)
        keys, keys2 = keys2, keys
        perm, perm2 = perm2, perm
    return perm, keys


@njit(parallel=True, cache=True)
def gather_points(points, perm, out):
    """``out[:] = points[perm]`` (``out`` float64 (m, 3)), in parallel: random reads are
    latency-bound, so two threads keep twice the misses in flight.  ``out`` comes from
    numpy, whose large allocations ask the kernel for huge pages (fewer TLB misses in
    every later pass over the sorted points)."""
    m = perm.shape[0]
    for i in prange(0, m):
        j = perm[i]
        out[i, 0] = points[j, 0]
        out[i, 1] = points[j, 1]
        out[i, 2] = points[j, 2]


@njit(parallel=True, cache=True)
def scatter_back(values, perm, out):
    """``out[perm] = values`` in parallel for (N, W) rows (``perm`` a permutation; a 1-D array as
    its (N, 1) view).  Element by element: a row slice's assignment took 3-4 s to compile."""
    w = values.shape[1]
    for i in prange(0, perm.shape[0]):
        r = perm[i]
        if w == 1:  # a column alone (the loop over one ran 2.6x slower)
            out[r, 0] = values[i, 0]
        else:
            for j in range(w):
                out[r, j] = values[i, j]
