"""Poisson-disk thinning of a dense sample (greedy dart throwing) and coordinate-hash sampling."""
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


@njit(parallel=True, cache=True)
def hash_below(bits, limit, out):
    """``out[i]``: whether the splitmix64 hash chain of row ``i``'s three 64-bit words
    (float64 coordinates viewed as uint64; -0.0 counted as +0.0) is below ``limit``."""
    neg_zero = np.uint64(0x8000000000000000)
    for i in prange(bits.shape[0]):
        h = np.uint64(0)
        for a in range(3):
            b = bits[i, a]
            if b == neg_zero:
                b = np.uint64(0)
            h = _splitmix(h ^ b)
        out[i] = h < limit
