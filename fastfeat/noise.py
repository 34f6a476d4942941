"""The noise sample: how much noise the cloud has, read at hash-picked points (the same in any
order and tiling), whether it reads alike everywhere, and what the denoising left of it."""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fastfeat.eigenfeatures import row_eigenvalues, scatter_mask, scatter_width
from fastfeat.kernels.planefit import along_line, inplane_nearest
from fastfeat.kernels.quadric import quadric_variance
from fastfeat.plane_estimate import PLANE_MIN_SPREAD
from fastfeat.spacing import nearest_distinct
from fastfeat.spatial import coordinate_sample


NOISE_K = 24  # neighbourhood size of the noise estimate
NOISE_SAMPLES = 8192  # expected number of points sampled for it (32768 before: the same F1 to 0.001, 4x the time)
# ... but at most this share of a smaller cloud, and at least NOISE_SAMPLES_MIN points: on a 10-15k
# point scan 8,192 samples were 57-77% of it and the noise stage a third of robust's extra time
# (sample_c.las); nine models at 10k and 20k points, noise 0 / 0.2 / 0.4, read the same median F1
# to 0.001 with a quarter; an eighth since session 31 (hexbin-crop.las, 38k points: the noise stage
# 17 -> 10 ms of robust's 160; the nine models at 10k / 20k / 50k, the mix of waves / i.i.d. / range /
# Student-t and scan lines at 50k: every median within 0.002, no scan's noise decision changed)
NOISE_SAMPLE_SHARE = 0.125
# 2,048 until session 30: on a 3,000-point scan that was 68% of it and the noise stage a fifth of
# robust's time (warsaw_small.las, robust / paper 1.85-2.10); the nine models at 3,000 and 6,000
# points, seeds 1-2, noise 0 / 0.2 / 0.4, read the same mean F1 to 0.001 with 1,024. 512 since
# session 35 (once the paper's method lost a fixed ~1-4 ms, warsaw_small read 1.83-2.01): the same
# 108 samples' mean F1 0.7025 -> 0.7026 (no sample by more than 0.017; 18 noise decisions moved,
# 15 of them K by 1-2), warsaw_small 19.1 -> 18.0 ms (ratio 1.83 -> 1.73 in the same run),
# epsg_4326 20.3 -> 19.2; their flagged fractions 21.3% -> 21.5%, 0.11% -> 0.11%
NOISE_SAMPLES_MIN = 512


# whether there is noise at all is judged at 12 neighbours, where curvature adds little (clean
# casting: 0.024 spacings at 12, 0.074 at 24); a/k there reads low by this factor in sigma
# (0.84-0.89 on four models at 0.1-0.4 spacings of noise)
NOISE_K_SMALL = 12
_SMALL_BIAS = 0.87
# QUADRIC_NOISE: the noise levels are read from the residual of a quadric height field (six terms,
# kernels.quadric), not of a plane, scaled to read as a plane's a/k on Gaussian noise (its median
# 0.98-0.99 of the plane's). A plane's residual also holds the surface's curvature, which at coarse
# sampling reads as noise: at 10,000 points per model, clean, joint's bores, sharp_sphere and
# rocker-arm read 0.06-0.12 spacings, were denoised and given noise-sized tolerances (nine models'
# median F1 0.881, below the single-scale baseline's best 0.913); the quadric reads 0.07-0.42 of the
# plane there and 0.62-1.02 on the real scans (terrain roughness it partly takes for shape). With
# it: 10k clean 0.929, 50k clean mean 0.881 -> 0.895 (sharp_sphere 0.787 -> 0.827, crank 0.811 ->
# 0.847, rocker-arm 0.638 -> 0.682), the 18 sets' nine-model means summed +0.086 (held out -0.008,
# no set below -0.001), models more than 0.03 below their best 19 -> 17. Whether the samples read
# alike stays the plane's spread (noise_statistic): the quadric's fewer degrees of freedom spread
# more, and Gaussian noise on crank read as uneven (isotropic 0.2: 0.769 -> 0.684). And the local
# noise threshold is the plane's (3.5 sigma > 0.2 spacings, 0.057) times ~0.7, the quadric's share
# on rough terrain: at 0.057 hexbin-crop's ground (0.06 read) lost its local tolerances and 22.1%
# was flagged instead of 14.8%; at 0.04 every real scan flags as before or less but fullwave.laz
# (elliptic scan lines, no local noise either way: 12.4% -> 16.9%).
QUADRIC_LOCAL_NOISE = 0.04


