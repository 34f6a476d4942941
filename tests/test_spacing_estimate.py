"""fastfeat info's mean spacing of a cloud read a chunk at a time, against the exact mean."""
import numpy as np
import pytest

from fastfeat import datasets
from fastfeat.spacing_estimate import mean_spacing_streamed


def _chunks(points, size):
    return lambda: (points[s:s + size] for s in range(0, len(points), size))


@pytest.mark.parametrize("sampling", ["poisson", "uniform"])
def test_cells_read_even_and_iid_samples_alike(sampling):
    # a random fifth x sqrt(5) read a Poisson-disk sample 0.7x (thinning makes any sample i.i.d.);
    # every point of random cells keeps its sampling
    v, f = datasets.box_cylinder_mesh()
    pts = datasets.sample_mesh(v, f, 60_000, seed=4, sampling=sampling).points
    pts = pts[np.random.default_rng(0).permutation(len(pts))]
    exact = datasets.mean_spacing(pts)
    est = mean_spacing_streamed(_chunks(pts, 7_000), len(pts), sample_points=12_000)
    assert abs(est / exact - 1) < 0.03, (est, exact)
    # up to sample_points, every point: exact
    assert mean_spacing_streamed(_chunks(pts, 7_000), len(pts), sample_points=60_000) == pytest.approx(exact,
                                                                                                       rel=1e-12)
    # reproducible, and the same whatever the chunking or the order
    assert est == mean_spacing_streamed(_chunks(pts, 5_000), len(pts), sample_points=12_000)
    assert est == mean_spacing_streamed(_chunks(pts[::-1], 7_000), len(pts), sample_points=12_000)


def test_duplicates_and_tiny_clouds():
    pts = np.repeat(np.arange(30.0)[:, None] * [1.0, 0.0, 0.0], 2, axis=0)  # every point twice
    assert mean_spacing_streamed(_chunks(pts, 7), len(pts)) == pytest.approx(1.0)
    assert mean_spacing_streamed(_chunks(np.zeros((5, 3)), 2), 5) is None
    assert mean_spacing_streamed(_chunks(np.zeros((0, 3)), 2), 0) is None
