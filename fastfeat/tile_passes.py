"""The tile passes: pure functions of a tile's data and the global numbers (:class:`Globals`), the
same locally and as Dask tasks. Each returns its core points' outputs, or a
:class:`~fastfeat.tile_data.Retry` where a row it needs is not proven exact."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fastfeat.denoise import denoise_points, row_members
from fastfeat.eigenfeatures import classify, scatter_mask
from fastfeat.filtering import filter_hops, filter_stage
from fastfeat.io.base import atomic_output
from fastfeat.knn import sorted_search
from fastfeat.noise import (noise_k, noise_left_fraction, noise_left_values, noise_sample, noise_values, noise_width,
                            sample_distances)
from fastfeat.pipeline import StageTimer, grow_all, grow_width
from fastfeat.plane_estimate import PlaneTolerance
from fastfeat.rowstore import CompactRows
from fastfeat.spacing import spacing_skips_scatter
from fastfeat.spatial import coordinate_sample
from fastfeat.support import raw_distance, support_hops, supported
from fastfeat.threads import using_threads
from fastfeat.tile_data import exterior, in_box, load_tile, retry

@dataclass
class Globals:
    """Numbers every tile needs, computed over the whole cloud."""

    total: int  # finite points in the cloud
    denoise_k: int = 0  # plane neighbours of the denoising projection (0 = none)
    denoise_sigma: float = 0.0  # the noise sigma it reads (input units)
    plane: PlaneTolerance = PlaneTolerance()  # 'plane' distance estimate's tolerances
    spacing_cut: float = math.inf  # nearest distances left out of the mean spacing (spacing.spacing_cut)
    local_noise: bool = False  # denoising and plane tolerances follow the local noise (noise.follows_local_noise)
    spacing: float = 0.0
    max_h: float = 0.0
    threshold: float = 0.0


def noise_pass(tile, points, params, g: Globals, threads=None):
    """Per-sample a/k values and nearest distances of the tile's hash-picked core points."""
    xyz, gi = load_tile(tile, points)
    with using_threads(threads):
        spts, perm, search = sorted_search(xyz)
        s_gi = gi[perm]
        core = in_box(spts, tile.box, 0.0)
        picked = np.zeros(spts.shape[0], bool)
        picked[noise_sample(spts, g.total)] = True
        q = np.flatnonzero(picked & core).astype(np.int64)
        k = noise_k(params)
        w = noise_width(params)
        idx, d2, cnt = search.rows(q, w)
        ext = exterior(spts, s_gi, tile)[q]
        reach2 = np.where(cnt >= w, d2[:, w - 1], np.inf)
        bad = (reach2 >= np.maximum(ext, 0.0) ** 2) & (g.total > spts.shape[0])
        if bad.any():
            return retry(tile, s_gi[q], spts[q], reach2, ext, bad)
        return (noise_values(spts, q, idx, d2, cnt, k, params.k_min),
                scatter_mask(spts, q, idx, d2, cnt, params),
                *sample_distances(spts, q, idx, d2, cnt, k), spts[q])


def noise_left_pass(tile, points, params, g: Globals, threads=None):
    """The noise the denoising left at the tile's hash-picked core points
    (:func:`fastfeat.noise.noise_left_values`): the tile denoised as the grow pass does, each
    sample's quadric proven to read exact projections (:func:`_projected_reach2`)."""
    xyz, gi = load_tile(tile, points)
    with using_threads(threads):
        spts, perm, search = sorted_search(xyz, grow_width(params))
        s_gi = gi[perm]
        core = in_box(spts, tile.box, 0.0)
        q = np.flatnonzero(coordinate_sample(spts, noise_left_fraction(g.total)) & core).astype(np.int64)
        idx, d2, cnt = search.rows(q, grow_width(params))
        used = noise_k(params) - 1  # the quadric's neighbours
        # only the samples' quadrics' points are denoised (the same displacements as the whole tile's)
        read = np.concatenate([q, row_members(idx[:, :used], cnt)])
        disp, _, k_reach2 = denoise_points(spts, search.rows, g.denoise_k, g.denoise_sigma, reach=True,
                                           local=g.local_noise, only=read)
        reach2 = _projected_reach2(np.where(cnt >= used, d2[:, used - 1], np.inf), k_reach2[q], g.local_noise)
        ext = exterior(spts, s_gi, tile)[q]
        bad = (reach2 >= np.maximum(ext, 0.0) ** 2) & (g.total > spts.shape[0])
        if bad.any():
            return retry(tile, s_gi[q], spts[q], reach2, ext, bad)
        return noise_left_values(spts, q, idx, cnt, disp, params)


