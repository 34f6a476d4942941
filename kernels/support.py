"""One hop of a dilation over neighbour rows: which points have a marked point in their row
(the zero-set support of the plane distance estimate, :func:`fastfeat.pipeline.supported_distance`)."""
from numba import njit, prange


@njit(parallel=True, cache=True)
def dilate(query, nbr, count, mask, out):
    """``out[query[r]]``: whether ``query[r]`` or one of its first ``count[r]`` neighbours is marked.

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
    out : (N,) bool array
        Written at ``query`` only.
    """
    for r in prange(query.shape[0]):
        p = query[r]
        hit = mask[p]
        j = 0
        while not hit and j < count[r]:
            hit = mask[nbr[r, j]]
            j += 1
        out[p] = hit
