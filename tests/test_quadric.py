"""kernels.quadric.quadric_variance: the noise reading with the curvature taken out, against
tests/naive.py and on surfaces whose answer is known."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import fastfeat
import naive
from conftest import full_call, small_clouds
from fastfeat.kernels.quadric import quadric_variance

CLOUDS = small_clouds()


def _rows(pts, k):
    idx, _ = fastfeat.neighbors(pts, k - 1)
    return np.arange(len(pts)), idx.astype(np.int32), np.full(len(pts), k - 1)  # the pipeline's dtype: one compile


def _reading(pts, k):
    pts = np.ascontiguousarray(pts, np.float64)
    out = np.empty(len(pts))
    full_call(quadric_variance, pts, *_rows(pts, k), k, out)
    return out


@pytest.mark.parametrize("k", [9, 10, 12, 24])
@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_quadric_variance_matches_naive(name, k):
    pts = CLOUDS[name]
    out = _reading(pts, k)
    ref = naive.quadric_variance(pts, k)
    scale = np.var(pts, axis=0).sum()
    assert np.allclose(out, ref, rtol=1e-6, atol=1e-12 * scale)


def _jittered_grid(n=40, seed=0):
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float)), -1).reshape(-1, 2)
    return g + rng.uniform(-0.3, 0.3, g.shape), rng


def test_noise_on_a_plane_reads_as_the_planes_reading():
    # Gaussian noise of sigma 0.2 along the normal of a plane: the mean reading at 12 and 24 points
    # is sigma^2 (k - 3) / k, as a plane fit's a / k reads it; the median a little below the
    # plane's (a chi-square of k - 6 degrees of freedom, not k - 3: 0.96 of it at 12)
    g, rng = _jittered_grid()
    pts = np.c_[g, rng.normal(0.0, 0.2, len(g))]
    for k in (12, 24):
        quad = _reading(pts, k)
        assert abs(quad.mean() / (0.04 * (k - 3) / k) - 1.0) < 0.05, (k, quad.mean())
        plane = np.median(naive.plane_variance(pts, k - 1) * (k - 3) / k)
        assert 0.92 < np.median(quad) / plane < 1.02, (k, np.median(quad), plane)


def test_curvature_is_not_read_as_noise():
    # a clean sphere of radius 6 spacings: the plane's reading is the sag of the patch, the
    # quadric's about 0; with noise the quadric's reading is the noise's
    g, rng = _jittered_grid(60)
    xy = g - 30.0
    keep = (xy ** 2).sum(axis=1) < 20.0 ** 2
    xy = xy[keep]
    z = np.sqrt(np.maximum(40.0 ** 2 - (xy ** 2).sum(axis=1), 0.0))  # radius 40 spacings
    pts = np.c_[xy, z]
    idx = np.flatnonzero((xy ** 2).sum(axis=1) < 12.0 ** 2)
    plane = naive.plane_variance(pts, 23)[idx] * 21 / 24  # the same k = 24 points, a / k
    quad = _reading(pts, 24)[idx]
    assert np.median(quad) < 1e-3 * np.median(plane)
    noisy = pts + rng.normal(0.0, 0.1, pts.shape)
    assert abs(np.median(_reading(noisy, 24)[idx]) / (0.01 * 21 / 24) - 1.0) < 0.15


def test_undetermined_fits_read_as_the_plane():
    # points along a line (a scan line), and rows of fewer than 10 points: the plane's a / k
    t = np.linspace(0.0, 10.0, 50)
    line = np.c_[t, 0.01 * np.sin(t), np.zeros_like(t)]
    np.testing.assert_allclose(_reading(line, 12), naive.quadric_variance(line, 12), rtol=1e-6, atol=1e-15)
    g, rng = _jittered_grid(10)
    pts = np.c_[g, rng.normal(0.0, 0.1, len(g))]
    out = _reading(pts, 9)
    a = np.array([np.linalg.eigvalsh(np.cov(np.vstack([pts[i], pts[j]]).T, bias=True))[0] * 9 / 9
                  for i, j in enumerate(fastfeat.neighbors(pts, 8)[0])])
    np.testing.assert_allclose(out, a, rtol=1e-6, atol=1e-15)
    assert np.all(_reading(np.zeros((20, 3)), 12) == 0.0)  # coincident points: no spread at all


@settings(max_examples=30, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi), st.floats(-1e5, 1e5), st.integers(0, 10_000))
def test_quadric_variance_is_invariant_to_rotation_and_translation(ax, az, shift, seed):
    g, rng = _jittered_grid(12, seed)
    pts = np.c_[g, 0.02 * (g[:, 0] - 6.0) ** 2 + rng.normal(0.0, 0.1, len(g))]
    ca, sa, cz, sz = np.cos(ax), np.sin(ax), np.cos(az), np.sin(az)
    rot = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]]) @ np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    moved = pts @ rot.T + shift
    k = 12
    rows = _rows(pts, k)  # the same neighbours for both (ties could order them apart)
    a, b = np.empty(len(pts)), np.empty(len(pts))
    full_call(quadric_variance, pts, *rows, k, a)
    full_call(quadric_variance, np.ascontiguousarray(moved), *rows, k, b)
    assert np.allclose(a, b, rtol=1e-6, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 0.5), st.floats(-1e5, 1e5))
def test_quadric_variance_of_displaced_points_reads_the_moved_cloud(seed, scale, shift):
    # disp: the fits are to pts + disp, with the same rows (a denoised cloud read on the raw rows)
    g, rng = _jittered_grid(12, seed)
    pts = np.c_[g, 0.02 * (g[:, 0] - 6.0) ** 2 + rng.normal(0.0, 0.1, len(g))] + shift
    disp = (scale * rng.normal(0.0, 1.0, pts.shape)).astype(np.float32)
    k = 12
    rows = _rows(pts, k)
    got, want = np.empty(len(pts)), np.empty(len(pts))
    full_call(quadric_variance, pts, *rows, k, got, disp)
    # the moved cloud relative to its first point: the reference loses no digits to the shift
    moved = np.ascontiguousarray((pts - pts[0]) + disp.astype(np.float64))
    full_call(quadric_variance, moved, *rows, k, want)
    assert np.allclose(got, want, rtol=1e-6, atol=1e-10)
