"""Out-of-core detection: spatial tiles with halos that are verified exact.

The cloud is cut into tiles in the x-y plane (recursive splits of a
point-count histogram, so each tile holds at most ``tile_points``).  Each
tile is processed with a halo: every point within ``halo`` of the tile's box,
plus, where that was not enough, every point within a verified radius of the
points that needed more ("balls").  A point's neighbour row computed inside
the tile is used only when it is *proven* equal to the row over the whole
cloud: its last neighbour is nearer than anything outside what was loaded.
Tiles that cannot prove a needed row fetch the missing balls and run again,
so the result is exactly the in-memory :func:`fastfeat.detect`, whatever the
tiling.

Global quantities are global: the noise estimate pools the hash-picked
samples of every tile, the mean spacing is an exactly rounded sum
(``math.fsum``) over every point, max(h) is the maximum over tiles, and the
threshold is resolved from those before any point is filtered.

Three passes over the tiles: noise (method 'robust' only), growth, filter; a fourth, the noise
the denoising left (:func:`noise_left_pass`), before the growth where a noisy cloud is denoised.
The same tile functions run locally (:func:`detect_tiled`) or as tasks on a
Dask cluster (:mod:`fastfeat.distributed`).
"""
from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

from fastfeat.io import InputError, PointFile, check_output, check_storable, same_format
from fastfeat.io.base import atomic_output
from fastfeat.kernels.balls import in_any_ball
from fastfeat.knn import neighbors, sorted_search
from fastfeat.params import Parameters
from fastfeat.denoise import denoise_points, row_members
from fastfeat.eigenfeatures import classify, scatter_mask, scatter_width
from fastfeat.estimates import reads_noise_sample, sample_globals
from fastfeat.filtering import filter_hops, filter_stage
from fastfeat.noise import (NOISE_K, NoiseReading, noise_left_fraction, noise_left_values, noise_sample,
                            noise_statistic, noise_values, noise_width, sample_distances)
from fastfeat.pipeline import _grow_all, _Timer, grow_width
from fastfeat.plane_estimate import PlaneTolerance, left_tolerances
from fastfeat.spacing import SpacingSum, spacing_skips_scatter
from fastfeat.support import raw_distance, support_hops, supported
from fastfeat.thresholds import resolve_threshold
from fastfeat.result import FeatureResult
from fastfeat.rowstore import CompactRows
from fastfeat.sources import ArraySource, open_source
from fastfeat.spatial import coordinate_sample
from fastfeat.threads import using_threads

# peak working set per point loaded into a tile (core, halo and fetched balls), through the CLI:
# 462 bytes (benchmarks/large.py's town, 30M LAZ at 2 GB: 9 tiles of 3.7M loaded, 1886 MiB; one
# run 1595), 380 (10M NPY at 1 GB, 6 tiles of 1.9M: 905 MiB); was ~620 until the closure and the
# filter pass stopped materializing N-wide rows (session 23).  The spread is the heap's: glibc
# keeps freed chunk-sized arrays resident
BYTES_PER_POINT = 480
HALO_ALLOWANCE = 1.15  # loaded / core points the budget plans for (the town: 1.08-1.21)
BASE_BYTES = 160 * 2 ** 20
# in memory: fastfeat.detect 161 bytes a point at 10M, 216 at 1M (per-chunk scratch), 190 at 10M
# denoised (benchmarks/large.py); `fastfeat detect` on a LAZ file, which holds its fields too,
# 262 at 3M, 289 at 1M (session 23)
IN_MEMORY_BYTES_PER_POINT = 300
HIST_CELLS = 256  # histogram cells along the longer side of the x-y extent (tile planning)
_REL_SAFETY = 1e-9  # a row counts as exact only when its reach is this far inside what was loaded


# ---------------------------------------------------------------------------------------------
# memory budget

def available_memory() -> int:
    """Bytes the kernel reports available (MemAvailable), or 4 GiB where unknown."""
    with contextlib.suppress(OSError, ValueError, IndexError):
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    return 4 * 2 ** 30


def default_memory_limit() -> int:
    """Default budget: half the memory available now."""
    return available_memory() // 2


_UNITS = {"": 1, "b": 1, "k": 2 ** 10, "kb": 2 ** 10, "m": 2 ** 20, "mb": 2 ** 20, "g": 2 ** 30,
          "gb": 2 ** 30, "t": 2 ** 40, "tb": 2 ** 40, "kib": 2 ** 10, "mib": 2 ** 20, "gib": 2 ** 30}


