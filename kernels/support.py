"""Counting marked points over neighbour rows: the zero-set support of the plane distance
estimate (:func:`fastfeat.pipeline.supported_distance`) dilates its seeds with it, and keeps
only the seeds that have seed company."""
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
    for r in prange(query.shape[0]):
        c = 0
        j = 0
        while c < need and j < count[r]:
            if mask[nbr[r, j]]:
                c += 1
            j += 1
        out[query[r]] = c >= need
