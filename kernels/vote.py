"""Majority vote of a per-point flag over each point's neighbour row."""
import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True)
def majority(flags, query, nbr, count, out):
    """``out[r]``: point ``j = query[r]`` is flagged, or more than half of j and its
    first ``count[r]`` neighbours in ``nbr[r]`` are.

    Parameters
    ----------
    flags : (N,) bool array
    query : (m,) int array
    nbr : (m, W) int array
        Neighbour indices per row (self excluded).
    count : (m,) int array
        Neighbours to use per row.
    out : (m,) bool array
    """
    m = query.shape[0]
    for r in prange(0, m):
        j = query[r]
        s = np.int64(flags[j])
        for t in range(count[r]):
            s += np.int64(flags[nbr[r, t]])
        out[r] = flags[j] or 2 * s > count[r] + 1
