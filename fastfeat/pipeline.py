"""The paper's pipeline: growing PCA -> distance field -> bilateral filter -> threshold.

Internally the cloud is processed in Morton order (for cache locality) and in
chunks of query points (so the N x k_max neighbour table never exists); every
output is returned in the caller's point order.
"""
from __future__ import annotations

import math
import time
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np

from fastfeat.duplicates import near_duplicate_fraction, warn_near_duplicates
from fastfeat.exactsum import ExactSum
from fastfeat.kernels.bilateral import bilateral
from fastfeat.kernels.grow import grow
from fastfeat.kernels.local_noise import pooled_quantiles
from fastfeat.kernels.order import scatter_back
from fastfeat.kernels.plane import along_line, inplane_nearest, plane_distance, project_to_plane, shift_projection
from fastfeat.kernels.quadric import quadric_variance
from fastfeat.kernels.support import marked_neighbours, neighbour_max
from fastfeat.kernels.vote import majority
from fastfeat.knn import fits_row_cache, sorted_search, table_rows
from fastfeat.params import Parameters
from fastfeat.spatial import coordinate_sample
from fastfeat.result import DistanceField, FeatureResult
from fastfeat.rowstore import CompactRows
from fastfeat.thinning import warn_scan_lines
from fastfeat.threads import using_threads
from fastfeat.validate import as_neighbor_table, as_points, as_values

CHUNK = 32768  # query points per neighbour chunk: ~20 MB of rows at k_max = 64
_RATIO_KIND = {"a/c": 0, "a/(a+b+c)": 1}


class _Timer(dict):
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
    """Where the noise sample is read (:func:`reads_noise_sample`) and the cloud is small enough
    (:func:`fastfeat.knn.fits_row_cache`), query every point's growth row now: the noise sample's
    and the denoising's rows are its prefixes, so one query serves the three (on clouds of 10-40k
    points the noise sample was a quarter to three quarters of the cloud, and those queries were a
    third of method 'robust''s extra time).  The rows are the same either way; the paper's
    method, whose growth is the only query, keeps its chunked queries."""
    if search is not None and reads_noise_sample(params) and fits_row_cache(search.n, grow_width(params)):
        search.cache_rows(grow_width(params))


