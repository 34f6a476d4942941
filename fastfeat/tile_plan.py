"""Planning a tiled run: the memory budget, one scan of the source (counts, bounds, x-y histogram,
a coordinate-hash sample) and the tiles' core boxes and first halo cut from it."""
from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

from fastfeat.filtering import filter_hops
from fastfeat.knn import neighbors
from fastfeat.params import Parameters
from fastfeat.pipeline import grow_width
from fastfeat.spatial import coordinate_sample
from fastfeat.support import support_hops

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
    """A memory budget in bytes.

    Parameters
    ----------
    value : int or str
        Bytes, or a size such as ``'2GB'``, ``'512M'``, ``'1.5 GiB'`` (k/M/G/T are powers of 1024).

    Returns
    -------
    int
        Bytes; more than BASE_BYTES (160 MiB, what the libraries take), else a ValueError.
    """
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
    """Most core points per tile under a memory budget.

    Parameters
    ----------
    memory_limit : int
        Bytes (see :func:`parse_memory`).

    Returns
    -------
    int
        Core points per tile, at least 10,000 (BYTES_PER_POINT per loaded point, HALO_ALLOWANCE
        loaded per core point, above BASE_BYTES).
    """
    return max(10_000, int((memory_limit - BASE_BYTES) / BYTES_PER_POINT / HALO_ALLOWANCE))


def in_memory_bytes(points: int) -> int:
    """Peak bytes :func:`fastfeat.detect` is planned to take in memory.

    Parameters
    ----------
    points : int
        Points in the cloud.

    Returns
    -------
    int
        BASE_BYTES plus IN_MEMORY_BYTES_PER_POINT (300) a point.
    """
    return BASE_BYTES + IN_MEMORY_BYTES_PER_POINT * int(points)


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


def finite_mask(xyz):
    """Which rows of ``xyz`` (m, 3) have every coordinate finite."""
    return np.isfinite(xyz).all(axis=1)


def scan(source, chunk: int, nonfinite: str = "raise") -> Scan:
    """Count, bound and histogram a source's finite points (two passes over it)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    finite = 0
    for start, xyz in source.chunks(chunk):
        ok = finite_mask(xyz)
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
            xyz = xyz[finite_mask(xyz)]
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
    the local noise: see :func:`fastfeat.tile_passes._projected_reach2`), measured on a coordinate-hash sample.

    In a sample of a fraction f of the cloud, the radius of the (w f)-th neighbour
    estimates the radius of the w-th in the whole cloud (the density scales by f,
    whatever the dimension of the scatter).  Only a starting point: tiles verify
    every row they use and fetch more where needed.
    """
    smp = sc.sample
    if smp.shape[0] < 8:
        return 0.0
    f = smp.shape[0] / sc.finite
    width = grow_width(params)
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
