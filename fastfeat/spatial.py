"""Spatial ordering of a cloud (Morton curve) for cache-friendly neighbour search."""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from fastfeat.kernels.order import grid_coords, morton_codes, radix_argsort
from fastfeat.kernels.sampling import hash_below


@dataclass
class MortonOrder:
    """A Morton sort of a cloud.

    Attributes
    ----------
    perm : (N,) int32 (int64 beyond 2**31 points)
        ``points[perm]`` is Morton-sorted.  Only locality depends on it, never a result.
    codes : (N,) uint64
        Their Morton codes, ascending.
    lo : (3,) float64
        Grid origin.
    step : float
        Finest grid step (input units).
    """

    perm: np.ndarray
    codes: np.ndarray
    lo: np.ndarray
    step: float


def morton_sort(points: np.ndarray) -> MortonOrder:
    """Sort ``points`` along a 3-D Morton (Z-order) curve.

    Parameters
    ----------
    points : (N, 3) float array
        Finite coordinates.

    Returns
    -------
    MortonOrder
    """
    lo = points.min(axis=0).astype(np.float64)
    extent = float((points.max(axis=0).astype(np.float64) - lo).max())
    step = extent / ((1 << 21) - 1)
    if not step > 0.0:  # all points equal, or a subnormal extent that underflows
        step = 1.0
    grid = grid_coords(points, lo, step)
    perm, codes = radix_argsort(morton_codes(grid), 4 * numba.get_num_threads())
    if perm.size < 2 ** 31:
        perm = perm.astype(np.int32)  # half the memory; indexing works the same
    del grid
    return MortonOrder(perm, codes, lo, step)


def morton_order(points: np.ndarray) -> np.ndarray:
    """Permutation that Morton-sorts ``points`` (see :func:`morton_sort`)."""
    return morton_sort(points).perm


def coordinate_sample(points: np.ndarray, fraction: float) -> np.ndarray:
    """Mask of a pseudo-random ``fraction`` of the points chosen from their coordinates alone.

    The choice hashes the float64 bits of (x, y, z), so it does not depend on
    point order, chunking or tiling: the same point is picked wherever it is
    processed.  Exact duplicates are picked together.

    Parameters
    ----------
    points : (N, 3) float array
    fraction : float
        Expected fraction picked, in [0, 1].

    Returns
    -------
    (N,) bool ndarray
    """
    if fraction >= 1.0:
        return np.ones(points.shape[0], dtype=bool)
    bits = np.ascontiguousarray(points, dtype=np.float64).view(np.uint64)  # no copy for float64 input
    out = np.empty(bits.shape[0], dtype=np.bool_)
    hash_below(bits, np.uint64(int(fraction * 2.0 ** 64) if fraction > 0 else 0), out)
    return out
