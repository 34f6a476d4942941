"""Spatial ordering of a cloud (Morton curve) for cache-friendly neighbour search."""
from __future__ import annotations

import numpy as np

from fastfeat.kernels.order import morton_codes


def morton_order(points: np.ndarray) -> np.ndarray:
    """Permutation that sorts ``points`` along a 3-D Morton (Z-order) curve.

    Parameters
    ----------
    points : (N, 3) float array
        Finite coordinates.

    Returns
    -------
    numpy.ndarray
        (N,) int64 permutation ``perm``; ``points[perm]`` is Morton-sorted.
        Only locality depends on it, never a result.
    """
    lo = points.min(axis=0).astype(np.float64)
    extent = float((points.max(axis=0).astype(np.float64) - lo).max())
    cell = extent / ((1 << 21) - 1) if extent > 0 else 1.0
    codes = morton_codes(points, lo, cell)
    return np.argsort(codes, kind="stable")
