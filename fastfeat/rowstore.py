"""Every point's filter rows, kept compactly between the growth and the filter.

In Morton order a neighbour's index is almost always within 32767 of its
point's own (measured: 99.2% of the 16-neighbour entries on a 10M-point cloud),
so a row is stored as int16 offsets, and the few entries that do not fit are
kept apart as (flat position, index) pairs: about 34 bytes per point instead
of 72 for int32 indices and int64 counts, and no second neighbour search.
"""
from __future__ import annotations

import numpy as np

from .kernels.rows import dilate_rows, pack_offsets

_FAR = 32767


class CompactRows:
    """Neighbour rows of points ``0..n-1``, ``width`` wide, filled chunk by chunk.

    Parameters
    ----------
    n : int
        Number of points (rows).
    width : int
        Neighbours kept per row.

    Notes
    -----
    Fill with :meth:`put` in ascending, non-overlapping chunks (or build with
    :meth:`filled`); read by calling the object like a row function,
    ``rows_fn(q, width) -> (idx, None, count)`` for an ascending contiguous
    ``q`` (the form :func:`fastfeat.filtering.run_filter` takes), or grow a
    mask of points by one hop with :meth:`dilate`.
    """

    def __init__(self, n: int, width: int):
        self.n = n
        self.width = width
        self.delta = np.zeros((n, width), np.int16)
        self.count = np.zeros(n, np.uint8 if width < 256 else np.int32)
        self._keys = []
        self._vals = []
        self._far = None
        self._dtype = np.int32 if n < 2 ** 31 else np.int64

    def put(self, start: int, idx: np.ndarray, count: np.ndarray) -> None:
        """Store rows ``start .. start + len(idx) - 1`` (``idx`` at least ``width`` wide)."""
        m, w = idx.shape[0], self.width
        far = np.empty(m * w, np.int64)
        nfar = pack_offsets(idx, count, start, w, _FAR, self.delta[start:start + m],
                            self.count[start:start + m], far)
        if nfar:
            pos = far[:nfar]  # row-major, so keys stay ascending across chunks
            self._keys.append(start * w + pos)
            self._vals.append(idx[pos // w, pos % w].astype(np.int64))
            self._far = None

    def _far_entries(self):
        if self._far is None:
            keys = np.concatenate(self._keys) if self._keys else np.zeros(0, np.int64)
            vals = np.concatenate(self._vals) if self._vals else np.zeros(0, np.int64)
            self._keys, self._vals = [keys], [vals]
            self._far = (keys, vals)
        return self._far

    def __call__(self, q: np.ndarray, width: int):
        if width != self.width:
            raise ValueError(f"rows kept {self.width} wide, asked for {width}")
        s, e = int(q[0]), int(q[-1]) + 1
        if e - s != q.size:
            raise ValueError("q must be an ascending contiguous range")
        w = self.width
        idx = self.delta[s:e].astype(self._dtype)
        idx += q[:, None].astype(self._dtype)
        keys, vals = self._far_entries()
        lo, hi = np.searchsorted(keys, [s * w, e * w])
        if hi > lo:
            idx.reshape(-1)[keys[lo:hi] - s * w] = vals[lo:hi]
        return idx, None, self.count[s:e].astype(np.int64)

    @classmethod
    def filled(cls, rows_fn, n: int, width: int, chunk: int = 32768) -> "CompactRows":
        """Rows of points ``0..n-1`` from ``rows_fn(q, width) -> (idx, d2, count)``, queried
        ``chunk`` rows at a time (nothing wider than a chunk is held but the compact store)."""
        out = cls(n, width)
        for start in range(0, n, chunk):
            idx, _, cnt = rows_fn(np.arange(start, min(n, start + chunk)), width)
            out.put(start, idx, cnt)
        return out

    def dilate(self, mask: np.ndarray) -> np.ndarray:
        """``mask`` (bool, one per point) grown by one hop: every point in the row of a point in it."""
        out = np.array(mask, dtype=np.bool_)
        keys, vals = self._far_entries()
        if self.width:
            dilate_rows(self.delta, self.count, keys, vals, np.ascontiguousarray(mask, np.bool_), out)
        return out

    @property
    def nbytes(self) -> int:
        keys, vals = self._far_entries()
        return self.delta.nbytes + self.count.nbytes + keys.nbytes + vals.nbytes
