"""Spatial ordering: grid cells and Morton (Z-order) codes of 3-D points."""
import numpy as np
from numba import njit, prange


@njit(cache=True)
def _spread21(v):
    # interleave the low 21 bits of v with two zero bits between each
    v = v & 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@njit(parallel=True, cache=True)
def grid_coords(points, lo, cell):
    """Integer cell of every point on a 2**21 grid starting at ``lo`` with step ``cell`` (clamped)."""
    n = points.shape[0]
    out = np.empty((n, 3), dtype=np.int32)  # 21 bits fit; half the memory of int64
    inv = 1.0 / cell
    top = (1 << 21) - 1
    for i in prange(n):
        for d in range(3):
            g = int((np.float64(points[i, d]) - lo[d]) * inv)
            if g < 0:
                g = 0
            elif g > top:
                g = top
            out[i, d] = g
    return out


@njit(parallel=True, cache=True)
def morton_codes(grid):
    """63-bit Morton codes of integer grid cells (x in the lowest bit of each triple)."""
    n = grid.shape[0]
    out = np.empty(n, dtype=np.uint64)
    for i in prange(n):
        out[i] = (_spread21(np.uint64(grid[i, 0])) | (_spread21(np.uint64(grid[i, 1])) << np.uint64(1))
                  | (_spread21(np.uint64(grid[i, 2])) << np.uint64(2)))
    return out
