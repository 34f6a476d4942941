"""The bilateral filter stage (paper Sec. 3) over neighbour rows, its default settings, and the
public :func:`bilateral_filter`."""
from __future__ import annotations

import numpy as np

from fastfeat.eigenfeatures import scatter_width
from fastfeat.kernels.bilateral import bilateral
from fastfeat.kernels.vote import majority
from fastfeat.knn import CHUNK, sorted_search, unpermute
from fastfeat.params import Parameters
from fastfeat.spacing import mean_spacing, nearest_distinct
from fastfeat.threads import using_threads
from fastfeat.validate import as_points, as_values


def run_filter(spts, values, rows, sigma_spatial, sigma_range, alpha, iterations, progress=None, own=False,
                scatter=None):
    """``iterations`` bilateral passes.  ``rows`` is ``(idx, count)`` for every point, or
    ``(row function, width)`` to make the rows chunk by chunk (nothing N-sized kept).
    ``own``: ``values`` is a float64 array the caller no longer needs (no copy is made).

    With ``scatter`` (a flag per point) the same rows also vote it (:func:`majority`,
    on the first pass) and ``(filtered, voted)`` is returned.
    """
    cur = values if own and values.dtype == np.float64 else np.array(values, dtype=np.float64)
    nxt = np.empty_like(cur) if iterations else None
    voted = None if scatter is None else np.empty_like(scatter)
    n = cur.size
    for it in range(max(iterations, int(scatter is not None))):
        for sl, q, idx, cnt in row_chunks(rows, n):
            if it < iterations:
                bilateral(spts, cur, q, idx, cnt, sigma_spatial, sigma_range, alpha, nxt[sl])
            if it == 0 and scatter is not None:
                majority(scatter, q, idx, cnt, voted[sl])
        if it < iterations:
            cur, nxt = nxt, cur
            if progress is not None:
                progress("filter", it + 1, iterations)
    return cur if scatter is None else (cur, voted)


def filter_hops(params):
    """Row hops from a point the filter stage reads: bilateral passes, and at least one
    where the scatter vote runs (:func:`filter_stage`)."""
    if not params.filter_neighbors:
        return 0
    return max(params.filter_iterations, int(scatter_width(params) > 0))


FILTER_RANGE_RADIUS = 1.0  # default range sigma of the bilateral filter, in mean spacings ...
FILTER_RANGE_PLANE = 2.5  # ... where h is the plane estimate (see Parameters.filter_sigma_range)
FILTER_ALPHA = 0.5  # default blend of the bilateral filter ...
FILTER_ALPHA_DENOISED = 0.7  # ... where the points were denoised (see Parameters.filter_alpha)


def filter_settings(params, plane=False, denoised=False):
    """(range sigma in mean spacings, blend alpha) of the bilateral filter: ``filter_sigma_range``
    and ``filter_alpha``, or their defaults for h the radius or, with ``plane``, the plane
    estimate (1.0 or 2.5), and for points as given or, with ``denoised``, moved (0.5 or 0.7)."""
    sigma = params.filter_sigma_range
    if sigma is None:
        sigma = FILTER_RANGE_PLANE if plane else FILTER_RANGE_RADIUS
    alpha = params.filter_alpha
    if alpha is None:
        alpha = FILTER_ALPHA_DENOISED if denoised else FILTER_ALPHA
    return float(sigma), float(alpha)


def run_filter_settings(params, run):
    """:func:`filter_settings` of a finished run (a :class:`~fastfeat.result.FeatureResult` or a
    tiled run): from its ``distance_estimate`` and ``denoise_neighbors``."""
    return filter_settings(params, run.distance_estimate == "plane", run.denoise_neighbors > 0)