def _denoised(spts, rows, search, params, est, timer):
    """What the growth needs of the points before it runs, as :class:`SampleEstimates` ``est``
    says: their displacements (``spts`` denoised, see :func:`denoise_points`; None when not),
    where the noise is read point by point its planes' residual variance, which the plane
    estimate's tolerances follow (None otherwise), and ``est`` with those tolerances following
    the noise the denoising left (:func:`left_tolerances`).  The search then keeps only the cell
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
    quadric_variance(spts, q, idx, cnt, min(NOISE_K, params.k_max), out, disp)
    return out


def left_tolerances(plane, sigma, k, values):
    """The :class:`PlaneTolerance` ``plane`` of a cloud denoised with ``k`` neighbours at the noise
    ``sigma`` (input units), its off-plane tolerance (``tau``, ``tau_per_sigma``) raised where the
    noise left reads above the ``sigma / sqrt(k + 1)`` it assumes: NOISE_LEFT_GAIN x the square
    root of the NOISE_LEFT_QUANTILE quantile of ``values`` (:func:`noise_left_values` of the noise
    sample; correlated noise), else ``plane`` itself."""
    left = sigma / math.sqrt(k + 1)
    if not (plane.active and values.size and left > 0.0):
        return plane
    lift = NOISE_LEFT_GAIN * math.sqrt(float(np.quantile(values, NOISE_LEFT_QUANTILE))) / left
    if not lift > 1.0:
        return plane
    # the far faces' RMS bound stays: lifted too, it passed rough ground as planes, and crease lines
    # drawn through them flagged more of it (4_6_crop.las ground 3.0% -> 4.4%, 3.2% with tau alone)
    return plane._replace(tau=max(plane.tau, PLANE_Z * left * lift), tau_per_sigma=plane.tau_per_sigma * lift)


def _grow_all(spts, rows, params, timer, progress=None, plane=None, reach=False, filter_rows=True,
              disp=None, spacing_cut=math.inf, local_var=None):
    """Grow every point of ``spts`` (processing order).  ``disp``: float32 displacements the
    growth sees the points moved by (denoised, see :func:`denoise_points`; default none); the
    rows, spacing and scatter test stay those of ``spts``, h is measured between moved points.
    ``spacing_cut``: see :func:`spacing_cut` (and :func:`spacing_skips_scatter`); ``local_var``: the
    per-point noise variance the plane estimate's tolerances follow where ``plane.tau_per_sigma`` > 0
    (:func:`denoise_points`)."""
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
            nn = _nearest_distinct(d2)
            g.nn_sum.add(nn, g.scatter[sl] if skip_scatter else None)
            if g.nn_dist is not None:
                g.nn_dist[sl] = nn
            if filter_rows:
                g.f_rows.put(start, idx, cnt)
            if reach:
                g.reach2[sl] = np.where(cnt >= width, d2[:, width - 1], np.inf)
            if g.sparse is not None:
                g.sparse[sl] = seed_sparseness(d2, cnt, min(NOISE_K, params.k_max), plane.area_r2)
        if g.plane is not None:
            with timer.stage("plane"):
                plane_distance(spts, q, idx, d2, cnt, params.k_min, params.k_max, plane.tau, plane.far_radius,
                               plane.far_rms, _SIN_MIN, PLANE_MIN_SPREAD, g.plane[sl], disp, plane.company,
                               plane.area_r2, min(NOISE_K, params.k_max), PLANE_DENSE, plane.angle_gain,
                               plane.gap, PLANE_GAP_DENSE, plane.rise,
                               local_var if plane.tau_per_sigma > 0.0 else None, LOCAL_NOISE_POOL,
                               plane.tau_per_sigma, plane.rms_per_sigma, PLANE_TWO_FACES, plane.two_faces_floor,
                               PLANE_TRIM, BOUNDARY_REACH if params.open_boundaries else 0.0)
        if progress is not None:
            progress("grow", start + q.size, n)
    return g


def grow_width(params):
    """Neighbours per row of the growth pass (the filter and scatter rows are their prefixes)."""
    return max(params.k_max, params.filter_neighbors, 1, scatter_width(params))


def noise_width(params):
    """Neighbours per row of the noise sample."""
    return max(min(NOISE_K, params.k_max), scatter_width(params))


def _nearest_distinct(d2):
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
    nn = _nearest_distinct(d2)
    return _mean_spacing(nn, spacing_cut(Parameters(), nn))


def _check_extent(spacing):
    if not spacing > 0.0:
        raise ValueError("points: all points coincide (no two distinct positions within any "
                         "neighbourhood); there is no surface to analyse")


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
# points, seeds 1-2, noise 0 / 0.2 / 0.4, read the same mean F1 to 0.001 with 1,024
NOISE_SAMPLES_MIN = 1024


# 'robust' denoises from this much noise (in mean spacings, read at 12 neighbours) where it reads
# alike at every sample (see noise_statistic): there the crease-keeping projection gains at 0.1
# spacings (nine models' median 0.906 -> 0.932, every model but sharp_sphere up); at 0.07 it loses a
# little (0.934 -> 0.928), and curved parts read up to ~0.06 without any noise (crank at 0.04: 0.778
# -> 0.725 if denoised). Noise that does not read alike is denoised wherever it is read per point
# (follows_local_noise: above 0.04 spacings, 0.057 before the quadric's reading), whose crease test
# keeps clean parts' creases too; until session 14 such clouds were denoised from 0.15 spacings only
# (below, the paper's growth ran)
_ROBUST_MIN_ALIKE_NOISE = 0.09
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
# 'robust' denoises by projecting each point onto the plane of it and its K nearest neighbours,
# K = 25 per mean spacing of noise sigma (read at NOISE_K), 50 per spacing above 0.4 of them,
# clipped to [8, 32]: on fandisk 100k the best K was 6-8 at 0.2 spacings of noise, 8-12 at 0.4,
# 16 at 0.6, 20 at 0.8; more rounds the creases off, fewer leaves noise the ratio test reads as
# edges. The noise inflates the spacing it is read in (0.8 reads ~0.62), hence the steeper slope
# above 0.4 read: the nine models' median at 0.8 spacings 0.569 -> 0.615, at 1.0 0.385 -> 0.479,
# at 0.6 0.714 -> 0.719, below unchanged (twice as steep again: 0.618 / 0.497, but 0.6 0.715)
DENOISE_PER_SIGMA = 25.0
DENOISE_KNEE = 0.4
DENOISE_K_MIN = 8
DENOISE_K_MAX = 32


# Noise that does not read alike at every sample -- a scanner's range noise, whose part along the
# normal follows the incidence angle; noise growing with range; smooth roofs beside rough ground --
# is read per point (follows_local_noise): the plane estimate's tolerances are at least PLANE_Z /
# PLANE_FAR_Z times the sigma of the point's surroundings (less what the denoising removed) as well
# as the cloud's: the median, over the point and its LOCAL_NOISE_POOL - 1 nearest neighbours, of the
# residual variance of each one's plane (the denoising's own: such clouds are denoised from 0.04
# spacings, not 0.15). The median keeps the surroundings' noise where a minority of the planes
# straddle a crease (at 0.2-0.4 spacings of even noise it reads 0.96-0.99 of the true sigma far from
# creases, 1.1-1.5x within a spacing of one; pools of 13 or 40 traded range noise against noise
# ramping across the part). The denoising's crease test reads each point's surroundings too, from
# the rows it already has: the median over its K-row of each one's lower quartile
# (LOCAL_GATE_QUANTILE) over its own K-row -- next to a crease most planes of one row straddle it, so
# one row's median (or the median over 25 re-queried neighbours, +0.6 s per 1M points) gated
# less well. quality.py --noise-model range at 0.15 / 0.3 / 0.5 spacings, median default F1, one
# sigma, the radius and denoising from 0.15 only before -> now: nine models 0.776 / 0.752 / 0.701 ->
# 0.920 / 0.874 / 0.816 (models more than 0.03 below their best 3 / 4 / 6 -> 2 / 2 / 1), the 12
# held-out parts 0.857 / 0.812 / 0.741 -> 0.925 / 0.898 / 0.872 (1 / 2 / 3 -> 0); a plane whose noise
# steps from 0.05 to 0.3 spacings flagged 15% of its rough half, now 2.5% (test_robust). Real
# airborne scans, ground flagged: ahn3_cropped_2 11.7% -> 5.3% (buildings 22.5% -> 18.6%),
# autzen_trim 5.4% -> 2.2%; append-bug.laz (ground 0% -> 4%, vegetation 1% -> 15%) and hexbin-crop
# (ground 9.3% -> 12.7%) the other way (README).
LOCAL_NOISE_POOL = 25
LOCAL_GATE_QUANTILE = 0.25
# The plane estimate's tolerances take the noise the denoising left as sigma / sqrt(K + 1): what the
# projection leaves of noise drawn independently at every point. Noise correlated over a few
# spacings (a smooth error field, as dense matching leaves in photogrammetric clouds: datasets'
# 'wavy' noise, 5 spacings' wavelength) survives it, and the tolerances then read its bumps as far
# faces (fandisk at 0.4 spacings RMS: 18% of the points more than 8 spacings from any crease
# flagged). So NOISE_LEFT_SAMPLES of the noise sample are read again on the denoised points, by the
# quadric at NOISE_K neighbours (noise_left_values), and the off-plane tolerance follows
# NOISE_LEFT_GAIN x its NOISE_LEFT_QUANTILE quantile (as a sigma) where that is above
# sigma / sqrt(K + 1) (left_tolerances). That quantile over sigma / sqrt(K + 1): 0.49-0.69 for independent noise
# (Poisson-disk and i.i.d. samples of fandisk, crank, casting, rocker-arm at 0.2-0.4 spacings,
# along the normal or a scanner's rays), 1.22-1.30 for the 5-spacing waves at 0.2-0.4. Nine
# models (seed 1, 50k), waves of 5 spacings at 0.2 / 0.3 / 0.4 RMS, median default F1 0.822 /
# 0.670 / 0.551 -> 0.854 / 0.780 / 0.717 (means 0.786 / 0.657 / 0.566 -> 0.811 / 0.755 / 0.704;
# single-scale baseline's best 0.809 / 0.772 / 0.718; crank -0.05, rocker-arm -0.02 to -0.027 at
# 0.2-0.3, their ribs and bends read as roughness; fandisk, block, joint +0.23-0.29 at 0.4);
# Poisson-disk and i.i.d. samples, range and Student-t noise unchanged (within 0.005). With the
# far-face RMS bound lifted too: 0.871 / 0.757 / 0.713 (means 0.808 / 0.747 / 0.690) and rough
# ground passed as far faces (below); the median instead of the 25th percentile (1.2x): 0.4 0.725,
# crank i.i.d. at 0.2 -0.051; the 10th percentile (1.8x): 0.703 (both with the RMS bound lifted).
NOISE_LEFT_QUANTILE = 0.25
NOISE_LEFT_GAIN = 1.5
# expected points of that second reading (of the noise sample: the same coordinate hash below a lower
# bound); its quantile needs no more (the nine models' wavy medians within 0.001 of 8,192 samples'),
# and the whole noise sample cost hexbin-crop.las 9 ms of robust's 150 (512: 0.5 ms of
# warsaw_small.las's 21)
NOISE_LEFT_SAMPLES = 512


PLANE_TOL = 0.2  # 'plane' distance: off-plane tolerance in mean spacings ...
PLANE_Z = 3.5  # ... or this many noise sigmas, whichever is larger
# The tangent plane is fitted again without those of its k_min neighbours more than PLANE_TRIM x that
# tolerance off the first fit (twice, keeping at least 5; kernels.plane TRIM_PASSES / TRIM_KEEP).
# Within about a k_min radius of a crease the first fit leans towards the far face's points, and
# the near face's points then leave the tilted plane: h read the nearest of them, short of the
# crease. On clumped samples the k_min neighbours reach farther in mean spacings, so that radius is
# 2-3 spacings there: on fandisk's clean i.i.d. sample 30% of the points 2-2.5 spacings from a
# crease read h more than 0.5 spacings short (1% on the Poisson-disk one; 16% with the refit at 2x,
# 30% with the crease-line estimate off: not its doing). The 18 seed-0 sets of session 19 (noise
# along the normal, isotropic, i.i.d., range, density ratios), means summed: nine +0.009, held out
# +0.051, filleted +0.036, no set's mean lower in any group (i.i.d. clean 0.795 / 0.826 / 0.822 ->
# 0.800 / 0.841 / 0.837; noisy sets barely move: tau is then 3.5 sigmas). Its cost: rocker-arm,
# whose coarse tessellated blends the tilted fits had flagged, -0.019 on i.i.d. samples clean. At
# 2x: held out +0.052, filleted +0.056 but nine -0.002 (rocker-arm's i.i.d. clean -0.041); 4x:
# +0.008 / +0.035 / +0.012. The off-plane tolerance itself at 0.25 / 0.3 spacings instead (it also
# removed fandisk i.i.d.'s far false positives): nine -0.017 / -0.065, filleted +0.084 / +0.157.
PLANE_TRIM = 3.0
# open_boundaries: h is at most the distance to the edge of the sampled surface where that is under
# this fraction of the k_max radius (inside a surface the least reach over 16 directions reads
# 0.8-1 of it; nine models cut open at three quarters of their height: median F1 0.850 / 0.806 /
# 0.781 -> 0.920 / 0.886 / 0.858 at 0 / 0.2 / 0.4 spacings, closed ones within 0.002 on Poisson samples)
BOUNDARY_REACH = 0.5
# crease-line estimate (kernels.plane._crease_line): the far face fitted within 2.5 spacings of the
# nearest off-plane neighbour must be a plane to within max(0.03 spacings, 1.2 noise sigmas left) --
# curved faces are not -- and meet the tangent plane at more than 30 degrees (the sharp-edge angle of
# fastfeat.datasets). Measured on the six CAD models, clean and at 0.1 spacings of noise. The 2.5 are
# density spacings where those are the wider (threshold_spacing): clumped samples (i.i.d., or
# isotropic noise's in-plane jitter) have a mean spacing well below their density's, and a far fit
# that few points wide failed, leaving the nearest off-plane neighbour's overshoot at gentle creases
# (nine models, i.i.d. samples at 0 / 0.2 / 0.4 spacings of noise: median F1 0.807 / 0.744 / 0.609
# -> 0.843 / 0.782 / 0.653; isotropic 0.4: 0.741 -> 0.767; even samples unchanged; the off-plane
# tolerance in density spacings too: clean i.i.d. 0.805, the company radius: no gain).
PLANE_FAR_RADIUS = 2.5
PLANE_FAR_RMS = 0.03
PLANE_FAR_Z = 1.2
PLANE_MIN_ANGLE = 30.0
# an off-plane neighbour counts only if another one lies within 3 spacings of it: a lone point just
# off the plane is an outlier, not the far side of a crease (fandisk 100k at 0.1 spacings of noise
# plus 2% uniform outliers: F1 0.885 -> 0.905, plus 5% at 0.2: 0.792 -> 0.818; nine-model medians
# the same or up at every noise level). 2 spacings gains a little more on outliers but costs i.i.d.
# samples, whose clumps halve the mean spacing (fandisk 100k at 0.4: 0.694 -> 0.661); 1 costs the
# clean Poisson-disk samples 0.05.
PLANE_COMPANY = 3.0
# where the 24th neighbour is nearer than typical (the median over the noise sample), the density
# q times the typical with q >= 1.4, the tangent plane is fitted to q k_min neighbours, not k_min:
# the same area as elsewhere, so a curved face leaves it no nearer where the sampling is denser
# (fandisk 100k with a 4x density ratio, clean: its fillets' false positives at the dense end took
# F1 to 0.878, now 0.902; nine models at 4x: median 0.870 -> 0.895, at 10x 0.823 -> 0.856, at 10x
# plus 0.2 spacings of noise 0.818 -> 0.851; even density unchanged but 0.4 spacings, 0.763 ->
# 0.762: near creases the 3D distances shrink, so 1.2 already moved creases' planes)
PLANE_DENSE = 1.4
# The nearest off-plane neighbour lies past where the surface leaves the plane by about a sampling
# gap, and the gap shrinks with the local spacing: where the sampling is denser a curved face reads
# nearer a feature (fandisk clean at a 30x density ratio: 21% of the densest fifth's points more
# than 6 spacings from any crease flagged, 0.6% at even density; their h was 0.4 spacings below
# the same surface's at even density). So in a row q >= PLANE_GAP_DENSE times denser than typical
# whose h is that neighbour's (not the crease line: that is measured, no sample's position), h grows
# by PLANE_GAP mean spacings x (1 - 1/sqrt(q)), the local spacing's shortfall (at most 3/4). Nine
# models / the 12 held-out parts (seed 0 samples), median default F1 before -> after: at a 4x
# density ratio clean 0.906 / 0.931 -> 0.929 / 0.941; 30x at 0.2 spacings 0.800 / 0.833 -> 0.870 /
# 0.863 (models more than 0.03 below their best 4 / 7 -> 1 / 3); even density unchanged at 0.4 and
# 0.6 spacings. From q > 1 instead (4x 0.935 / 0.943, 30x 0.871 / 0.866) even samples lost 0.003-0.005
# under noise: near creases the 3-D ball holds more surface and q reads up to ~1.2 there.
# 0.8 and 1.3 spacings were worse at 4x and 30x; so was lowering h where q < 1 (30x clean: median
# 0.872 against 0.900) and growing the crease line's h too (0.895).
PLANE_GAP = 1.0
PLANE_GAP_DENSE = 1.2
# An off-plane neighbour must also rise above the tangent plane more steeply than PLANE_RISE degrees
# as seen from the point: a bend gentler than about twice that leaves nothing off the plane (the
# truth's sharp edges are those over 30 degrees; tessellated curved faces bend by 5-25 degrees
# between facets), nor does a curved face nearer than about its radius x tan(8 deg).
# Clean, nine models / 12 held-out parts, median default F1 0.954 / 0.960 -> 0.965 / 0.965, means
# 0.876 / 0.940 -> 0.882 / 0.945 (sharp_sphere 0.772 -> 0.793, fandisk 0.954 -> 0.966, the lathe part
# with 25-degree turns 0.934 -> 0.963; the convex polyhedra's 35-degree creases within 0.003); at a 4x
# density ratio 0.929 / 0.941 -> 0.950 / 0.950. 6 degrees gained less, 10 cost the convex polyhedra
# 0.007-0.011, 14 0.03. Until session 15 it was off under noise (denoised clouds), where at 0.1
# spacings it cost the convex polyhedra 0.006-0.007; with the two-faces estimate, on there too:
# seed-0 samples at 0.1 / 0.2 spacings, medians 0.938 / 0.887 -> 0.933 / 0.881 (nine: the convex
# polyhedra sit at the median and lose 0.005-0.009, crank 0.010) and 0.939 / 0.923 -> 0.943 / 0.924
# (held-out), means 0.866 / 0.833 -> 0.870 / 0.838 and 0.923 / 0.901 -> 0.924 / 0.905
# (sharp_sphere at 0.1 0.748 -> 0.783, within 0.03 of its best now; casting, joint, fandisk,
# rocker-arm +0.003-0.013); over 18 sets (noise along the normal, isotropic, i.i.d., range,
# density ratios) no mean fell by more than 0.001 and models more than 0.03 below their best went
# 25 -> 21; real scans flag less ground (append-bug 4.2% -> 2.9%, hexbin-crop 12.8% -> 11.0%).
PLANE_RISE = 8.0
# Under noise the plane estimate's error follows the crease angle: the denoising rounds creases off
# and the far-face fit sees the far face flatter than it is, so at right angles the crease line falls
# short (fandisk at 0.6 spacings: -0.3 spacings at a true 2), while at gentle ones (30-60 degrees)
# the fit fails the 30-degree test and the nearest off-plane neighbour overshoots by its height over
# the slope (+0.5-0.7). So wherever the far face could be fitted, h moves by PLANE_ANGLE_GAIN x (the
# noise read above 0.1 spacings) per radian of the fitted angle between the planes from 65 degrees
# (fading out below 25; kernels.plane._angle_move). Nine models, 0.2/0.4/0.6/0.8/1.0 spacings:
# median F1 at default parameters 0.862/0.776/0.734/0.636/0.493 -> 0.873/0.817/0.757/0.676/0.559
# (with the Th floor 1.5, plane_threshold), models more than 0.03 below their best threshold
# 1/3/5/6/3 -> 1/1/1/2/2; 0 and 0.1 unchanged. Gentle creases gain most (convex polyhedra at 0.4: 0.78 -> 0.83), right angles
# lose up to 0.01-0.02 at 0.2. Tried: from 0 noise (1.72 x the noise: means -0.010/-0.005 at
# 0.1/0.2), 1.3x, 2.6x above 0.15, no fade (medians +0.01-0.03, but dense curved parts turn into
# features: fandisk at a 10x density ratio and 0.2 spacings 0.897 -> 0.842, with the fade 0.869).
PLANE_ANGLE_GAIN = 2.2
# A point on a crease that the denoising rounded off fits the bisector as its tangent plane, which
# each face leaves at half the crease's angle: below the crease line's 30 degrees at gentle creases,
# so h was the nearest off-plane neighbour's, about tau / tan(half the angle) away on either side
# (42-48 degree creases at 0.4 spacings of noise: median raw h 1.7 spacings on the crease line, 1.5
# at 1-1.5 spacings from it -- h rose towards the crease). Where the far face is a plane too flat
# for the crease line, the nearest off-plane neighbour on the other side has a planar far face too,
# the two meet at over 30 degrees and their intersection line passes within PLANE_TWO_FACES x tau
# of the point along its normal (the apex of the V), h is the in-plane distance to that line
# (kernels.plane._two_faces; the planes fitted to a curved face beyond meet about as far above
# the point as they lie below its tangent plane, tau or more). Nine models / 12 held-out parts
# (seed 0 samples), median default F1, noise along the normal 0.4 / 0.6 spacings: 0.830 / 0.773
# -> 0.856 / 0.801 and 0.893 / 0.852 -> 0.900 / 0.860 (held-out means 0.865 / 0.810 -> 0.872 /
# 0.823, parts more than 0.03 below their best 1 / 2 -> 0 / 1; lathe-1 at 0.4 0.760 -> 0.808, the
# convex polyhedra 0.83 -> 0.86; right angles and curved faces lose up to 0.008: joint 0.904 ->
# 0.896, whose small bores turn partly into features); clean / 0.1 / 0.2 0.965 / 0.937 / 0.880 ->
# 0.966 / 0.938 / 0.887; isotropic 0.2 / 0.4 / 0.6 0.869 / 0.770 / 0.687 -> 0.877 / 0.789 /
# 0.710; i.i.d. samples 0.2 / 0.4 0.767 / 0.656 -> 0.773 / 0.676; range noise 0.15 / 0.3 / 0.5
# 0.920 / 0.874 / 0.824 -> 0.921 / 0.884 / 0.838; density ratios 4x / 10x at 0.2 0.871 / 0.881 ->
# 0.880 / 0.884. Means over those 18 sets never fell. Run wherever a far face was fitted (not only
# where it is too flat) the same within 0.005 at 1.6x the plane stage's time; offsets from the
# tangent plane (not the point) found fewer rounded creases for as many curved-face false positives
# (0.5 x tau: the nine models' 0.4 median 0.845); 0.75 x tau from the point gained 0.005 more in
# the means but cost joint and rocker-arm 0.017-0.019 at 0.4.
PLANE_TWO_FACES = 0.5
# ... and within at least PLANE_TWO_FACES_ROUNDING x sqrt(K + 1) mean spacings on clouds denoised
# with K neighbours. The projection onto each point's K-plane lowers a crease's apex by a sag that
# grows with the K-neighbourhood's radius (~sqrt(K + 1) spacings), not with the noise it leaves:
# on lathe-1 the apex the two faces' planes meet at lay a median 0.33 spacings above the point on
# the crease at 0.2 spacings of noise (K 8; 1.4 tau, so the test failed on 55% of them), 0.47 at
# 0.6 (K 14; 0.9 tau). Over the 18 sets (as above, seed 0): nine-model means summed +0.023,
# held-out +0.063, parts more than 0.03 below their best 21 -> 19; at 0.4 / 0.6 the nine models'
# medians 0.857 / 0.799 -> 0.867 / 0.822 (lathe-1 at 0.6 0.699 -> 0.767, within 0.03 of its best;
# the convex polyhedra +0.01-0.025; joint, rocker-arm -0.010-0.012, casting, fandisk -0.005: more
# of the small bores and fillets turn into features). Clean clouds (K = 0) are unchanged. A fixed
# 0.3 / 0.4 spacings read +0.024 / +0.006 (nine) and +0.052 / +0.089 (held out); 0.08 / 0.12 x
# sqrt(K + 1): +0.019 / +0.016 and +0.036 / +0.087.
PLANE_TWO_FACES_ROUNDING = 0.1
PLANE_ANGLE_NOISE = 0.1
_SIN_MIN = math.sin(math.radians(PLANE_MIN_ANGLE))
# a k_min neighbourhood with b/c <= 0.05 is a line, not a surface: no CAD sample has one (the 1st
# percentile is 0.26); 22% of fullwave.laz (UAV scan lines) and 8% of append-bug.laz do. Nor do
# far faces that spread less and no more than LINE_WIDTH tolerances across fix a plane (session 26):
# on scan-line samples (datasets 'scanlines') the off-plane points beyond a crease often lie on one
# line, and the crease line drawn from any plane through it landed anywhere (a cube on lines 3
# spacings apart: 97 points more than 4 spacings from any edge read h < 1 spacing, now 0). Nine
# models, lines 1.5 / 2 / 3 spacings apart, clean and at 0.2: means +0.012 / +0.013 / +0.017 /
# +0.009 / +0.002 / +0.004 (casting +0.07-0.11 at 1.5-2, joint +0.04 at 2-3; the convex polyhedra
# -0.025 / -0.069 at 3 clean, where planes through one line had read about right); Poisson-disk
# and i.i.d. samples (nine, held out, filleted) unchanged; real scans flag 0-0.5 points less, on
# ground and vegetation (append-bug 5.8% -> 5.5%, MixedConifer 13.9% -> 13.4%, buildings unchanged)
PLANE_MIN_SPREAD = 0.05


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


def reads_noise_sample(params):
    """Whether the noise sample is read: method 'robust', or the 'plane' estimate's tolerances."""
    return params.method == "robust" or params.distance_estimate == "plane"


