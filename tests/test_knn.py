"""The Morton-grid kNN gives exactly the kd-tree's rows (same order, same ties), on any density."""
import numpy as np
import pytest
from hypothesis import given, strategies as st

from fastfeat import datasets
from fastfeat.knn import NeighborSearch
from fastfeat.spatial import morton_sort


def _clouds():
    rng = np.random.default_rng(4)
    v, f = datasets.box_cylinder_mesh()
    surface = datasets.sample_mesh(v, f, 30000, sampling="uniform", seed=4).points
    # density varying by 1000x: a dense blob inside a sparse volume, plus far outliers
    mixed = np.vstack([rng.random((5000, 3)) * 100, rng.normal(50, 0.05, (20000, 3)), [[1e4, 0, 0], [-1e4, 5, 5]]])
    g = np.arange(60, dtype=np.float64)
    grid = np.array(np.meshgrid(g, g, [0.0, 1.0])).reshape(3, -1).T  # exact distance ties everywhere
    dup = np.repeat(rng.random((3000, 3)), 3, axis=0)
    # 40 copies of each point: equal distances fill one bucket of the rows' bucket sort
    stacked = np.repeat(rng.random((400, 3)), 40, axis=0)
    # a line: d2 crowds towards 0 (r spreads evenly, not r^2)
    line = np.column_stack([np.sort(rng.random(20000)) * 1000, np.zeros(20000), np.zeros(20000)])
    return {"surface": surface, "mixed": mixed, "grid": grid, "duplicates": dup, "stacked": stacked,
            "line": line}


@pytest.mark.parametrize("name", ["surface", "mixed", "grid", "duplicates", "stacked", "line"])
@pytest.mark.parametrize("width", [8, 64])
def test_grid_rows_equal_tree_rows(name, width):
    pts = _clouds()[name]
    order = morton_sort(pts)
    spts = np.ascontiguousarray(pts[order.perm])
    q = np.arange(len(spts))
    fast = NeighborSearch(spts, order)
    ref = NeighborSearch(spts).rows(q, width)
    got = []
    for start in range(0, len(spts), 7000):  # chunked, as detect() does
        got.append(fast.rows(q[start:start + 7000], width))
    got = [np.concatenate(x) for x in zip(*got)]
    if name == "stacked":  # which copies of a point fill a row is not specified: they are identical
        got[0], ref = spts[got[0]], (spts[ref[0]],) + ref[1:]
    for a, b in zip(got, ref):
        np.testing.assert_array_equal(a, b)
    if name == "surface":  # the grid answers every row of a surface (a wrong bound would not show)
        assert fast.fallback_rows == 0 and fast.level_rows < len(spts) // 1000
    if name == "mixed":  # the finer / coarser grid levels and the kd-tree fallback were exercised
        assert fast.level_rows > 0 and fast.fallback_rows > 0


@pytest.mark.parametrize("name", ["surface", "mixed", "grid", "duplicates", "stacked"])
def test_cached_rows_are_the_queried_rows(name):
    # a cached row table serves narrower rows as prefixes: the same as a query of that width
    pts = _clouds()[name]
    order = morton_sort(pts)
    spts = np.ascontiguousarray(pts[order.perm])
    cached = NeighborSearch(spts, order)
    cached.cache_rows(64)
    sample = np.flatnonzero(np.arange(len(spts)) % 3 == 1)  # a sample, like the noise estimate's
    chunk = np.arange(7, 407)  # consecutive points, as the growth asks: served as views at full width
    swapped = chunk.copy()
    swapped[[1, 2]] = swapped[[2, 1]]  # the same span, out of order: a copy in that order
    for q in (sample, chunk, swapped, chunk[:1]):
        for width in (8, 16, 29, 64):
            ref = NeighborSearch(spts, order).rows(q, width)
            got = list(cached.rows(q, width))
            if name == "stacked":  # which copies of a point fill a row is not specified: they are identical
                got[0], ref = spts[got[0]], (spts[ref[0]],) + ref[1:]
            for a, b in zip(got, ref):
                assert a.flags.c_contiguous and a.dtype == b.dtype
                np.testing.assert_array_equal(a, b)
    q = sample
    wider = cached.rows(q[:5], 65)  # wider than the cache: a query
    np.testing.assert_array_equal(wider[0], NeighborSearch(spts).rows(q[:5], 65)[0])