def parse_memory(value) -> int:
    """Bytes from an int or a string such as ``'2GB'``, ``'512M'``, ``'1.5 GiB'``."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        out = int(value)
    else:
        text = str(value).strip().lower().replace(" ", "")
        num = text.rstrip("kmgtib")
        unit = text[len(num):]
        try:
            out = int(float(num) * _UNITS[unit])
        except (ValueError, KeyError):
            raise ValueError(f"memory_limit: cannot read {value!r} as a size (e.g. 2GB, 512MB, 1500000000)") from None
    if out <= BASE_BYTES:
        raise ValueError(f"memory_limit must exceed {BASE_BYTES // 2 ** 20} MB (the libraries alone), got {value!r}")
    return out


def tile_points_for(memory_limit: int) -> int:
    """Most core points per tile under ``memory_limit`` bytes (at least 10,000)."""
    return max(10_000, int((memory_limit - BASE_BYTES) / BYTES_PER_POINT / HALO_ALLOWANCE))


def in_memory_bytes(points: int) -> int:
    """Peak bytes :func:`fastfeat.detect` is planned to take for ``points`` points in memory."""
    return BASE_BYTES + IN_MEMORY_BYTES_PER_POINT * int(points)


# ---------------------------------------------------------------------------------------------
# planning

@dataclass
class Scan:
    """What one pass over a source learns: counts, bounds, x-y histogram."""

    count: int
    finite: int
    lo: np.ndarray
    hi: np.ndarray
    hist: np.ndarray
    xedges: np.ndarray
    yedges: np.ndarray
    sample: np.ndarray  # coordinate-hash sample of the finite points (halo estimate)


def _finite_mask(xyz):
    return np.isfinite(xyz).all(axis=1)


def _new_las(output, src) -> bool:
    """Whether ``output`` is a LAS/LAZ file written with a new header (from a source of another format)."""
    return os.path.splitext(os.fspath(output))[1].lower() in (".las", ".laz") and not same_format(output, src.path)


def _check_fields_storable(output, src, rows: int) -> None:
    """Ask ``output``'s format, before any work, whether it can hold the source's fields (names,
    types, and the first ``rows`` values; the write checks every row again): a field a new LAS or
    PLY file cannot hold fails now, not after every tile was grown.  The coordinates are the
    planning scan's to check, over all points."""
    if not src.count or not src.field_names:
        return
    _, xyz, fields = next(src.chunks_with(min(rows, src.count), src.field_names))
    # ``src`` stands for the file's own original: a writer of the same format keeps the fields as they are
    check_storable(output, PointFile(np.zeros_like(xyz), fields, src.path, src))


