"""Degenerate and hostile input: defined behaviour, finite outputs or a clear error, never a crash."""
import threading
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import fastfeat


def _f1(a, b):
    return 2 * np.count_nonzero(a & b) / max(np.count_nonzero(a) + np.count_nonzero(b), 1)


def test_five_percent_duplicates_do_not_change_the_mask(fandisk_sample):
    p = fandisk_sample.points
    pick = np.random.default_rng(0).choice(len(p), len(p) // 20, replace=False)
    ref = fastfeat.detect(p)
    dup = fastfeat.detect(np.vstack([p, p[pick]]))
    assert _f1(dup.is_feature[:len(p)], ref.is_feature) >= 0.95
    assert dup.spacing == pytest.approx(ref.spacing, rel=1e-3)


def test_planar_and_collinear_clouds_are_finite_and_featureless():
    rng = np.random.default_rng(0)
    plane = np.column_stack([rng.random((3000, 2)), np.full(3000, 7.0)])
    r = fastfeat.detect(plane)
    assert not r.is_feature.any()  # an exactly planar cloud has no features, border included
    line = np.column_stack([rng.random(400), np.zeros(400), np.zeros(400)])
    with pytest.warns(fastfeat.ScanLineWarning, match="100% of the sampled points' 8 nearest"):
        r = fastfeat.detect(line)
    for a in (r.distance, r.filtered, r.normal, r.eigenvalues):
        assert np.isfinite(a).all()


def test_identical_points_are_a_clear_error():
    with pytest.raises(ValueError, match="coincide"):
        fastfeat.detect(np.ones((100, 3)))


def test_clusters_of_duplicates_are_finite():
    rng = np.random.default_rng(1)
    base = rng.random((60, 3))
    pts = np.repeat(base, 10, axis=0)  # every position 10 times
    r = fastfeat.detect(pts, k_max=32)
    assert np.isfinite(r.filtered).all() and np.isfinite(r.normal).all()


@pytest.mark.parametrize("scale, offset", [(1e-6, 0.0), (1e7, 0.0), (1.0, 1e7), (1e-3, 1e6)])
def test_extreme_magnitudes_same_mask(cube_sample, scale, offset):
    p = cube_sample.points[:6000]
    ref = fastfeat.detect(p)
    r = fastfeat.detect(p * scale + offset)
    assert _f1(r.is_feature, ref.is_feature) >= 0.99
    assert np.mean(r.k_stop == ref.k_stop) >= 0.99


def test_concurrent_calls_from_python_threads(cube_sample):
    p = cube_sample.points[:5000]
    ref = fastfeat.detect(p)
    out, errors = [None] * 4, []

    def work(i):
        try:
            out[i] = fastfeat.detect(p, threads=1 + i % 2)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)
    ts = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    [t.start() for t in ts]
    [t.join() for t in ts]
    assert not errors
    for r in out:
        np.testing.assert_array_equal(r.filtered, ref.filtered)


values = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                   st.sampled_from([0.0, 1.0, 1e-300, 1e300, -1e12]))


@pytest.mark.filterwarnings("ignore::fastfeat.thinning.ScanLineWarning")  # random lines of points
@settings(suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 90), st.just(3)), elements=values),
       st.integers(3, 12), st.booleans())
def test_random_arrays_give_result_or_clear_error(pts, k_max, dup):
    if dup and len(pts):
        pts = np.vstack([pts, pts[: len(pts) // 2]])
    try:
        r = fastfeat.detect(pts, k_min=3, k_max=k_max, filter_neighbors=4)
    except (ValueError, TypeError):
        return
    for a in (r.distance, r.filtered, r.normal, r.eigenvalues):
        assert np.isfinite(a).all()
    assert r.is_feature.dtype == bool


@pytest.mark.filterwarnings("ignore::fastfeat.thinning.ScanLineWarning")  # cube corners: edges of 3 neighbours
def test_subnormal_squared_distances_do_not_crash_the_grid_rows():
    # squared distances ~1e-320: the grid kNN's bucket sort scaled them by n / d2 = inf, and
    # 0 x inf made a NaN bucket index out of bounds (a segfault one random array found)
    base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1.0]])
    pts = np.vstack([base, base, base * 2, base * 3, base * 0.5]) * 1e-160
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", fastfeat.NearDuplicateWarning)
        r = fastfeat.detect(np.vstack([pts, pts]), k_min=3, k_max=5, filter_neighbors=4)
    for a in (r.distance, r.filtered, r.normal, r.eigenvalues):
        assert np.isfinite(a).all()


