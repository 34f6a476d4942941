"""Eigenvalue features of fixed-size neighbour rows: Pauly et al.'s surface variation, the
volumetric-scatter (sphericity) test and the per-point feature type it gives."""
from __future__ import annotations

import numpy as np

from fastfeat.kernels.grow import grow
from fastfeat.knn import CHUNK, sorted_search, unpermute
from fastfeat.threads import using_threads
from fastfeat.validate import as_points


def row_eigenvalues(spts, q, idx, d2, cnt, k):
    """Eigenvalues (m, 3) of each row's first ``k`` neighbours about their mean.

    The grow kernel with k_min = k_max = k and a threshold of 2 (a ratio never
    exceeds 1, so it never fires) reports exactly that.
    """
    m = q.size
    out = (np.empty(m), np.empty(m, np.int32), np.empty(m, np.bool_), np.empty((m, 3)), np.empty((m, 3)))
    grow(spts, q, idx, d2, cnt, k, k, 1, 2.0, 0, True, 0.0, *out, 0, 1.0, np.empty(0, np.bool_), None)
    return out[4]


def scatter_width(params):
    """Neighbours the scatter test needs (0 when it is off)."""
    return params.scatter_neighbors if params.scatter_threshold < 1.0 else 0


def scatter_mask(spts, q, idx, d2, cnt, params):
    """Whether each row's point is volumetric scatter: sphericity a/c of its first
    ``scatter_neighbors`` neighbours about their mean above ``scatter_threshold``.

    A surface sample, even on a crease or a corner, stays below about 0.25 at
    32 neighbours (six CAD models, noise up to 0.4 spacings); tree crowns in
    airborne scans mostly lie above 0.3.
    """
    if scatter_width(params) == 0:
        return np.zeros(q.size, np.bool_)
    e = row_eigenvalues(spts, q, idx, d2, cnt, params.scatter_neighbors)
    # a/c > t without dividing (c = 0 only where every neighbour coincides: not scatter)
    return np.maximum(e[:, 0], 0.0) > params.scatter_threshold * e[:, 2]


FEATURE_TYPES = {"surface": 0, "edge": 1, "scatter": 2}


def classify(filtered, threshold, scatter):
    """``(is_feature, feature_type)`` from the filtered distances.

    feature_type is 0 (surface: filtered h above Th), 1 (edge: the feature
    points) or 2 (volumetric scatter, whatever its h: never a feature).
    """
    is_feature = (filtered <= threshold) & ~scatter
    feature_type = is_feature.astype(np.uint8)
    feature_type[scatter] = FEATURE_TYPES["scatter"]
    return is_feature, feature_type


def surface_variation(points, scales=(8, 16, 24, 32, 40, 48, 56, 64), *, threads: int | None = None) -> np.ndarray:
    """Pauly et al.'s surface variation a/(a+b+c) about the mean, at several neighbourhood sizes.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Coordinates.
    scales : sequence of int, default 8, 16, ..., 64
        Neighbourhood sizes k (neighbours besides the point), each in [3, N-1].
    threads : int, optional
        Threads (default: Numba's setting).

    Returns
    -------
    (N, len(scales)) float64 ndarray
        Surface variation in [0, 1/3] per point and scale, in the caller's order.
    """
    pts = as_points(points, min_points=4)
    ks = [int(k) for k in scales]
    if not ks or min(ks) < 3 or max(ks) >= pts.shape[0]:
        raise ValueError(f"scales must be integers in [3, N-1] = [3, {pts.shape[0] - 1}], got {list(scales)}")
    n = pts.shape[0]
    out = np.empty((n, len(ks)))
    with using_threads(threads):
        spts, perm, search = sorted_search(pts, max(ks))
        for start in range(0, n, CHUNK):
            q = np.arange(start, min(n, start + CHUNK))
            idx, d2, cnt = search.rows(q, max(ks))
            for j, k in enumerate(ks):
                e = row_eigenvalues(spts, q, idx, d2, cnt, k)
                tot = e.sum(axis=1)
                out[q, j] = np.where(tot > 0, np.maximum(e[:, 0], 0) / np.where(tot > 0, tot, 1), 0.0)
    return unpermute(perm, out)[0]
