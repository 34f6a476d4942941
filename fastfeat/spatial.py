"""Spatial ordering of a cloud (Morton curve) for cache-friendly neighbour search."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fastfeat.kernels.order import grid_coords, morton_codes


@dataclass
class MortonOrder:
    """A Morton sort of a cloud.

    Attributes
    ----------
    perm : (N,) int64
        ``points[perm]`` is Morton-sorted.  Only locality depends on it, never a result.
    grid : (N, 3) int64
        Sorted points' cells on the finest (2**21 per axis) grid.
    codes : (N,) uint64
        Their Morton codes, ascending.
    lo : (3,) float64
        Grid origin.
    step : float
        Finest grid step (input units).
    """

    perm: np.ndarray
    grid: np.ndarray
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
    step = extent / ((1 << 21) - 1) if extent > 0 else 1.0
    grid = grid_coords(points, lo, step)
    codes = morton_codes(grid)
    perm = np.argsort(codes, kind="stable")
    return MortonOrder(perm, grid[perm], codes[perm], lo, step)


def morton_order(points: np.ndarray) -> np.ndarray:
    """Permutation that Morton-sorts ``points`` (see :func:`morton_sort`)."""
    return morton_sort(points).perm
