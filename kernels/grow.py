"""The growing-neighbourhood PCA of the paper (Sec. 3), one pass per point.

For every query point the 3x3 moment sums of its sorted neighbours are
accumulated one neighbour at a time (a rank-one add each).  At every tested
size k the flatness ratio is compared with the threshold; the first k where it
is exceeded stops the growth.  Most tests are settled by a Rayleigh
quotient with a normal estimate kept from an earlier size
(:func:`rayleigh_at_most`, a few flops), the rest by the matrix invariants
(:func:`ratio_at_most`); the closed-form eigenvalues are computed only when
neither bound can decide.  Where the surface is flat, one Rayleigh bound at the
end of a block of ``BLOCK`` sizes settles them all (the sums only grow), so the
neighbours in between are added with no test at all.
"""
import numpy as np
from numba import njit, prange

from .eig3 import (approx_normal3, eigvalsh3, ratio_at_most, ratio_from_eigvals, rayleigh_at_most,
                   smallest_eigvec3)
from .moments import add_moments, add_offset, moved_offset, point, query_disp
from .rows import row_blocks


@njit(cache=True)
def _centered(s00, s01, s02, s11, s12, s22, sx, sy, sz, k, center_mean):
    if not center_mean:
        return s00, s01, s02, s11, s12, s22
    ik = 1.0 / k
    return (s00 - sx * sx * ik, s01 - sx * sy * ik, s02 - sx * sz * ik,
            s11 - sy * sy * ik, s12 - sy * sz * ik, s22 - sz * sz * ik)


@njit(cache=True)
def _quad(w00, w11, w22, w01, w02, w12, m00, m01, m02, m11, m12, m22):
    """v^T M v from the products (vx^2, vy^2, vz^2, 2vxvy, 2vxvz, 2vyvz) of v."""
    return w00 * m00 + w11 * m11 + w22 * m22 + w01 * m01 + w02 * m02 + w12 * m12


BLOCK = 16  # tested sizes settled by one Rayleigh bound when the surface is flat (see grow)


@njit(parallel=True, cache=True)
def grow(pts, query, nbr, d2, count, k_min, k_max, k_step, threshold, kind,
         center_mean, deriv_weight, out_radius, out_kstop, out_fired,
         out_normal, out_eig, scatter_k, scatter_t, out_scatter, disp=None):
    """Grow each query's neighbourhood until the flatness ratio exceeds ``threshold``.

    Parameters
    ----------
    pts : (N, 3) float array
        Points; neighbour indices refer to it.  The growth sees ``pts + disp``
        where ``disp`` is given.
    query : (m,) int array
        Query point of each row.
    nbr, d2 : (m, W) arrays
        Sorted neighbour indices (self excluded) and squared distances.
    count : (m,) int array
        Valid neighbours per row; the largest size tried is ``min(k_max, count)``.
    k_min, k_max, k_step : int
        Sizes tested: ``k_min, k_min + k_step, ...`` and always the last size.
    threshold : float
        Ratio threshold T; the test fires when ``f(k) + w * f'(k) > T``.
    kind : int
        0 for ``a/c``, 1 for ``a/(a+b+c)``.
    center_mean : bool
        Covariance about the neighbourhood mean instead of the query point.
    deriv_weight : float
        Weight ``w`` of the backward-difference derivative ``f'(k)`` (per
        neighbour); 0 disables it.  ``f'`` at the first tested size is 0.
    out_radius : (m,) float64
        Distance to the farthest neighbour of the stopping neighbourhood (between the moved
        points where ``disp`` is given).
    out_kstop : (m,) int32
        Stopping size (the last size tried when the test never fired).
    out_fired : (m,) bool
        Whether the test fired at all.
    out_normal : (m, 3) float64
        Unit eigenvector of the smallest eigenvalue at the stopping size.
    out_eig : (m, 3) float64
        Eigenvalues ``a <= b <= c`` at the stopping size (unnormalised sums).
    scatter_k, scatter_t, out_scatter : int, float, (m,) bool
        With ``scatter_k > 0``: whether the first ``min(scatter_k, count)``
        neighbours, about their mean, have ``max(a, 0) > scatter_t * c``
        (volumetric scatter), from the same running sums as the growth; with
        ``disp``, of the points as given (not moved), summed after the growth
        while the row is in cache.
    disp : (N, 3) float32 array, optional
        Per-point displacement (the denoising projection, see
        :func:`fastfeat.kernels.projection.project_to_plane`): offsets are taken as
        ``(pts[c] - pts[q]) + (disp[c] - disp[q])``, small numbers whatever the
        coordinates' magnitude.  None (the default) compiles without it.
    """
    m = query.shape[0]
    nblocks, per = row_blocks(m)
    for b in prange(0, nblocks):
        _grow_rows(pts, query, nbr, d2, count, k_min, k_max, k_step, threshold, kind, center_mean, deriv_weight,
                   out_radius, out_kstop, out_fired, out_normal, out_eig, scatter_k, scatter_t, out_scatter, disp,
                   b * per, min(m, (b + 1) * per))