def _sample_estimates(spts, rows, params):
    """:class:`SampleEstimates` from the noise sample (defaults for the paper's method)."""
    if not reads_noise_sample(params):
        return SampleEstimates()  # the paper's method: nothing to estimate
    *reading, sample = _noise_variance(spts, rows, params)
    return sample_globals(params, *reading)._replace(sample=sample)


def spacing_cut(params, nn_sample):
    """Nearest distance above which a point is left out of the mean spacing: SPACING_CUT x the
    median of the sample's ``nn_sample`` for method 'robust', else (or without a sample) inf."""
    med = float(np.median(nn_sample)) if nn_sample.size else 0.0
    return SPACING_CUT * med if params.method == "robust" and med > 0.0 else math.inf


def spacing_skips_scatter(params):
    """Whether the mean spacing leaves out the points typed volumetric scatter: method 'robust'
    (the paper's method keeps the paper's mean over every point)."""
    return params.method == "robust"


def sample_globals(params, nv, nn_sample, rk2_sample, inplane_sample, coords=None, scatter=None):
    """:class:`SampleEstimates` from the sample's :class:`NoiseReading` ``nv`` (see
    :func:`noise_statistic`), :func:`sample_distances` ``nn_sample``, ``rk2_sample``,
    ``inplane_sample``, the sampled points' ``coords`` (m, 3: where they lie on a lattice,
    the noise is at least its rounding error, and counts as alike where that explains at least
    half of it, ROUNDING_ALIKE) and ``scatter`` (m,: the samples typed volumetric scatter, which
    the threshold's in-plane spacing leaves out)."""
    warn_near_duplicates(near_duplicate_fraction(nn_sample))
    if uses_plane(params):
        warn_scan_lines(nv.line_share, params.k_min)
    cut = spacing_cut(params, nn_sample)
    sample_spacing = _mean_spacing(nn_sample, cut, scatter if spacing_skips_scatter(params) else None)
    sigma = float(np.sqrt(nv.variance))
    # the noise read at 12 neighbours, in spacings (curvature adds almost nothing there)
    # (coincident points have no spacing: the growth's extent check reports them)
    small = np.sqrt(nv.variance_small) / _SMALL_BIAS / sample_spacing if sample_spacing > 0 else 0.0
    alike = nv.homogeneous
    if coords is not None and coords.shape[0] and sample_spacing > 0:
        rounding = rounding_sigma(coords, LATTICE_MAX_STEP * sample_spacing)
        if rounding > 0.0:
            # at least the rounding's noise, even where exact axis-aligned faces are most samples
            sigma = max(sigma, rounding)
            small = max(small, rounding / sample_spacing)
            alike = alike or rounding >= ROUNDING_ALIKE * small * sample_spacing
    local = follows_local_noise(params, small, alike)
    k = 0
    if params.method == "robust" and sample_spacing > 0 and (
            local or (alike and small >= _ROBUST_MIN_ALIKE_NOISE)):
        k = denoise_neighbors(params, sigma / sample_spacing)
    plane = PlaneTolerance()
    if uses_plane(params):  # against the noise left after denoising, if any
        shrink = 1.0 / math.sqrt(k + 1) if k else 1.0
        left = sigma * shrink
        area_r2 = float(np.median(rk2_sample)) if rk2_sample.size else 0.0
        density = DENSITY_SPACING * math.sqrt(area_r2)
        # a stray's or a crown's "tangent plane" spacing is not the surface's (10% outliers: +10%)
        surface = (nn_sample <= cut) if scatter is None else (nn_sample <= cut) & ~scatter
        th = plane_threshold(small * sample_spacing, sample_spacing, _mean_spacing(inplane_sample[surface]),
                             density)
        plane = PlaneTolerance(max(PLANE_TOL * sample_spacing, PLANE_Z * left),
                               PLANE_FAR_RADIUS * max(sample_spacing, density),
                               max(PLANE_FAR_RMS * sample_spacing, PLANE_FAR_Z * left), th,
                               PLANE_COMPANY * sample_spacing, area_r2,
                               PLANE_ANGLE_GAIN * max(0.0, small - PLANE_ANGLE_NOISE) * sample_spacing,
                               PLANE_GAP * sample_spacing, math.tan(math.radians(PLANE_RISE)),
                               two_faces_floor=PLANE_TWO_FACES_ROUNDING * math.sqrt(k + 1) * sample_spacing
                               if k else 0.0, support_seed=SUPPORT_SEED * sample_spacing,
                               first_fire=FIRST_FIRE_UNITS * max(sample_spacing, density))
    if local and plane.active:
        plane = plane._replace(tau_per_sigma=PLANE_Z * shrink, rms_per_sigma=PLANE_FAR_Z * shrink)
    return SampleEstimates(k, sigma if params.method == "robust" else 0.0, plane, cut, local)


