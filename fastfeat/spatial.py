"""Spatial ordering of a cloud (Morton curve) for cache-friendly neighbour search."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from fastfeat.kernels.knn_grid import count_cells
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


def morton_sort(points: np.ndarray, cell_fill: float | None = None) -> MortonOrder:
    """Sort ``points`` along a 3-D Morton (Z-order) curve.

    Parameters
    ----------
    points : (N, 3) float array
        Finite coordinates.
    cell_fill : float, optional
        Points per occupied cell a neighbour grid over these codes should hold
        at its finest sufficient level: the grid step is then stretched by up
        to 2x so that level's cells hold about 1.2 times this many, whatever
        the extent (see :func:`_fill_stretch`).  Only speed depends on it.

    Returns
    -------
    MortonOrder
    """
    lo = points.min(axis=0).astype(np.float64)
    extent = float((points.max(axis=0).astype(np.float64) - lo).max())
    step = extent / ((1 << 21) - 1)
    if not step > 0.0:  # all points equal, or a subnormal extent that underflows
        step = 1.0
    elif cell_fill is not None:
        step *= _fill_stretch(points, lo, step, cell_fill)  # coarser: extent / step stays below 2**21
    grid = grid_coords(points, lo, step)
    perm, codes = radix_argsort(morton_codes(grid), 4 * numba.get_num_threads())
    if perm.size < 2 ** 31:
        perm = perm.astype(np.int32)  # half the memory; indexing works the same
    del grid
    return MortonOrder(perm, codes, lo, step)


# cells are powers of two of the step, so at a fixed density the points per cell of the finest
# sufficient level jump with the extent by up to 4x (surfaces): the 1M "town" of
# benchmarks/large.py got 55 per cell at 64 neighbours, its 2M-10M versions 84 (k_max rows 30%
# slower a point). A continuous stretch of the step takes every extent to about FILL_AIM x target.
FILL_AIM = 1.2
_STRETCH_SAMPLE = 1 / 8
_STRETCH_MIN_POINTS = 1 << 16


def _fill_stretch(points, lo, step, target):
    """Factor in [1, 2) for the grid step so that the finest level whose cells hold >= ``target``
    points holds about FILL_AIM x ``target`` (estimated on a coordinate-hash eighth of the points)."""
    n = points.shape[0]
    if n < _STRETCH_MIN_POINTS:
        return 1.0
    sample = points[coordinate_sample(points, _STRETCH_SAMPLE)]
    if sample.shape[0] < 2:
        return 1.0
    codes = np.sort(morton_codes(grid_coords(sample, lo, step)))
    level = finest_level(codes, n, target)
    here = cell_fill(codes, n, level)
    if level == 21 or not FILL_AIM * target < here:  # (level 1 may hold fewer than target)
        return 1.0
    finer = cell_fill(codes, n, level + 1)
    dim = math.log2(here / finer)  # ~2 on a surface, ~3 in a volume
    if not dim > 0.5:
        return 1.0
    return float(min(max((FILL_AIM * target / finer) ** (1.0 / dim), 1.0), 1.999))


def cell_fill(codes, n, level):
    """Points per occupied cell at grid ``level`` (1..21) of ascending Morton ``codes`` standing
    for ``n`` points (a sample's codes stand for the whole cloud)."""
    return n / count_cells(codes, np.uint64(3 * (21 - level)))


def finest_level(codes, n, target):
    """The finest grid level (1..21) whose occupied cells hold >= ``target`` points on average
    (1 if none does), by bisection: the fill only falls as the level grows."""
    lo, hi = 1, 21
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if cell_fill(codes, n, mid) >= target:
            lo = mid
        else:
            hi = mid - 1
    return lo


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
