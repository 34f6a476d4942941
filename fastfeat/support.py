"""The zero-set support of the plane estimate (a small h needs a crease line near it) and the
paper's first-k rule with it."""
from __future__ import annotations

import numpy as np

from fastfeat.filtering import row_chunks
from fastfeat.kernels.support import marked_neighbours, neighbour_max
from fastfeat.plane_estimate import uses_plane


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


def support_lengths(spacing, density):
    """``{"support_seed": ..., "first_fire": ...}`` of :class:`fastfeat.plane_estimate.PlaneTolerance`
    for a cloud of mean spacing ``spacing`` and density spacing ``density`` (input units):
    SUPPORT_SEED spacings, and FIRST_FIRE_UNITS of the larger of the two."""
    return {"support_seed": SUPPORT_SEED * spacing, "first_fire": FIRST_FIRE_UNITS * max(spacing, density)}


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
        ``(idx, count)`` or ``(row function, width)`` for every point (see :func:`fastfeat.filtering.run_filter`).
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
    for _, q, idx, cnt in row_chunks(rows, mask.size):
        marked_neighbours(q, idx, cnt, mask, need, out)
    return out


def _dilated(rows, level, hops, top):
    """``level`` (uint8 per point, at most ``top``) raised ``hops`` times to the largest level
    in each point's row (changed in place or returned anew)."""
    out = np.empty_like(level)
    for _ in range(hops):
        for _, q, idx, cnt in row_chunks(rows, level.size):
            neighbour_max(q, idx, cnt, level, top, out)
        level, out = out, level
    return level


def raw_distance(g, params, plane):
    """Raw h, 0 where the test fired at k_min (with the plane estimate: where that estimate agrees,
    ``plane.first_fire``): the plane estimate's own array, changed in place (nothing reads it
    after: 8 bytes a point less at the peak), or a copy of the radius."""
    h = g.radius.copy() if g.plane is None else g.plane
    first = g.fired & (g.k_stop == params.k_min)
    if g.plane is not None and plane.first_fire > 0.0:
        first &= (h <= FIRST_FIRE_RADIUS * g.radius) & (h <= plane.first_fire)
    h[first] = 0.0
    return h