def uses_plane(params):
    """Whether h is the 'plane' estimate: asked for, or 'auto' with method 'robust' (the paper's
    method keeps the paper's radius)."""
    return params.distance_estimate == "plane" or (
        params.distance_estimate == "auto" and params.method == "robust")


def follows_local_noise(params, noise, homogeneous):
    """Whether the denoising's crease test (:func:`_local_straddlers`) and the plane estimate's
    tolerances (LOCAL_NOISE_POOL) follow each point's surrounding noise rather than the cloud's
    median: with method 'robust' where the noise (the quadric's reading at 12 neighbours, in
    spacings) is above QUADRIC_LOCAL_NOISE (0.04: what the base tolerance takes in, 3.5 sigma > 0.2
    spacings, times the quadric's share of rough terrain's reading) and does not read alike at
    every sample (``homogeneous``, see :func:`noise_statistic`)."""
    return bool(params.method == "robust" and not homogeneous and noise > QUADRIC_LOCAL_NOISE)


# default Th in mean spacings: the best-F1 threshold against "within 2 spacings of a sharp edge"
TH_RADIUS = 3.25
# Parameters.feature_band b: the default threshold times 1 + FEATURE_BAND_SLOPE x (b - 2). Scored
# against "within b spacings", the best threshold over the nine models (seed 0) is that factor times
# the band-2 default to within 0.05 at 0 / 0.2 / 0.4 / 0.6 spacings of noise: 0.61-0.67 at b = 1,
# 0.80-0.81 at 1.5, 1.07-1.20 at 2.5, 1.27-1.42 at 3 (clean i.i.d. 0.63 / 0.83 / 1.28 / 1.48; the
# paper's radius 0.75 / 0.83 / 1.27 / 1.52), not b / 2: the filtered h is compressed near the
# crease and under noise. Median default F1 at b = 1 / 1.5 / 3, clean: 0.818 / 0.928 / 0.970
# against the best 0.822 / 0.926 / 0.979 (Th = b spacings: 0.714 / 0.876 / 0.978), at 0.4
# spacings 0.681 / 0.794 / 0.869 against 0.689 / 0.802 / 0.893 (0.609 / 0.792 / 0.775).
FEATURE_BAND_SLOPE = 0.375
# the plane estimate's: 2.15 units of threshold_spacing, lowered by PLANE_TH_PER_NOISE per unit of
# noise above PLANE_TH_NOISE, down to PLANE_TH_MIN (plane_threshold). Before, 2.15 mean spacings less
# 1.5x the noise in mean spacings above 0.1: the mean spacing grows with noise along the normal
# (1.09x the clean one at 0.4 spacings) but shrinks with isotropic noise (0.90x), and i.i.d.
# samples' best threshold does not fall with noise at all, so one schedule could not serve the
# three. Nine models (benchmarks/quality.py), median default-parameter F1, old -> new (with the far
# fit in density spacings, PLANE_FAR_RADIUS): noise along the normal 0 / 0.1 / 0.2 / 0.4 / 0.6 /
# 0.8 / 1.0 spacings 0.954 / 0.938 / 0.873 / 0.817 / 0.757 / 0.676 / 0.559 -> 0.957 / 0.938 /
# 0.883 / 0.829 / 0.769 / 0.687 / 0.559; isotropic 0.2 / 0.4 / 0.6: 0.795 / 0.617 / 0.542 -> 0.872
# / 0.767 / 0.691; i.i.d. samples 0 / 0.2 / 0.4: 0.807 / 0.720 / 0.569 -> 0.843 / 0.782 / 0.653.
# Fitted offline on those clouds' filtered h: 2.15 / 0.7 / 0.15; slopes 0.4-1.3 and knees 0.1-0.25
# lose up to 0.003 in the mean over the fourteen sets, 2.2 costs the clean models 0.011 in the
# median; the floor acts only above 1.08 units of noise.
TH_PLANE = 2.15
PLANE_TH_NOISE = 0.15
PLANE_TH_PER_NOISE = 0.7
PLANE_TH_MIN = 1.5
# mean nearest-neighbour distance / sqrt(median squared 24th-neighbour distance) of clean
# Poisson-disk samples (0.278-0.285 over the nine quality models): times the latter, the spacing
# an even sample of the cloud's density would have (threshold_spacing)
DENSITY_SPACING = 0.2795
# isotropic noise of sigma density spacings clumps an even sample: density / in-plane spacing
# rises by 1.05 per spacing of it above 0.05 (fandisk 100k: 1.05 / 1.14 / 1.26 / 1.36 / 1.50 at
# 0.1 / 0.2 / 0.3 / 0.4 / 0.6; 0.9 or 1.2 per spacing score within 0.002 of it)
JITTER_PER_NOISE = 1.05
JITTER_NOISE = 0.05


