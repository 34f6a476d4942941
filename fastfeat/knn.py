"""k-nearest-neighbour rows: pykdtree candidates made exact and order-independent."""
from __future__ import annotations

import contextlib
import dataclasses

import numpy as np
from pykdtree.kdtree import KDTree

from fastfeat.kernels.knn_grid import grid_rows
from fastfeat.kernels.order import gather_points, scatter_back
from fastfeat.kernels.rows import prepare_rows
from fastfeat.spatial import MortonOrder, finest_level, morton_sort
from fastfeat.threads import openmp_limit, using_threads
from fastfeat.validate import as_points

# kd-tree queries of fewer rows (the grid's few unproven rows: strays, sparse edges) run on one
# OpenMP thread: libgomp's threads spin for ~10 ms after a parallel query, on the cores the Numba
# kernels after it need (epsg_4326, 33 such rows: the paper's method 12.3 -> 8.4 ms, robust 22.4 -> 12.8)
SERIAL_TREE_ROWS = 4096
CHUNK = 32768  # query points per neighbour chunk: ~20 MB of rows at k_max = 64

# extra candidates asked of the tree so that distance ties at the last kept
# neighbour can be ordered by coordinates without a second query
_TIE_MARGIN = 1


# grid cells hold at least this many points per neighbour asked, so that the 3x3x3
# block around a query usually proves its row exact.  The level is the finest that
# does: 0.5 rather than 0.75 keeps 3M and 10M clouds one level finer (k = 64 rows: 3M
# 9.7 -> 6.3 s, 10M 27.1 -> 20.6 s) and a noisy 1M cloud (0.4 spacings) from dropping a
# level (4.1 -> 2.3 s, no fallback rows left); clean 1M is unchanged
_CELL_FILL = 0.5
# rows the grid cannot prove exact try the same grid one level finer (crowded blocks: dense
# parts of a cloud whose median density set the level), then up to this many levels coarser
# (sparse parts: the last neighbour beyond the 3x3x3 block), before the kd-tree
_COARSER = 2


def _merge_cells(codes, shift, starts, n):
    """Ascending cell ``codes`` (each starting its run at ``starts``; None: one point each) merged
    into the cells of ``codes >> shift``: (their codes, the start of each one's run + [n])."""
    coarse = codes >> np.uint64(shift)
    first = np.flatnonzero(np.r_[True, coarse[1:] != coarse[:-1]])
    return coarse[first], np.r_[first if starts is None else starts[first], n].astype(np.int64)


def _cell_table(codes, level, n):
    """(level, sorted codes of the occupied cells at ``level``, start of each cell's run + [n])."""
    return (level,) + _merge_cells(codes, 3 * (21 - level), None, n)


