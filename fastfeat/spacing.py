"""The mean spacing every length of method 'robust' is counted in: nearest distinct distances,
strays and volumetric scatter left out, summed exactly (the same in any point order or tiling)."""
from __future__ import annotations

import math

import numpy as np

from fastfeat.exactsum import ExactSum
from fastfeat.knn import sorted_search
from fastfeat.params import Parameters
from fastfeat.threads import using_threads
from fastfeat.validate import as_points


# Method 'robust' leaves out of the mean spacing the points whose nearest neighbour is more than
# SPACING_CUT x the median (of the noise sample) away: isolated outliers, which would otherwise swing
# it and every length in spacings (fandisk 100k with 2% of its points scattered uniformly over the
# bounding box: +16% on the mean, +2.7% with the cut). On clean and noisy samples nothing is that
# far (the largest: 2.1x, Poisson and i.i.d. alike); real scans lose 0-0.8% of their points to it
# but append-bug.laz (2.8%, far strays: its mean spacing halves). A density that varies smoothly,
# as a terrestrial scan's falls with range, keeps its tail: 6x the median is a stray, not a range.
SPACING_CUT = 6.0
# Nor does it count the points typed volumetric scatter (scatter_mask): a stray's or a tree crown's
# nearest neighbour is not the surface's spacing, and every length in spacings followed it. Seed-0
# samples with 10% of their points thrown into the bounding box (typed scatter: 6-7% of them), mean
# spacing 1.22x -> 1.11x the surface's; median default F1 nine models / the 12 held-out parts, clean
# 0.767 / 0.786 -> 0.771 / 0.810 (means 0.768 / 0.773 -> 0.781 / 0.801), at 0.2 spacings 0.744 /
# 0.804 -> 0.757 / 0.801 (means 0.767 / 0.799 -> 0.770 / 0.800); 3% outliers within 0.003, clouds
# without scatter unchanged. Real scans' spacing falls where trees are (ahn3 -4%, 4_6_crop -10%),
# the flagged fractions move by at most 0.4 points (the threshold's unit already left them out).


def spacing_cut(params, nn_sample):
    """Nearest distance above which a point is left out of the mean spacing: SPACING_CUT x the
    median of the sample's ``nn_sample`` for method 'robust', else (or without a sample) inf."""
    med = float(np.median(nn_sample)) if nn_sample.size else 0.0
    return SPACING_CUT * med if params.method == "robust" and med > 0.0 else math.inf


def spacing_skips_scatter(params):
    """Whether the mean spacing leaves out the points typed volumetric scatter: method 'robust'
    (the paper's method keeps the paper's mean over every point)."""
    return params.method == "robust"


def nearest_distinct(d2):
    """Distance to the nearest neighbour at a non-zero distance (0 if none in the row).

    Exact duplicates would otherwise pull the mean spacing, and with it every
    length in spacing units, towards zero.
    """
    out = np.sqrt(d2[:, 0]) if d2.shape[1] else np.zeros(d2.shape[0])
    dup = np.flatnonzero(out == 0.0)  # rows starting with a duplicate: the slow way, only for them
    if dup.size:
        pos = d2[dup] > 0.0
        first = np.argmax(pos, axis=1)
        out[dup] = np.where(pos.any(axis=1), np.sqrt(d2[dup, first]), 0.0)
    return out


class SpacingSum:
    """Mean of the nearest distances at most ``cut`` (see :func:`spacing_cut`), less those of the
    points flagged ``left_out`` (see :func:`spacing_skips_scatter`) unless that leaves none, added
    chunk by chunk. Exactly rounded (== math.fsum), so it depends neither on the point order nor on tiling."""

    def __init__(self, cut=math.inf):
        self.cut = cut
        self.kept = ExactSum()
        self.rest = ExactSum()  # within the cut but left out

    def add(self, nn_dist, left_out=None):
        within = nn_dist <= self.cut
        if left_out is not None:
            self.rest.add(nn_dist[within & left_out])
            within &= ~left_out
        self.kept.add(nn_dist[within])

    def value(self):
        total = self.kept if self.kept.n else self.rest
        return total.value() / total.n if total.n else 0.0


def mean_spacing(nn_dist, cut=math.inf, left_out=None):
    """:class:`SpacingSum`'s mean of the nearest distances ``nn_dist`` in one go (input units)."""
    total = SpacingSum(cut)
    total.add(nn_dist, left_out)
    return total.value()


def robust_spacing(points, *, threads: int | None = None) -> float:
    """Mean nearest-neighbour spacing of a cloud as method 'robust' reads it (input units): the
    nearest distance at a non-zero distance, strays beyond SPACING_CUT x the median left out
    (:func:`spacing_cut`; detect takes the median over its noise sample, this over every point).
    For lengths in spacings of a cloud whose detection result is gone (a detect output file)."""
    pts = as_points(points, min_points=2)
    width = min(8, pts.shape[0] - 1)
    with using_threads(threads):
        _, _, search = sorted_search(pts, width)
        _, d2, _ = search.rows(np.arange(pts.shape[0]), width)
    nn = nearest_distinct(d2)
    return mean_spacing(nn, spacing_cut(Parameters(), nn))


def check_extent(spacing):
    """A clear error where the mean spacing is 0: every point coincides with another."""
    if not spacing > 0.0:
        raise ValueError("points: all points coincide (no two distinct positions within any "
                         "neighbourhood); there is no surface to analyse")
