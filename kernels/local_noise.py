"""The noise around a point, pooled from its own and its neighbours' plane-fit residuals."""
import numpy as np
from numba import njit, prange

from .rows import row_blocks


@njit(cache=True)
def pooled_quantile(var, q, nbr, r, n, frac, scratch):
    """The value of rank floor(``frac`` (n - 1)) (0-based, ascending) of ``var`` over point
    ``q`` and its first ``n - 1`` neighbours in row ``r`` of ``nbr``: ``frac`` 0.5 is the
    median (the lower of the two middle values for an even count).

    A median or a lower quantile keeps the pool's typical value where a minority of the
    fits straddle a crease (their residual is the crease's, not noise).  ``scratch``: at
    least ``n`` floats.
    """
    keep = int(frac * (n - 1)) + 1  # that value is the largest of the pool's ``keep`` smallest
    scratch[0] = var[q]
    m = 1
    for j in range(n - 1):
        x = var[nbr[r, j]]
        if m == keep and not x < scratch[m - 1]:
            continue  # not among the smallest: most of a median's or a quartile's pool
        i = m if m < keep else m - 1  # full: the largest kept value drops out
        while i > 0 and scratch[i - 1] > x:  # insertion sort: the pool is a few dozen values
            scratch[i] = scratch[i - 1]
            i -= 1
        scratch[i] = x
        m = min(m + 1, keep)
    return scratch[keep - 1]


@njit(parallel=True, cache=True)
def pooled_quantiles(var, query, nbr, count, n, frac, out):
    """:func:`pooled_quantile` of every query row (the point and at most ``n - 1`` of its
    neighbours: fewer where the row is shorter), into ``out`` by row."""
    m = query.shape[0]
    nblocks, per = row_blocks(m)
    for b in prange(nblocks):
        scratch = np.empty(n, np.float64)
        for r in range(b * per, min(m, (b + 1) * per)):
            out[r] = pooled_quantile(var, query[r], nbr, r, min(n, count[r] + 1), frac, scratch)
