"""Results independent of scale, offset, point order, thread count and input dtype/layout."""
import numpy as np
import pytest

import fastfeat


@pytest.fixture(scope="module")
def cloud(cube_sample):
    # coordinates on a dyadic grid, so the UTM offset below is exact in float64
    return np.round(cube_sample.points[:8000] * 2 ** 20) / 2 ** 20


@pytest.fixture(scope="module")
def base(cloud):
    return fastfeat.detect(cloud, threads=2)


def _same(a, b, scale=1.0):
    np.testing.assert_array_equal(a.k_stop, b.k_stop)
    np.testing.assert_array_equal(a.is_feature, b.is_feature)
    np.testing.assert_allclose(a.distance, b.distance * scale, rtol=1e-12)
    np.testing.assert_allclose(a.filtered, b.filtered * scale, rtol=1e-9, atol=1e-12 * abs(scale))


def test_scale_invariant(cloud, base):
    _same(fastfeat.detect(cloud * 1000.0), base, 1000.0)
    _same(fastfeat.detect(cloud * 1e-3), base, 1e-3)


def test_utm_translation(cloud, base):
    res = fastfeat.detect(cloud + np.array([500000.0, 4000000.0, 100.0]))
    np.testing.assert_array_equal(res.k_stop, base.k_stop)
    np.testing.assert_array_equal(res.is_feature, base.is_feature)
    np.testing.assert_allclose(res.distance, base.distance, rtol=1e-9)


def test_permutation(cloud, base):
    perm = np.random.default_rng(1).permutation(len(cloud))
    res = fastfeat.detect(cloud[perm])
    for name in ("k_stop", "is_feature", "distance", "filtered", "normal"):
        np.testing.assert_array_equal(getattr(res, name), getattr(base, name)[perm], err_msg=name)


def test_threads_bit_identical(cloud, base):
    one = fastfeat.detect(cloud, threads=1)
    for name in ("k_stop", "is_feature", "distance", "filtered", "normal", "eigenvalues"):
        np.testing.assert_array_equal(getattr(one, name), getattr(base, name), err_msg=name)
    assert one.spacing == base.spacing


def test_float32_and_layouts(cloud):
    p32 = cloud.astype(np.float32)
    ref = fastfeat.detect(p32.astype(np.float64))
    for arr in (p32, np.asfortranarray(p32), np.asfortranarray(p32.astype(np.float64)),
                np.hstack([p32.astype(np.float64), np.zeros((len(p32), 1))])[:, :3]):
        res = fastfeat.detect(arr)
        np.testing.assert_array_equal(res.k_stop, ref.k_stop)
        np.testing.assert_array_equal(res.filtered, ref.filtered)


def test_input_not_modified(cloud):
    c = cloud.copy()
    fastfeat.detect(c)
    np.testing.assert_array_equal(c, cloud)


def test_row_cache_changes_nothing(monkeypatch):
    # a small cloud's rows are queried once and served as prefixes (fastfeat.knn.cache_rows):
    # the noise sample, the denoising (here each point's own noise: half the cube is rougher)
    # and the growth see the rows the chunked queries give
    from fastfeat import datasets, knn

    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 8000, seed=3, noise=0.2)
    rough = s.points[:, 0] > 0.5
    pts = s.points + s.normals * (rough * np.random.default_rng(3).normal(0, 0.4 * s.spacing, len(s.points)))[:, None]
    cached = fastfeat.detect(pts)
    assert cached.denoise_neighbors > 0 and cached.local_noise
    monkeypatch.setattr(knn, "ROW_CACHE_BYTES", 0)
    queried = fastfeat.detect(pts)
    for name in ("distance", "filtered", "is_feature", "feature_type", "k_stop", "normal"):
        np.testing.assert_array_equal(getattr(cached, name), getattr(queried, name))