def scan(source, chunk: int, nonfinite: str = "raise") -> Scan:
    """Count, bound and histogram a source's finite points (two passes over it)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    finite = 0
    for start, xyz in source.chunks(chunk):
        ok = _finite_mask(xyz)
        if not ok.all() and nonfinite == "raise":
            bad = np.flatnonzero(~ok)
            raise ValueError(f"{source.name} has NaN or infinite coordinates (first at point {start + bad[0]}); "
                             "pass nonfinite='drop' (--nonfinite drop) to skip such points")
        if ok.any():
            lo = np.minimum(lo, xyz[ok].min(axis=0))
            hi = np.maximum(hi, xyz[ok].max(axis=0))
        finite += int(ok.sum())
    ext = max(float(hi[0] - lo[0]), float(hi[1] - lo[1]), 0.0) if finite else 0.0
    cell = ext / HIST_CELLS if ext > 0 else 1.0
    gx = max(1, int(math.ceil((hi[0] - lo[0]) / cell))) if finite else 1
    gy = max(1, int(math.ceil((hi[1] - lo[1]) / cell))) if finite else 1
    xedges = lo[0] + cell * np.arange(gx + 1) if finite else np.array([0.0, 1.0])
    yedges = lo[1] + cell * np.arange(gy + 1) if finite else np.array([0.0, 1.0])
    hist = np.zeros((gx, gy), np.int64)
    picked = []
    if finite:
        frac = HALO_SAMPLE / finite
        for _, xyz in source.chunks(chunk):
            xyz = xyz[_finite_mask(xyz)]
            picked.append(xyz[coordinate_sample(xyz, frac)])
            ix = np.clip(((xyz[:, 0] - lo[0]) / cell).astype(np.int64), 0, gx - 1)
            iy = np.clip(((xyz[:, 1] - lo[1]) / cell).astype(np.int64), 0, gy - 1)
            hist += np.bincount(ix * gy + iy, minlength=gx * gy).reshape(gx, gy)
    sample = np.concatenate(picked) if picked else np.zeros((0, 3))
    return Scan(source.count, finite, lo, hi, hist, xedges, yedges, sample)


def plan_tiles(sc: Scan, tile_points: int) -> list:
    """Core boxes ``(x0, x1, y0, y1)`` (half-open, outer sides infinite) of at most
    ``tile_points`` points each, by splits of the histogram along the longer side.

    A box that needs ``m = ceil(points / tile_points)`` tiles is cut where ``floor(m / 2)``
    of them fall on one side (the median when m is even), so the plan has about
    ``points / tile_points`` tiles, not the next power of two (up to twice as many tiles,
    each half the size the budget allows, and more halo)."""
    boxes = []
    stack = [(0, sc.hist.shape[0], 0, sc.hist.shape[1])]
    while stack:
        i0, i1, j0, j1 = stack.pop()
        sub = sc.hist[i0:i1, j0:j1]
        total = int(sub.sum())
        if total <= tile_points or (i1 - i0 == 1 and j1 - j0 == 1):
            boxes.append((i0, i1, j0, j1))
            continue
        along_x = (i1 - i0 >= j1 - j0 and i1 - i0 > 1) or j1 - j0 == 1
        marg = sub.sum(axis=1) if along_x else sub.sum(axis=0)
        m = -(-total // tile_points)
        cut = int(np.searchsorted(np.cumsum(marg), total * (m // 2) / m)) + 1
        cut = min(max(cut, 1), marg.size - 1)
        if along_x:
            stack += [(i0, i0 + cut, j0, j1), (i0 + cut, i1, j0, j1)]
        else:
            stack += [(i0, i1, j0, j0 + cut), (i0, i1, j0 + cut, j1)]
    gx, gy = sc.hist.shape

    def edge(edges, i, last):
        return -np.inf if i == 0 else (np.inf if i == last else float(edges[i]))

    out = [(edge(sc.xedges, i0, gx), edge(sc.xedges, i1, gx), edge(sc.yedges, j0, gy), edge(sc.yedges, j1, gy))
           for i0, i1, j0, j1 in boxes]
    return sorted(out, key=lambda b: (b[2], b[0]))


HALO_SAMPLE = 50_000  # points picked (by coordinate hash) to measure neighbourhood radii
HALO_QUANTILE = 0.995


def estimate_halo(sc: Scan, params: Parameters, denoise_k: int = 0, local: bool = False) -> float:
    """A first halo (input units): the 99.5th percentile of the radius holding a point's
    neighbour row, plus the filter's reach (and, with ``denoise_k`` plane neighbours, the
    reach of the projections the growth sees, farther with ``local``, whose crease test reads
    the local noise: see :func:`_projected_reach2`), measured on a coordinate-hash sample.

    In a sample of a fraction f of the cloud, the radius of the (w f)-th neighbour
    estimates the radius of the w-th in the whole cloud (the density scales by f,
    whatever the dimension of the scatter).  Only a starting point: tiles verify
    every row they use and fetch more where needed.
    """
    smp = sc.sample
    if smp.shape[0] < 8:
        return 0.0
    f = smp.shape[0] / sc.finite
    width = max(params.k_max, params.filter_neighbors, scatter_width(params))
    iters = filter_hops(params) + support_hops(params)

    def radius(k):
        ks = k * f
        kk = int(min(max(1, math.ceil(ks)), smp.shape[0] - 1))
        _, d = neighbors(smp, kk)
        r = d[:, kk - 1]
        if ks < 1:  # fewer than one sample neighbour: scale as on a surface
            r = r * math.sqrt(ks)
        return float(np.quantile(r, HALO_QUANTILE))

    reach = radius(width) + (iters * radius(max(params.filter_neighbors, 1)) if iters else 0.0)
    if denoise_k:  # 4r + 3rk, or 8r + 7rk reading the local noise: see _projected_reach2
        reach += (7.0 if local else 3.0) * (radius(width) + radius(denoise_k))
    return 1.2 * reach


# ---------------------------------------------------------------------------------------------
# tiles and their data

@dataclass
class Tile:
    """One tile: its core box, halo and the extra balls fetched to make its rows exact.

    Attributes
    ----------
    index : int
    box : tuple of 4 floats
        Core box ``x0 <= x < x1, y0 <= y < y1`` (outer sides infinite).
    halo : float
        Points within this x-y distance of the box are loaded too (input units).
    ball_gi, ball_r : arrays
        Points (global indices) whose rows needed more than the halo, and the
        radius around each that has been loaded completely.
    extra_gi : array
        Global indices of the points fetched for those balls.
    files : tuple or None
        ``(xyz_path, gi_path)`` of the tile's points in a scratch folder (file
        sources); None for array sources (indices are taken from the array).
    """

    index: int
    box: tuple
    halo: float
    ball_gi: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    ball_r: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ball_xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    extra_gi: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    files: tuple | None = None


def _in_box(xyz, box, pad):
    x0, x1, y0, y1 = box
    return (xyz[:, 0] >= x0 - pad) & (xyz[:, 0] < x1 + pad) & (xyz[:, 1] >= y0 - pad) & (xyz[:, 1] < y1 + pad)


def _balls_mask(xyz, tile):
    if tile.ball_gi.size == 0:
        return np.zeros(xyz.shape[0], bool)
    order = np.argsort(tile.ball_xyz[:, 0], kind="stable")
    c = tile.ball_xyz[order]
    r = tile.ball_r[order]
    out = np.empty(xyz.shape[0], np.bool_)
    in_any_ball(np.ascontiguousarray(xyz, np.float64), np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1:]),
                r * r, float(r.max()), out)
    return out


def load_tile(tile: Tile, points=None):
    """``(xyz float64 (m, 3), gi int64 (m,))`` of a tile: box + halo members in point order, then extras."""
    if tile.files is not None:
        xyz = np.fromfile(tile.files[0], dtype=np.float64).reshape(-1, 3)
        gi = np.fromfile(tile.files[1], dtype=np.int64)
        return xyz, gi
    member = _in_box(points, tile.box, tile.halo)
    gi = np.concatenate([np.flatnonzero(member), tile.extra_gi]).astype(np.int64)
    return np.ascontiguousarray(points[gi], dtype=np.float64), gi


def _exterior(xyz, gi, tile):
    """Per loaded point: a distance within which every point of the cloud has been loaded."""
    x0, x1, y0, y1 = tile.box
    h = tile.halo
    m = np.full(xyz.shape[0], np.inf)
    for bound, coord, sign in ((x0, 0, 1), (x1, 0, -1), (y0, 1, 1), (y1, 1, -1)):
        if np.isfinite(bound):
            edge = bound - h if sign > 0 else bound + h
            m = np.minimum(m, sign * (xyz[:, coord] - edge))
    m = np.maximum(m, 0.0)
    if tile.ball_gi.size:
        srt = np.argsort(tile.ball_gi, kind="stable")
        sorted_gi = tile.ball_gi[srt]
        pos = np.minimum(np.searchsorted(sorted_gi, gi), sorted_gi.size - 1)
        hit = sorted_gi[pos] == gi
        m[hit] = np.maximum(m[hit], tile.ball_r[srt][pos[hit]])
    scale = float(np.abs(xyz).max()) if xyz.size else 1.0
    return m * (1.0 - _REL_SAFETY) - 8.0 * np.spacing(max(scale, 1.0))


@dataclass
class Retry:
    """A tile's request: load everything within ``radius`` of these points, then run again."""

    gi: np.ndarray
    xyz: np.ndarray
    radius: np.ndarray