def threshold_spacing(sigma, inplane, density):
    """The length the plane estimate's default threshold is counted in (input units; 0 where
    the sample reads none): the in-plane spacing ``inplane`` (mean distance to the nearest
    neighbour in the tangent plane, which noise along the normal does not inflate), raised
    towards the density spacing ``density`` (the spacing an even Poisson-disk sample of the
    same density would have, see DENSITY_SPACING) by at most what in-plane jitter of the noise
    ``sigma`` (input units) explains.

    Both read alike on even samples (1.0-1.06 of each other from 0 to 0.6 spacings of noise
    along the normal). Isotropic noise's in-plane jitter clumps the points as i.i.d. sampling
    does: the in-plane spacing falls (0.75x the clean one at 0.4 spacings) while the density
    spacing does not, and then the density spacing is the unit. i.i.d. samples (density /
    in-plane 1.53 without any noise) keep the in-plane one, the truth's unit too; a grid
    (below 1) keeps it as well."""
    if not (inplane > 0.0 and density > 0.0):
        return 0.0
    jitter = 1.0 + JITTER_PER_NOISE * max(0.0, sigma / density - JITTER_NOISE)
    return inplane * min(max(density / inplane, 1.0), jitter)


def plane_threshold(sigma, spacing, inplane=0.0, density=0.0):
    """Default Th of the plane estimate, in mean spacings ``spacing``, for a cloud with noise
    ``sigma`` (read at 12 neighbours; input units, as are ``inplane`` and ``density``, see
    :func:`threshold_spacing`): 2.15 units, less 0.7x the noise in units above 0.15, down to
    1.5. Noise the denoising leaves behind shrinks h; the estimate's dependence on the crease
    angle is corrected per point (``PLANE_ANGLE_GAIN``), so one threshold serves right-angle and
    gentle creases alike. Without a unit from the sample (0) the unit is the mean spacing."""
    unit = threshold_spacing(sigma, inplane, density) or spacing
    if not unit > 0.0:
        return TH_PLANE
    return max(PLANE_TH_MIN, TH_PLANE - PLANE_TH_PER_NOISE * max(0.0, sigma / unit - PLANE_TH_NOISE)) * unit / spacing


class PlaneTolerance(NamedTuple):
    """Tolerances of the 'plane' distance estimate (input units; see
    :func:`fastfeat.kernels.plane.plane_distance`) and its default threshold."""
    tau: float = 0.0  # off-plane tolerance
    far_radius: float = 0.0  # radius of the far-face fit around the nearest off-plane neighbour
    far_rms: float = 0.0  # largest RMS residual of that fit
    threshold: float = TH_PLANE  # default threshold, in mean spacings (plane_threshold)
    company: float = 0.0  # an off-plane neighbour counts only with another off-plane one this near
    area_r2: float = 0.0  # typical squared distance of the NOISE_K-th neighbour (the plane's fit area)
    angle_gain: float = 0.0  # h moves by this times the crease angle's offset from 65 degrees (per radian)
    gap: float = 0.0  # h grows by this times the local spacing's shortfall where the sampling is denser
    rise: float = 0.0  # off-plane neighbours must rise more steeply than this slope (tangent)
    # where > 0: each point's tau is at least this, and far_rms at least rms_per_sigma, times the
    # noise sigma of its surroundings (LOCAL_NOISE_POOL); 0: one tolerance for the whole cloud
    tau_per_sigma: float = 0.0
    rms_per_sigma: float = 0.0
    two_faces_floor: float = 0.0  # the two-faces apex tolerance's least value (the denoising's sag)
    support_seed: float = 0.0  # raw h at most this marks the zero set (supported_distance; 0: off)
    # a point whose test fired at k_min has h = 0 only where the plane estimate puts a crease within
    # this and within its k_min radius (see FIRST_FIRE_UNITS; 0: always, the paper's rule)
    first_fire: float = 0.0

    @property
    def active(self) -> bool:
        """Whether h is the plane estimate (else the radius)."""
        return self.tau > 0.0

    @property
    def default_threshold(self):
        """The default threshold in mean spacings for :func:`resolve_threshold` where h is the
        plane estimate, else None (the radius's)."""
        return self.threshold if self.active else None


class SampleEstimates(NamedTuple):
    """What the noise sample decides for the whole cloud (:func:`sample_globals`)."""
    denoise_k: int = 0  # plane neighbours K of the denoising projection (0 = none)
    noise_sigma: float = 0.0  # noise sigma (input units; method 'robust' only)
    plane: PlaneTolerance = PlaneTolerance()  # tolerances of the 'plane' estimate, if it is used
    spacing_cut: float = math.inf  # nearest distances above it are left out of the mean spacing
    local_noise: bool = False  # the denoising and the plane estimate follow each point's local noise
    sample: tuple = None  # the noise sample's (q, idx, cnt): read again after the denoising (left_tolerances)


def denoise_neighbors(params, sigma):
    """Plane neighbours K of the denoising projection for a noise ``sigma`` in mean spacings
    (at most k_max)."""
    k = max(DENOISE_K_MIN, math.ceil(DENOISE_PER_SIGMA * (sigma + max(0.0, sigma - DENOISE_KNEE))))
    return int(min(k, DENOISE_K_MAX, params.k_max))


# A point whose own K-plane fits worse than the noise explains -- residual variance (the sum of
# squares over its K + 1 - 3 degrees of freedom) above SHIFT_GATE x sigma^2, about 4x its median:
# the fit straddles a crease -- takes instead the best-fitting of its K neighbours' planes that it
# lies within SHIFT_TOL sigmas of, so the projection keeps it on its own face rather than rounding
# the crease off. Nine models at 0.2 spacings of noise: median F1 0.829 -> 0.849, fandisk 100k
# 0.891 -> 0.926; at 0.4 the same within 0.001 (gate 3x: 0.4 median 0.752; 2x: flat parts lose
# their noise reduction, 0.2 median 0.794; 6x: 0.834, little shifts).
SHIFT_GATE = 4.0
# A point farther from its K-plane than DENOISE_LONE sigmas and than every one of its K neighbours
# is a lone heavy-tailed point (a scanner's mixed pixel, multipath): it moves onto the plane of its
# neighbours alone, where they fit one (residual variance within SHIFT_GATE sigma^2), instead of the
# plane it tilted. Gaussian noise is that far rarely (nine models and held out at 0.1-0.6 spacings
# along the normal within 0.002 in the median); Student-t (3) / Laplace noise of the same sd, nine
# models (seed 0) at 0.15 / 0.3 / 0.5 spacings: median 0.904 / 0.834 / 0.818 -> 0.915 / 0.869 / 0.839,
# 0.912 / 0.854 / 0.819 -> 0.920 / 0.869 / 0.826. Its far false positives came from such points
# (fandisk, t3 at 0.3: 12% of the points beyond 3 sd flagged). Costs: i.i.d. samples at 0.2 -0.006 in
# the mean, isotropic 0.2 -0.002. At 3 sigmas the heavy tails gained as much but held-out parts
# lost 0.004; removing the farthest point of every row (not only the point's own) cost the
# flat-faced parts 0.005-0.013 near creases.
DENOISE_LONE = 3.5
SHIFT_TOL = 2.2


