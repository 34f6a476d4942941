"""The tiled detector on a Dask cluster (``dask.distributed``), like stumpy's ``stumped``.

Setting up the cluster stays the caller's business: pass a connected
``distributed.Client`` (a ``LocalCluster``, dask-jobqueue, Kubernetes ...).
Tiles run as tasks; the three passes (noise, growth, filter) are separated by
the global reductions, which run on the client.  Results are exactly those of
:func:`fastfeat.detect` in memory.
"""
from __future__ import annotations

import math

from fastfeat.params import Parameters
from fastfeat.tiles import detect_tiled, tile_points_for
from fastfeat.sources import open_source


def _run_task(fn, tile, points, args, threads):
    if threads is None:
        from distributed import get_worker

        threads = max(1, int(get_worker().state.nthreads))
    return fn(tile, points, *args, threads=threads)


class DaskExecutor:
    """Runs tile tasks on a ``distributed.Client``; results are yielded as tasks finish."""

    def __init__(self, client, threads=None):
        self.client = client
        self.threads = threads
        self._scattered = None

    def _points(self, points):
        if points is None:
            return None
        if self._scattered is None or self._scattered[0] is not points:
            self._scattered = (points, self.client.scatter(points, broadcast=True))
        return self._scattered[1]

    def run(self, fn, tiles, points, *args):
        from distributed import as_completed

        pts = self._points(points)
        futures = {self.client.submit(_run_task, fn, t, pts, args, self.threads, pure=False): t for t in tiles}
        for fut in as_completed(futures):
            res = fut.result()
            tile = futures.pop(fut)
            fut.release()
            yield tile, res


def _worker_budget(client):
    info = client.scheduler_info().get("workers", {})
    per_thread = [w.get("memory_limit", 0) / max(1, w.get("nthreads", 1)) for w in info.values()]
    per_thread = [p for p in per_thread if p > 0]
    threads = sum(max(1, w.get("nthreads", 1)) for w in info.values()) or 1
    return (min(per_thread) if per_thread else None), threads


def detect(client, source, *, output=None, tile_points: int | None = None, scratch=None,
           params: Parameters | None = None, threads: int | None = None, nonfinite: str = "raise",
           overwrite: bool = False, progress=None, **kwargs):
    """Detect features with the tiles as tasks on a Dask cluster.

    Parameters
    ----------
    client : distributed.Client
        A connected client.
    source : array_like (N, 3) or path
        Points (scattered to every worker once), or a point file the client
        reads (LAS/LAZ/PLY/NPY streamed) and splits into tile files in ``scratch``.
    output : path, optional
        Write the source plus the result fields there (see
        :func:`fastfeat.tiles.detect_tiled`); then a ``TiledRun`` is returned.
    tile_points : int, optional
        Core points per tile.  Default: what the smallest worker's memory per
        thread holds, and small enough to give every worker thread two tiles.
    scratch : path, optional
        Folder for tile files and per-tile intermediate results; it must be
        readable and writable by every worker (a shared file system on a real
        cluster; the local temporary folder suits a ``LocalCluster``).
    params, **kwargs
        Detector parameters as for :func:`fastfeat.detect`.
    threads : int, optional
        Numba threads per task (default: the worker's thread count).
    nonfinite, overwrite, progress
        As for :func:`fastfeat.tiles.detect_tiled`.

    Returns
    -------
    FeatureResult when ``output`` is None, else ``TiledRun``.
    """
    src = open_source(source)
    if tile_points is None:
        per_thread, total_threads = _worker_budget(client)
        spread = max(10_000, math.ceil(src.count / (2 * total_threads)))
        fit = tile_points_for(per_thread) if per_thread else spread
        tile_points = max(10_000, min(spread, fit))
    run = detect_tiled(src, output=output, tile_points=tile_points, scratch=scratch, params=params,
                       nonfinite=nonfinite, overwrite=overwrite, executor=DaskExecutor(client, threads),
                       progress=progress, **kwargs)
    return run if output is not None else run.result
