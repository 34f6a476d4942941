"""The paper's bilateral filter of a per-point scalar (Sec. 3)."""
import math

import numpy as np
from numba import njit, prange


_FLOAT_MAX = float(np.finfo(np.float64).max)


@njit(parallel=True, cache=True)
def bilateral(pts, values, query, nbr, count, sigma_spatial, sigma_range, alpha, out):
    """One pass of ``h'_j = (1-alpha) h_j + alpha * sum(w h_i) / sum(w)``.

    ``w = exp(-|p_j - p_i|^2 / (2 s_s^2) - (h_j - h_i)^2 / (2 s_r^2))`` over
    point ``j = query[r]`` itself (weight 1) and its first ``count[r]``
    neighbours in ``nbr[r]``.  Including j keeps the denominator >= 1, so the result is
    always finite for finite input.

    Parameters
    ----------
    pts : (N, 3) float array
    values : (N,) float64
        Input values h.
    query : (m,) int array
        Points filtered (row r is point ``query[r]``).
    nbr : (m, W) int array
        Neighbour indices per row (self excluded), nearest first.
    count : (m,) int array
        Neighbours to use per row.
    sigma_spatial, sigma_range : float
        Standard deviations of the spatial and range Gaussians (> 0).
    alpha : float
        Blend between the input (0) and the weighted mean (1).
    out : (m,) float64
        Filtered value of each row's point (must not alias ``values``).
    """
    m = query.shape[0]
    # offsets in sigmas, not squared offsets over squared sigmas: 1/sigma^2 overflows at tiny scales
    # (a spacing of 1e-160) and 0 * inf would make the weight NaN; the clamp keeps 1/sigma finite
    inv_s = min(1.0 / sigma_spatial, _FLOAT_MAX)
    inv_r = min(1.0 / sigma_range, _FLOAT_MAX)
    for r in prange(0, m):
        j = query[r]
        px = np.float64(pts[j, 0])
        py = np.float64(pts[j, 1])
        pz = np.float64(pts[j, 2])
        hj = values[j]
        num = hj
        den = 1.0
        for t in range(count[r]):
            i = nbr[r, t]
            ux = (np.float64(pts[i, 0]) - px) * inv_s
            uy = (np.float64(pts[i, 1]) - py) * inv_s
            uz = (np.float64(pts[i, 2]) - pz) * inv_s
            uh = (values[i] - hj) * inv_r
            w = math.exp(-0.5 * (ux * ux + uy * uy + uz * uz) - 0.5 * uh * uh)
            num += w * values[i]
            den += w
        out[r] = (1.0 - alpha) * hj + alpha * (num / den)