def _retry(tile, gi, xyz, reach2, ext, mask):
    r = np.sqrt(reach2[mask])
    short = ~np.isfinite(r)
    prev = np.zeros(mask.sum())
    if tile.ball_gi.size:
        look = dict(zip(tile.ball_gi.tolist(), tile.ball_r.tolist()))
        prev = np.array([look.get(int(g), 0.0) for g in gi[mask]])
    grow_r = np.maximum(2.0 * np.maximum(prev, np.maximum(ext[mask], 0.0)), max(tile.halo, 1e-300))
    r = np.where(short, grow_r, r * (1.0 + 1e-6) + 8.0 * np.spacing(np.abs(xyz[mask]).max(axis=1) + 1.0))
    return Retry(gi[mask], xyz[mask], np.maximum(r, prev * (1 + 1e-6)))


# ---------------------------------------------------------------------------------------------
# the tile passes (pure functions of the tile's data and global numbers)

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
        core = _in_box(spts, tile.box, 0.0)
        picked = np.zeros(spts.shape[0], bool)
        picked[noise_sample(spts, g.total)] = True
        q = np.flatnonzero(picked & core).astype(np.int64)
        k = min(NOISE_K, params.k_max)
        w = noise_width(params)
        idx, d2, cnt = search.rows(q, w)
        ext = _exterior(spts, s_gi, tile)[q]
        reach2 = np.where(cnt >= w, d2[:, w - 1], np.inf)
        bad = (reach2 >= np.maximum(ext, 0.0) ** 2) & (g.total > spts.shape[0])
        if bad.any():
            return _retry(tile, s_gi[q], spts[q], reach2, ext, bad)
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
        core = _in_box(spts, tile.box, 0.0)
        q = np.flatnonzero(coordinate_sample(spts, noise_left_fraction(g.total)) & core).astype(np.int64)
        idx, d2, cnt = search.rows(q, grow_width(params))
        used = min(NOISE_K, params.k_max) - 1  # the quadric's neighbours
        # only the samples' quadrics' points are denoised (the same displacements as the whole tile's)
        read = np.concatenate([q, row_members(idx[:, :used], cnt)])
        disp, _, k_reach2 = denoise_points(spts, search.rows, g.denoise_k, g.denoise_sigma, reach=True,
                                           local=g.local_noise, only=read)
        reach2 = _projected_reach2(np.where(cnt >= used, d2[:, used - 1], np.inf), k_reach2[q], g.local_noise)
        ext = _exterior(spts, s_gi, tile)[q]
        bad = (reach2 >= np.maximum(ext, 0.0) ** 2) & (g.total > spts.shape[0])
        if bad.any():
            return _retry(tile, s_gi[q], spts[q], reach2, ext, bad)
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

    Returns a :class:`Retry` or ``dict`` of the core points' outputs (by global index).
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
        grown = _grow_all(spts, search.rows, params, _Timer(), None, g.plane, reach=True, disp=disp,
                          local_var=var)
    core = _in_box(spts, tile.box, 0.0)
    need = _closure(grown, core, filter_hops(params) + support_hops(params))
    ext = _exterior(spts, s_gi, tile)
    reach2 = grown.reach2
    if k_reach2 is not None:
        reach2 = _projected_reach2(reach2, k_reach2, g.local_noise)
    bad = need & (reach2 >= np.maximum(ext, 0.0) ** 2) & (g.total > spts.shape[0])
    if bad.any():
        return _retry(tile, s_gi, spts, reach2, ext, bad)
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
        core = _in_box(spts, tile.box, 0.0)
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


