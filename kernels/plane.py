"""Tangent planes fitted to a point and its nearest neighbours: a finer distance
estimate (:func:`plane_distance`) and a denoising projection (:func:`project_to_plane`)."""
import numpy as np
from numba import njit, prange

from .eig3 import eigvalsh3, smallest_eigvec3
from .moments import add_moments


@njit(cache=True)
def _fit_plane(pts, nbr, r, px, py, pz, kp):
    """Mean (relative to p) and unit normal of p and its first ``kp`` neighbours in row ``r``."""
    # moments about p, then about the mean of p and its neighbours
    s00, s01, s02, s11, s12, s22, sx, sy, sz = add_moments(
        pts, nbr, r, 0, kp, px, py, pz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    n = kp + 1.0
    mx = sx / n
    my = sy / n
    mz = sz / n
    m00 = s00 - n * mx * mx
    m01 = s01 - n * mx * my
    m02 = s02 - n * mx * mz
    m11 = s11 - n * my * my
    m12 = s12 - n * my * mz
    m22 = s22 - n * mz * mz
    a, b, cc = eigvalsh3(m00, m01, m02, m11, m12, m22)
    nx, ny, nz = smallest_eigvec3(m00, m01, m02, m11, m12, m22, a)
    return mx, my, mz, nx, ny, nz


@njit(parallel=True, cache=True)
def plane_distance(pts, query, nbr, d2, count, k_plane, k_max, tau, out):
    """In-plane distance from each query to the nearest neighbour that leaves its tangent plane.

    The plane is fitted (about the mean) to the query and its first
    ``k_plane`` neighbours.  Among the first ``k_max`` neighbours, those whose
    distance to the plane exceeds ``tau`` are "off the plane"; the result is
    the smallest distance, measured within the plane, from the query to one of
    them, and at most the distance to the ``k_max``-th neighbour (the largest
    neighbourhood: nothing farther can be seen).  A neighbour more than 45
    degrees off the plane counts with its full distance: that is another sheet
    (the far wall of a thin part), whose in-plane distance would be about 0,
    not a crease, beyond which the surface leaves the plane gradually.

    Parameters
    ----------
    pts : (N, 3) float array
    query : (m,) int array
    nbr, d2 : (m, W) arrays
        Sorted neighbour rows (self excluded) and squared distances.
    count : (m,) int array
        Valid neighbours per row.
    k_plane, k_max : int
        Neighbours fitting the plane; neighbours searched.
    tau : float
        Off-plane tolerance (input units).
    out : (m,) float64
    """
    m = query.shape[0]
    for r in prange(m):
        q = query[r]
        px = np.float64(pts[q, 0])
        py = np.float64(pts[q, 1])
        pz = np.float64(pts[q, 2])
        kmax = min(k_max, count[r])
        mx, my, mz, nx, ny, nz = _fit_plane(pts, nbr, r, px, py, pz, min(k_plane, count[r]))
        best = d2[r, kmax - 1] if kmax > 0 else 0.0
        for j in range(kmax):
            c = nbr[r, j]
            dx = np.float64(pts[c, 0]) - px
            dy = np.float64(pts[c, 1]) - py
            dz = np.float64(pts[c, 2]) - pz
            along = dx * nx + dy * ny + dz * nz  # offset from p along the normal
            if abs(along - (mx * nx + my * ny + mz * nz)) > tau:
                ip2 = d2[r, j] - along * along
                if along * along > ip2:  # steeper than 45 deg: another sheet, not a crease
                    ip2 = d2[r, j]
                if ip2 < 0.0:
                    ip2 = 0.0
                if ip2 < best:
                    best = ip2
        out[r] = np.sqrt(best)


@njit(parallel=True, cache=True)
def project_to_plane(pts, query, nbr, count, k, out):
    """Each query point moved along its normal onto the plane fitted to it and its
    first ``k`` neighbours (about their mean): the noise along the normal shrinks
    by about the square root of ``k + 1``.

    Parameters
    ----------
    pts : (N, 3) float array
    query : (m,) int array
    nbr : (m, W) int array
        Sorted neighbour rows (self excluded).
    count : (m,) int array
        Valid neighbours per row (at most ``k`` are used).
    k : int
        Neighbours fitting the plane.
    out : (m, 3) float64
        Projected coordinates.
    """
    m = query.shape[0]
    for r in prange(m):
        q = query[r]
        px = np.float64(pts[q, 0])
        py = np.float64(pts[q, 1])
        pz = np.float64(pts[q, 2])
        mx, my, mz, nx, ny, nz = _fit_plane(pts, nbr, r, px, py, pz, min(k, count[r]))
        off = mx * nx + my * ny + mz * nz  # the plane's offset from p along the normal
        out[r, 0] = px + off * nx
        out[r, 1] = py + off * ny
        out[r, 2] = pz + off * nz