class NeighborSearch:
    """Sorted kNN rows of a cloud, exact in float64 and independent of point order.

    Rows exclude the query point itself and are sorted by ``(d2, x, y, z)``.
    With the cloud's :class:`MortonOrder` (points Morton-sorted), queries
    are answered on a uniform cell grid (fastest in ascending order); rows the grid cannot
    prove exact, and every other query, go to a pykdtree kd-tree (built on
    first use).
    """

    def __init__(self, points: np.ndarray, order: MortonOrder | None = None, leafsize: int = 16):
        self.points = points
        self.n = points.shape[0]
        self.order = order
        self.leafsize = leafsize
        self._tree = None
        self._cells = {}
        self.fallback_rows = 0  # rows answered by the kd-tree
        self.level_rows = 0  # rows answered by the grid one level finer or coarser
        self._cached = None  # (width, idx, d2, count) of every point, see cache_rows

    @property
    def tree(self):
        if self._tree is None:
            self._tree = KDTree(self.points, leafsize=self.leafsize)
        return self._tree

    def cache_rows(self, width: int) -> None:
        """Query every point's row ``width`` wide once and keep it (12 bytes a neighbour); a row
        at most that wide is then its prefix, the same as queried (rows are sorted by the total
        order ``(d2, x, y, z)``).  For clouds small enough to hold them (:func:`fits_row_cache`):
        one query serves the noise sample, the denoising and the growth."""
        idx, d2, count = self.rows(np.arange(self.n), width)
        self._cached = (width, idx, d2, count)

    def keep_only(self, widths) -> None:
        """Build the cell tables for row widths ``widths`` and drop the Morton codes
        (8 bytes per point); rows of any other width then come from the kd-tree (or the cached
        rows, :meth:`cache_rows`)."""
        if self.order is None:
            return
        for w in widths:
            if w + 1 <= self.n and not (self._cached is not None and w <= self._cached[0]):
                self._cell_index(w)
        self.order = dataclasses.replace(self.order, codes=None)

    def _cell_index(self, width):
        if width not in self._cells:
            codes = self.order.codes
            level = finest_level(codes, self.n, max(4.0, _CELL_FILL * width))
            self._cells[width] = _cell_table(codes, level, self.n)
            if level < 21:  # one level finer, for the crowded blocks (needs the codes: built now)
                self._cells[(width, -1)] = _cell_table(codes, level + 1, self.n)
        return self._cells[width]

    def rows(self, query: np.ndarray, width: int):
        """Neighbour rows of ``query`` (indices into the cloud), ``width`` wide.

        Returns ``(idx int32 (m, width), d2 float64 (m, width), count int64 (m,))``. Rows of
        consecutive points at the full width of the cached rows (:meth:`cache_rows`) are views of
        them: read them, never write into them.
        """
        if self._cached is not None and width <= self._cached[0]:
            full, idx, d2, count = self._cached
            if width == full and query.size and (np.diff(query) == 1).all():
                # a chunk of the growth (consecutive points, the full width): views, not copies
                s, e = int(query[0]), int(query[-1]) + 1
                return idx[s:e], d2[s:e], count[s:e].copy()
            return (np.ascontiguousarray(idx[query, :width]), np.ascontiguousarray(d2[query, :width]),
                    np.minimum(count[query], width))
        if (self.order is None or query.shape[0] == 0 or width + 1 > self.n
                or (self.order.codes is None and width not in self._cells)):
            return self._tree_rows(query, width)
        table = self._cell_index(width)
        level = table[0]
        idx, d2, count, ok = self._grid_rows(table, query, width)
        bad = np.flatnonzero(~ok)
        for up in (-1,) + tuple(range(1, _COARSER + 1)):
            if bad.size == 0 or up > level:
                break
            if up == -1 and (width, -1) not in self._cells:  # already the finest level
                continue
            # crowded blocks (dense parts: cells 2x narrower), then sparse parts (cells 2**up wider)
            s_idx, s_d2, s_cnt, s_ok = self._grid_rows(self._level_table(width, up), query[bad], width)
            done = bad[s_ok]
            idx[done], d2[done], count[done] = s_idx[s_ok], s_d2[s_ok], s_cnt[s_ok]
            self.level_rows += done.size
            bad = bad[~s_ok]
        if bad.size:
            self.fallback_rows += bad.size
            idx[bad], d2[bad], count[bad] = self._tree_rows(query[bad], width)
        return idx, d2, count

    def _grid_rows(self, table, query, width):
        """``(idx, d2, count, ok)`` of ``query`` on the cell table ``(level, codes, starts)``."""
        level, cell_codes, cell_start = table
        m = query.shape[0]
        idx = np.empty((m, width), dtype=np.int32)
        d2 = np.empty((m, width), dtype=np.float64)
        count = np.empty(m, dtype=np.int64)
        ok = np.empty(m, dtype=np.bool_)
        grid_rows(self.points, cell_codes, cell_start, level, self.order.lo, self.order.step,
                  np.ascontiguousarray(query, dtype=np.int64), width, idx, d2, count, ok)
        return idx, d2, count, ok

    def _level_table(self, width, up):
        """The cell table of rows ``width`` at ``up`` levels coarser (cells 2**up times wider),
        from the finer table alone (the Morton codes may be gone); ``up = -1``: the table one
        level finer, built with the main one."""
        key = (width, up)
        if key not in self._cells:
            level, codes, starts = self._cell_index(width)
            self._cells[key] = (level - up,) + _merge_cells(codes, 3 * up, starts, self.n)
        return self._cells[key]

    def _tree_rows(self, query: np.ndarray, width: int):
        m = query.shape[0]
        idx = np.empty((m, width), dtype=np.int32)
        d2 = np.empty((m, width), dtype=np.float64)
        count = np.empty(m, dtype=np.int64)
        todo = np.arange(m)
        kq = min(self.n, width + 1 + _TIE_MARGIN)
        while todo.size:
            qpts = self.points[query[todo]]
            with openmp_limit(1) if todo.size < SERIAL_TREE_ROWS else contextlib.nullcontext():
                _, cand = self.tree.query(qpts, k=kq, sqr_dists=True)
            cand = cand.reshape(todo.size, kq)
            o_idx = np.empty((todo.size, width), dtype=np.int32)
            o_d2 = np.empty((todo.size, width), dtype=np.float64)
            o_cnt = np.empty(todo.size, dtype=np.int64)
            o_open = np.empty(todo.size, dtype=np.bool_)
            prepare_rows(self.points, query[todo], cand, width, kq >= self.n, o_idx, o_d2, o_cnt, o_open)
            done = ~o_open
            idx[todo[done]] = o_idx[done]
            d2[todo[done]] = o_d2[done]
            count[todo[done]] = o_cnt[done]
            todo = todo[o_open]
            kq = min(self.n, 2 * kq)
        return idx, d2, count


