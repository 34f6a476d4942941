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
the denoising left, before the growth where a noisy cloud is denoised (:mod:`fastfeat.tile_passes`;
the plan in :mod:`fastfeat.tile_plan`, a tile's data in :mod:`fastfeat.tile_data`). The same tile
functions run locally (:func:`detect_tiled`) or as tasks on a Dask cluster (:mod:`fastfeat.distributed`).
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from fastfeat.estimates import reads_noise_sample, sample_globals
from fastfeat.io import InputError, PointFile, check_output, check_storable, same_format
from fastfeat.noise import NoiseReading, noise_statistic
from fastfeat.params import Parameters
from fastfeat.pipeline import NONFINITE, StageTimer
from fastfeat.plane_estimate import left_tolerances
from fastfeat.result import FeatureResult
from fastfeat.sources import open_source
from fastfeat.spacing import SpacingSum, check_extent
from fastfeat.thresholds import resolve_threshold
from fastfeat.tile_data import Retry, TileSet
from fastfeat.tile_passes import Globals, filter_task, grow_task, noise_left_pass, noise_pass
from fastfeat.tile_plan import (default_memory_limit, estimate_halo, in_memory_bytes, parse_memory, plan_tiles, scan,
                                tile_points_for)

# the memory budget's helpers are part of this module's interface (the CLI and fastfeat.distributed plan with them)
__all__ = ["detect_tiled", "TiledRun", "in_memory_bytes", "parse_memory", "default_memory_limit", "tile_points_for"]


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


# ---------------------------------------------------------------------------------------------
# executors: the same passes locally or on a cluster

class LocalExecutor:
    """Runs tile tasks one after another in this process (each using every thread)."""

    def __init__(self, threads=None):
        self.threads = threads

    def run(self, fn, tiles, points, *args):
        for t in tiles:
            yield t, fn(t, points, *args, threads=self.threads)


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
    if nonfinite not in NONFINITE:
        raise ValueError(f"nonfinite must be one of {NONFINITE}, got {nonfinite!r}")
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
    timer = StageTimer()  # {stage: (wall s, cpu s of this process)}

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
        rounds["grow"] = run_pass(executor, tileset, grow_task, params, g, h_paths, on_result=keep_grow)
        since("grow", t0)
        nn_sum = SpacingSum(g.spacing_cut)  # the same exactly rounded mean as in memory, streamed
        for a, left_out in sink.nn_values():
            nn_sum.add(a, left_out)
        spacing = nn_sum.value()
        check_extent(spacing)
        g.spacing = spacing
        g.max_h = float(sink.max_radius)
        g.threshold = resolve_threshold(params, spacing, g.max_h, g.plane.active, g.plane.default_threshold)
        t0 = (time.perf_counter(), time.process_time())
        tick = ticker("filter")

        def keep_filter(t, res):
            sink.put(res)
            tick(t, res)

        rounds["filter"] = run_pass(executor, tileset, filter_task, params, g, h_paths, on_result=keep_filter)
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