def test_grid_cell_of_nonfinite_or_huge_coordinates_is_clamped():
    # int() of a NaN or an out-of-range float is undefined in compiled code: clamp as floats first
    from fastfeat.kernels.order import fine_cell
    top = (1 << 21) - 1
    assert fine_cell(np.nan, 0.0, 1.0) == 0
    assert fine_cell(-1e300, 0.0, 1e300) == 0
    assert fine_cell(1.0, 0.0, np.inf) == top
    assert fine_cell(1e300, 0.0, 1e300) == top
    assert fine_cell(0.0, 0.0, np.inf) == 0  # 0 x inf is NaN
    assert fine_cell(2.5, 0.0, 1.0) == 2


@pytest.mark.filterwarnings("ignore::fastfeat.thinning.ScanLineWarning")  # 4 points: a line
def test_tiny_scales_filter_to_finite_values():
    # a spacing of ~1e-160: 1/sigma^2 of the filter would overflow, and 0 * inf give NaN weights
    pts = np.zeros((4, 3))
    pts[0, 0] = 8.85922836e-160
    r = fastfeat.detect(pts, k_min=3, k_max=3, filter_neighbors=4)
    assert np.isfinite(r.filtered).all() and np.isfinite(r.distance).all()


@pytest.mark.filterwarnings("ignore::fastfeat.thinning.ScanLineWarning")  # the points lie along a line
def test_span_that_would_overflow_is_refused():
    pts = np.zeros((20, 3))
    pts[:, 2] = np.arange(20)
    pts[0, 0] = 7.7e153  # squared differences overflow float64
    with pytest.raises(ValueError, match=r"points span 7.7e\+153.*rescale"):
        fastfeat.detect(pts, k_max=8)
    pts[0, 0] = 1e140
    assert np.isfinite(fastfeat.detect(pts, k_min=3, k_max=8).eigenvalues).all()


def test_subnormal_extent_does_not_divide_by_zero():
    pts = np.zeros((4, 3))
    pts[0, 0] = 5e-324  # the grid step underflows to 0
    with pytest.raises(ValueError, match="all points coincide"):
        fastfeat.detect(pts, k_min=3, k_max=3, filter_neighbors=4)


def test_nonfinite_drop_keeps_indices(cube_sample):
    p = cube_sample.points[:3000].copy()
    ref = fastfeat.detect(np.delete(p, [3, 100], axis=0))
    p[3, 1] = np.inf
    p[100, 0] = np.nan
    with pytest.raises(ValueError, match=r"2 point\(s\).*first at index 3"):
        fastfeat.detect(p)
    r = fastfeat.detect(p, nonfinite="drop")
    assert r.k_stop[3] == -1 and r.k_stop[100] == -1 and not r.is_feature[[3, 100]].any()
    assert np.isnan(r.distance[[3, 100]]).all() and np.isnan(r.normal[[3, 100]]).all()
    keep = np.ones(len(p), bool)
    keep[[3, 100]] = False
    np.testing.assert_array_equal(r.filtered[keep], ref.filtered)
    np.testing.assert_array_equal(r.k_stop[keep], ref.k_stop)
    df = fastfeat.distance_field(p, nonfinite="drop")
    np.testing.assert_array_equal(df.k_stop, r.k_stop)
    with pytest.raises(ValueError, match="nonfinite"):
        fastfeat.detect(p, nonfinite="ignore")


def test_progress_callback_reports_every_stage(cube_sample):
    seen = []
    fastfeat.detect(cube_sample.points, progress=lambda s, d, t: seen.append((s, d, t)))
    assert seen[-1] == ("filter", 1, 1)
    grow = [x for x in seen if x[0] == "grow"]
    assert grow[-1][1] == grow[-1][2] == len(cube_sample.points)