ROW_CACHE_BYTES = 64 << 20  # largest cached row table (cache_rows): 87,000 points at 64 neighbours


def fits_row_cache(n: int, width: int) -> bool:
    """Whether ``n`` rows ``width`` wide fit ROW_CACHE_BYTES (int32 index + float64 d2 a neighbour)."""
    return n * width * 12 <= ROW_CACHE_BYTES


def sorted_search(pts: np.ndarray, width: int | None = None):
    """Morton-sort a validated cloud: ``(float64 sorted copy, permutation, NeighborSearch)``.
    ``width``: the row width that matters most (the grid's cells are sized for it)."""
    order = morton_sort(pts, None if width is None else max(4.0, _CELL_FILL * width))
    spts = np.empty((pts.shape[0], 3), np.float64)
    gather_points(pts, order.perm, spts)
    return spts, order.perm, NeighborSearch(spts, order)


def unpermute(perm, *arrays):
    """``arrays`` (rows in :func:`sorted_search`'s order) back in the caller's order, as a tuple
    (``arrays`` themselves where ``perm`` is None)."""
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


def table_rows(points: np.ndarray, cand: np.ndarray, width: int):
    """Sort user-supplied candidate rows like :meth:`NeighborSearch.rows` (no re-query)."""
    n = points.shape[0]
    idx = np.empty((n, width), dtype=np.int32)
    d2 = np.empty((n, width), dtype=np.float64)
    count = np.empty(n, dtype=np.int64)
    open_ = np.empty(n, dtype=np.bool_)
    prepare_rows(points, np.arange(n), cand, width, True, idx, d2, count, open_)
    return idx, d2, count


def neighbors(points, k: int, *, threads: int | None = None):
    """Sorted k nearest neighbours of every point, the point itself excluded.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Coordinates (float32 or float64, any layout).
    k : int
        Neighbours per point, ``1 <= k < N``.
    threads : int, optional
        Threads for the query (default: Numba's current setting).

    Returns
    -------
    indices : (N, k) int64 ndarray
        Neighbour indices, nearest first.  Equal distances are ordered by the
        neighbours' coordinates (x, then y, then z), so the table does not
        depend on the input's point order.
    distances : (N, k) float64 ndarray
        Euclidean distances in the input's units, computed in float64.
    """
    pts = as_points(points)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise TypeError(f"k must be an integer, got {type(k).__name__}")
    if not 1 <= k < pts.shape[0]:
        raise ValueError(f"k must be in [1, N-1] = [1, {pts.shape[0] - 1}], got {k}")
    with using_threads(threads):
        _, perm, search = sorted_search(pts, int(k))
        idx, d2, _ = search.rows(np.arange(pts.shape[0]), int(k))
    out_idx = np.empty((pts.shape[0], k), dtype=np.int64)
    out_d = np.empty((pts.shape[0], k), dtype=np.float64)
    out_idx[perm] = perm[idx]
    out_d[perm] = np.sqrt(d2)
    return out_idx, out_d