@pytest.mark.parametrize("level", [18, 19, 20, 21])
def test_grid_rows_exact_at_fine_levels_where_codes_pass_2_to_53(level):
    # cell codes at level >= 18 exceed 2**53: looking them up must stay in integers
    from fastfeat.kernels.knn_grid import grid_rows

    pts = _clouds()["mixed"]
    order = morton_sort(pts)
    spts = np.ascontiguousarray(pts[order.perm])
    s = np.uint64(3 * (21 - level))
    coarse = order.codes >> s
    starts = np.flatnonzero(np.r_[True, coarse[1:] != coarse[:-1]])
    q = np.arange(len(spts), dtype=np.int64)
    w = 8
    idx, d2 = np.empty((q.size, w), np.int32), np.empty((q.size, w))
    cnt, ok = np.empty(q.size, np.int64), np.empty(q.size, np.bool_)
    grid_rows(spts, coarse[starts], np.r_[starts, len(spts)].astype(np.int64), level, order.lo, order.step,
              q, w, idx, d2, cnt, ok)
    ref_idx, ref_d2, _ = NeighborSearch(spts).rows(q, w)
    assert ok.sum() > 0
    np.testing.assert_array_equal(idx[ok], ref_idx[ok])
    np.testing.assert_array_equal(d2[ok], ref_d2[ok])


def test_count_cells_equals_numpy():
    from fastfeat.kernels.knn_grid import count_cells

    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 63, 64, 65, 5000):
        codes = np.sort(rng.integers(0, 2 ** 63, size=n, dtype=np.uint64) >> np.uint64(rng.integers(0, 60)))
        for sh in (0, 3, 30, 60):
            s = np.uint64(sh)
            ref = (1 + np.count_nonzero((codes[1:] >> s) != (codes[:-1] >> s))) if n else 0
            assert count_cells(codes, s) == ref


def _fill(pts, width, stretch):
    from fastfeat.knn import _CELL_FILL

    target = max(4.0, _CELL_FILL * width)
    order = morton_sort(pts, target if stretch else None)
    spts = np.ascontiguousarray(pts[order.perm])
    search = NeighborSearch(spts, order)
    _, cells, _ = search._cell_index(width)
    return len(pts) / len(cells), target, search, spts


def test_grid_step_stretch_sizes_cells_for_any_extent_and_keeps_rows_exact():
    """The same surface density over different extents: without the stretch the cells of the
    finest sufficient level hold 1x..4x the target (powers of two), with it about 1.2x."""
    rng = np.random.default_rng(7)
    base = rng.random((80_000, 2))
    fills = {}
    for scale in (1.0, 1.25, 1.5, 1.75):
        pts = np.c_[base * [scale, 1.0], 0.01 * np.sin(7 * base[:, 0])]  # a gently curved sheet
        plain, target, _, _ = _fill(pts, 64, False)
        stretched, _, search, spts = _fill(pts, 64, True)
        fills[scale] = (plain, stretched)
        assert target <= stretched <= 1.8 * target, (scale, plain, stretched)
        q = np.arange(0, len(spts), 17)
        for a, b in zip(search.rows(q, 64), NeighborSearch(spts).rows(q, 64)):
            np.testing.assert_array_equal(a, b)
    assert max(p for p, _ in fills.values()) > 2.0 * target, fills  # the test can fail


@given(st.lists(st.floats(0, 10, allow_nan=False), min_size=1, max_size=300), st.data())
def test_kth_smallest_equals_numpy_partition(values, data):
    # the grid's first bound for a row (a wrong one would only send rows to the kd-tree)
    from fastfeat.kernels.knn_grid import _kth_smallest
    a = np.array(values + [values[0]] * (len(values) // 3))  # with ties
    k = data.draw(st.integers(0, len(a) - 1))
    assert _kth_smallest(a.copy(), len(a), k) == np.partition(a, k)[k]
