"""The mean spacing of a cloud read a chunk at a time (``fastfeat info``), from whole grid cells."""
from __future__ import annotations

import numpy as np
from pykdtree.kdtree import KDTree

from fastfeat.spatial import coordinate_sample

SAMPLE_POINTS = 200_000  # points the estimate holds at once (every point below it: exact)
# A random sample's nearest distances, scaled by sqrt(sample / points), are right for i.i.d.
# sampling but read an even (Poisson-disk) cloud ~0.7x: thinning at random makes any sample i.i.d.
# So the estimate takes every point of random grid cells CELL rough spacings wide instead, and
# averages over the points at least MARGIN rough spacings inside their cell whose nearest neighbour
# is nearer than their cell's wall: those nearest distances are exact.
CELL = 40.0
MARGIN = 4.0
_MIX = (np.int64(0x9E3779B1), np.int64(0x85EBCA77))  # cell key mixing (wraps; a collision only adds a cell)


def _nearest_distinct(points):
    """Nearest distinct-neighbour distance of every point of a duplicate-free cloud."""
    if points.shape[0] < 2:
        return np.zeros(0)
    return KDTree(points).query(points, k=2)[0][:, 1]


def mean_spacing_streamed(chunks, n: int, sample_points: int | None = None, seed: int = 0) -> float | None:
    """Mean distance from each point to its nearest distinct neighbour, in at most two passes.

    Parameters
    ----------
    chunks : callable
        ``chunks()`` returns a fresh iterable of (m, 3) float arrays of finite coordinates, the
        whole cloud once (called twice where ``n`` > ``sample_points``).
    n : int
        Number of points in all (an upper bound will do).
    sample_points : int, optional
        Points held at once (default SAMPLE_POINTS, 200,000). Up to that many the mean is over
        every point (exact); above, over the interior points of random grid cells of about that
        many points in all.
    seed : int, default 0
        Seed of the cells' random order. The sample hashes the coordinates
        (:func:`fastfeat.spatial.coordinate_sample`), so the estimate depends neither on the
        points' order nor on the chunking.

    Returns
    -------
    float or None
        The mean spacing (input units); None for fewer than two distinct points.
    """
    sample_points = SAMPLE_POINTS if sample_points is None else sample_points
    rng = np.random.default_rng(seed)
    keep = min(1.0, sample_points / n) if n else 1.0
    sample = [xyz[coordinate_sample(xyz, keep)] for xyz in chunks()]  # by coordinates: any order
    sample = np.unique(np.concatenate(sample), axis=0) if sample else np.zeros((0, 3))
    nn = _nearest_distinct(sample)
    if nn.size == 0:
        return None
    if keep >= 1.0:
        return float(nn.mean())
    rough = float(nn.mean()) * keep ** 0.5  # right for i.i.d. samples, short for even ones
    lo = sample.min(axis=0)
    cell = CELL * rough
    if not (cell > 0.0 and np.all((sample.max(axis=0) - lo) / cell < 1e15)):  # int64 cell indices
        return rough
    keys = _cell_keys(sample, lo, cell)
    cells, counts = np.unique(keys, return_counts=True)
    order = rng.permutation(cells.size)
    need = np.searchsorted(np.cumsum(counts[order]), sample_points * keep, side="left") + 1
    picked = np.sort(cells[order[:need]])
    inside = [xyz[np.isin(_cell_keys(xyz, lo, cell), picked, assume_unique=False)] for xyz in chunks()]
    pts = np.unique(np.concatenate(inside), axis=0) if inside else np.zeros((0, 3))
    d = _nearest_distinct(pts)
    local = (pts - lo) - np.floor((pts - lo) / cell) * cell
    wall = np.minimum(local, cell - local).min(axis=1) if pts.size else np.zeros(0)
    exact = (wall >= MARGIN * rough) & (d <= wall)
    return float(d[exact].mean()) if exact.sum() >= 100 else rough


def _cell_keys(xyz, lo, cell):
    idx = np.floor((xyz - lo) / cell).astype(np.int64)
    with np.errstate(over="ignore"):
        return idx[:, 0] * _MIX[0] + idx[:, 1] * _MIX[1] + idx[:, 2]
