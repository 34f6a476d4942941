"""Poisson-disk thinning of a dense sample (greedy dart throwing)."""
import numpy as np
from numba import njit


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