def follows_local_noise(params, noise, homogeneous):
    """Whether the denoising's crease test (:func:`fastfeat.denoise.denoise_points`) and the plane
    estimate's tolerances (LOCAL_NOISE_POOL) follow each point's surrounding noise rather than the cloud's
    median: with method 'robust' where the noise (the quadric's reading at 12 neighbours, in
    spacings) is above QUADRIC_LOCAL_NOISE (0.04: what the base tolerance takes in, 3.5 sigma > 0.2
    spacings, times the quadric's share of rough terrain's reading) and does not read alike at
    every sample (``homogeneous``, see :func:`noise_statistic`)."""
    return bool(params.method == "robust" and not homogeneous and noise > QUADRIC_LOCAL_NOISE)


# expected points of that second reading (of the noise sample: the same coordinate hash below a lower
# bound); its quantile needs no more (the nine models' wavy medians within 0.001 of 8,192 samples'),
# and the whole noise sample cost hexbin-crop.las 9 ms of robust's 150 (512: 0.5 ms of
# warsaw_small.las's 21)
NOISE_LEFT_SAMPLES = 512


def noise_left_fraction(total):
    """The fraction of a cloud of ``total`` points whose noise is read again after the denoising
    (NOISE_LEFT_SAMPLES of them: a subset of :func:`noise_sample`'s, picked by the same hash)."""
    return NOISE_LEFT_SAMPLES / max(total, 1)


def noise_left_values(spts, q, idx, cnt, disp, params):
    """The noise variance the denoising left at each of the sampled points ``q`` (input units
    squared): the quadric's reading (:func:`fastfeat.kernels.quadric.quadric_variance`, NOISE_K
    points) of the points moved by ``disp``, on their rows ``idx`` / ``cnt`` (sorted, at least
    NOISE_K - 1 wide where the cloud has them)."""
    out = np.empty(q.size)
    quadric_variance(spts, q, idx, cnt, noise_k(params), out, disp)
    return out


def noise_k(params):
    """Neighbours of the noise readings (and of the plane estimate's fit area): NOISE_K, at most k_max."""
    return min(NOISE_K, params.k_max)


def noise_width(params):
    """Neighbours per row of the noise sample."""
    return max(noise_k(params), scatter_width(params))


def read_noise_sample(spts, rows, params):
    """(:class:`NoiseReading`, the samples' :func:`sample_distances`, their coordinates, which of them are
    volumetric scatter, their rows ``(q, idx, cnt)``) from sampled points.

    The variance is the median over the samples of a/k, k = 24, about the mean
    (and, to judge whether there is noise at all, the same at k = 12).

    On a sampled surface a/k is the variance of the points along the normal
    (curvature adds little at this size); the median ignores the minority of
    points near features.  The sample is picked by a hash of each point's
    coordinates (:func:`fastfeat.spatial.coordinate_sample`), so tiled and
    in-memory runs pick the same points.
    """
    q = noise_sample(spts)
    k = noise_k(params)
    idx, d2, cnt = rows(q, noise_width(params))
    values = noise_values(spts, q, idx, d2, cnt, k, params.k_min)
    scatter = scatter_mask(spts, q, idx, d2, cnt, params)
    return (noise_statistic(values, scatter), *sample_distances(spts, q, idx, d2, cnt, k), spts[q], scatter,
            (q, idx, cnt))


def sample_distances(spts, q, idx, d2, cnt, k):
    """Of sampled rows: the nearest distinct distances (the mean spacing's, see
    :func:`fastfeat.spacing.spacing_cut`), the squared distances of the ``k``-th neighbours (rows that have
    one; the typical density the plane estimate's fit area follows, ``PLANE_DENSE``) and the
    nearest distances in the tangent plane of ``k`` neighbours (:func:`fastfeat.thresholds.threshold_spacing`)."""
    inplane = np.empty(q.size)
    inplane_nearest(spts, q, idx, d2, cnt, k, inplane)
    return nearest_distinct(d2[:, :k]), d2[cnt >= k, k - 1], inplane