def denoise_points(spts, rows, k, sigma=0.0, reach=False, local=False, only=None):
    """How far every point moves along its normal onto the plane fitted to it and its ``k``
    nearest neighbours (:func:`fastfeat.kernels.plane.project_to_plane`), in processing order.

    With the noise ``sigma`` (input units; 0: off), a lone point farther than DENOISE_LONE
    sigma off its plane and than each of its neighbours takes its neighbours' plane alone
    (a heavy-tailed point: the plane it tilted would keep it off the surface), and a point
    whose own plane fits worse than the noise explains (it straddles a crease) is projected
    instead onto the best-fitting of its ``k`` neighbours' planes that it lies within 2.2 sigma of
    (:func:`fastfeat.kernels.plane.shift_projection`); their rows are kept from the first pass
    for the second (4k + 16 bytes a straddling point while it runs) rather than queried again.
    With ``local``, sigma is each point's surroundings' instead (:func:`_local_straddlers`;
    every row is kept while it runs).

    ``only`` (indices, optional): the points whose displacements are wanted; then only the planes
    they read are fitted (theirs and, with ``sigma``, their ``k``-rows', with ``local`` those
    rows' rows' too: :func:`_denoise_reads`), the same values as over the whole cloud; the
    other points' displacements are 0, their reach inf (nothing proven) and their variance NaN.
    A tile's reading of the noise the denoising left needs a few hundred points'
    (:func:`fastfeat.tiles.noise_left_pass`).

    Returns the (N, 3) float32 displacements (the moved points are ``spts + disp``; 12 bytes
    a point instead of a 24-byte moved copy), with ``local`` the (N,) float32 residual variance of
    each point's own plane (the noise along its normal where the surface is smooth; else None)
    and, with ``reach``, the squared distance of each point's k-th neighbour (inf where it has
    fewer): a tile proves its projections exact with it (a projection reads the k-rows of the
    point's k-row, see :func:`fastfeat.tiles.grow_pass`).
    """
    n = spts.shape[0]
    shift = sigma > 0.0
    local = local and shift
    reads, read_rows = (None, None) if only is None else _denoise_reads(rows, k, only, int(shift) + int(local))
    fit = np.arange(n) if reads is None else reads[-1]
    out = np.empty((n, 3), np.float32)
    reach2 = np.empty(n, np.float64) if reach else None
    wanted = None if reads is None else np.zeros(n, np.bool_)
    if wanted is not None:
        wanted[reads[0]] = True
    fits = np.empty((n if shift else 0, 7), np.float32)  # 28 bytes a point while it runs
    if reads is not None:  # planes not fitted read NaN: nothing may depend on them
        fits[:] = np.nan
    gate = SHIFT_GATE * sigma * sigma
    straddlers = []  # (points, their rows, tolerances) of each chunk, for the second pass: no second query
    kept = []  # with local, over the whole cloud: every chunk's rows
    for start in range(0, fit.size, CHUNK):
        q = fit[start:start + CHUNK]
        idx, d2, cnt = rows(q, k)
        moved = np.empty((q.size, 3), np.float32)
        project_to_plane(spts, q, idx, cnt, k, moved, fits, DENOISE_LONE * sigma, gate)
        out[q] = moved
        if reach:
            reach2[q] = np.where(cnt >= k, d2[:, k - 1], np.inf)
        if local:
            if reads is None:  # a subset reads its own, smaller sets of rows below
                kept.append((q, idx, cnt))
        elif shift:
            mine = fits[q, 6] > gate if wanted is None else (fits[q, 6] > gate) & wanted[q]
            mine = np.flatnonzero(mine)
            straddlers.append((q[mine], idx[mine], cnt[mine], np.full(mine.size, SHIFT_TOL * sigma)))
    if local and reads is not None:  # the lower quartiles pooled at reads[1], the straddlers picked at reads[0]
        straddlers = _local_straddlers(fits[:, 6], [read_rows[1]], [read_rows[0]], k)
    elif kept:
        straddlers = _local_straddlers(fits[:, 6], kept, kept, k)
    del kept
    # the second pass reads the neighbours' planes, all kept by now
    for q, idx, cnt, tol in straddlers:
        moved = out[q]
        shift_projection(spts, q, idx, cnt, k, fits, tol, moved)
        out[q] = moved
    var = fits[:, 6].copy() if local else None
    if wanted is not None:  # the points fitted only for the wanted ones' sake, and the rest: not moved
        out[~wanted] = 0.0
        if reach:
            reach2[~wanted] = np.inf
        if local:
            var[~wanted] = np.nan
    return out, var, reach2


def _denoise_reads(rows, k, only, hops):
    """The points whose planes the displacements of ``only`` read, as a list: ``only`` (sorted,
    unique), then that set with every member's ``k``-row added, ``hops`` times; and the rows
    queried on the way, ``(points, rows, counts)`` of every set but the last."""
    sets, queried = [np.unique(np.asarray(only, np.int64))], []
    for _ in range(hops):
        idx, _, cnt = rows(sets[-1], k)
        queried.append((sets[-1], idx, cnt))
        sets.append(np.union1d(sets[-1], row_members(idx, cnt)))
    return sets, queried


def row_members(idx, cnt):
    """The indices in the valid part of each neighbour row (row i's first ``cnt[i]``), flat."""
    return idx[np.arange(idx.shape[1]) < cnt[:, None]]


def _local_straddlers(var, low_rows, kept, k):
    """The denoising's straddlers where the noise differs across the cloud: (points, rows,
    shift tolerances) per chunk of ``kept`` rows (the first pass's ``k``-rows), picked by
    their own planes' residual variance ``var`` against their surroundings'.

    The surroundings' variance is, over the point and its k-row, the median of each one's
    lower quartile over its own k-row (LOCAL_GATE_QUANTILE): next to a crease most of a row's
    planes straddle it, so a median of one row would read the crease as noise there. The lower
    quartiles are pooled at the points of ``low_rows`` (chunks of (points, rows, counts), which
    must hold every point of ``kept``'s rows: the same chunks over a whole cloud).
    """
    low = np.empty(var.shape[0], np.float32)
    for q, idx, cnt in low_rows:
        part = np.empty(q.size)
        pooled_quantiles(var, q, idx, cnt, k + 1, LOCAL_GATE_QUANTILE, part)
        low[q] = part
    out = []
    for q, idx, cnt in kept:
        around = np.empty(q.size)
        pooled_quantiles(low, q, idx, cnt, k + 1, 0.5, around)
        mine = np.flatnonzero(var[q] > SHIFT_GATE * around)
        out.append((q[mine], idx[mine], cnt[mine], SHIFT_TOL * np.sqrt(around[mine])))
    return out


def _noise_variance(spts, rows, params):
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
    k = min(NOISE_K, params.k_max)
    idx, d2, cnt = rows(q, noise_width(params))
    values = noise_values(spts, q, idx, d2, cnt, k, params.k_min)
    scatter = scatter_mask(spts, q, idx, d2, cnt, params)
    return (noise_statistic(values, scatter), *sample_distances(spts, q, idx, d2, cnt, k), spts[q], scatter,
            (q, idx, cnt))


def sample_distances(spts, q, idx, d2, cnt, k):
    """Of sampled rows: the nearest distinct distances (the mean spacing's, see
    :func:`spacing_cut`), the squared distances of the ``k``-th neighbours (rows that have
    one; the typical density the plane estimate's fit area follows, ``PLANE_DENSE``) and the
    nearest distances in the tangent plane of ``k`` neighbours (:func:`threshold_spacing`)."""
    inplane = np.empty(q.size)
    inplane_nearest(spts, q, idx, d2, cnt, k, inplane)
    return _nearest_distinct(d2[:, :k]), d2[cnt >= k, k - 1], inplane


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
    the plane estimate: :func:`fastfeat.kernels.plane.along_line`), else 0."""
    ks = min(NOISE_K_SMALL, k)
    out = np.empty((4, q.size))
    for row, kk in zip(out, (k, ks)):
        quadric_variance(spts, q, idx, cnt, kk, row, None)  # every argument given: one compile
    out[2] = np.maximum(_eigenvalues_at(spts, q, idx, d2, cnt, ks)[:, 0], 0.0) / ks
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
    its readings more, QUADRIC_NOISE).

    Samples flagged as volumetric scatter (``scatter``) are left out, unless
    every sample is: vegetation would otherwise pass for surface noise.
    """
    if scatter is not None and not scatter.all():
        values = values[~scatter]
    if not values.shape[0]:
        return NoiseReading()
    med = np.median(values[:, :2], axis=0)
    # quantiles of the variances: squared ratios of those of the noise
    q10, q25, q50 = np.quantile(values[:, 2], [0.1, 0.25, 0.5])
    homogeneous = bool(q50 > 0.0 and q10 >= HOMOGENEOUS_Q10 ** 2 * q25 and q25 >= HOMOGENEOUS_Q25 ** 2 * q50)
    return NoiseReading(float(med[0]), float(med[1]), homogeneous, float(values[:, 3].mean()))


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
    e = _eigenvalues_at(spts, q, idx, d2, cnt, params.scatter_neighbors)
    # a/c > t without dividing (c = 0 only where every neighbour coincides: not scatter)
    return np.maximum(e[:, 0], 0.0) > params.scatter_threshold * e[:, 2]


