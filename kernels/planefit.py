"""Tangent planes of neighbour rows: the fit of a point and its first neighbours (mean, normal,
eigenvalues), in-plane axes, and two readings of sampled rows (the in-plane nearest distance, and
whether a row lies along a line)."""
import math

import numpy as np
from numba import njit, prange

from .eig3 import plane_eigh3
from .moments import about_mean, add_moments, offset, point


@njit(cache=True)
def fit_plane(pts, disp, nbr, r, px, py, pz, qdx, qdy, qdz, kp):
    """Mean (relative to p) and unit normal of p and its first ``kp`` neighbours in row ``r``
    (moved by ``disp`` where given, see :func:`fastfeat.kernels.moments.moved_offset`)."""
    # moments about p, then about the mean of p and its neighbours
    s00, s01, s02, s11, s12, s22, sx, sy, sz = add_moments(
        pts, disp, nbr, r, np.int64(0), kp, px, py, pz, qdx, qdy, qdz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    mx, my, mz, a, b, c, nx, ny, nz = plane_of_sums(s00, s01, s02, s11, s12, s22, sx, sy, sz, kp + 1.0)
    return mx, my, mz, nx, ny, nz, a, b, c


@njit(cache=True)
def plane_of_sums(s00, s01, s02, s11, s12, s22, sx, sy, sz, n):
    """From the raw sums of n offsets (products and coordinates): their mean, the eigenvalues
    ``a <= b <= c`` of the scatter about it (``a``: the squared residual of the plane fit,
    summed) and the plane's unit normal."""
    mx, my, mz, m00, m01, m02, m11, m12, m22 = about_mean(s00, s01, s02, s11, s12, s22, sx, sy, sz, n)
    a, b, cc, nx, ny, nz = plane_eigh3(m00, m01, m02, m11, m12, m22)
    return mx, my, mz, a, b, cc, nx, ny, nz


@njit(cache=True)
def tangent_axes(nx, ny, nz):
    """Unit in-plane axes ``(u, v)`` across the unit normal n: an orthonormal pair, u built from
    n's two largest components (well conditioned for any n), v = n x u."""
    ux, uy, uz = (0.0, -nz, ny) if abs(nx) <= min(abs(ny), abs(nz)) else (
        (-nz, 0.0, nx) if abs(ny) <= abs(nz) else (-ny, nx, 0.0))
    inv = 1.0 / np.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux * inv, uy * inv, uz * inv
    return ux, uy, uz, ny * uz - nz * uy, nz * ux - nx * uz, nx * uy - ny * ux


@njit(parallel=True, cache=True)
def inplane_nearest(pts, query, nbr, d2, count, k, out):
    """Distance from each query point to its nearest neighbour measured in its tangent plane
    (fitted to it and its first ``k`` neighbours, about their mean): the nearest-neighbour
    spacing with the offsets along the normal, which noise along the normal inflates, taken out.

    Parameters
    ----------
    pts : (N, 3) float array
    query : (m,) int array
    nbr : (m, W) int array
        Sorted neighbour rows (self excluded).
    d2 : (m, W) float array
        Their squared distances.
    count : (m,) int array
        Valid neighbours per row (at most ``k`` are used).
    k : int
        Neighbours fitting the plane, and searched for the nearest.
    out : (m,) float64 array
        The in-plane distance (input units); 0 for a row without a neighbour at a
        non-zero distance (duplicates are skipped).
    """
    for r in prange(0, query.shape[0]):
        kk = min(k, count[r])
        px, py, pz = point(pts, query[r])
        mx, my, mz, nx, ny, nz, a, b, c = fit_plane(pts, None, nbr, r, px, py, pz, 0.0, 0.0, 0.0, kk)
        best = np.inf
        for j in range(kk):
            if d2[r, j] > 0.0:
                dx, dy, dz = offset(pts, nbr[r, j], px, py, pz)
                z = dx * nx + dy * ny + dz * nz
                best = min(best, max(dx * dx + dy * dy + dz * dz - z * z, 0.0))
        out[r] = math.sqrt(best) if best < np.inf else 0.0


@njit(parallel=True, cache=True)
def along_line(pts, query, nbr, count, k, min_spread, out):
    """Whether each query point and its first ``k`` neighbours lie along a line: the plane
    estimate's first tangent-plane fit (about their mean) has a middle eigenvalue at most
    ``min_spread`` times a non-zero largest one (:func:`plane_distance` finds no plane there).

    Parameters
    ----------
    pts : (N, 3) float array
    query : (m,) int array
    nbr : (m, W) int array
        Sorted neighbour rows (self excluded).
    count : (m,) int array
        Valid neighbours per row (at most ``k`` are used).
    k : int
    min_spread : float
    out : (m,) bool array
    """
    for r in prange(0, query.shape[0]):
        px, py, pz = point(pts, query[r])
        a, b, c = fit_plane(pts, None, nbr, r, px, py, pz, 0.0, 0.0, 0.0, min(k, count[r]))[6:]
        out[r] = c > 0.0 and not b > min_spread * c
