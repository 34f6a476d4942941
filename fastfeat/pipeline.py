"""The paper's pipeline: growing PCA -> distance field -> bilateral filter -> threshold.

Internally the cloud is processed in Morton order (for cache locality) and in
chunks of query points (so the N x k_max neighbour table never exists); every
output is returned in the caller's point order.
"""
from __future__ import annotations

import math
import time
from contextlib import contextmanager

import numpy as np

from fastfeat.denoise import denoise_points
from fastfeat.eigenfeatures import classify, scatter_width
from fastfeat.estimates import reads_noise_sample, sample_estimates
from fastfeat.filtering import filter_stage
from fastfeat.kernels.grow import grow
from fastfeat.knn import CHUNK, fits_row_cache, sorted_search, table_rows, unpermute
from fastfeat.noise import noise_k, noise_left_fraction, noise_left_values
from fastfeat.params import Parameters
from fastfeat.plane_estimate import left_tolerances, plane_distances
from fastfeat.result import DistanceField, FeatureResult
from fastfeat.rowstore import CompactRows
from fastfeat.spacing import SpacingSum, check_extent, nearest_distinct, spacing_skips_scatter
from fastfeat.spatial import coordinate_sample
from fastfeat.support import raw_distance, seed_sparseness, support_active, supported
from fastfeat.thresholds import resolve_threshold
from fastfeat.threads import using_threads
from fastfeat.validate import as_neighbor_table, as_points

_RATIO_KIND = {"a/c": 0, "a/(a+b+c)": 1}


class StageTimer(dict):
    """Wall and CPU seconds per named stage: ``with timer.stage(name): ...`` adds to ``timer[name]``."""

    @contextmanager
    def stage(self, name):
        w, c = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            ow, oc = self.get(name, (0.0, 0.0))
            self[name] = (ow + time.perf_counter() - w, oc + time.process_time() - c)


class _Grown:
    """Growth outputs in processing order plus what the filter needs."""

    def __init__(self, n, n_filter, reach=False, filter_rows=True, spacing_cut=math.inf):
        self.radius = np.empty(n, np.float64)
        self.k_stop = np.empty(n, np.int32)
        self.fired = np.empty(n, np.bool_)
        self.normal = np.empty((n, 3), np.float64)
        self.eig = np.empty((n, 3), np.float64)
        # per-point nearest distances only where tiles must pick their core's; the mean needs none
        self.nn_dist = np.empty(n, np.float64) if reach else None
        self.nn_sum = SpacingSum(spacing_cut)
        self.f_rows = CompactRows(n, n_filter) if filter_rows else None  # first n_filter of each row
        # squared distance of each row's last neighbour (inf if short): tiles prove rows exact with it
        self.reach2 = np.empty(n, np.float64) if reach else None
        self.plane = None  # plane distance estimate, when asked for
        self.sparse = None  # float32 local sparseness (seed_sparseness), where the zero-set support runs
        self.scatter = np.zeros(n, np.bool_)  # volumetric scatter (see scatter_mask), set by the growth


def _prepare(points, params, neighbors, nn_ptr):
    """Validated float64 points in processing order, the permutation, a row source and
    the :class:`NeighborSearch` behind it (None for a user's table)."""
    pts = as_points(points, min_points=params.k_max + 1 if neighbors is None else params.k_min + 1)
    n = pts.shape[0]
    if neighbors is None:
        spts, perm, search = sorted_search(pts, grow_width(params))
        return spts, perm, search.rows, search
    cand = as_neighbor_table(neighbors, n, nn_ptr)
    spts = np.ascontiguousarray(pts, dtype=np.float64)
    cache = {}

    def rows(q, w):
        if w not in cache:
            cache[w] = table_rows(spts, cand, w)
        idx, d2, cnt = cache[w]
        return idx[q], d2[q], cnt[q]

    idx, d2, cnt = rows(np.arange(n), grow_width(params))  # the rows the growth will ask for
    short = np.flatnonzero(cnt < params.k_min)
    if short.size:
        raise ValueError(f"neighbors: {short.size} row(s) have fewer than k_min={params.k_min} neighbours "
                         f"besides the point itself (first: row {short[0]} has {cnt[short[0]]})")
    return spts, None, rows, None


