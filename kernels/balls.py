"""Membership of points in a set of balls (the extra points a tile's halo must fetch)."""
from numba import njit, prange

from .knn_grid import lower_bound


@njit(parallel=True, cache=True)
def in_any_ball(pts, cx, cyz, r2, rmax, out):
    """``out[i]`` = point i lies within some ball (|p - c| <= r, closed).

    Parameters
    ----------
    pts : (N, 3) float64
    cx : (B,) float64
        Ball centres' x, ascending.
    cyz : (B, 2) float64
        Their y and z, in the same order.
    r2 : (B,) float64
        Squared radii.
    rmax : float
        Largest radius (bounds the x range searched per point).
    out : (N,) bool
    """
    n = pts.shape[0]
    b = cx.shape[0]
    for i in prange(0, n):
        px = pts[i, 0]
        hit = False
        j = lower_bound(cx, px - rmax)  # first centre that can reach px
        while j < b and cx[j] <= px + rmax:
            dx = px - cx[j]
            dy = pts[i, 1] - cyz[j, 0]
            dz = pts[i, 2] - cyz[j, 1]
            if dx * dx + dy * dy + dz * dz <= r2[j]:
                hit = True
                break
            j += 1
        out[i] = hit
