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
    rank = int(frac * (n - 1))
    scratch[0] = var[q]
    for j in range(n - 1):
        scratch[j + 1] = var[nbr[r, j]]
    # the value with at most ``rank`` values below it and more than ``rank`` at or below it, found
    # by counting: branch-free inner loops, faster than a selection on pools of a few dozen
    for i in range(n):
        x = scratch[i]
        below = 0
        at_or_below = 0
        for j in range(n):
            below += scratch[j] < x
            at_or_below += scratch[j] <= x
        if below <= rank < at_or_below:
            return x
    return scratch[0]  # not reached on finite values


@njit(cache=True)
def pooled_at_most(var, q, nbr, r, n, frac, limit):
    """Whether :func:`pooled_quantile` (same arguments) is at most ``limit``: at least rank + 1 of
    the pool's values are, counted in one pass (the quantile itself takes a pass per candidate)."""
    need = int(frac * (n - 1)) + 1
    at_most = np.int64(var[q] <= limit)
    for j in range(n - 1):
        at_most += var[nbr[r, j]] <= limit
    return at_most >= need


@njit(parallel=True, cache=True)
def pooled_quantiles(var, query, nbr, count, n, frac, out):
    """:func:`pooled_quantile` of every query row (the point and at most ``n - 1`` of its
    neighbours: fewer where the row is shorter), into ``out`` by row."""
    m = query.shape[0]
    nblocks, per = row_blocks(m)
    for b in prange(0, nblocks):
        scratch = np.empty(n, np.float64)
        for r in range(b * per, min(m, (b + 1) * per)):
            out[r] = pooled_quantile(var, query[r], nbr, r, min(n, count[r] + 1), frac, scratch)
