"""Near-duplicate points: told apart from the sampling, and merged before a detection.

Exact duplicates are harmless (the spacing skips them). Points a tiny fraction of a spacing apart
-- fused depth maps, overlapping tiles stored at different scales -- are not: the mean spacing, in
which every length and tolerance of the detection is expressed, becomes their gap. A clean fandisk
with 10% of its points doubled 0.001 spacings away scores F1 0.881 instead of 0.971, with half of
them doubled 0.378. :func:`merge_duplicates` makes each group of such points one point;
:func:`fastfeat.detect` warns (:class:`NearDuplicateWarning`) where its noise sample sees many
within 0.015 x the 90th percentile of its nearest distances.
"""
from __future__ import annotations

import warnings

import numpy as np
from pykdtree.kdtree import KDTree

from fastfeat.validate import as_points

# merge_duplicates' default: points within this fraction of the typical 24th-neighbour distance
# (about 0.07 even spacings) are one
NEAR_DUPLICATE = 0.02
# detect warns where more than WARN_FRACTION of its sample has a distinct neighbour within
# WARN_DISTANCE x the 90th percentile of the sample's nearest distinct distances (about 0.02
# spacings; a percentile that twins below 85% of the points cannot move). A line's or a scan line's
# i.i.d. points are that close by chance more often than a surface's: fractions of every point,
# a 1-D i.i.d. line / simple1_3.las's scan lines / i.i.d. and Poisson-disk fandisk 50k 3.7% / 1.2% /
# 0.02% / 0% (the other real scans <= 0.6%); fandisk with 10% of its points twinned 0.01 / 0.03
# spacings away 18% / 4-8%, 70% twinned 0.01 away 67-73%. Until session 22 the unit was 0.002 x the
# median 24th-neighbour distance (~0.007 spacings), which a line's 24th neighbour stretches: 5.0% of
# the i.i.d. line, 1.7% of simple1_3, and 10% of fandisk twinned 0.01 away 5.6-12% (F1 0.879,
# merged 0.970; 0.03 away 0.880 and 0.970, 0.3-1.0% read).
WARN_DISTANCE = 0.015
WARN_FRACTION = 0.05
_PAIR_K = 16  # neighbours searched for a point's near-duplicates


class NearDuplicateWarning(UserWarning):
    """Many points have another within a tiny fraction of the spacing (see :func:`merge_duplicates`)."""


def near_duplicate_fraction(nn_distinct) -> float:
    """Fraction of sampled points whose nearest distinct neighbour (``nn_distinct``, input units)
    lies within WARN_DISTANCE x the 90th percentile of those distances (points with none, inf,
    left out: coincident points are another error's)."""
    d = nn_distinct[np.isfinite(nn_distinct)]
    if not d.size:
        return 0.0
    unit = WARN_DISTANCE * np.quantile(d, 0.9)
    return float(np.mean(d <= unit)) if unit > 0.0 else 0.0


def warn_near_duplicates(fraction: float) -> None:
    """Warn where a detection's sample holds more than WARN_FRACTION near-duplicates."""
    if fraction > WARN_FRACTION:
        warnings.warn(
            f"{fraction:.0%} of the sampled points have another point within {WARN_DISTANCE} x the 90th "
            "percentile of their nearest distances (near-duplicates, e.g. fused depth maps or tiles merged at "
            "different scales); the mean spacing, and every length in it, is then their gap. Merge them first: "
            "keep, inverse = fastfeat.merge_duplicates(points); res = fastfeat.detect(points[keep]); "
            "res.is_feature[inverse] (command line: fastfeat detect --merge-duplicates)", NearDuplicateWarning, stacklevel=3)


def merge_duplicates(points, tolerance: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Group points closer than ``tolerance`` (chains included) and keep one of each group.

    Parameters
    ----------
    points : (N, 3) array_like
        Coordinates; a NaN or infinite point is a group of its own.
    tolerance : float, optional
        Points at most this far apart (input units) are one. Default: NEAR_DUPLICATE (0.02) x the
        median distance to the 24th neighbour, about 0.07 mean spacings of an even sample.
        0 merges exact duplicates only.

    Returns
    -------
    keep : (M,) int64
        Index of each group's kept point (its lexicographically smallest x, y, z: the same
        points whatever the input order), ascending.
    inverse : (N,) int64
        For every input point, its group's position in ``keep``: ``result[inverse]`` gives a
        result on ``points[keep]`` back to every point.
    """
    pts = as_points(points, min_points=1, finite=False)
    n = pts.shape[0]
    finite = np.flatnonzero(np.isfinite(pts).all(axis=1))
    fpts = pts[finite]
    tree = KDTree(fpts) if finite.size else None  # one tree for the default tolerance and the pairs
    if tolerance is None:
        tolerance = _default_tolerance(tree, fpts)
    if isinstance(tolerance, bool) or not np.isfinite(tolerance) or tolerance < 0:
        raise ValueError(f"tolerance must be a finite distance >= 0, got {tolerance!r}")
    label = np.arange(n, dtype=np.int64)  # each group's smallest index; NaN / inf points alone
    if finite.size:
        label[finite] = finite[_group_labels(tree, fpts, float(tolerance))]
    # the kept point: the group's lexicographically smallest coordinates (independent of order)
    order = np.lexsort((pts[:, 2], pts[:, 1], pts[:, 0], label))
    first = np.ones(n, bool)
    first[1:] = label[order][1:] != label[order][:-1]
    keep = np.sort(order[first])
    group_of_keep = np.empty(n, np.int64)
    group_of_keep[label[keep]] = np.arange(keep.size)
    return keep, group_of_keep[label]


def _group_labels(tree, pts, tolerance):
    """Per point, the smallest index of its group (points within ``tolerance``, chains included;
    ``tree``: the kd-tree of ``pts``)."""
    n = pts.shape[0]
    k = min(_PAIR_K, n)
    # the search's bound is strict and squared: a hair above, so that 0 keeps exact duplicates
    bound = tolerance * (1 + 1e-9) + np.sqrt(np.finfo(np.float64).tiny)
    dist, idx = tree.query(pts, k=k, distance_upper_bound=bound)
    dist, idx = dist.reshape(n, k), idx.reshape(n, k).astype(np.int64)
    rows, cols = np.nonzero((idx < n) & (dist <= tolerance))
    a, b = rows, idx[rows, cols]
    a, b = a[a != b], b[a != b]
    label = np.arange(n, dtype=np.int64)
    while True:  # each pair takes its smaller label, then labels follow their own labels
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        new = new[new]
        if np.array_equal(new, label):
            return label
        label = new


def _default_tolerance(tree, pts) -> float:
    """NEAR_DUPLICATE x the median 24th-neighbour distance of the noise sample's points."""
    from fastfeat.noise import NOISE_K, noise_sample

    if pts.shape[0] <= NOISE_K:
        return 0.0
    q = noise_sample(pts)
    d, _ = tree.query(pts[q], k=NOISE_K + 1)
    return NEAR_DUPLICATE * float(np.median(d[:, NOISE_K]))