def _cache_rows(search, params):
    """Where the noise sample is read (:func:`fastfeat.estimates.reads_noise_sample`) and the cloud is small enough
    (:func:`fastfeat.knn.fits_row_cache`), query every point's growth row now: the noise sample's
    and the denoising's rows are its prefixes, so one query serves the three (on clouds of 10-40k
    points the noise sample was a quarter to three quarters of the cloud, and those queries were a
    third of method 'robust''s extra time).  The rows are the same either way; the paper's
    method, whose growth is the only query, keeps its chunked queries."""
    if search is not None and reads_noise_sample(params) and fits_row_cache(search.n, grow_width(params)):
        search.cache_rows(grow_width(params))


def _denoised(spts, rows, search, params, est, timer):
    """What the growth needs of the points before it runs, as :class:`fastfeat.estimates.SampleEstimates` ``est``
    says: their displacements (``spts`` denoised, see :func:`fastfeat.denoise.denoise_points`; None when not),
    where the noise is read point by point its planes' residual variance, which the plane
    estimate's tolerances follow (None otherwise), and ``est`` with those tolerances following
    the noise the denoising left (:func:`fastfeat.plane_estimate.left_tolerances`).  The search then keeps only the cell
    tables the growth and denoising ask for."""
    k = est.denoise_k
    if search is not None:
        search.keep_only({grow_width(params)} | ({k} if k else set()))
    if not k:
        return None, None, est._replace(sample=None)
    with timer.stage("denoise"):
        disp, var, _ = denoise_points(spts, rows, k, est.noise_sigma, local=est.local_noise)
        if est.plane.active:
            q, idx, cnt = est.sample
            mine = coordinate_sample(spts[q], noise_left_fraction(spts.shape[0]))
            values = noise_left_values(spts, q[mine], idx[mine], cnt[mine], disp, params)
            est = est._replace(plane=left_tolerances(est.plane, est.noise_sigma, k, values))
    return disp, var, est._replace(sample=None)


def grow_all(spts, rows, params, timer, progress=None, plane=None, reach=False, filter_rows=True,
              disp=None, spacing_cut=math.inf, local_var=None):
    """Grow every point of ``spts`` (processing order).  ``disp``: float32 displacements the
    growth sees the points moved by (denoised, see :func:`fastfeat.denoise.denoise_points`;
    default none); the rows, spacing and scatter test stay those of ``spts``, h is measured
    between moved points. ``spacing_cut``: see :func:`fastfeat.spacing.spacing_cut` (and
    :func:`fastfeat.spacing.spacing_skips_scatter`); ``local_var``: the per-point noise variance
    the plane estimate's tolerances follow where ``plane.tau_per_sigma`` > 0
    (:func:`fastfeat.denoise.denoise_points`)."""
    n = spts.shape[0]
    nf = params.filter_neighbors
    width = grow_width(params)
    g = _Grown(n, nf, reach, filter_rows, spacing_cut)
    if plane is not None and plane.active:
        g.plane = np.empty(n, np.float64)
        if filter_rows and plane.support_seed > 0.0:
            g.sparse = np.empty(n, np.float32)
    # the scatter test runs in the growth's pass (its running sums, or with moved points the unmoved
    # row's); off (0), the flags stay False
    scatter_k = scatter_width(params)
    skip_scatter = spacing_skips_scatter(params)
    area_k = noise_k(params)  # the plane's fit area and the seed's sparseness are read there
    for start in range(0, n, CHUNK):
        q = np.arange(start, min(n, start + CHUNK))
        with timer.stage("neighbors"):
            idx, d2, cnt = rows(q, width)
        with timer.stage("grow"):
            sl = slice(start, start + q.size)
            grow(spts, q, idx, d2, cnt, params.k_min, params.k_max, params.k_step,
                 float(params.ratio_threshold), _RATIO_KIND[params.ratio], params.center == "mean",
                 float(params.derivative_weight),
                 g.radius[sl], g.k_stop[sl], g.fired[sl],
                 g.normal[sl], g.eig[sl], scatter_k, float(params.scatter_threshold),
                 g.scatter[sl], disp)
            nn = nearest_distinct(d2)
            g.nn_sum.add(nn, g.scatter[sl] if skip_scatter else None)
            if g.nn_dist is not None:
                g.nn_dist[sl] = nn
            if filter_rows:
                g.f_rows.put(start, idx, cnt)
            if reach:
                g.reach2[sl] = np.where(cnt >= width, d2[:, width - 1], np.inf)
            if g.sparse is not None:
                g.sparse[sl] = seed_sparseness(d2, cnt, area_k, plane.area_r2)
        if g.plane is not None:
            with timer.stage("plane"):
                plane_distances(spts, q, idx, d2, cnt, params, plane, area_k, g.plane[sl], disp, local_var)
        if progress is not None:
            progress("grow", start + q.size, n)
    return g


