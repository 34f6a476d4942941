"""Exact k-nearest neighbours of Morton-sorted points on a uniform cell grid.

The points are sorted by their Morton code, so every grid cell whose size is a
power-of-two multiple of the Morton step is a contiguous run of the array.
Each query gathers the 3x3x3 block of cells around its own cell (skipping
cells wholly beyond a distance bound), keeps the candidates inside the bound
and sorts them by ``(d2, x, y, z, index)`` (the same order as
:mod:`kernels.rows`; a bucket sort on d2, see :func:`_bucket_sort`).  A row is exact when its last kept
distance is strictly inside the block (no unseen point can be nearer); rows
where that is not proven are flagged for the kd-tree.
"""
import numpy as np
from numba import njit, prange

from .order import _spread21, fine_cell
from .rows import _key_less, row_blocks


@njit(cache=True)
def lower_bound(arr, key):
    """First index of ascending ``arr`` whose value is >= ``key`` (``len(arr)`` if none)."""
    lo = 0
    hi = arr.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if arr[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def _find_cell(cell_codes, code):
    lo = lower_bound(cell_codes, code)
    if lo < cell_codes.shape[0] and cell_codes[lo] == code:
        return lo
    return -1


@njit(cache=True)
def _less(da, ia, db, ib, pts):
    # inline fast path: distances differ almost always
    if da < db:
        return True
    if da > db:
        return False
    return _key_less(da, ia, db, ib, pts)


@njit(cache=True, inline="always")
def _insert(bd, bi, lo, a, d, ix, pts):
    """Insertion step: put the pair (d, ix) into the sorted run ``lo .. a - 1`` of (bd, bi),
    shifting the greater pairs up one (slot ``a`` is free to take them)."""
    b = a - 1
    while b >= lo and _less(d, ix, bd[b], bi[b], pts):
        bd[b + 1] = bd[b]
        bi[b + 1] = bi[b]
        b -= 1
    bd[b + 1] = d
    bi[b + 1] = ix


@njit(cache=True)
def _sort_pairs(bd, bi, n, pts, stack):
    """Sort the first ``n`` (d2, index) pairs by (d2, x, y, z): quicksort + insertion sort."""
    top = 0
    stack[0, 0] = 0
    stack[0, 1] = n - 1
    top = 1
    while top > 0:
        top -= 1
        lo = stack[top, 0]
        hi = stack[top, 1]
        while hi - lo > 16:
            mid = (lo + hi) >> 1
            # median of three to bd[hi]
            if _less(bd[mid], bi[mid], bd[lo], bi[lo], pts):
                bd[mid], bd[lo] = bd[lo], bd[mid]
                bi[mid], bi[lo] = bi[lo], bi[mid]
            if _less(bd[hi], bi[hi], bd[lo], bi[lo], pts):
                bd[hi], bd[lo] = bd[lo], bd[hi]
                bi[hi], bi[lo] = bi[lo], bi[hi]
            if _less(bd[mid], bi[mid], bd[hi], bi[hi], pts):
                bd[mid], bd[hi] = bd[hi], bd[mid]
                bi[mid], bi[hi] = bi[hi], bi[mid]
            pd = bd[hi]
            pi = bi[hi]
            i = lo
            for j in range(lo, hi):
                if _less(bd[j], bi[j], pd, pi, pts):
                    bd[i], bd[j] = bd[j], bd[i]
                    bi[i], bi[j] = bi[j], bi[i]
                    i += 1
            bd[i], bd[hi] = bd[hi], bd[i]
            bi[i], bi[hi] = bi[hi], bi[i]
            # recurse into the smaller side later, loop on the larger
            if i - lo < hi - i:
                stack[top, 0] = i + 1
                stack[top, 1] = hi
                top += 1
                hi = i - 1
            else:
                stack[top, 0] = lo
                stack[top, 1] = i - 1
                top += 1
                lo = i + 1
        for a in range(lo + 1, hi + 1):
            _insert(bd, bi, lo, a, bd[a], bi[a], pts)


@njit(cache=True)
def _bucket_sort(bd, bi, n, top, pts, slot, td, ti, stack):
    """Sort the first ``n`` (d2, index) pairs, all d2 in [0, top], like :func:`_sort_pairs`.

    Around a point of a surface the number of neighbours within r grows as r^2, so their d2
    spread evenly over [0, top]: n buckets of equal width hold about one pair each.  A
    counting sort by bucket (monotone in d2) then an insertion sort by the full key, which
    only reorders within a bucket, gives the exact order at a few branches per pair where a
    quicksort mispredicts half its comparisons.  Where one bucket holds more than 32 pairs
    (many equal distances: duplicates, a regular grid's shells) the quicksort runs instead.
    """
    scale = n / top
    if not scale < 1e300:  # a subnormal top: 0 x inf would be a NaN bucket, indexing out of bounds
        _sort_pairs(bd, bi, n, pts, stack)
        return
    for b in range(n + 1):
        slot[b] = 0
    for t in range(n):
        b = min(int(bd[t] * scale), n - 1)
        slot[b + 1] += 1
    most = 0
    for b in range(n):
        most = max(most, slot[b + 1])
        slot[b + 1] += slot[b]
    if most > 32:
        _sort_pairs(bd, bi, n, pts, stack)
        return
    for t in range(n):
        b = min(int(bd[t] * scale), n - 1)
        u = slot[b]
        td[u] = bd[t]
        ti[u] = bi[t]
        slot[b] = u + 1
    for a in range(n):
        _insert(bd, bi, 0, a, td[a], ti[a], pts)


@njit(cache=True)
def _kth_smallest(a, n, k):
    """The ``k``-th smallest (0-based) of ``a[:n]``, which it reorders (quickselect)."""
    lo = 0
    hi = n - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if a[mid] < a[lo]:
            a[mid], a[lo] = a[lo], a[mid]
        if a[hi] < a[lo]:
            a[hi], a[lo] = a[lo], a[hi]
        if a[hi] < a[mid]:
            a[hi], a[mid] = a[mid], a[hi]
        pivot = a[mid]
        i = lo
        j = hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return a[k]
    return a[k]


@njit(cache=True)
def _box_d2(corner, t, cw, px, py, pz):
    """Squared distance from (px, py, pz) to block cell ``t`` (lower corner ``corner[t]``, width
    ``cw``), the cell widened by 1e-7 of its width: a lower bound whatever the rounding of the
    points' cell assignment."""
    eps = 1e-7 * cw
    s = 0.0
    for a, pa in ((0, px), (1, py), (2, pz)):
        below = corner[t, a] - eps - pa
        above = pa - (corner[t, a] + cw + eps)
        d = max(below, above, 0.0)
        s += d * d
    return s


@njit(parallel=True, cache=True)
def grid_rows(pts, cell_codes, cell_start, level, lo, fine, queries, width,
              out_idx, out_d2, out_count, out_ok):
    """Neighbour rows of ``queries`` (indices into ``pts``, best ascending).

    Candidates are the points of the 3x3x3 cell block around the query's cell.
    Consecutive queries are usually close (Morton order), so the previous row bounds
    this one: its ``width`` neighbours plus the previous query itself all lie
    within ``r_prev + |q - q_prev|`` of q, hence so do q's ``width`` nearest.
    Only candidates inside a bound are kept and sorted: first a tight guess,
    (1 + 0.4 / sqrt(width)) r_prev (1.05 r_prev at 64 neighbours, 1.14 at 8),
    then that triangle bound, then all.  Any bound that keeps at least
    ``width`` candidates is exact, and the count is checked, so a guess can
    cost time but never correctness.

    Parameters
    ----------
    pts : (N, 3) float64, Morton-sorted.
    cell_codes, cell_start : arrays
        Sorted Morton codes of the occupied cells at ``level`` and the start
        of each cell's run in ``pts`` (``cell_start[-1] == N``).
    level : int
        Cells are ``2**(21 - level)`` fine steps wide.
    lo : (3,) float64, fine : float
        Grid origin and fine step; a point's fine cell is computed exactly as
        :func:`kernels.order.grid_coords` did for the sort (no N x 3 table kept).
    queries : (m,) int64
        Query indices.
    width : int
        Neighbours per row (self excluded).
    out_idx, out_d2, out_count, out_ok :
        Rows as in :func:`kernels.rows.prepare_rows`; ``out_ok[r]`` is False
        where the block did not prove the row exact.
    """
    m = queries.shape[0]
    # the tight guess: the width-th neighbour's distance moves between consecutive queries by
    # about 1/sqrt(width) of itself (1.05 at 64; a guess that fails costs a second scan)
    guess2 = (1.0 + 0.4 / np.sqrt(width)) ** 2
    inv_fine = 1.0 / fine
    shift = 21 - level
    ncell = 1 << level
    cw = fine * (1 << shift)
    biggest = 0
    for c in range(cell_codes.shape[0]):
        biggest = max(biggest, cell_start[c + 1] - cell_start[c])
    cap = 27 * biggest + 1
    nblocks, per = row_blocks(m)
    for b in prange(0, nblocks):
        _grid_block(pts, cell_codes, cell_start, lo, queries, width, out_idx, out_d2, out_count, out_ok,
                    b * per, min(m, (b + 1) * per), cap, guess2, inv_fine, shift, ncell, cw)


@njit(cache=True)
def _grid_block(pts, cell_codes, cell_start, lo, queries, width, out_idx, out_d2, out_count, out_ok, r0, r1, cap,
                guess2, inv_fine, shift, ncell, cw):
    """:func:`grid_rows` of the rows ``r0 .. r1 - 1``, with scratch for ``cap`` candidates
    (outside the parallel loop: see :mod:`fastfeat.kernels`)."""
    bd = np.empty(cap, np.float64)
    bi = np.empty(cap, np.int64)
    td = np.empty(cap, np.float64)
    ti = np.empty(cap, np.int64)
    slot = np.empty(cap + 1, np.int64)
    ranges = np.empty((27, 2), np.int64)
    corner = np.empty((27, 3), np.float64)  # each block cell's lower corner
    stack = np.empty((64, 2), np.int64)
    nr = 0
    crowded = False
    pcx = -1
    pcy = -1
    pcz = -1
    prev_r = np.inf
    qx = 0.0
    qy = 0.0
    qz = 0.0
    for r in range(r0, r1):
        q = queries[r]
        px = pts[q, 0]
        py = pts[q, 1]
        pz = pts[q, 2]
        cx = fine_cell(px, lo[0], inv_fine) >> shift
        cy = fine_cell(py, lo[1], inv_fine) >> shift
        cz = fine_cell(pz, lo[2], inv_fine) >> shift
        if cx != pcx or cy != pcy or cz != pcz:
            # runs of the 3x3x3 block around the query's cell
            nr = 0
            for t in range(27):
                x = cx + t % 3 - 1
                y = cy + (t // 3) % 3 - 1
                z = cz + t // 9 - 1
                if x < 0 or y < 0 or z < 0 or x >= ncell or y >= ncell or z >= ncell:
                    continue
                code = (_spread21(np.uint64(x)) | (_spread21(np.uint64(y)) << np.uint64(1))
                        | (_spread21(np.uint64(z)) << np.uint64(2)))
                c = _find_cell(cell_codes, code)
                if c >= 0:
                    ranges[nr, 0] = cell_start[c]
                    ranges[nr, 1] = cell_start[c + 1]
                    corner[nr, 0] = lo[0] + x * cw
                    corner[nr, 1] = lo[1] + y * cw
                    corner[nr, 2] = lo[2] + z * cw
                    nr += 1
            pcx, pcy, pcz = cx, cy, cz
            total = 0
            for t in range(nr):
                total += ranges[t, 1] - ranges[t, 0]
            crowded = total > 32 * width + 1024
        if crowded:
            # a very dense block: the kd-tree is cheaper than scanning it per query
            out_count[r] = 0
            out_ok[r] = False
            prev_r = np.inf
            continue
        # any tau with >= width candidates inside is exact; try a tight guess first,
        # then the triangle bound, then everything
        tau = np.inf
        tau_safe = np.inf
        if prev_r < np.inf:
            ddx = px - qx
            ddy = py - qy
            ddz = pz - qz
            t2 = prev_r + np.sqrt(ddx * ddx + ddy * ddy + ddz * ddz)
            tau_safe = t2 * t2 * (1.0 + 1e-12)
            tau = min(tau_safe, prev_r * prev_r * guess2)
        size = np.int64(0)  # not a literal 0: see fastfeat.kernels (the sorts compiled twice)
        for attempt in range(3):
            size = np.int64(0)
            for t in range(nr):
                if tau < np.inf and _box_d2(corner, t, cw, px, py, pz) > tau:
                    continue  # the whole cell lies beyond the bound
                for j in range(ranges[t, 0], ranges[t, 1]):
                    ddx = pts[j, 0] - px
                    ddy = pts[j, 1] - py
                    ddz = pts[j, 2] - pz
                    d2 = ddx * ddx + ddy * ddy + ddz * ddz
                    # written always, kept by the count: no branch to mispredict (cap >= the block)
                    bd[size] = d2
                    bi[size] = j
                    size += (d2 <= tau) & (j != q)
            if size >= width or tau == np.inf:
                break
            tau = tau_safe if tau < tau_safe else np.inf
        if tau == np.inf and size > 2 * width:
            # no bound yet (a block's first query, or after a row left to the kd-tree): the
            # width-th smallest d2 is one, and keeps every pair the row can hold
            for t in range(size):
                td[t] = bd[t]
            tau = _kth_smallest(td, size, width - 1)
            kept = 0
            for t in range(size):
                if bd[t] <= tau:
                    bd[kept] = bd[t]
                    bi[kept] = bi[t]
                    kept += 1
            size = kept
        if size > 1:
            if 0.0 < tau < np.inf:
                _bucket_sort(bd, bi, size, tau, pts, slot, td, ti, stack)
            else:
                _sort_pairs(bd, bi, size, pts, stack)
        keep = min(size, width)
        for t in range(keep):
            out_idx[r, t] = bi[t]
            out_d2[r, t] = bd[t]
        for t in range(keep, width):
            out_idx[r, t] = -1
            out_d2[r, t] = np.inf
        out_count[r] = keep
        # radius proven complete: distance from q to the block's faces (a face on
        # the grid's edge has nothing beyond it)
        cov = np.inf
        for a in range(3):
            ca = (cx, cy, cz)[a]
            pa = (px, py, pz)[a]
            low = lo[a] + (ca - 1) * cw
            high = lo[a] + (ca + 2) * cw
            if ca - 1 >= 0:
                cov = min(cov, pa - low)
            if ca + 1 < ncell:
                cov = min(cov, high - pa)
        cov = cov * (1.0 - 1e-9) - 1e-9 * cw
        ok = keep == width and cov > 0.0 and bd[width - 1] < cov * cov
        out_ok[r] = ok
        if ok:
            prev_r = np.sqrt(bd[width - 1])
            qx = px
            qy = py
            qz = pz
        else:
            prev_r = np.inf


@njit(parallel=True, cache=True)
def count_cells(codes, shift):
    """Number of distinct values of ``codes >> shift`` in ascending ``codes`` (occupied cells)."""
    n = codes.shape[0]
    if n == 0:
        return 0
    nblocks, per = row_blocks(n)
    counts = np.zeros(nblocks, np.int64)
    for b in prange(0, nblocks):
        c = 0
        for i in range(max(1, b * per), min(n, (b + 1) * per)):
            if (codes[i] >> shift) != (codes[i - 1] >> shift):
                c += 1
        counts[b] = c
    return 1 + counts.sum()
