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


@pytest.fixture(scope="module")
def small(cloud):
    # every point of a cloud this small is in the noise sample (fastfeat.noise.NOISE_SAMPLES_MIN); above,
    # the sample is picked by a hash of the coordinates' bits, which scaling and offsets change. The
    # points nearest a corner: a dense patch with three edges, which reads no noise (a sparse subset of
    # the whole cube would be denoised, and float32 displacements scale only to ~1e-7)
    from fastfeat.noise import NOISE_SAMPLES_MIN

    near = np.argsort(np.linalg.norm(cloud - cloud.min(axis=0), axis=1), kind="stable")[:NOISE_SAMPLES_MIN]
    pts = cloud[near]
    res = fastfeat.detect(pts, threads=2)
    assert res.denoise_neighbors == 0 and res.n_features > 0
    return pts, res


def test_scale_invariant(small):
    pts, base = small
    _same(fastfeat.detect(pts * 1000.0), base, 1000.0)
    _same(fastfeat.detect(pts * 1e-3), base, 1e-3)


def test_utm_translation(small):
    pts, base = small
    res = fastfeat.detect(pts + np.array([500000.0, 4000000.0, 100.0]))
    np.testing.assert_array_equal(res.k_stop, base.k_stop)
    np.testing.assert_array_equal(res.is_feature, base.is_feature)
    np.testing.assert_allclose(res.distance, base.distance, rtol=1e-9)


@pytest.mark.parametrize("scale, shift", [(1000.0, 0.0), (1e-3, 0.0), (1.0, 1.0)])
def test_scale_and_offset_change_only_the_noise_sample(cloud, base, scale, shift):
    # a larger cloud reads a sample of its points, the same in any order or tiling, not under a
    # change of units or origin: the readings agree statistically, not to the bit
    res = fastfeat.detect(cloud * scale + shift * np.array([500000.0, 4000000.0, 100.0]))
    assert np.mean(res.is_feature != base.is_feature) < 0.005
    assert res.spacing == pytest.approx(base.spacing * scale, rel=0.01)
    assert res.threshold == pytest.approx(base.threshold * scale, rel=0.02)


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
