"""Quadrics fitted to a point and its nearest neighbours: the spread along the normal that no smooth
surface explains (:func:`quadric_variance`), where a plane's residual also holds the curvature."""
import numpy as np
from numba import njit, prange

from .moments import moved_offset, point, query_disp
from .planefit import fit_plane, tangent_axes

MIN_POINTS = 10  # fewer points leave the six-term fit under 4 degrees of freedom: the plane's reading


@njit(parallel=True, cache=True)
def quadric_variance(pts, query, nbr, count, k, out, disp=None):
    """Residual of the quadric height field fitted to each query point and its first ``k - 1``
    neighbours, in the units of a plane fit's a / k: the noise variance along the normal, with
    the surface's curvature taken out.

    In the frame of the points' best plane (origin at their mean), the heights z over the plane are
    fitted by least squares with ``z = c0 u^2 + c1 u v + c2 v^2 + c3 u + c4 v + c5``; the residual
    sum of squares over its n - 6 degrees of freedom times the plane's n - 3 is what the smallest
    eigenvalue a of the points' scatter would read on a plane with the same noise, and ``out`` is
    that over k (n = k points, as the growth counts its size k). On a curved face a / k reads the
    curvature as noise too, the more so the coarser the sampling; the quadric reads only the noise
    (and what of a crease or a rib it cannot follow). Where the fit is not well determined (n < 10,
    or the points lie about a line, as along a scan line) ``out`` is the plane's a / k.

    Parameters
    ----------
    pts : (N, 3) float array
    query : (m,) int array
    nbr : (m, W) int array
        Sorted neighbour rows (self excluded).
    count : (m,) int array
        Valid neighbours per row (at most ``k - 1`` are used).
    k : int
        Points per fit, the query included.
    out : (m,) float64 array
        Variance (input units squared, >= 0).
    disp : (N, 3) float32 array, optional
        Displacements: the fits are to the moved points ``pts + disp`` (the denoised cloud).
    """
    for r in prange(0, query.shape[0]):
        out[r] = _row_variance(pts, disp, query, nbr, count, r, k)


@njit(cache=True)
def _row_variance(pts, disp, query, nbr, count, r, k):
    q = query[r]
    px, py, pz = point(pts, q)
    qdx, qdy, qdz = query_disp(disp, q)
    n = min(k - 1, count[r]) + 1
    # the points' plane (offsets from p, p itself at 0), as the plane estimate fits it
    mx, my, mz, nx, ny, nz, a, b, c = fit_plane(pts, disp, nbr, r, px, py, pz, qdx, qdy, qdz, n - 1)
    plane = max(a, 0.0) / k
    if n < MIN_POINTS or not b > 1e-6 * c or not c > 0.0:
        return plane
    # in-plane axes u, v (any orthonormal pair across n: the quadric's terms span the same space),
    # scaled by the spread so the normal equations stay well conditioned
    ux, uy, uz, vx, vy, vz = tangent_axes(nx, ny, nz)
    inv = 1.0 / np.sqrt(c / n)
    ux, uy, uz, vx, vy, vz = ux * inv, uy * inv, uz * inv, vx * inv, vy * inv, vz * inv
    # the normal equations from running sums in registers: G holds the 15 moments u^i v^j
    # (i + j <= 4) of the six terms' products, h the heights' sums against the terms
    m40 = m31 = m22 = m13 = m04 = m30 = m21 = m12 = m03 = m20 = m11 = m02 = m10 = m01 = 0.0
    h0 = h1 = h2 = h3 = h4 = h5 = 0.0
    for j in range(n):
        dx, dy, dz = _centred(pts, disp, nbr, r, j, px, py, pz, qdx, qdy, qdz, mx, my, mz)
        u = dx * ux + dy * uy + dz * uz
        v = dx * vx + dy * vy + dz * vz
        z = dx * nx + dy * ny + dz * nz
        uu, uv, vv = u * u, u * v, v * v
        m40 += uu * uu
        m31 += uu * uv
        m22 += uu * vv
        m13 += uv * vv
        m04 += vv * vv
        m30 += uu * u
        m21 += uu * v
        m12 += u * vv
        m03 += vv * v
        m20 += uu
        m11 += uv
        m02 += vv
        m10 += u
        m01 += v
        h0 += uu * z
        h1 += uv * z
        h2 += vv * z
        h3 += u * z
        h4 += v * z
        h5 += z
    # lower triangle of G over the terms (u^2, uv, v^2, u, v, 1)
    g = np.empty((6, 6))
    g[0, 0] = m40
    g[1, 0], g[1, 1] = m31, m22
    g[2, 0], g[2, 1], g[2, 2] = m22, m13, m04
    g[3, 0], g[3, 1], g[3, 2], g[3, 3] = m30, m21, m12, m20
    g[4, 0], g[4, 1], g[4, 2], g[4, 3], g[4, 4] = m21, m12, m03, m11, m02
    g[5, 0], g[5, 1], g[5, 2], g[5, 3], g[5, 4], g[5, 5] = m20, m11, m02, m10, m01, float(n)
    h = np.array((h0, h1, h2, h3, h4, h5))
    if not _cholesky_solve(g, h):
        return plane
    c0, c1, c2, c3, c4, c5 = h[0], h[1], h[2], h[3], h[4], h[5]
    rss = 0.0
    for j in range(n):
        dx, dy, dz = _centred(pts, disp, nbr, r, j, px, py, pz, qdx, qdy, qdz, mx, my, mz)
        u = dx * ux + dy * uy + dz * uz
        v = dx * vx + dy * vy + dz * vz
        e = dx * nx + dy * ny + dz * nz - (c0 * u * u + c1 * u * v + c2 * v * v + c3 * u + c4 * v + c5)
        rss += e * e
    return rss * (n - 3) / (n - 6) / k


@njit(cache=True)
def _centred(pts, disp, nbr, r, j, px, py, pz, qdx, qdy, qdz, mx, my, mz):
    """Point ``j`` of row ``r``'s fit (0: the query, else its neighbour j - 1) less the mean
    (moved by ``disp`` where given)."""
    if j == 0:
        return -mx, -my, -mz
    dx, dy, dz = moved_offset(pts, disp, nbr[r, j - 1], px, py, pz, qdx, qdy, qdz)
    return dx - mx, dy - my, dz - mz


@njit(cache=True)
def _cholesky_solve(g, h):
    """Solve ``G x = h`` in place (``h`` becomes x) for the symmetric G given by its lower
    triangle; False where G is not clearly positive definite (a pivot at most 1e-10 of its
    diagonal entry)."""
    n = h.shape[0]
    for j in range(n):
        d = g[j, j]
        for i in range(j):
            d -= g[j, i] * g[j, i]
        if not d > 1e-10 * g[j, j] or not d > 0.0:
            return False
        d = np.sqrt(d)
        g[j, j] = d
        for i in range(j + 1, n):
            s = g[i, j]
            for l in range(j):
                s -= g[i, l] * g[j, l]
            g[i, j] = s / d
    for i in range(n):  # L y = h
        s = h[i]
        for l in range(i):
            s -= g[i, l] * h[l]
        h[i] = s / g[i, i]
    for i in range(n - 1, -1, -1):  # L^T x = y
        s = h[i]
        for l in range(i + 1, n):
            s -= g[l, i] * h[l]
        h[i] = s / g[i, i]
    return True