def grow_width(params):
    """Neighbours per row of the growth pass (the filter and scatter rows are their prefixes)."""
    return max(params.k_max, params.filter_neighbors, 1, scatter_width(params))


NONFINITE = ("raise", "drop")


def _finite_rows(points, nonfinite, neighbors):
    """(points to process, mask of kept rows or None) for the ``nonfinite`` policy."""
    if nonfinite not in NONFINITE:
        raise ValueError(f"nonfinite must be one of {NONFINITE}, got {nonfinite!r}")
    if nonfinite == "raise":
        return points, None
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.dtype.kind not in "fiu":
        return points, None  # as_points reports the real problem
    mask = np.isfinite(arr).all(axis=1)
    if mask.all():
        return points, None
    if neighbors is not None:
        raise ValueError("nonfinite='drop' cannot be combined with a precomputed neighbour table "
                         "(its indices refer to the dropped points too); drop them before building it")
    return arr[mask], mask


def _expand(arr, mask, fill):
    out = np.full((mask.size,) + arr.shape[1:], fill, dtype=arr.dtype)
    out[mask] = arr
    return out


def distance_field(points, *, neighbors=None, nn_ptr=None, params: Parameters | None = None,
                   threads: int | None = None, nonfinite: str = "raise", progress=None,
                   **kwargs) -> DistanceField:
    """Per-point distance to the nearest feature, by growing PCA (paper Sec. 3).

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Coordinates, float32 or float64, any layout; N >= k_max + 1.
    neighbors : array_like, optional
        Precomputed neighbours: an (N, k) index array, or with ``nn_ptr`` the
        flat index array of a pgeof-style CSR table.  Rows are re-sorted by
        distance; the point itself may be present (it is dropped).  Default:
        exact kNN from pykdtree.
    nn_ptr : array_like, optional
        CSR row pointers (N + 1,) for ``neighbors``.
    params : Parameters, optional
        Base parameters; keyword arguments override single fields.
    threads : int, optional
        Threads (default: Numba's setting, i.e. ``NUMBA_NUM_THREADS``).
    nonfinite : {'raise', 'drop'}, default 'raise'
        Points with NaN/inf coordinates: a ValueError, or processed without
        them and given NaN / -1 / False in every output, in place.
    progress : callable, optional
        Called as ``progress(stage, done, total)`` after each chunk.
    **kwargs
        Any field of :class:`Parameters` (only the growth ones matter here).

    Returns
    -------
    DistanceField
    """
    params = Parameters.from_kwargs(params, **kwargs)
    points, keep = _finite_rows(points, nonfinite, neighbors)
    with using_threads(threads):
        spts, perm, rows, search = _prepare(points, params, neighbors, nn_ptr)
        _cache_rows(search, params)
        est = sample_estimates(spts, rows, params)
        timer = StageTimer()
        disp, var, est = _denoised(spts, rows, search, params, est, timer)
        g = grow_all(spts, rows, params, timer, progress, est.plane, filter_rows=support_active(params, est.plane),
                      disp=disp, spacing_cut=est.spacing_cut, local_var=var)
        del disp, var
    h = supported(raw_distance(g, params, est.plane), g, params, est.plane)
    spacing = g.nn_sum.value()
    check_extent(spacing)
    h, radius, k_stop, fired, normal, eig = unpermute(perm, h, g.radius, g.k_stop, g.fired, g.normal, g.eig)
    if keep is not None:
        h, radius, normal, eig = (_expand(a, keep, np.nan) for a in (h, radius, normal, eig))
        k_stop, fired = _expand(k_stop, keep, -1), _expand(fired, keep, False)
    return DistanceField(h, radius, k_stop, fired, normal, eig, spacing)