# ---------------------------------------------------------------------------------------------
# executors: the same passes locally or on a cluster

class LocalExecutor:
    """Runs tile tasks one after another in this process (each using every thread)."""

    def __init__(self, threads=None):
        self.threads = threads

    def run(self, fn, tiles, points, *args):
        for t in tiles:
            yield t, fn(t, points, *args, threads=self.threads)


# ---------------------------------------------------------------------------------------------
# building tile data

class TileSet:
    """Tiles of a source plus their data (scratch files for file sources)."""

    def __init__(self, source, boxes, halo, scratch, chunk):
        self.source = source
        self.scratch = scratch
        self.chunk = chunk
        self.points = source.points if isinstance(source, ArraySource) else None
        self.tiles = [Tile(i, b, halo) for i, b in enumerate(boxes)]
        if self.points is None:
            self._distribute()

    def _distribute(self):
        folder = os.path.join(self.scratch, "tiles")
        os.makedirs(folder, exist_ok=True)
        handles = []
        for t in self.tiles:
            t.files = (os.path.join(folder, f"t{t.index:05d}.xyz"), os.path.join(folder, f"t{t.index:05d}.gi"))
            handles.append((open(t.files[0], "wb"), open(t.files[1], "wb")))
        try:
            for start, xyz in self.source.chunks(self.chunk):
                gi = np.arange(start, start + xyz.shape[0], dtype=np.int64)
                for t, (fx, fg) in zip(self.tiles, handles):
                    m = _in_box(xyz, t.box, t.halo)
                    if m.any():
                        fx.write(np.ascontiguousarray(xyz[m]).tobytes())
                        fg.write(gi[m].tobytes())
        finally:
            for fx, fg in handles:
                fx.close()
                fg.close()

    def add_balls(self, requests: dict):
        """Load, for each tile in ``requests`` (index -> Retry), every point within its balls."""
        for i, req in requests.items():
            t = self.tiles[i]
            order = {int(g): k for k, g in enumerate(t.ball_gi.tolist())}
            gi = t.ball_gi.tolist()
            r = t.ball_r.tolist()
            c = [tuple(v) for v in t.ball_xyz.tolist()]
            for g_, x_, r_ in zip(req.gi.tolist(), req.xyz.tolist(), req.radius.tolist()):
                if g_ in order:
                    r[order[g_]] = max(r[order[g_]], r_)
                else:
                    order[g_] = len(gi)
                    gi.append(g_)
                    r.append(r_)
                    c.append(tuple(x_))
            t.ball_gi = np.array(gi, np.int64)
            t.ball_r = np.array(r)
            t.ball_xyz = np.array(c, np.float64).reshape(-1, 3)
        found = {i: [] for i in requests}
        for start, xyz in self.source.chunks(self.chunk):
            for i in requests:
                t = self.tiles[i]
                m = _balls_mask(xyz, t) & ~_in_box(xyz, t.box, t.halo) & _finite_mask(xyz)
                if m.any():
                    found[i].append(start + np.flatnonzero(m))
        for i, parts in found.items():
            t = self.tiles[i]
            new = np.concatenate(parts) if parts else np.zeros(0, np.int64)
            new = new[~np.isin(new, t.extra_gi)]
            if t.files is not None and new.size:
                xyz_new = self._gather(new)
                with open(t.files[0], "ab") as fx, open(t.files[1], "ab") as fg:
                    fx.write(np.ascontiguousarray(xyz_new).tobytes())
                    fg.write(new.astype(np.int64).tobytes())
            t.extra_gi = np.concatenate([t.extra_gi, new]).astype(np.int64)

    def _gather(self, gi):
        out = np.empty((gi.size, 3))
        srt = np.argsort(gi)
        sg = gi[srt]
        for start, xyz in self.source.chunks(self.chunk):
            lo, hi = np.searchsorted(sg, [start, start + xyz.shape[0]])
            out[srt[lo:hi]] = xyz[sg[lo:hi] - start]
        return out


def run_pass(executor, tileset, fn, *args, on_result):
    """Run ``fn`` over every tile, fetching balls and re-running tiles that ask, until all succeed."""
    pending = list(tileset.tiles)
    rounds = 0
    while pending:
        retry = {}
        for t, res in executor.run(fn, pending, tileset.points, *args):
            if isinstance(res, Retry):
                retry[t.index] = res
            else:
                on_result(t, res)
            del res  # not held while the next tile runs
        rounds += 1
        if retry:
            tileset.add_balls(retry)
        pending = [tileset.tiles[i] for i in sorted(retry)]
        if rounds > 64:
            raise RuntimeError("tiles: neighbour rows still not proven exact after 64 rounds of fetching")
    return rounds


# ---------------------------------------------------------------------------------------------
# results

