"""Method 'robust''s denoising: each point projected along its normal onto the plane of its K
nearest neighbours, straddlers of a crease onto a neighbour's plane instead."""
from __future__ import annotations

import math

import numpy as np

from fastfeat.kernels.local_noise import pooled_quantiles
from fastfeat.kernels.projection import project_to_plane, shift_projection
from fastfeat.knn import CHUNK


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


def denoise_neighbors(params, sigma):
    """Plane neighbours K of the denoising projection for a noise ``sigma`` in mean spacings
    (at most k_max)."""
    k = max(DENOISE_K_MIN, math.ceil(DENOISE_PER_SIGMA * (sigma + max(0.0, sigma - DENOISE_KNEE))))
    return int(min(k, DENOISE_K_MAX, params.k_max))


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
    nearest neighbours (:func:`fastfeat.kernels.projection.project_to_plane`), in processing order.

    With the noise ``sigma`` (input units; 0: off), a lone point farther than DENOISE_LONE
    sigma off its plane and than each of its neighbours takes its neighbours' plane alone
    (a heavy-tailed point: the plane it tilted would keep it off the surface), and a point
    whose own plane fits worse than the noise explains (it straddles a crease) is projected
    instead onto the best-fitting of its ``k`` neighbours' planes that it lies within 2.2 sigma of
    (:func:`fastfeat.kernels.projection.shift_projection`); their rows are kept from the first pass
    for the second (4k + 16 bytes a straddling point while it runs) rather than queried again.
    With ``local``, sigma is each point's surroundings' instead (:func:`_local_straddlers`;
    every row is kept while it runs).

    ``only`` (indices, optional): the points whose displacements are wanted; then only the planes
    they read are fitted (theirs and, with ``sigma``, their ``k``-rows', with ``local`` those
    rows' rows' too: :func:`_denoise_reads`), the same values as over the whole cloud; the
    other points' displacements are 0, their reach inf (nothing proven) and their variance NaN.
    A tile's reading of the noise the denoising left needs a few hundred points'
    (:func:`fastfeat.tile_passes.noise_left_pass`).

    Returns the (N, 3) float32 displacements (the moved points are ``spts + disp``; 12 bytes
    a point instead of a 24-byte moved copy), with ``local`` the (N,) float32 residual variance of
    each point's own plane (the noise along its normal where the surface is smooth; else None)
    and, with ``reach``, the squared distance of each point's k-th neighbour (inf where it has
    fewer): a tile proves its projections exact with it (a projection reads the k-rows of the
    point's k-row, see :func:`fastfeat.tile_passes.grow_pass`).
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
