"""Validation of arrays at the API boundary, with messages that name the argument."""
from __future__ import annotations

import numpy as np


def as_points(points, name: str = "points", min_points: int = 1, finite: bool = True) -> np.ndarray:
    """Check an (N, 3) real array of coordinates and return it without copying.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Coordinates; float32/float64 (or integer) of any memory layout.
    name : str, default "points"
        Argument name used in error messages.
    min_points : int, default 1
        Fewest points accepted.
    finite : bool, default True
        Reject NaN/inf coordinates (False leaves them to the caller's policy).

    Returns
    -------
    numpy.ndarray
        The input itself where it already is a float32/float64 array, else a
        float64 copy.

    Raises
    ------
    TypeError
        Non-numeric, complex or boolean dtype.
    ValueError
        Wrong rank or shape, too few points, non-finite coordinates, or a
        span above 1e150 (its squares would overflow).
    """
    arr = np.asarray(points)
    if arr.dtype.kind == "c":
        raise TypeError(f"{name} must be real, got complex dtype {arr.dtype}")
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got shape {arr.shape}")
    if arr.shape[0] < min_points:
        raise ValueError(f"{name} has {arr.shape[0]} points; at least {min_points} are needed")
    if arr.dtype not in (np.float32, np.float64):
        arr = arr.astype(np.float64)
    bad = ~np.isfinite(arr).all(axis=1) if finite else np.zeros(0, bool)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} has {int(bad.sum())} point(s) with NaN or infinite coordinates "
                         f"(first at index {first})")
    if finite and arr.shape[0]:
        with np.errstate(over="ignore"):  # a span past float64's range is inf: refused just below
            span = float(np.max(arr.max(axis=0).astype(np.float64) - arr.min(axis=0)))
        if not span <= MAX_SPAN:
            raise ValueError(f"{name} span {span:.3g} along an axis; differences above {MAX_SPAN:g} overflow "
                             "float64 moment sums (squares of differences), so recentre or rescale the points")
    return arr


# squared differences summed over a few thousand neighbours stay far below float64's 1.8e308
MAX_SPAN = 1e150


def as_values(values, n: int, name: str = "values") -> np.ndarray:
    """Check a length-``n`` finite real vector and return it as float64 (no copy when already so)."""
    arr = np.asarray(values)
    if arr.dtype.kind not in "fiu" or arr.dtype.kind == "c":
        raise TypeError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n},) to match the points, got shape {arr.shape}")
    arr = np.asarray(arr, dtype=np.float64)
    if not np.isfinite(arr).all():
        bad = ~np.isfinite(arr)
        raise ValueError(f"{name} has {int(bad.sum())} non-finite value(s) (first at index "
                         f"{int(np.flatnonzero(bad)[0])})")
    return arr


def as_neighbor_table(neighbors, n: int, nn_ptr=None, name: str = "neighbors"):
    """Check a user neighbour table and return it as padded candidate rows.

    Parameters
    ----------
    neighbors : array_like
        Either an (N, k) integer index array (row i lists neighbours of point
        i, in any order, the point itself optional) or, with ``nn_ptr``, the
        flat index array of a pgeof-style CSR table.
    n : int
        Number of points.
    nn_ptr : array_like, optional
        CSR row pointers, shape (N + 1,): row i is ``neighbors[nn_ptr[i]:nn_ptr[i+1]]``.

    Returns
    -------
    numpy.ndarray
        (N, L) int64 rows padded with -1.
    """
    nn = np.asarray(neighbors)
    if nn.dtype.kind not in "iu":
        raise TypeError(f"{name} must be an integer index array, got dtype {nn.dtype}")
    bad = (nn < 0) | (nn >= n)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name} has {int(bad.sum())} index(es) outside [0, {n}); first at position "
                         f"{where}: {nn[where]}")
    if nn_ptr is None:
        if nn.ndim != 2 or nn.shape[0] != n:
            raise ValueError(f"{name} must have shape ({n}, k) (one row per point), got shape {nn.shape}; "
                             "pass nn_ptr for a CSR table")
        rows = nn.astype(np.int64, copy=False)
    else:
        ptr = np.asarray(nn_ptr)
        if ptr.dtype.kind not in "iu":
            raise TypeError(f"nn_ptr must be an integer array, got dtype {ptr.dtype}")
        if nn.ndim != 1:
            raise ValueError(f"{name} must be 1-D with nn_ptr (CSR), got shape {nn.shape}")
        if ptr.ndim != 1 or ptr.shape[0] != n + 1:
            raise ValueError(f"nn_ptr must have shape ({n + 1},), got shape {ptr.shape}")
        ptr = ptr.astype(np.int64)
        if ptr[0] != 0 or ptr[-1] != nn.shape[0] or np.any(np.diff(ptr) < 0):
            raise ValueError(f"nn_ptr must start at 0, end at len({name})={nn.shape[0]} and never decrease")
        lengths = np.diff(ptr)
        width = int(lengths.max()) if n else 0
        rows = np.full((n, width), -1, dtype=np.int64)
        col = np.arange(nn.shape[0]) - np.repeat(ptr[:-1], lengths)
        rows[np.repeat(np.arange(n), lengths), col] = nn
    return rows
