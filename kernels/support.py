"""Marked points over neighbour rows, for the zero-set support of the plane distance estimate
(:func:`fastfeat.support.supported_distance`): counting them keeps only the seeds that have seed
company, the largest level among them dilates seeds and candidates in one pass."""
from numba import njit, prange


@njit(parallel=True, cache=True)
def marked_neighbours(query, nbr, count, mask, need, out):
    """``out[query[r]]``: whether at least ``need`` of the first ``count[r]`` neighbours of
    ``query[r]`` (the point itself not counted) are marked.

    Parameters
    ----------
    query : (m,) int array
        Points of the rows.
    nbr : (m, W) int array
        Neighbour indices per row (self excluded).
    count : (m,) int array
        Neighbours to read per row.
    mask : (N,) bool array
        Marked points (read only; must not alias ``out``).
    need : int
        Marked neighbours asked for (0: always True).
    out : (N,) bool array
        Written at ``query`` only.
    """
    for r in prange(0, query.shape[0]):
        c = 0
        j = 0
        while c < need and j < count[r]:
            if mask[nbr[r, j]]:
                c += 1
            j += 1
        out[query[r]] = c >= need


@njit(parallel=True, cache=True)
def neighbour_max(query, nbr, count, level, top, out):
    """``out[query[r]]``: the largest ``level`` of ``query[r]`` and its first ``count[r]``
    neighbours (a row is read no further once ``top`` is reached).

    Parameters
    ----------
    query : (m,) int array
        Points of the rows.
    nbr : (m, W) int array
        Neighbour indices per row (self excluded).
    count : (m,) int array
        Neighbours to read per row.
    level : (N,) uint8 array
        Level per point (read only; must not alias ``out``).
    top : int
        The largest level there is.
    out : (N,) uint8 array
        Written at ``query`` only.
    """
    for r in prange(0, query.shape[0]):
        v = level[query[r]]
        j = 0
        while v < top and j < count[r]:
            v = max(v, level[nbr[r, j]])
            j += 1
        out[query[r]] = v