def _projected_reach2(reach2, k_reach2, local):
    """Squared radius within which everything a point sees of the denoised cloud lies, from its
    row's squared reach ``reach2`` and its k-th neighbour's ``k_reach2``, with r and rk their roots.
    A row neighbour j lies within r of p, and j's k-th neighbour within rk(j) <= r + rk(p) of j (p
    and p's k-row are that close to j); j's projection may take the plane of any c in its k-row (c
    within 2r + rk of p), fitted to c's k-row, within rk(c) <= |c - p| + rk of c: 4r + 3rk. With
    ``local`` whether j straddles depends on the planes of the k-rows of j's k-row too (two hops from
    j: c, then e within |e - p| <= 4r + 3rk), each fitted to e's k-row, within rk(e) <= |e - p| + rk
    of e: 8r + 7rk."""
    r, rk = np.sqrt(reach2), np.sqrt(k_reach2)
    return ((8.0 * r + 7.0 * rk) if local else (4.0 * r + 3.0 * rk)) ** 2


def _closure(g, core, iterations):
    need = core
    for _ in range(iterations):
        need = g.f_rows.dilate(need)
    return need


def grow_pass(tile, points, params, g: Globals, h_path, threads=None):
    """Grow every loaded point; verify the rows the core's outputs need; keep h of the loaded points.

    Returns a :class:`~fastfeat.tile_data.Retry` or ``dict`` of the core points' outputs (by global index).
    ``h`` of every loaded point (load order) is saved to ``h_path`` for the filter pass.
    """
    xyz, gi = load_tile(tile, points)
    with using_threads(threads):
        spts, perm, search = sorted_search(xyz, grow_width(params))
        s_gi = gi[perm]
        disp = var = k_reach2 = None
        if g.denoise_k:
            disp, var, k_reach2 = denoise_points(spts, search.rows, g.denoise_k, g.denoise_sigma, reach=True,
                                                 local=g.local_noise)
        grown = grow_all(spts, search.rows, params, StageTimer(), None, g.plane, reach=True, disp=disp,
                          local_var=var)
    core = in_box(spts, tile.box, 0.0)
    need = _closure(grown, core, filter_hops(params) + support_hops(params))
    ext = exterior(spts, s_gi, tile)
    reach2 = grown.reach2
    if k_reach2 is not None:
        reach2 = _projected_reach2(reach2, k_reach2, g.local_noise)
    bad = need & (reach2 >= np.maximum(ext, 0.0) ** 2) & (g.total > spts.shape[0])
    if bad.any():
        return retry(tile, s_gi, spts, reach2, ext, bad)
    h = supported(raw_distance(grown, params, g.plane), grown, params, g.plane)  # the zero-set support, as in memory
    h_load = np.empty(h.size, dtype=[("h", np.float64), ("scatter", np.bool_)])
    h_load["h"][perm] = h
    h_load["scatter"][perm] = grown.scatter
    with atomic_output(h_path) as tmp:
        np.save(tmp, h_load)
    c = np.flatnonzero(core)
    return {"gi": s_gi[c], "distance": h[c], "radius": grown.radius[c], "k_stop": grown.k_stop[c],
            "fired": grown.fired[c], "normal": grown.normal[c], "eigenvalues": grown.eig[c],
            "nn_dist": grown.nn_dist[c], "nn_left_out": grown.scatter[c] & spacing_skips_scatter(params),
            "loaded": int(spts.shape[0])}


def filter_pass(tile, points, params, g: Globals, h_path, threads=None):
    """Filtered h and the feature mask of the tile's core points (by global index)."""
    xyz, gi = load_tile(tile, points)
    h_load = np.load(h_path)
    with using_threads(threads):
        spts, perm, search = sorted_search(xyz)
        s_gi = gi[perm]
        core = in_box(spts, tile.box, 0.0)
        vals = h_load["h"][perm]  # a fresh array: fancy indexing copies
        if params.replace_zeros:
            vals[vals == 0.0] = -g.max_h
        scatter = h_load["scatter"][perm]
        if filter_hops(params):
            nf = params.filter_neighbors
            rows = CompactRows.filled(search.rows, spts.shape[0], nf)  # ~34 bytes a point, as in memory
            filtered, scatter = filter_stage(spts, vals, (rows, nf), params, g.spacing, scatter,
                                             plane=g.plane.active, denoised=g.denoise_k > 0)
        else:
            filtered = vals
    c = np.flatnonzero(core)
    is_feature, feature_type = classify(filtered[c], g.threshold, scatter[c])
    return {"gi": s_gi[c], "filtered": filtered[c], "is_feature": is_feature, "feature_type": feature_type}


def grow_task(tile, points, params, g, h_paths, threads=None):
    return grow_pass(tile, points, params, g, h_paths[tile.index], threads=threads)


def filter_task(tile, points, params, g, h_paths, threads=None):
    return filter_pass(tile, points, params, g, h_paths[tile.index], threads=threads)