def classify(filtered, threshold, scatter):
    """``(is_feature, feature_type)`` from the filtered distances.

    feature_type is 0 (surface: filtered h above Th), 1 (edge: the feature
    points) or 2 (volumetric scatter, whatever its h: never a feature).
    """
    is_feature = (filtered <= threshold) & ~scatter
    feature_type = is_feature.astype(np.uint8)
    feature_type[scatter] = FEATURE_TYPES["scatter"]
    return is_feature, feature_type


FEATURE_TYPES = {"surface": 0, "edge": 1, "scatter": 2}


def _eigenvalues_at(spts, q, idx, d2, cnt, k):
    """Eigenvalues (m, 3) of each row's first ``k`` neighbours about their mean.

    The grow kernel with k_min = k_max = k and a threshold of 2 (a ratio never
    exceeds 1, so it never fires) reports exactly that.
    """
    m = q.size
    out = (np.empty(m), np.empty(m, np.int32), np.empty(m, np.bool_), np.empty((m, 3)), np.empty((m, 3)))
    grow(spts, q, idx, d2, cnt, k, k, 1, 2.0, 0, True, 0.0, *out, 0, 1.0, np.empty(0, np.bool_), None)
    return out[4]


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


def _mean_spacing(nn_dist, cut=math.inf, left_out=None):
    total = SpacingSum(cut)
    total.add(nn_dist, left_out)
    return total.value()


# A distance needs its zero set (session 17). The plane estimate reads a smooth face of radius R as
# leaving the tangent plane about sqrt(2 R tau) away (1.3 + 0.5 spacings of sampling gap at R = 4
# and tau = 0.2), so a fillet up to ~6 spacings in radius is a plateau of h below the threshold with
# no feature under it, where along a crease the points on it read h near 0. So where no seed lies
# within SUPPORT_HOPS hops over the filter's rows, h is the growth's radius instead, if larger (the
# paper's h). A seed reads raw h at most SUPPORT_SEED mean spacings (the growth's firing points, h =
# 0, included) times the local sparseness (seed_sparseness: where the sampling is sparser, a crease
# line's h is larger), and (session 18) has SUPPORT_COMPANY other such points in its own row: a
# plateau's h dips to near 0 at scattered points, a crease's line of them is contiguous. Where only
# such lone candidates are in reach, h is raised to min(radius, SUPPORT_LONE_CAP seeds) only: above
# the threshold as the radius is, but points of a gentle crease whose seeds lack company (i.i.d.
# samples) are not sent to the radius, which would cost the distance's RMSE (nine models, i.i.d.
# clean, median 0.98 spacings -> 1.17 raised to the radius, 0.97 capped; F1 the same). Over the 18
# seed-0 sets (noise along the normal, isotropic, i.i.d., range, density ratios), sums of the
# changes in the mean default F1 against no support: nine models +0.063, the 12 held-out parts
# +0.024, the held-out prisms with fillets of 2 / 4 / 8 spacings (quality.py --models filleted)
# +0.159 (session 17, the seed alone); company and sparseness on top: +0.034 / +0.003 / +0.126 (the
# medians -0.025 / +0.020 / +0.110), worst part on average lathe-4 -0.003 (worst set -0.019). Either
# alone was worse: company with one global seed cost the gentle creases, whose line has few seeds on
# sparse samples (lathe-1 -0.011 on average, worst -0.043), and the sparseness alone cost the
# fillets what it gained on the creases. A seed of 0.85 spacings gained more on the fillets (+0.285) and
# cost more (rocker-arm -0.080 in one set); raising h wherever the nearest seed is farther than h +
# 1.5 spacings (not only where none is in reach) cost the gentle creases up to 0.07: along a crease
# the seeds are a few spacings apart. See docs/robust.md#fillets-curved-faces-a-few-spacings-across-session-17.
SUPPORT_SEED = 1.0
SUPPORT_HOPS = 2
SUPPORT_COMPANY = 1
SUPPORT_LONE_CAP = 3.0

# The paper's h = 0 where the test fires at the very first k is also what one stray point does: an
# outlier among a surface point's k_min neighbours lifts a/c over T, and a stray in open space fires
# among the strays around it. With the plane estimate, such a point is on a feature only where that
# estimate agrees: a crease within FIRST_FIRE_RADIUS x its k_min radius and within FIRST_FIRE_UNITS
# even spacings (max of the sample's mean and density spacings). Where the test fired at a crease
# the plane estimate reads 0.36-0.75 x the k_min radius and 0.8-1.5 spacings (10th-90th
# percentiles, fandisk / block / convex-1, Poisson-disk and i.i.d.); beside an outlier it reads
# 1.0-3.1 x that radius (the far face it found, or k_max), at a stray 2-34 spacings. Clean fandisk
# with 3% of its points thrown into the bounding box: F1 0.916 -> 0.956. Nine models / held out,
# 3% outliers clean 0.839 / 0.845 -> 0.917 / 0.939, at 0.2 spacings 0.865 / 0.872 -> 0.892 /
# 0.908; 10% 0.717 / 0.620 -> 0.763 / 0.756; without outliers within 0.002 (i.i.d. clean 0.859 ->
# 0.857). 1.5 units: i.i.d. clean 0.846; the radius test alone (no units): 3% clean 0.894 only,
# the strays in open space, whose k_min radius is as wide as their distance, stay features.
FIRST_FIRE_RADIUS = 1.0
FIRST_FIRE_UNITS = 2.0


def support_hops(params):
    """Row hops :func:`supported` reads from a point: its ``SUPPORT_HOPS`` of dilation and, with
    ``SUPPORT_COMPANY``, one more for the seeds' company, where h is the plane estimate and the
    filter has rows; else 0."""
    if not (uses_plane(params) and params.filter_neighbors):
        return 0
    return SUPPORT_HOPS + (1 if SUPPORT_COMPANY else 0)


def support_active(params, plane):
    """Whether :func:`supported` changes h: the plane estimate with a zero-set seed and filter rows."""
    return plane.support_seed > 0.0 and support_hops(params) > 0


def seed_sparseness(d2, cnt, k, area_r2):
    """Per row, how much sparser than typical the sampling is: the ``k``-th neighbour's distance
    (the row's last where it has fewer) over the cloud's typical one ``sqrt(area_r2)``, at least 1
    (float32; 1 where ``area_r2`` is 0).  The zero-set seed of :func:`supported` scales with it.

    Parameters
    ----------
    d2 : (m, W) float array
        Squared neighbour distances per row, ascending (input units squared).
    cnt : (m,) int array
        Neighbours per row.
    k : int
        Neighbour whose distance is read (1-based).
    area_r2 : float
        Typical squared distance of the ``k``-th neighbour (``PlaneTolerance.area_r2``).

    Returns
    -------
    (m,) float32
    """
    out = np.ones(d2.shape[0], np.float32)
    if area_r2 > 0.0 and d2.shape[1]:
        last = np.clip(np.minimum(cnt, k), 1, d2.shape[1]) - 1
        r2 = np.where(cnt > 0, d2[np.arange(d2.shape[0]), last], 0.0)
        # clipped to float32's range: a far stray's ratio would overflow the cast (inf seeds nothing less)
        ratio = np.minimum(np.sqrt(r2 / area_r2), np.finfo(np.float32).max)
        np.maximum(out, ratio, out=out, casting="unsafe")
    return out


def supported(h, g, params, plane):
    """Raw h (processing order, changed in place) after the zero-set support where it applies:
    :func:`supported_distance` over the growth's filter rows ``g.f_rows`` and radius ``g.radius``,
    the seed ``plane.support_seed`` times each point's :func:`seed_sparseness` ``g.sparse``, with
    ``SUPPORT_HOPS``, ``SUPPORT_COMPANY`` and ``SUPPORT_LONE_CAP``."""
    if not support_active(params, plane):
        return h
    # in float64: float32 sparseness times the seed's length would overflow at a far stray
    seed = np.multiply(g.sparse, plane.support_seed, dtype=np.float64) if g.sparse is not None else plane.support_seed
    return supported_distance(h, g.radius, (g.f_rows, params.filter_neighbors), seed, SUPPORT_HOPS,
                              SUPPORT_COMPANY, SUPPORT_LONE_CAP)


