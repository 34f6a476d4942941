"""fastfeat.thin / scan_line_gap and the ScanLineWarning: clouds whose scan lines lie far apart."""
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pykdtree.kdtree import KDTree

import fastfeat
import naive
from fastfeat import datasets as ds
from fastfeat.kernels.sampling import thin_in_cells
from fastfeat.metrics import mask_scores


def _flat_lines(ratio, n=4_000, seed=3):
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    return ds.sample_mesh(v, np.array([[0, 1, 2], [0, 2, 3]]), n, sampling="scanlines", line_ratio=ratio, seed=seed)


def test_thinning_kernel_matches_the_greedy_reference():
    rng = np.random.default_rng(0)
    pts = np.vstack([rng.random((600, 3)), rng.random((200, 3)) * [1, 1, 0]])  # a volume and a plane
    pts[5] = pts[4]  # an exact duplicate
    for radius in (0.03, 0.1, 0.25):
        order = rng.permutation(len(pts))
        cells = np.floor((pts - pts.min(axis=0)) / radius).astype(np.int64)
        np.testing.assert_array_equal(thin_in_cells(pts, order, cells, radius ** 2),
                                      naive.greedy_thin(pts, order, radius))


@pytest.mark.parametrize("radius", [0.02, 0.05])
def test_thin_keeps_points_apart_and_covers_the_rest(radius):
    s = _flat_lines(3.0)
    keep = fastfeat.thin(s.points, radius)
    assert np.all(np.diff(keep) > 0)
    kept = s.points[keep]
    d = KDTree(kept).query(kept, k=2)[0][:, 1]
    assert d.min() >= radius
    # every point left out lies within the radius of a kept one (the greedy pass is maximal)
    assert KDTree(kept).query(s.points, k=1)[0].max() < radius
    # the order of a hash of the coordinates: the same subsample in any point order, float32 alike
    perm = np.random.default_rng(1).permutation(len(s.points))
    np.testing.assert_array_equal(np.sort(perm[fastfeat.thin(s.points[perm], radius)]), keep)
    np.testing.assert_array_equal(fastfeat.thin(s.points.astype(np.float32), radius),
                                  fastfeat.thin(s.points.astype(np.float32).astype(np.float64), radius))


@pytest.mark.parametrize("ratio", [3.0, 5.0])
def test_scan_line_gap_reads_the_gap_between_lines(ratio):
    # on a flat square the lines are ratio / |u_t| along-line spacings apart (the test of
    # datasets' scan lines measures them): the gap is that, plus a little along the line
    s = _flat_lines(ratio)
    across = np.sort(s.points @ np.cross([0.0, 0.0, 1.0], _line_direction(s.points)))
    steps = np.diff(across)
    line_gap = np.median(steps[steps > 0.5 * ratio * s.spacing])
    assert line_gap <= fastfeat.scan_line_gap(s.points) <= 1.15 * line_gap
    even = ds.sample_mesh(*ds.cube_mesh(), 5_000, seed=1)
    assert fastfeat.scan_line_gap(even.points) == pytest.approx(1.2 * even.spacing, rel=0.15)


def _line_direction(points):
    i = KDTree(points).query(points, k=2)[1][:, 1]
    off = points[i] - points
    theta = 0.5 * np.angle(np.exp(2j * np.arctan2(off[:, 1], off[:, 0])).mean())
    return np.array([np.cos(theta), np.sin(theta), 0.0])


def test_scan_lines_far_apart_warn_and_thinning_finds_the_features():
    v, f = ds.cube_mesh()
    far = ds.sample_mesh(v, f, 20_000, sampling="scanlines", line_ratio=6.0, seed=1)
    with pytest.warns(fastfeat.ScanLineWarning, match="fastfeat.thin"):
        res = fastfeat.detect(far.points)
    # the 8 nearest neighbours lie along the lines: h is the k_max radius, nothing near an edge is flagged
    assert mask_scores(res.is_feature, far.edge_distance <= 2.0 * far.spacing)["f1"] < 0.2
    keep = fastfeat.thin(far.points)
    with warnings.catch_warnings():
        warnings.simplefilter("error", fastfeat.ScanLineWarning)
        thinned = fastfeat.detect(far.points[keep])
    spacing = ds.mean_spacing(far.points[keep])
    assert mask_scores(thinned.is_feature, far.edge_distance[keep] <= 2.0 * spacing)["f1"] > 0.9
    with warnings.catch_warnings():  # lines 1.5 spacings apart: planes fit, no warning
        warnings.simplefilter("error", fastfeat.ScanLineWarning)
        fastfeat.detect(ds.sample_mesh(v, f, 20_000, sampling="scanlines", line_ratio=1.5, seed=1).points)


@pytest.mark.parametrize("points, radius, message", [
    (np.zeros((10, 2)), 1.0, "shape"),
    (np.zeros((2, 3)), 1.0, "at least 3"),
    (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0]]), 1.0, "point 2"),
    (np.random.default_rng(0).random((50, 3)), 0.0, "radius"),
    (np.random.default_rng(0).random((50, 3)), np.nan, "radius"),
    (np.random.default_rng(0).random((50, 3)), 1e-9, "too small"),
])
def test_thin_names_the_bad_argument(points, radius, message):
    with pytest.raises(ValueError, match=message):
        fastfeat.thin(points, radius)


@settings(max_examples=60, deadline=None)
@given(st.integers(3, 120), st.integers(0, 2 ** 32 - 1), st.sampled_from([0.25, 0.5, 1.0, 1.5, 0.3]),
       st.booleans())
def test_thinning_kernel_edge_cases_match_the_reference(n, seed, radius, lattice):
    # points on a lattice of the radius' fractions sit on cell borders and exactly a radius apart
    rng = np.random.default_rng(seed)
    pts = rng.integers(0, 8, (n, 3)) * 0.25 if lattice else rng.random((n, 3)) * 3
    pts = np.vstack([pts, pts[: n // 4]])  # exact duplicates
    order = rng.permutation(len(pts))
    cells = np.floor((pts - pts.min(axis=0)) / radius).astype(np.int64)
    np.testing.assert_array_equal(thin_in_cells(pts, order, cells, radius ** 2),
                                  naive.greedy_thin(pts, order, radius))
