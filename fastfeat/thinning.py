"""Thinning clouds whose scan lines lie far apart to an even sample before detection.

A line scanner (a mobile-mapping profiler, an airborne sweep, a terrestrial scan at grazing
incidence) samples densely along its lines and sparsely across them.  Where the lines lie more
than about k_min / 2 along-line spacings apart, a point's k_min nearest neighbours all lie on its
own line: there is no tangent plane to fit, and the robust method reads h there as the k_max
radius, so features are missed (datasets ``sampling='scanlines'``; README, "Scan lines").
:func:`fastfeat.detect` warns (:class:`ScanLineWarning`) where its noise sample sees many such
neighbourhoods; :func:`thin` keeps an even subsample at the lines' own spacing, on which the
detector works as on any even sample (features at the resolution the lines allow).
"""
from __future__ import annotations

import warnings

import numpy as np
from pykdtree.kdtree import KDTree

from fastfeat.kernels.sampling import row_hashes, thin_in_cells
from fastfeat.spatial import coordinate_sample

# ScanLineWarning above this share of sampled k_min neighbourhoods along a line (b <= 0.05 c): scan
# lines 3 / 4 / 6 along-line spacings apart read 18% / 64% / 95%; the real scans of ../shared/data/scans
# at most 24% (epsg_4326.las; fullwave.laz 23%, append-bug.laz 9%, the others under 2%)
WARN_SHARE = 0.3
# thin()'s default radius, in scan-line gaps: fandisk 100k on lines 3 / 4 / 6 spacings apart, thinned
# at 0.8 gaps, scores F1 0.966 / 0.960 / 0.954 against its own 2-spacing band (0.5 gaps: 0.92-0.93)
THIN_GAP = 0.8
GAP_SAMPLES = 8192
GAP_NEIGHBORS = 32


class ScanLineWarning(UserWarning):
    """Many points' k_min nearest neighbours lie along one line (scan lines far apart)."""


def warn_scan_lines(share: float, k_min: int) -> None:
    """Warn where a detection's sample has more than WARN_SHARE of its k_min neighbourhoods
    along a line."""
    if share > WARN_SHARE:
        warnings.warn(
            f"{share:.0%} of the sampled points' {k_min} nearest neighbours lie along a line (scan lines "
            "farther apart than about k_min / 2 spacings along them): no tangent plane is fitted there and "
            "features on them are missed. Thin the cloud to an even sample first: keep = fastfeat.thin(points); "
            "res = fastfeat.detect(points[keep]) (command line: fastfeat detect --thin)", ScanLineWarning,
            stacklevel=3)


def scan_line_gap(points) -> float:
    """Typical gap between neighbouring scan lines (input units).

    For each of about GAP_SAMPLES points picked by a hash of their coordinates: the distance
    to its nearest neighbour more than 30 degrees off the direction to its nearest neighbour
    (on a line scan: the nearest point of the next line), of its GAP_NEIGHBORS nearest; the
    median over them.  On an even sample it is about 1.2 mean spacings.

    Parameters
    ----------
    points : (N, 3) array_like
        Finite coordinates, N >= 3.

    Returns
    -------
    float
    """
    pts = _checked(points)
    q = pts[coordinate_sample(pts, min(1.0, GAP_SAMPLES / pts.shape[0]))]
    k = min(GAP_NEIGHBORS, pts.shape[0] - 1)
    d, nb = KDTree(pts).query(q, k=k + 1)
    off = pts[nb[:, 1:]] - q[:, None, :]
    dist = d[:, 1:]
    first = off[:, 0] / np.maximum(dist[:, :1], np.finfo(float).tiny)
    along = np.einsum("mkj,mj->mk", off, first)
    across2 = np.maximum(dist ** 2 - along ** 2, 0.0)
    gap = np.where(across2 > 0.25 * dist ** 2, dist, np.inf).min(axis=1)  # sin 30 deg = 0.5
    gap = gap[np.isfinite(gap) & (gap > 0)]
    if not gap.size:
        raise ValueError("points: no sampled point has a neighbour off its own line (all collinear?)")
    return float(np.median(gap))


def thin(points, radius: float | None = None) -> np.ndarray:
    """Indices of an even (Poisson-disk) subsample: no two kept points closer than ``radius``.

    Points are taken in the order of a hash of their coordinates and kept unless a kept point
    lies within ``radius``, so the subsample does not depend on point order (exact duplicates
    keep one of them).

    Parameters
    ----------
    points : (N, 3) array_like
        Finite coordinates.
    radius : float, optional
        Least distance between kept points (input units). Default: THIN_GAP (0.8) x
        :func:`scan_line_gap`, an even sample at the spacing of the lines.

    Returns
    -------
    (M,) int64 ndarray
        Ascending indices of the kept points: ``fastfeat.detect(points[keep])``.
    """
    pts = _checked(points)
    if radius is None:
        radius = THIN_GAP * scan_line_gap(pts)
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a positive finite distance, got {radius}")
    lo = pts.min(axis=0)
    cells = np.floor((pts - lo) / radius)
    if cells.max() > 2.0 ** 20:
        raise ValueError(f"radius {radius} is too small for the cloud's extent "
                         f"{(pts.max(axis=0) - lo).max():.6g}: over 2**20 cells along an axis")
    hashes = np.empty(pts.shape[0], np.uint64)
    row_hashes(pts.view(np.uint64), hashes)
    order = np.argsort(hashes, kind="stable")
    keep = thin_in_cells(pts, order, cells.astype(np.int64), float(radius) ** 2)
    return np.flatnonzero(keep)


def _checked(points):
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must be an (N, 3) array, got shape {pts.shape}")
    if pts.shape[0] < 3:
        raise ValueError(f"points: need at least 3, got {pts.shape[0]}")
    if not np.isfinite(pts).all():
        bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
        raise ValueError(f"points must be finite: point {bad} is {pts[bad].tolist()}")
    return pts