def supported_distance(h, radius, rows, seed, hops, company=0, lone_cap=0.0):
    """h kept where the zero set is near, else raised (in place).

    Parameters
    ----------
    h, radius : (N,) float64
        Raw distance (changed in place and returned) and the growth's stopping radius, input units.
    rows : tuple
        ``(idx, count)`` or ``(row function, width)`` for every point (see :func:`_run_filter`).
    seed : float or (N,) array
        Raw h at most this marks a candidate point of the zero set (input units; one for all or
        per point).
    hops : int
        Rows hopped from each point to look for a seed.
    company : int, optional
        A candidate is a seed only with at least this many candidates in its own row (default 0:
        every candidate is one).
    lone_cap : float, optional
        Where no seed but a candidate without company lies within ``hops``, h is raised to
        ``min(radius, lone_cap * seed)`` only (default 0: to the radius there too).

    Returns
    -------
    (N,) float64
        ``h``, raised to ``max(h, radius)`` where no seed lies within ``hops`` hops; with
        ``company`` and ``lone_cap``, where a candidate does but no seed, to at least
        ``min(radius, lone_cap * seed)`` only.
    """
    cand = h <= seed
    seeds = cand & _row_has(rows, cand, company) if company else cand
    if company and lone_cap > 0.0:
        # 2 where a seed is within reach, 1 where only lone candidates are: one dilation for both
        level = _dilated(rows, cand.astype(np.uint8) + seeds, hops, 2)
        np.maximum(h, np.minimum(radius, lone_cap * seed), out=h, where=level == 1)
    else:
        level = _dilated(rows, seeds.astype(np.uint8), hops, 1)
    np.maximum(h, radius, out=h, where=level == 0)
    return h


def _row_has(rows, mask, need):
    """Whether at least ``need`` of each point's row neighbours are in ``mask``."""
    out = np.empty_like(mask)
    for _, q, idx, cnt in _row_chunks(rows, mask.size):
        marked_neighbours(q, idx, cnt, mask, need, out)
    return out


def _dilated(rows, level, hops, top):
    """``level`` (uint8 per point, at most ``top``) raised ``hops`` times to the largest level
    in each point's row (changed in place or returned anew)."""
    out = np.empty_like(level)
    for _ in range(hops):
        for _, q, idx, cnt in _row_chunks(rows, level.size):
            neighbour_max(q, idx, cnt, level, top, out)
        level, out = out, level
    return level


def _raw_distance(g, params, plane):
    """Raw h, 0 where the test fired at k_min (with the plane estimate: where that estimate agrees,
    ``plane.first_fire``): the plane estimate's own array, changed in place (nothing reads it
    after: 8 bytes a point less at the peak), or a copy of the radius."""
    h = g.radius.copy() if g.plane is None else g.plane
    first = g.fired & (g.k_stop == params.k_min)
    if g.plane is not None and plane.first_fire > 0.0:
        first &= (h <= FIRST_FIRE_RADIUS * g.radius) & (h <= plane.first_fire)
    h[first] = 0.0
    return h


def _unpermute(perm, *arrays):
    if perm is None:
        return arrays
    out = []
    for a in arrays:
        if a.dtype == np.float64:  # the large outputs: in parallel, as C-ordered rows (one compiled kernel)
            b = np.empty(a.shape, np.float64)
            scatter_back(np.ascontiguousarray(a).reshape(a.shape[0], -1), perm, b.reshape(a.shape[0], -1))
        else:
            b = np.empty_like(a)
            b[perm] = a
        out.append(b)
    return tuple(out)


def _run_filter(spts, values, rows, sigma_spatial, sigma_range, alpha, iterations, progress=None, own=False,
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
        for sl, q, idx, cnt in _row_chunks(rows, n):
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
    return _run_filter(*args, scatter=scatter) if vote else (_run_filter(*args), scatter)


def _row_chunks(rows, n):
    """``(slice, query, idx, count)`` covering points 0..n-1 (see :func:`_run_filter`)."""
    if not callable(rows[0]):
        yield slice(0, n), np.arange(n), rows[0], rows[1]
        return
    fn, width = rows
    for start in range(0, n, CHUNK):
        q = np.arange(start, min(n, start + CHUNK))
        idx, _, cnt = fn(q, width)
        yield slice(start, start + q.size), q, idx, np.minimum(cnt, width)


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


def resolve_threshold(params: Parameters, spacing: float, max_distance: float, plane: bool = False,
                      default: float | None = None) -> float:
    """Absolute threshold Th (input units) for ``params.feature_threshold``.

    Parameters
    ----------
    params : Parameters
        ``threshold_unit`` 'spacing' multiplies ``feature_threshold`` by the
        mean spacing, 'relative' by max(h), 'absolute' takes it as is; the
        default is scaled for ``feature_band`` (FEATURE_BAND_SLOPE).
    spacing : float
        Mean nearest-neighbour spacing (input units).
    max_distance : float
        max(h) over the cloud (input units).
    plane : bool, default False
        Whether h is the plane estimate: ``feature_threshold`` None is then
        2.15 spacings (it does not overshoot the way the radius does), else 3.25.
    default : float, optional
        The threshold in mean spacings where ``feature_threshold`` is None;
        None: 2.15 with the plane estimate, 3.25 with the radius. Detection
        passes the one its noise sample chose for the plane
        (:func:`plane_threshold`: lower under noise).

    Returns
    -------
    float
    """
    scale = {"spacing": spacing, "relative": max_distance, "absolute": 1.0}[params.threshold_unit]
    th = params.feature_threshold
    if th is None:
        th = default if default is not None else TH_PLANE if plane else TH_RADIUS
        th *= 1.0 + FEATURE_BAND_SLOPE * (params.feature_band - 2.0)
    return float(th) * scale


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
        est = _sample_estimates(spts, rows, params)
        timer = _Timer()
        disp, var, est = _denoised(spts, rows, search, params, est, timer)
        g = _grow_all(spts, rows, params, timer, progress, est.plane, filter_rows=support_active(params, est.plane),
                      disp=disp, spacing_cut=est.spacing_cut, local_var=var)
        del disp, var
    h = supported(_raw_distance(g, params, est.plane), g, params, est.plane)
    spacing = g.nn_sum.value()
    _check_extent(spacing)
    h, radius, k_stop, fired, normal, eig = _unpermute(perm, h, g.radius, g.k_stop, g.fired, g.normal, g.eig)
    if keep is not None:
        h, radius, normal, eig = (_expand(a, keep, np.nan) for a in (h, radius, normal, eig))
        k_stop, fired = _expand(k_stop, keep, -1), _expand(fired, keep, False)
    return DistanceField(h, radius, k_stop, fired, normal, eig, spacing)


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
                e = _eigenvalues_at(spts, q, idx, d2, cnt, k)
                tot = e.sum(axis=1)
                out[q, j] = np.where(tot > 0, np.maximum(e[:, 0], 0) / np.where(tot > 0, tot, 1), 0.0)
    return _unpermute(perm, out)[0]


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
        spacing = _mean_spacing(_nearest_distinct(d2))
        ss = spacing if sigma_spatial is None else float(sigma_spatial)
        sr = spacing if sigma_range is None else float(sigma_range)
        if not (ss > 0 and sr > 0):
            raise ValueError("the mean nearest-neighbour distance is 0 (all points coincide): "
                             "give sigma_spatial and sigma_range explicitly")
        out = _run_filter(spts, vals[perm], (idx[:, :n_neighbors], np.minimum(cnt, n_neighbors)), ss, sr,
                          float(p.filter_alpha), p.filter_iterations)
    return _unpermute(perm, out)[0]


def extract_features(values, threshold: float = 0.0) -> np.ndarray:
    """Feature mask ``values <= threshold`` (paper Sec. 3, last step).

    Parameters
    ----------
    values : array_like, shape (N,)
        Filtered distance function (input units).
    threshold : float, default 0.0
        Absolute threshold Th in the units of ``values`` (0 is the paper's
        Fig. 4).  :func:`resolve_threshold` converts spacing/relative units.

    Returns
    -------
    (N,) bool ndarray
    """
    vals = np.asarray(values)
    if vals.ndim != 1 or vals.dtype.kind not in "fiu":
        raise ValueError(f"values must be a 1-D real array, got shape {vals.shape} dtype {vals.dtype}")
    if not np.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold}")
    return vals <= threshold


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
    timer = _Timer()
    with using_threads(threads):
        with timer.stage("order"):
            spts, perm, rows, search = _prepare(points, params, neighbors, nn_ptr)
        with timer.stage("neighbors"):
            _cache_rows(search, params)
        with timer.stage("noise"):
            est = _sample_estimates(spts, rows, params)
        disp, var, est = _denoised(spts, rows, search, params, est, timer)
        g = _grow_all(spts, rows, params, timer, progress, est.plane, disp=disp, spacing_cut=est.spacing_cut,
                      local_var=var)
        rows = search = disp = var = None  # the search (Morton codes, cell tables) is not needed past the growth
        h = _raw_distance(g, params, est.plane)
        if support_active(params, est.plane):
            with timer.stage("support"):
                h = supported(h, g, params, est.plane)
        with timer.stage("filter"):
            spacing = g.nn_sum.value()
            _check_extent(spacing)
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
            h, = _unpermute(perm, h)
            filtered, = _unpermute(perm, filtered)
            is_feature, = _unpermute(perm, is_feature)
            feature_type, = _unpermute(perm, feature_type)
            k_stop, = _unpermute(perm, g.k_stop)
            g.k_stop = None
            normal, = _unpermute(perm, g.normal)
            g.normal = None
            eig, = _unpermute(perm, g.eig)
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
