"""The Morton-grid kNN gives exactly the kd-tree's rows (same order, same ties), on any density."""
import numpy as np
import pytest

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
    return {"surface": surface, "mixed": mixed, "grid": grid, "duplicates": dup}


@pytest.mark.parametrize("name", ["surface", "mixed", "grid", "duplicates"])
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
    for a, b in zip((np.concatenate(x) for x in zip(*got)), ref):
        np.testing.assert_array_equal(a, b)
    if name == "mixed":
        assert fast.fallback_rows > 0  # the kd-tree fallback was exercised
