"""The denoising projection: each point moved along its normal onto the plane of it and its
neighbours (:func:`project_to_plane`), or onto a neighbour's plane where its own straddles a
crease (:func:`shift_projection`)."""
import numpy as np
from numba import njit, prange

from .moments import add_moments, offset, point
from .planefit import plane_of_sums


@njit(parallel=True, cache=True)
def project_to_plane(pts, query, nbr, count, k, out, fits, lone=0.0, plane_var=0.0):
    """How far each query point moves along its normal onto the plane fitted to it and
    its first ``k`` neighbours (about their mean): the noise along the normal shrinks
    by about the square root of ``k + 1``.  The moved point is ``pts[q] + out[r]``.
    A point farther than ``lone`` from that plane and farther than any of its neighbours
    moves onto the plane of its neighbours alone, where their residual variance is at most
    ``plane_var`` (0: never).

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
    out : (m, 3) float32 (or float64)
        Displacement vectors (a fraction of the noise each: float32 keeps them
        to ~1e-8 of the noise and halves the memory of a moved copy).
    fits : (N, 7) float32 array, or a (0, 7) one
        Where it holds a row per point, each query's plane is kept in it, by
        point index, for :func:`shift_projection`: the mean's offset from the
        point, the unit normal, and the residual variance of the fit
        (:func:`_residual_variance`).
    """
    m = query.shape[0]
    keep = fits.shape[0] > 0
    for r in prange(0, m):
        q = query[r]
        px, py, pz = point(pts, q)
        kk = min(k, count[r])
        # moments about p: p's own offset is 0, so the same sums without p are the neighbours' alone
        s00, s01, s02, s11, s12, s22, sx, sy, sz = add_moments(
            pts, None, nbr, r, np.int64(0), kk, px, py, pz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        mx, my, mz, a, b, c, nx, ny, nz = plane_of_sums(s00, s01, s02, s11, s12, s22, sx, sy, sz, kk + 1.0)
        off = mx * nx + my * ny + mz * nz  # the plane's offset from p along the normal
        dof = kk
        if lone > 0.0 and kk >= 5 and abs(off) > lone and _farthest(pts, nbr, r, kk, px, py, pz, mx, my, mz,
                                                                    nx, ny, nz, abs(off)):
            # p lies off its own plane by more than the noise's tail, and farthest: refitted without it
            # (a heavy-tailed point tilts no plane it projects onto), where they fit one
            tx, ty, tz, ta, tb, tc, tnx, tny, tnz = plane_of_sums(s00, s01, s02, s11, s12, s22, sx, sy, sz,
                                                                   float(kk))
            if _residual_variance(ta, kk - 1) <= plane_var:
                mx, my, mz, a, nx, ny, nz = tx, ty, tz, ta, tnx, tny, tnz
                off = mx * nx + my * ny + mz * nz
                dof = kk - 1
        out[r, 0] = off * nx
        out[r, 1] = off * ny
        out[r, 2] = off * nz
        if keep:
            fits[q, 0] = mx
            fits[q, 1] = my
            fits[q, 2] = mz
            fits[q, 3] = nx
            fits[q, 4] = ny
            fits[q, 5] = nz
            fits[q, 6] = _residual_variance(a, dof)


@njit(cache=True)
def _farthest(pts, nbr, r, kk, px, py, pz, mx, my, mz, nx, ny, nz, own):
    """Whether no neighbour of row ``r`` lies farther than ``own`` from the plane (mean and
    normal relative to p)."""
    for j in range(kk):
        dx, dy, dz = offset(pts, nbr[r, j], px, py, pz)
        if abs((dx - mx) * nx + (dy - my) * ny + (dz - mz) * nz) > own:
            return False
    return True


@njit(cache=True)
def _residual_variance(a, k):
    """Noise variance along the normal read from a plane fitted to a point and ``k``
    neighbours: the residual sum of squares ``a`` over its k + 1 - 3 degrees of freedom."""
    return max(a, 0.0) / max(k - 2, 1)


@njit(parallel=True, cache=True)
def shift_projection(pts, query, nbr, count, k, fits, tol, out):
    """Project each query point onto the best-fitting plane among its own and its first ``k``
    neighbours' (:func:`project_to_plane` with ``fits``): the smallest residual variance among the
    planes it lies within ``tol[r]`` of (input units, per row), its own if none fits better.

    For the points whose own plane straddles a crease (the caller picks them by
    their residual variance): a neighbour's plane that lies wholly on one face keeps the
    point on that face instead of rounding the crease off.  ``out`` (m, 3)
    holds the query's own projection (:func:`project_to_plane`) and is
    overwritten where a neighbour's plane is chosen.
    """
    m = query.shape[0]
    for r in prange(0, m):
        q = query[r]
        px, py, pz = point(pts, q)
        best = fits[q, 6]
        e = 0.0
        bc = -1
        for j in range(min(k, count[r])):
            c = nbr[r, j]
            if fits[c, 6] < best:
                dx, dy, dz = offset(pts, c, px, py, pz)  # c from p
                # height of c's plane over p along c's normal
                ec = (dx + fits[c, 0]) * fits[c, 3] + (dy + fits[c, 1]) * fits[c, 4] + (dz + fits[c, 2]) * fits[c, 5]
                if abs(ec) <= tol[r]:
                    best = fits[c, 6]
                    e = ec
                    bc = c
        if bc >= 0:
            out[r, 0] = e * fits[bc, 3]
            out[r, 1] = e * fits[bc, 4]
            out[r, 2] = e * fits[bc, 5]