_GROW_FIELDS = {"distance": (np.float64, np.nan, ()), "radius": (np.float64, np.nan, ()),
                "k_stop": (np.int32, -1, ()), "fired": (np.bool_, False, ()),
                "normal": (np.float64, np.nan, (3,)), "eigenvalues": (np.float64, np.nan, (3,)),
                "nn_dist": (np.float64, np.nan, ()), "nn_left_out": (np.bool_, False, ())}
_FILTER_FIELDS = {"filtered": (np.float64, np.nan, ()), "is_feature": (np.bool_, False, ()),
                  "feature_type": (np.uint8, 0, ())}


def _empty_fields(n):
    """Every per-point output for ``n`` points, filled with its 'not computed' value."""
    return {k: np.full((n,) + shape, fill, dtype) for k, (dtype, fill, shape)
            in {**_GROW_FIELDS, **_FILTER_FIELDS}.items()}


class ArraySink:
    """Per-point outputs held in memory, indexed by global point index."""

    def __init__(self, n):
        self.arrays = _empty_fields(n)
        self.max_radius = -np.inf

    def put(self, res):
        gi = res["gi"]
        for k, v in res.items():
            if k in self.arrays:
                self.arrays[k][gi] = v
        if "radius" in res and res["radius"].size:
            self.max_radius = max(self.max_radius, float(res["radius"].max()))

    def nn_values(self):
        a = self.arrays["nn_dist"]
        done = np.isfinite(a)
        yield a[done], self.arrays["nn_left_out"][done]

    def chunks(self, size):
        n = self.arrays["distance"].shape[0]
        for s in range(0, n, size):
            yield s, {k: v[s:s + size] for k, v in self.arrays.items()}