def noise_sample(points, total=None):
    """Indices of the points the noise estimate uses (``total``: the whole cloud's size): about
    NOISE_SAMPLES of them, at most NOISE_SAMPLE_SHARE of the cloud, at least NOISE_SAMPLES_MIN
    (every point of a smaller cloud), picked by a hash of their coordinates
    (:func:`fastfeat.spatial.coordinate_sample`: the same in any order and any tiling)."""
    n = points.shape[0] if total is None else total
    expected = max(NOISE_SAMPLES_MIN, min(NOISE_SAMPLES, NOISE_SAMPLE_SHARE * n))
    return np.flatnonzero(coordinate_sample(points, expected / max(n, 1))).astype(np.int64)


def noise_values(spts, q, idx, d2, cnt, k, k_min):
    """Per sampled point, as an (m, 4) array: the noise variance read at size ``k`` and at
    NOISE_K_SMALL from the residual of the quadric fitted to the point and its neighbours, in the
    units of a plane fit's a/k (:func:`fastfeat.kernels.quadric.quadric_variance`: the curvature
    of a coarsely sampled curved face is not read as noise, QUADRIC_NOISE), the plane's a/k at
    NOISE_K_SMALL (about the mean, clipped at 0), whose spread tells whether the samples read alike,
    and 1 where the point and its ``k_min`` nearest neighbours lie along a line (no tangent plane for
    the plane estimate: :func:`fastfeat.kernels.planefit.along_line`), else 0."""
    ks = min(NOISE_K_SMALL, k)
    out = np.empty((4, q.size))
    for row, kk in zip(out, (k, ks)):
        quadric_variance(spts, q, idx, cnt, kk, row, None)  # every argument given: one compile
    out[2] = np.maximum(row_eigenvalues(spts, q, idx, d2, cnt, ks)[:, 0], 0.0) / ks
    line = np.empty(q.size, np.bool_)
    along_line(spts, q, idx, cnt, min(k_min, idx.shape[1]), PLANE_MIN_SPREAD, line)
    out[3] = line
    return out.T


class NoiseReading(NamedTuple):
    """What the noise sample read (see :func:`noise_statistic`)."""
    variance: float = 0.0  # noise variance per neighbour at NOISE_K (input units squared)
    variance_small: float = 0.0  # the same at NOISE_K_SMALL
    homogeneous: bool = False  # whether the samples read alike, as Gaussian sensor noise does
    line_share: float = 0.0  # the share whose k_min neighbours lie along a line (scan lines far apart)

    @property
    def sigma_small(self) -> float:
        """The noise sigma read at NOISE_K_SMALL, its bias there taken out (input units)."""
        return math.sqrt(self.variance_small) / _SMALL_BIAS


# Gaussian noise on a smooth surface reads alike at every sample: at 12 neighbours the 10th percentile
# of sqrt(a/k) sits at 0.81-0.85 of the 25th, the 25th at 0.75-0.84 of the median (nine models at
# 0.1-0.4 spacings of noise, along the normal or isotropic, Poisson or uniform samples, 2% outliers;
# curvature lifts the median: crank at 0.1 reads 0.75, hence the looser second bound).
# Real scans mix smooth roofs with rough ground and vegetation: every file in ../shared/data/scans
# but sample_c.las reads q10/q25 <= 0.76 or q25/q50 <= 0.69 (autzen_trim 0.76/0.60, ahn3 0.53/0.51)
HOMOGENEOUS_Q10 = 0.78  # q10/q25
HOMOGENEOUS_Q25 = 0.70  # q25/q50