def detect(points, *, neighbors=None, nn_ptr=None, params: Parameters | None = None,
           threads: int | None = None, nonfinite: str = "raise", progress=None,
           **kwargs) -> FeatureResult:
    """Detect sharp features: distance field, bilateral filter, threshold.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Coordinates, float32 or float64, C or Fortran order or a view; N >= k_max + 1.
        Computation is in float64 relative to each query point.
    neighbors, nn_ptr : array_like, optional
        A precomputed neighbour table (see :func:`distance_field`).
    params : Parameters, optional
        Base parameters; keyword arguments override single fields.
    threads : int, optional
        Threads for every stage (default: Numba's setting, i.e. NUMBA_NUM_THREADS).
        Results are bit-identical for any thread count.
    nonfinite : {'raise', 'drop'}, default 'raise'
        Points with NaN/inf coordinates: a ValueError naming how many and the
        first index, or ``'drop'``: the finite points are processed and the
        dropped ones get NaN (distances, normals), -1 (k_stop) and False
        (is_feature) in place, so indices still line up.
    progress : callable, optional
        Called as ``progress(stage, done, total)`` as stages advance
        ("grow" per chunk of points, "filter" per pass).
    **kwargs
        Fields of :class:`Parameters`, e.g. ``k_max=48, feature_threshold=0.2,
        threshold_unit="relative"``.

    Returns
    -------
    FeatureResult
        Arrays in the input's point order.
    """
    params = Parameters.from_kwargs(params, **kwargs)
    points, keep = _finite_rows(points, nonfinite, neighbors)
    timer = StageTimer()
    with using_threads(threads):
        with timer.stage("order"):
            spts, perm, rows, search = _prepare(points, params, neighbors, nn_ptr)
        with timer.stage("neighbors"):
            _cache_rows(search, params)
        with timer.stage("noise"):
            est = sample_estimates(spts, rows, params)
        disp, var, est = _denoised(spts, rows, search, params, est, timer)
        g = grow_all(spts, rows, params, timer, progress, est.plane, disp=disp, spacing_cut=est.spacing_cut,
                      local_var=var)
        rows = search = disp = var = None  # the search (Morton codes, cell tables) is not needed past the growth
        h = raw_distance(g, params, est.plane)
        if support_active(params, est.plane):
            with timer.stage("support"):
                h = supported(h, g, params, est.plane)
        with timer.stage("filter"):
            spacing = g.nn_sum.value()
            check_extent(spacing)
            max_h = float(g.radius.max()) if g.radius.size else 0.0
            vals = g.radius  # reduced already: its memory takes the filter's input
            vals[:] = h
            g.radius = g.fired = g.reach2 = g.plane = None
            if params.replace_zeros:
                vals[h == 0.0] = -max_h
            filtered, g.scatter = filter_stage(spts, vals, (g.f_rows, params.filter_neighbors), params, spacing,
                                               g.scatter, progress, est.plane.active, est.denoise_k > 0)
            del vals
            g.f_rows = spts = None  # free before the outputs are un-permuted
        with timer.stage("extract"):
            th = resolve_threshold(params, spacing, max_h, est.plane.active, est.plane.default_threshold)
            is_feature, feature_type = classify(filtered, th, g.scatter)
            g.scatter = None
            # one array at a time, each sorted copy dropped once restored: the peak holds one extra
            h, = unpermute(perm, h)
            filtered, = unpermute(perm, filtered)
            is_feature, = unpermute(perm, is_feature)
            feature_type, = unpermute(perm, feature_type)
            k_stop, = unpermute(perm, g.k_stop)
            g.k_stop = None
            normal, = unpermute(perm, g.normal)
            g.normal = None
            eig, = unpermute(perm, g.eig)
            g.eig = None
            if keep is not None:
                h, filtered, normal, eig = (_expand(a, keep, np.nan) for a in (h, filtered, normal, eig))
                k_stop, is_feature = _expand(k_stop, keep, -1), _expand(is_feature, keep, False)
                feature_type = _expand(feature_type, keep, 0)
    return FeatureResult(distance=h, filtered=filtered, is_feature=is_feature, feature_type=feature_type,
                         k_stop=k_stop, normal=normal,
                         eigenvalues=eig, params=params, spacing=spacing, max_distance=max_h, threshold=th,
                         noise_sigma=est.noise_sigma, denoise_neighbors=int(est.denoise_k),
                         distance_estimate="plane" if est.plane.active else "radius",
                         local_noise=est.local_noise, timings=dict(timer))
