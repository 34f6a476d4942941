"""Public API: parameters, validation messages, precomputed neighbour tables, result fields."""
import numpy as np
import pytest

import fastfeat
from conftest import small_clouds

PTS = small_clouds()["cube"]


def test_result_fields_and_shapes():
    res = fastfeat.detect(PTS, k_max=32)
    n = len(PTS)
    assert res.distance.shape == res.filtered.shape == res.k_stop.shape == res.is_feature.shape == (n,)
    assert res.normal.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(res.normal, axis=1), 1.0)
    assert res.is_feature.dtype == bool
    assert res.params.k_max == 32
    assert set(res.fields()) == {"feature_distance", "feature_distance_filtered", "is_feature", "feature_type", "k_stop",
                                 "nx", "ny", "nz"}
    assert np.array_equal(res.is_feature, res.feature_type == fastfeat.FEATURE_TYPES["edge"])
    assert set(res.timings) >= {"neighbors", "grow", "filter"}
    assert np.all((res.k_stop >= res.params.k_min) & (res.k_stop <= 32))
    assert np.all(res.distance[res.k_stop > res.params.k_min] > 0)


def test_params_object_and_kwargs_agree():
    p = fastfeat.Parameters(k_max=24, feature_threshold=0.2, threshold_unit="relative")
    a = fastfeat.detect(PTS, params=p)
    b = fastfeat.detect(PTS, k_max=24, feature_threshold=0.2, threshold_unit="relative")
    np.testing.assert_array_equal(a.is_feature, b.is_feature)
    assert a.threshold == pytest.approx(0.2 * a.max_distance)


def test_threshold_units():
    r = fastfeat.detect(PTS, k_max=24, feature_threshold=0.01, threshold_unit="absolute")
    np.testing.assert_array_equal(r.is_feature, r.filtered <= 0.01)
    r = fastfeat.detect(PTS, k_max=24, feature_threshold=2.0, threshold_unit="spacing")
    assert r.threshold == pytest.approx(2.0 * r.spacing)


@pytest.mark.parametrize("kwargs, exc, words", [
    (dict(k_min=2), ValueError, "k_min"),
    (dict(k_min=10, k_max=9), ValueError, "k_max"),
    (dict(k_max=8.5), TypeError, "k_max"),
    (dict(ratio_threshold=0), ValueError, "ratio_threshold"),
    (dict(ratio_threshold=float("nan")), ValueError, "ratio_threshold"),
    (dict(ratio="b/c"), ValueError, "ratio"),
    (dict(center="median"), ValueError, "center"),
    (dict(filter_alpha=1.5), ValueError, "filter_alpha"),
    (dict(filter_sigma_range=0), ValueError, "filter_sigma_range"),
    (dict(threshold_unit="percent"), ValueError, "threshold_unit"),
    (dict(threshold_unit="relative"), ValueError, "feature_threshold must be given"),
    (dict(distance_estimate="normal"), ValueError, "distance_estimate"),
    (dict(replace_zeros="yes"), TypeError, "replace_zeros"),
    (dict(kmax=3), TypeError, "unknown parameter"),
    (dict(threads=0), ValueError, "threads"),
    (dict(feature_band=0), ValueError, "feature_band must be > 0"),
    (dict(feature_band=float("inf")), ValueError, "feature_band must be finite"),
    (dict(feature_band=1.0, feature_threshold=1.2), ValueError, "feature_band=1.0 chooses the default Th"),
])
def test_bad_parameters_are_named(kwargs, exc, words):
    with pytest.raises(exc, match=words):
        fastfeat.detect(PTS, **kwargs)


@pytest.mark.parametrize("points, exc, words", [
    (np.zeros((10, 2)), ValueError, "shape"),
    (np.zeros(30), ValueError, "shape"),
    (np.zeros((100, 3), dtype=complex), TypeError, "complex"),
    (np.array([["a", "b", "c"]] * 100), TypeError, "dtype"),
    (np.zeros((0, 3)), ValueError, "at least"),
    (np.random.default_rng(0).random((40, 3)), ValueError, "at least 65"),
])
def test_bad_points_are_named(points, exc, words):
    with pytest.raises(exc, match=words):
        fastfeat.detect(points)