# Coordinates rounded to a lattice (LAS stores integers times a scale) carry an error of step / sqrt(12)
# per axis; along a face's normal it is 0 where the face is axis-aligned and about that elsewhere, so
# it does not read alike at every sample, though it is storage noise, not the scene's roughness.
# Where the sample's coordinates lie on lattices whose rounding error is at least this fraction of the
# noise read at 12 neighbours, the noise counts as alike (nine models rounded to 0.25 / 0.5 mean
# spacings, clean: median F1 0.929 / 0.905 -> 0.947 / 0.909; the real scans' rounding is at most 0.15
# of their reading: append-bug.laz, 0.01 m at 0.086 m spacing). The rounding is also a floor of the
# noise read: rounded prisms, whose exact axis-aligned faces are most samples, read none (F1 0.49-0.51,
# with the floor 0.92-0.94). A step of 0.8 mean spacings or more is the sampling itself (a raster's
# grid: one point a node), not rounding, and is left out.
ROUNDING_ALIKE = 0.5
LATTICE_MAX_STEP = 0.8
_LATTICE_TOL = 1e-4  # coordinate differences within this fraction of a step of a whole multiple of it


def lattice_steps(coords):
    """Per axis, the step of the lattice the coordinates ``coords`` (m, 3) lie on: the smallest
    positive difference between distinct values, where every difference is a whole multiple
    of it (to 1e-4 of the step); 0 for an axis with fewer than 16 distinct values or whose
    values are not on such a lattice (continuous coordinates, or a lattice too sparsely
    occupied for adjacent values to appear)."""
    out = np.zeros(3)
    for a in range(3):
        u = np.unique(coords[:, a])
        if u.size < 16:
            continue
        d = np.diff(u)  # > 0: the values are distinct
        step = d.min()
        r = d / step
        if np.all(np.abs(r - np.round(r)) <= _LATTICE_TOL * np.maximum(r, 1.0)):
            out[a] = step
    return out


def rounding_sigma(coords, max_step=math.inf):
    """RMS over the axes of the rounding error of lattice coordinates, step / sqrt(12) (input
    units; an axis off any lattice, or whose step is ``max_step`` or more, counts 0; see
    :func:`lattice_steps`)."""
    steps = lattice_steps(coords)
    steps[steps >= max_step] = 0.0
    return float(np.sqrt(np.mean(steps ** 2) / 12.0))


def noise_statistic(values, scatter=None):
    """:class:`NoiseReading` from the pooled per-sample values of :func:`noise_values`: the
    medians of the quadric's readings, and whether the samples read alike: of the plane's reading
    at NOISE_K_SMALL, the 10th percentile at least 0.78 of the 25th, the 25th at least 0.70 of the
    median (the bounds were read off the plane's; the quadric's fewer degrees of freedom spread
    its readings more, QUADRIC_NOISE), over the samples whose k_min neighbours do not lie along a
    line (all of them where every one does). Along a line the plane is undetermined and its a/k
    reads the lesser of two noise-sized spreads, low: on scan lines 3 spacings apart (a fifth of
    the samples along a line) Gaussian noise read unalike, and the cloud's tolerances followed each
    point's local noise, which a crease inflates (nine models at R = 3, 0.1 / 0.2 spacings: median
    F1 0.600 / 0.561 -> 0.631 / 0.580; 8 of 108 scan-line sets changed their decision, all at R = 3,
    each up by 0.002-0.058; no Poisson-disk, i.i.d., isotropic, range, outlier, wavy, density or
    10k-point set and no real scan changed).

    Samples flagged as volumetric scatter (``scatter``) are left out, unless
    every sample is: vegetation would otherwise pass for surface noise.
    """
    if scatter is not None and not scatter.all():
        values = values[~scatter]
    if not values.shape[0]:
        return NoiseReading()
    med = np.median(values[:, :2], axis=0)
    # quantiles of the variances: squared ratios of those of the noise (line samples left out: above)
    planar = values[:, 2] if values[:, 3].all() else values[values[:, 3] == 0, 2]
    q10, q25, q50 = np.quantile(planar, [0.1, 0.25, 0.5])
    homogeneous = bool(q50 > 0.0 and q10 >= HOMOGENEOUS_Q10 ** 2 * q25 and q25 >= HOMOGENEOUS_Q25 ** 2 * q50)
    return NoiseReading(float(med[0]), float(med[1]), homogeneous, float(values[:, 3].mean()))