def filter_stage(spts, vals, rows, params, spacing, scatter, progress=None, plane=False, denoised=False):
    """(filtered h, scatter flags after the vote) for points in processing order.

    The bilateral filter runs ``filter_iterations`` passes over the
    ``filter_neighbors`` rows; on the first, the same rows vote the scatter
    flags: a point is scatter when it or a strict majority of it and its
    filter neighbours are (a crown's flat-looking patches go with the tree).
    ``plane``, ``denoised``: whether h is the plane estimate and the growth saw denoised points
    (:func:`filter_settings`). ``vals`` is consumed.
    """
    iters = params.filter_iterations if (params.filter_neighbors and spacing > 0) else 0
    vote = filter_hops(params) > 0
    if not (iters or vote):
        return vals, scatter
    sigma_range, alpha = filter_settings(params, plane, denoised)
    args = (spts, vals, rows, params.filter_sigma_spatial * spacing, sigma_range * spacing, alpha, iters,
            progress, True)
    return run_filter(*args, scatter=scatter) if vote else (run_filter(*args), scatter)


def row_chunks(rows, n):
    """``(slice, query, idx, count)`` covering points 0..n-1 (see :func:`run_filter`)."""
    if not callable(rows[0]):
        yield slice(0, n), np.arange(n), rows[0], rows[1]
        return
    fn, width = rows
    for start in range(0, n, CHUNK):
        q = np.arange(start, min(n, start + CHUNK))
        idx, _, cnt = fn(q, width)
        yield slice(start, start + q.size), q, idx, np.minimum(cnt, width)


def bilateral_filter(points, values, *, alpha: float = 0.5, sigma_spatial: float | None = None,
                     sigma_range: float | None = None, n_neighbors: int = 16, iterations: int = 1,
                     threads: int | None = None) -> np.ndarray:
    """The paper's bilateral filter of a per-point scalar.

    ``h'_j = (1 - alpha) h_j + alpha * sum_i g_s(|p_j - p_i|) g_r(|h_j - h_i|) h_i / sum_i g_s g_r``
    over point j and its ``n_neighbors`` nearest neighbours.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Coordinates.
    values : array_like, shape (N,)
        Finite values to filter (e.g. ``distance_field(...).distance``).
    alpha : float, default 0.5
        Blend in [0, 1] between the input (0) and the weighted mean (1).
    sigma_spatial : float, optional
        Spatial standard deviation, input units.  Default: the mean
        nearest-neighbour distance (as in the paper).
    sigma_range : float, optional
        Range standard deviation, in the units of ``values``.  Default: the
        mean nearest-neighbour distance.
    n_neighbors : int, default 16
        Neighbours besides the point itself.
    iterations : int, default 1
        Passes of the filter.
    threads : int, optional
        Threads (default: Numba's setting).

    Returns
    -------
    (N,) float64 ndarray
        Filtered values, in the caller's point order.
    """
    pts = as_points(points, min_points=2)
    vals = as_values(values, pts.shape[0])
    p = Parameters(filter_alpha=alpha, filter_neighbors=n_neighbors, filter_iterations=iterations,
                   k_min=3, k_max=max(3, min(n_neighbors, pts.shape[0] - 1)))
    if n_neighbors >= pts.shape[0]:
        raise ValueError(f"n_neighbors must be < N = {pts.shape[0]}, got {n_neighbors}")
    for name, s in (("sigma_spatial", sigma_spatial), ("sigma_range", sigma_range)):
        if s is not None and not (np.isfinite(s) and s > 0):
            raise ValueError(f"{name} must be a positive finite number, got {s}")
    with using_threads(threads):
        spts, perm, search = sorted_search(pts, max(n_neighbors, 1))
        idx, d2, cnt = search.rows(np.arange(pts.shape[0]), max(n_neighbors, 1))
        spacing = mean_spacing(nearest_distinct(d2))
        ss = spacing if sigma_spatial is None else float(sigma_spatial)
        sr = spacing if sigma_range is None else float(sigma_range)
        if not (ss > 0 and sr > 0):
            raise ValueError("the mean nearest-neighbour distance is 0 (all points coincide): "
                             "give sigma_spatial and sigma_range explicitly")
        out = run_filter(spts, vals[perm], (idx[:, :n_neighbors], np.minimum(cnt, n_neighbors)), ss, sr,
                          float(p.filter_alpha), p.filter_iterations)
    return unpermute(perm, out)[0]