class BucketSink:
    """Per-point outputs on disk in buckets of global index, so memory stays bounded."""

    def __init__(self, n, folder, bucket):
        self.n = n
        self.folder = folder
        self.bucket = bucket
        self.max_radius = -np.inf
        self._seq = 0
        os.makedirs(folder, exist_ok=True)

    def put(self, res):
        gi = res["gi"]
        if "radius" in res and res["radius"].size:
            self.max_radius = max(self.max_radius, float(res["radius"].max()))
        b = gi // self.bucket
        order = np.argsort(b, kind="stable")
        bounds = np.flatnonzero(np.r_[True, b[order][1:] != b[order][:-1], True])
        for s, e in zip(bounds[:-1], bounds[1:]):
            sel = order[s:e]
            bb = int(b[sel[0]])
            self._seq += 1
            np.savez(os.path.join(self.folder, f"b{bb:06d}_{self._seq:07d}.npz"),
                     **{k: np.asarray(v)[sel] for k, v in res.items() if k != "loaded"})

    def _parts(self, bb):
        prefix = f"b{bb:06d}_"
        return sorted(f for f in os.listdir(self.folder) if f.startswith(prefix))

    def nn_values(self):
        for bb in range((self.n + self.bucket - 1) // self.bucket):
            for f in self._parts(bb):
                with np.load(os.path.join(self.folder, f)) as z:
                    if "nn_dist" in z:
                        yield z["nn_dist"], z["nn_left_out"]

    def chunks(self, size):
        assert size == self.bucket
        for bb in range((self.n + self.bucket - 1) // self.bucket):
            s = bb * self.bucket
            m = min(self.bucket, self.n - s)
            out = _empty_fields(m)
            for f in self._parts(bb):
                with np.load(os.path.join(self.folder, f)) as z:
                    loc = z["gi"] - s
                    for k in z.files:
                        if k in out:
                            out[k][loc] = z[k]
            yield s, out


# ---------------------------------------------------------------------------------------------
# the driver

@dataclass
class TiledRun:
    """Summary of a tiled run (:func:`detect_tiled`).

    Attributes
    ----------
    points, features, scatter : int
        Points in the source, points flagged, and volumetric scatter points
        (feature_type 2, never flagged).
    spacing, max_distance, threshold, noise_sigma : float
        The global quantities, as in :class:`fastfeat.FeatureResult`.
    denoise_neighbors : int
    distance_estimate : str
    local_noise : bool
        As in :class:`fastfeat.FeatureResult`.
    tiles : int
        Number of tiles.
    tile_points : int
        Most core points per tile allowed by the budget.
    halo : float
        Initial halo (input units).
    loaded : int
        Points loaded over all tiles in the growth pass (core + halo + balls).
    rounds : dict
        Passes over the tiles per stage (1 = every row proven exact at once).
    seconds : dict
        Wall seconds per stage.
    result : FeatureResult or None
        The arrays, when no output file was asked for.
    output : str or None
        The file written.
    """

    points: int
    features: int
    scatter: int
    spacing: float
    max_distance: float
    threshold: float
    noise_sigma: float
    denoise_neighbors: int
    distance_estimate: str
    local_noise: bool
    tiles: int
    tile_points: int
    halo: float
    loaded: int
    rounds: dict
    seconds: dict
    result: FeatureResult | None = None
    output: str | None = None


def detect_tiled(source, *, output=None, memory_limit=None, tile_points: int | None = None, scratch=None,
                 params: Parameters | None = None, threads: int | None = None, nonfinite: str = "raise",
                 overwrite: bool = False, chunk: int | None = None, executor=None, progress=None,
                 **kwargs) -> TiledRun:
    """Detect features tile by tile under a memory budget; exactly :func:`fastfeat.detect`'s result.

    Parameters
    ----------
    source : array_like (N, 3) or path
        Points, or a point file: LAS/LAZ, PLY and NPY are streamed in chunks (never
        held whole); other formats (text, NPZ) are read whole.
    output : path, optional
        Write the source with the result fields added (format by extension,
        input point order; LAS/LAZ, binary PLY and NPY from a file of the same
        format streamed, atomically), and the detection's
        spacing, threshold and noise in its header where the format has one
        (:mod:`fastfeat.io.metadata`).  Without it the arrays are returned in
        ``TiledRun.result``.
    memory_limit : int or str, optional
        Budget for the working set, bytes or e.g. ``'2GB'``.  Default: half the
        memory available now.  Sets the tile size (see ``tile_points``).
    tile_points : int, optional
        Most core points per tile (overrides ``memory_limit``).
    scratch : path, optional
        Folder for temporary tile files (default: the system's temporary folder).
        Removed afterwards.
    params, **kwargs
        Detector parameters as for :func:`fastfeat.detect`.
    threads : int, optional
        Threads per tile (default: Numba's setting).
    nonfinite : {'raise', 'drop'}, default 'raise'
        Points with NaN/inf coordinates: an error, or skipped (NaN / -1 / False outputs).
    overwrite : bool, default False
        Replace an existing ``output``.
    chunk : int, optional
        Points read per chunk from the source (default from the budget).
    executor : optional
        Runs the tile tasks (default: this process; :mod:`fastfeat.distributed` passes a Dask one).
    progress : callable, optional
        ``progress(stage, done, total)`` per tile.

    Returns
    -------
    TiledRun
    """
    params = Parameters.from_kwargs(params, **kwargs)
    if nonfinite not in ("raise", "drop"):
        raise ValueError(f"nonfinite must be one of ('raise', 'drop'), got {nonfinite!r}")
    src = open_source(source)
    if output is not None:
        check_output(output, src.path, overwrite)
        _check_fields_storable(output, src, 100_000)
    limit = parse_memory(memory_limit) if memory_limit is not None else default_memory_limit()
    if tile_points is None:
        tile_points = tile_points_for(limit)
    elif isinstance(tile_points, bool) or not isinstance(tile_points, (int, np.integer)) or tile_points < 1:
        raise ValueError(f"tile_points must be a positive integer, got {tile_points!r}")
    chunk = int(chunk or max(100_000, min(4_000_000, tile_points // 2)))
    executor = executor or LocalExecutor(threads)
    timer = _Timer()  # {stage: (wall s, cpu s of this process)}

    def since(name, start):
        timer[name] = (time.perf_counter() - start[0], time.process_time() - start[1])
    base = tempfile.mkdtemp(prefix="fastfeat-tiles-", dir=scratch)
    try:
        t0 = (time.perf_counter(), time.process_time())
        sc = scan(src, chunk, nonfinite)
        if output is not None and sc.finite < sc.count and _new_las(output, src):  # before the work
            raise InputError(f"{os.fspath(output)}: LAS/LAZ cannot store NaN or infinite coordinates "
                             f"({sc.count - sc.finite:,} such points in {src.name}); write PLY, NPY or text")
        if sc.finite < params.k_max + 1:
            raise ValueError(f"{src.name} has {sc.finite} finite points; at least k_max + 1 = "
                             f"{params.k_max + 1} are needed")
        boxes = plan_tiles(sc, tile_points)
        halo = estimate_halo(sc, params)
        tileset = TileSet(src, boxes, halo, base, chunk)
        since("plan", t0)
        g = Globals(total=sc.finite)
        rounds = {}
        noise_sigma = 0.0
        n_tiles = len(tileset.tiles)

        def ticker(stage):
            done = [0]

            def tick(t, res):
                done[0] += 1
                if progress is not None:
                    progress(stage, done[0], n_tiles)
            return tick

        if reads_noise_sample(params):
            t0 = (time.perf_counter(), time.process_time())
            vals, scat, nn, rk2, inplane, coords = [], [], [], [], [], []
            tick = ticker("noise")

            def keep_noise(t, res):
                for out, a in zip((vals, scat, nn, rk2, inplane, coords), res):
                    out.append(a)
                tick(t, res)

            rounds["noise"] = run_pass(executor, tileset, noise_pass, params, g, on_result=keep_noise)
            nv = noise_statistic(np.concatenate(vals), np.concatenate(scat)) if vals else NoiseReading()
            est = sample_globals(params, nv, *(np.concatenate(a) if a else np.zeros(0) for a in (nn, rk2, inplane)),
                                 np.concatenate(coords) if coords else None,
                                 np.concatenate(scat) if scat else None)
            g.denoise_k, g.plane, g.spacing_cut, g.local_noise = (est.denoise_k, est.plane, est.spacing_cut,
                                                                  est.local_noise)
            g.denoise_sigma = noise_sigma = est.noise_sigma
            since("noise", t0)
            if g.denoise_k:  # the growth will see projected neighbours: cut the tiles again, wider
                t0 = (time.perf_counter(), time.process_time())
                halo = estimate_halo(sc, params, g.denoise_k, g.local_noise)
                old = os.path.join(base, "tiles")
                tileset = TileSet(src, boxes, halo, os.path.join(base, "denoise"), chunk)
                shutil.rmtree(old, ignore_errors=True)
                since("replan", t0)
                if g.plane.active:  # the tolerances follow the noise the denoising left, as in memory
                    t0 = (time.perf_counter(), time.process_time())
                    left = []
                    tick = ticker("noise_left")
                    rounds["noise_left"] = run_pass(executor, tileset, noise_left_pass, params, g,
                                                    on_result=lambda t, res: (left.append(res), tick(t, res)))
                    g.plane = left_tolerances(g.plane, g.denoise_sigma, g.denoise_k,
                                              np.concatenate(left) if left else np.zeros(0))
                    since("noise_left", t0)

        bucket = chunk
        sink = ArraySink(src.count) if output is None else BucketSink(src.count, os.path.join(base, "out"), bucket)
        h_paths = {t.index: os.path.join(base, f"h{t.index:05d}.npy") for t in tileset.tiles}
        loaded = [0]
        tick = ticker("grow")

        def keep_grow(t, res):
            loaded[0] += res["loaded"]
            sink.put(res)
            tick(t, res)

        t0 = (time.perf_counter(), time.process_time())
        rounds["grow"] = run_pass(executor, tileset, _grow_task, params, g, h_paths, on_result=keep_grow)
        since("grow", t0)
        nn_sum = SpacingSum(g.spacing_cut)  # the same exactly rounded mean as in memory, streamed
        for a, left_out in sink.nn_values():
            nn_sum.add(a, left_out)
        spacing = nn_sum.value()
        if not spacing > 0.0:
            raise ValueError("points: all points coincide (no two distinct positions within any "
                             "neighbourhood); there is no surface to analyse")
        g.spacing = spacing
        g.max_h = float(sink.max_radius)
        g.threshold = resolve_threshold(params, spacing, g.max_h, g.plane.active, g.plane.default_threshold)
        t0 = (time.perf_counter(), time.process_time())
        tick = ticker("filter")

        def keep_filter(t, res):
            sink.put(res)
            tick(t, res)

        rounds["filter"] = run_pass(executor, tileset, _filter_task, params, g, h_paths, on_result=keep_filter)
        since("filter", t0)
        t0 = (time.perf_counter(), time.process_time())
        result = None
        estimate = "plane" if g.plane.active else "radius"
        if output is None:
            a = sink.arrays
            counts = np.bincount(a["feature_type"], minlength=3)
            result = FeatureResult(distance=a["distance"], filtered=a["filtered"], is_feature=a["is_feature"],
                                   feature_type=a["feature_type"],
                                   k_stop=a["k_stop"], normal=a["normal"], eigenvalues=a["eigenvalues"],
                                   params=params, spacing=spacing, max_distance=g.max_h, threshold=g.threshold,
                                   noise_sigma=noise_sigma, denoise_neighbors=g.denoise_k,
                                   distance_estimate=estimate, local_noise=g.local_noise, timings=dict(timer))
        else:
            from fastfeat.io.metadata import detection_metadata
            from fastfeat.tiled_output import write_streamed

            meta = detection_metadata(spacing=spacing, threshold=g.threshold, max_distance=g.max_h,
                                      noise_sigma=noise_sigma, denoise_neighbors=g.denoise_k,
                                      distance_estimate=estimate)
            counts = write_streamed(src, output, sink, bucket, meta)
        since("write", t0)
        return TiledRun(points=src.count, features=int(counts[1]), scatter=int(counts[2]), spacing=spacing,
                        max_distance=g.max_h, threshold=g.threshold, noise_sigma=noise_sigma,
                        denoise_neighbors=g.denoise_k, distance_estimate=estimate, local_noise=g.local_noise,
                        tiles=n_tiles, tile_points=int(tile_points), halo=float(halo), loaded=loaded[0], rounds=rounds,
                        seconds={k: w for k, (w, _) in timer.items()}, result=result,
                        output=None if output is None else os.fspath(output))
    finally:
        shutil.rmtree(base, ignore_errors=True)


def _grow_task(tile, points, params, g, h_paths, threads=None):
    return grow_pass(tile, points, params, g, h_paths[tile.index], threads=threads)


def _filter_task(tile, points, params, g, h_paths, threads=None):
    return filter_pass(tile, points, params, g, h_paths[tile.index], threads=threads)