@njit(cache=True)
def _grow_rows(pts, query, nbr, d2, count, k_min, k_max, k_step, threshold, kind, center_mean, deriv_weight,
               out_radius, out_kstop, out_fired, out_normal, out_eig, scatter_k, scatter_t, out_scatter, disp, r0, r1):
    """:func:`grow` of the rows ``r0 .. r1 - 1`` (outside the parallel loop: see
    :mod:`fastfeat.kernels`; called once a row, passing its 21 arguments cost ~8% of the growth)."""
    for r in range(r0, r1):
        q = query[r]
        px, py, pz = point(pts, q)
        kmax = min(k_max, count[r])
        qdx, qdy, qdz = query_disp(disp, q)
        s00 = 0.0
        s01 = 0.0
        s02 = 0.0
        s11 = 0.0
        s12 = 0.0
        s22 = 0.0
        sx = 0.0
        sy = 0.0
        sz = 0.0
        next_k = k_min
        f_prev = 0.0
        k_prev = 0
        stop = kmax
        fired = False
        # normal estimate v as the products (vx^2, vy^2, vz^2, 2vxvy, 2vxvz, 2vyvz) of v^T M v
        need_v = True
        w00 = w11 = w22 = w01 = w02 = w12 = 0.0
        sk = min(scatter_k, count[r])
        t00 = t01 = t02 = t11 = t12 = t22 = tx = ty = tz = 0.0  # the sums at size sk
        resume = 0  # no block is tried before this size (one failed block, then single steps)
        j = 0
        while j < kmax:
            dx, dy, dz = moved_offset(pts, disp, nbr[r, j], px, py, pz, qdx, qdy, qdz)
            s00, s01, s02, s11, s12, s22, sx, sy, sz = add_offset(
                s00, s01, s02, s11, s12, s22, sx, sy, sz, dx, dy, dz)
            j += 1
            k = j
            if k == sk:
                t00, t01, t02, t11, t12, t22, tx, ty, tz = s00, s01, s02, s11, s12, s22, sx, sy, sz
            if k != next_k and k != kmax:
                continue
            next_k += k_step
            m00, m01, m02, m11, m12, m22 = _centered(
                s00, s01, s02, s11, s12, s22, sx, sy, sz, k, center_mean)
            if deriv_weight == 0.0:
                if need_v:
                    vx, vy, vz = approx_normal3(m00, m01, m02, m11, m12, m22)
                    w00, w11, w22 = vx * vx, vy * vy, vz * vz
                    w01, w02, w12 = 2.0 * vx * vy, 2.0 * vx * vz, 2.0 * vy * vz
                    need_v = False
                tr = m00 + m11 + m22
                qv = _quad(w00, w11, w22, w01, w02, w12, m00, m01, m02, m11, m12, m22)
                if rayleigh_at_most(qv, tr, threshold, kind, 0.0):
                    if k >= resume and k < kmax:
                        # Settle the next BLOCK tested sizes at once: for k <= k1 the moment matrix
                        # grows by positive semi-definite terms (about p, and about the mean too), so
                        # a_k <= v^T M_k1 v and c_k >= (tr_k - a_k) / 2 >= (tr_now - v^T M_k1 v) / 2.
                        k1 = min(next_k + (BLOCK - 1) * k_step, kmax)
                        u00, u01, u02, u11, u12, u22, ux, uy, uz = s00, s01, s02, s11, s12, s22, sx, sy, sz
                        for jj in range(k, k1):
                            ex, ey, ez = moved_offset(pts, disp, nbr[r, jj], px, py, pz, qdx, qdy, qdz)
                            u00, u01, u02, u11, u12, u22, ux, uy, uz = add_offset(
                                u00, u01, u02, u11, u12, u22, ux, uy, uz, ex, ey, ez)
                            if jj + 1 == sk:
                                t00, t01, t02, t11, t12, t22, tx, ty, tz = u00, u01, u02, u11, u12, u22, ux, uy, uz
                        m00, m01, m02, m11, m12, m22 = _centered(
                            u00, u01, u02, u11, u12, u22, ux, uy, uz, k1, center_mean)
                        qv = _quad(w00, w11, w22, w01, w02, w12, m00, m01, m02, m11, m12, m22)
                        if rayleigh_at_most(qv, tr, threshold, kind, 0.0):
                            s00, s01, s02, s11, s12, s22, sx, sy, sz = u00, u01, u02, u11, u12, u22, ux, uy, uz
                            j = k1
                            next_k = k1 + k_step
                        else:  # single steps from k (they retake a snapshot at sk if it fell inside)
                            resume = k1
                    continue
                need_v = True  # the normal has turned: estimate it afresh at the next test
                if ratio_at_most(m00, m01, m02, m11, m12, m22, threshold, kind, 0.0):
                    continue
                a, b, cc = eigvalsh3(m00, m01, m02, m11, m12, m22)
                score = ratio_from_eigvals(a, b, cc, kind, 0.0)
            else:
                a, b, cc = eigvalsh3(m00, m01, m02, m11, m12, m22)
                f = ratio_from_eigvals(a, b, cc, kind, 0.0)
                score = f
                if k_prev > 0:
                    score = f + deriv_weight * (f - f_prev) / (k - k_prev)
                f_prev = f
                k_prev = k
            if score > threshold:
                stop = k
                fired = True
                break
        m00, m01, m02, m11, m12, m22 = _centered(
            s00, s01, s02, s11, s12, s22, sx, sy, sz, stop, center_mean)
        a, b, cc = eigvalsh3(m00, m01, m02, m11, m12, m22)
        nx, ny, nz = smallest_eigvec3(m00, m01, m02, m11, m12, m22, a)
        if disp is None:
            out_radius[r] = np.sqrt(d2[r, stop - 1])
        else:  # measured between the moved points
            dx, dy, dz = moved_offset(pts, disp, nbr[r, stop - 1], px, py, pz, qdx, qdy, qdz)
            out_radius[r] = np.sqrt(dx * dx + dy * dy + dz * dz)
        out_kstop[r] = stop
        out_fired[r] = fired
        out_normal[r, 0] = nx
        out_normal[r, 1] = ny
        out_normal[r, 2] = nz
        out_eig[r, 0] = a
        out_eig[r, 1] = b
        out_eig[r, 2] = cc
        if sk > 0:
            if disp is not None:  # the test reads the points as given: their sums afresh (the row is in cache)
                t00, t01, t02, t11, t12, t22, tx, ty, tz = add_moments(
                    pts, None, nbr, r, np.int64(0), sk, px, py, pz,
                    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            elif sk > stop:  # the growth stopped first: carry its sums on to size sk
                t00, t01, t02, t11, t12, t22, tx, ty, tz = add_moments(
                    pts, disp, nbr, r, stop, sk, px, py, pz, qdx, qdy, qdz, s00, s01, s02, s11, s12, s22, sx, sy, sz)
            m00, m01, m02, m11, m12, m22 = _centered(t00, t01, t02, t11, t12, t22, tx, ty, tz, sk, np.bool_(True))
            a, b, cc = eigvalsh3(m00, m01, m02, m11, m12, m22)
            out_scatter[r] = max(a, 0.0) > scatter_t * cc