def test_nonfinite_points_named_with_first_index():
    p = PTS.copy()
    p[[5, 9]] = np.nan
    with pytest.raises(ValueError, match=r"2 point\(s\).*first at index 5"):
        fastfeat.detect(p)


def test_precomputed_dense_and_csr_tables_match_internal_knn():
    ref = fastfeat.detect(PTS, k_max=32)
    idx, _ = fastfeat.neighbors(PTS, 32)
    # any order within a row, self included: both are normalised
    shuffled = np.random.default_rng(0).permuted(np.hstack([np.arange(len(PTS))[:, None], idx]), axis=1)
    dense = fastfeat.detect(PTS, k_max=32, neighbors=shuffled)
    np.testing.assert_array_equal(dense.k_stop, ref.k_stop)
    np.testing.assert_array_equal(dense.filtered, ref.filtered)
    nn = shuffled.reshape(-1).astype(np.uint32)
    ptr = np.arange(0, nn.size + 1, 33)
    csr = fastfeat.detect(PTS, k_max=32, neighbors=nn, nn_ptr=ptr)
    np.testing.assert_array_equal(csr.k_stop, ref.k_stop)
    df = fastfeat.distance_field(PTS, k_max=32, neighbors=idx)
    np.testing.assert_array_equal(df.k_stop, ref.k_stop)


def test_bad_neighbor_tables():
    idx, _ = fastfeat.neighbors(PTS, 16)
    with pytest.raises(ValueError, match="outside"):
        bad = idx.copy()
        bad[3, 2] = -1
        fastfeat.detect(PTS, k_max=16, neighbors=bad)
    with pytest.raises(ValueError, match="outside"):
        bad = idx.copy()
        bad[0, 0] = len(PTS)
        fastfeat.detect(PTS, k_max=16, neighbors=bad)
    with pytest.raises(ValueError, match="shape"):
        fastfeat.detect(PTS, k_max=16, neighbors=idx[:-1])
    with pytest.raises(TypeError, match="integer"):
        fastfeat.detect(PTS, k_max=16, neighbors=idx.astype(float))
    with pytest.raises(ValueError, match="fewer than k_min"):
        fastfeat.detect(PTS, k_max=16, neighbors=idx[:, :4])
    with pytest.raises(ValueError, match="nn_ptr"):
        fastfeat.detect(PTS, k_max=16, neighbors=idx.reshape(-1), nn_ptr=np.arange(5))


def test_extract_features_and_resolve_threshold():
    v = np.array([-1.0, 0.0, 0.5, 2.0])
    np.testing.assert_array_equal(fastfeat.extract_features(v, 0.5), [True, True, True, False])
    p = fastfeat.Parameters(feature_threshold=0.25, threshold_unit="relative")
    assert fastfeat.resolve_threshold(p, spacing=1.0, max_distance=8.0) == 2.0


def test_neighbors_validation():
    with pytest.raises(ValueError, match="k must be"):
        fastfeat.neighbors(PTS, len(PTS))
    with pytest.raises(TypeError, match="k must be"):
        fastfeat.neighbors(PTS, 2.0)


def test_threads_limit_pykdtree_openmp_and_restore_it():
    from threadpoolctl import threadpool_info

    from fastfeat.threads import _openmp_controller, openmp_limit, using_threads

    ours = {lib["filepath"] for lib in _openmp_controller().info()}  # pykdtree's runtime

    def openmp_threads():
        return {lib["filepath"]: lib["num_threads"] for lib in threadpool_info() if lib["filepath"] in ours}

    before = openmp_threads()
    assert before, "pykdtree's OpenMP runtime should be loaded"
    with using_threads(1):
        assert set(openmp_threads().values()) == {1}
        with openmp_limit(2):
            assert set(openmp_threads().values()) == {2}
        assert set(openmp_threads().values()) == {1}
    assert openmp_threads() == before
