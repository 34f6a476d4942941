"""Kernels against the slow references of tests/naive.py."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import fastfeat
import naive
from fastfeat import datasets
from fastfeat.filtering import filter_settings
from conftest import full_call, small_clouds

CLOUDS = small_clouds()
CASES = [
    dict(),
    dict(center="mean"),
    dict(ratio="a/(a+b+c)", ratio_threshold=0.05),
    dict(k_min=5, k_max=30, k_step=3),
    dict(derivative_weight=4.0, k_max=40),
    dict(ratio_threshold=0.3, k_min=3, k_max=20),
]

NAIVE_KEYS = {"ratio": "ratio_kind"}


def _naive_kwargs(params):
    p = fastfeat.Parameters(**params).to_dict()
    # the paper's method: h is the radius, the points are not moved
    p["filter_sigma_range"], p["filter_alpha"] = filter_settings(fastfeat.Parameters(**params))
    drop = {"method", "feature_threshold", "feature_band", "threshold_unit", "distance_estimate", "scatter_neighbors",
            "scatter_threshold", "open_boundaries"}
    return {NAIVE_KEYS.get(k, k): v for k, v in p.items() if k not in drop}


def test_neighbors_match_bruteforce():
    for name, pts in CLOUDS.items():
        idx, dist = fastfeat.neighbors(pts, 20)
        ridx, rd2 = naive.knn(pts, 20)
        np.testing.assert_array_equal(idx, ridx, err_msg=name)
        np.testing.assert_array_equal(dist, np.sqrt(rd2), err_msg=name)


@pytest.mark.parametrize("case", CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()) or "defaults")
@pytest.mark.parametrize("name", list(CLOUDS))
def test_detect_matches_naive(name, case):
    pts = CLOUDS[name]
    res = fastfeat.detect(pts, method="paper", **case)  # naive.detect is the paper's method
    h, filtered, k_stop, spacing, max_h = naive.detect(pts, **_naive_kwargs(case))
    np.testing.assert_array_equal(res.k_stop, k_stop)
    np.testing.assert_allclose(res.distance, h, rtol=1e-9, atol=0)
    scale = np.abs(filtered).max()
    np.testing.assert_allclose(res.filtered, filtered, rtol=1e-9, atol=1e-12 * scale)
    assert res.spacing == pytest.approx(spacing, rel=1e-12)
    assert res.max_distance == pytest.approx(max_h, rel=1e-12)


@pytest.mark.parametrize("case", [dict(), dict(scatter_neighbors=12, scatter_threshold=0.15, k_max=20),
                                  dict(filter_iterations=0, filter_neighbors=8)],
                         ids=["defaults", "k12,t0.15", "unfiltered,vote8"])
@pytest.mark.parametrize("name", list(CLOUDS))
def test_feature_type_matches_naive(name, case):
    pts = CLOUDS[name]
    p = fastfeat.Parameters(**case)
    res = fastfeat.detect(pts, params=p)
    sph = naive.sphericity(pts, p.scatter_neighbors)
    assert np.all(np.abs(sph - p.scatter_threshold) > 1e-9)  # no rounding-borderline point in these clouds
    flag = sph > p.scatter_threshold
    idx, _ = naive.knn(pts, p.filter_neighbors)
    votes = flag.astype(int) + flag[idx].sum(axis=1)
    scatter = flag | (2 * votes > p.filter_neighbors + 1)  # the point or a strict majority with its neighbours
    below = res.filtered <= res.threshold
    expected = np.where(scatter, 2, np.where(below, 1, 0))
    np.testing.assert_array_equal(res.feature_type, expected)
    np.testing.assert_array_equal(res.is_feature, res.feature_type == 1)
    assert res.feature_type.dtype == np.uint8


def test_bilateral_filter_stage_matches_naive():
    pts = CLOUDS["cube"]
    vals = np.random.default_rng(0).random(len(pts))
    out = fastfeat.bilateral_filter(pts, vals, alpha=0.7, sigma_spatial=0.05, sigma_range=0.3,
                                    n_neighbors=10, iterations=2)
    idx, _ = naive.knn(pts, 10)
    ref = naive.bilateral(pts, vals, idx, 0.05, 0.3, 0.7, iterations=2)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-14)


def test_distance_field_stage_matches_naive():
    pts = CLOUDS["box_cylinder_noisy"]
    df = fastfeat.distance_field(pts, k_min=6, k_max=32, method="paper")
    h, radius, k_stop, fired = naive.distance_field(pts, k_min=6, k_max=32)
    np.testing.assert_array_equal(df.k_stop, k_stop)
    np.testing.assert_array_equal(df.fired, fired)
    np.testing.assert_allclose(df.distance, h, rtol=1e-12)
    np.testing.assert_allclose(df.radius, radius, rtol=1e-12)


def test_normals_are_smallest_eigenvectors():
    pts = CLOUDS["cube"]
    df = fastfeat.distance_field(pts, k_max=24)
    idx, _ = naive.knn(pts, 24)
    for i in range(0, len(pts), 37):
        d = pts[idx[i, :df.k_stop[i]]] - pts[i]
        w, v = np.linalg.eigh(d.T @ d)
        if w[1] - w[0] > 1e-6 * w[2]:
            assert abs(abs(v[:, 0] @ df.normal[i]) - 1) < 1e-6
        np.testing.assert_allclose(df.eigenvalues[i], w, rtol=1e-9, atol=1e-12 * w[2])


@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "wavy_grid", "volume"])
def test_inplane_nearest_matches_naive(name):
    from fastfeat.kernels.planefit import inplane_nearest
    pts = CLOUDS[name]
    idx, d2 = naive.knn(pts, 24)
    out = np.empty(len(pts))
    inplane_nearest(pts, np.arange(len(pts)), idx, d2, np.full(len(pts), 24), 24, out)
    want = naive.inplane_nearest(pts, 24)
    np.testing.assert_allclose(out, want, rtol=1e-7, atol=1e-9 * np.sqrt(d2.max()))
    assert (out <= np.sqrt(d2[:, 0]) * (1 + 1e-12)).all()  # never more than the 3D nearest distance


def test_inplane_nearest_edge_cases():
    from fastfeat.kernels.planefit import inplane_nearest
    # duplicates are skipped, a row of nothing but duplicates reads 0; short rows use what they have
    pts = np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 2, 0], [3, 3, 0]])
    idx = np.array([[1, 2, 3, 4], [0, 2, 3, 4], [0, 1, 0, 0]])
    d2 = np.array([[0.0, 0, 1, 4], [0, 0, 1, 4], [0, 0, 0, 0]])
    out = np.full(3, np.nan)
    inplane_nearest(pts, np.array([0, 1, 2]), idx, d2, np.array([4, 4, 2]), 4, out)
    np.testing.assert_allclose(out, [1.0, 1.0, 0.0])
    # points stacked along the normal of a flat patch are no nearer in its plane than it says
    rng = np.random.default_rng(3)
    flat = np.column_stack([rng.random((200, 2)) * 10, np.zeros(200)])
    flat[0] = [5, 5, 0]
    flat[1] = [5, 5, 0.01]  # right above point 0: 3D distance 0.01, in-plane 0
    i2, dd = naive.knn(flat, 12)
    out = np.empty(1)
    inplane_nearest(flat, np.array([0]), i2[:1], dd[:1], np.array([12]), 12, out)
    assert out[0] < 1e-3 * 0.01  # the 12-neighbour plane tilts by ~1e-3 rad at most


def test_surface_variation_matches_eigvalsh():
    pts = CLOUDS["box_cylinder_noisy"]
    sv = fastfeat.surface_variation(pts, scales=(5, 12, 30))
    idx, _ = naive.knn(pts, 30)
    for i in range(0, len(pts), 23):
        for j, k in enumerate((5, 12, 30)):
            d = pts[idx[i, :k]] - pts[idx[i, :k]].mean(axis=0)
            w = np.linalg.eigvalsh(d.T @ d)
            assert sv[i, j] == pytest.approx(max(w[0], 0) / w.sum(), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "volume"])
@pytest.mark.parametrize("tau", [0.01, 0.05, 0.2])
@pytest.mark.parametrize("far", [(0.0, 0.0), (2.5, 0.03), (2.5, 0.3)])
def test_plane_distance_kernel_matches_naive(name, tau, far):
    from fastfeat.kernels.plane import plane_distance

    pts = CLOUDS[name]
    idx, dist = fastfeat.neighbors(pts, 30)
    out = np.empty(len(pts))
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    t, fr, frms = tau * sp, far[0] * sp, far[1] * sp
    full_call(plane_distance, pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30,
              t, fr, frms, 0.5, 0.05, out)
    ref = naive.plane_distance(pts, 8, 30, t, fr, frms, 0.5, 0.05)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    if fr and name == "cube":  # the crease-line estimate fires on the cube's planar faces
        plain = naive.plane_distance(pts, 8, 30, t)
        assert (out < plain - 1e-9).mean() > 0.05


@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "volume"])
@pytest.mark.parametrize("company", [1.0, 3.0])
def test_plane_distance_with_company_matches_naive(name, company):
    from fastfeat.kernels.plane import plane_distance

    pts = CLOUDS[name]
    idx, dist = fastfeat.neighbors(pts, 30)
    out = np.empty(len(pts))
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    args = (0.05 * sp, 2.5 * sp, 0.03 * sp, 0.5, 0.05)
    full_call(plane_distance, pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30,
              *args, out, None, company * sp)
    ref = naive.plane_distance(pts, 8, 30, *args, company=company * sp)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    if company < 2:  # lone off-plane neighbours there; at 3 spacings every one has company
        assert not np.allclose(ref, naive.plane_distance(pts, 8, 30, *args), rtol=1e-7, atol=1e-12)


def _floor_scene(name):
    """A floor grid of 0.5 spacing and something above or beside it, and the distance the plane
    estimate should read at the floor point (0.25, 5.25, 0), 0.25 from x = 0.

    - 'wall_with_hole': a right-angle crease whose wall has a hole near the floor (as i.i.d.
      samples do): the nearest off-plane neighbour is a wall point 1 unit up, more than 45 degrees
      off the plane, so it counted as another sheet with its full distance (1.27); the wall points
      fit a plane at 90 degrees, and the distance is the in-plane one to the crease (0.25).
    - 'plate': a thin plate's far wall runs parallel: another sheet, at its full distance (1.5).
    - 'line_beyond_floor': scan lines that cross a crease's far face at a grazing angle leave one
      line within reach, 1 unit up: too few points for the steep-face fit, so it counted as
      another sheet (1.03) and a point 0.25 from the crease read h over 4 spacings; the floor ends
      short of the line, so it is a far face, in-plane distance 0.25.
    - 'line_over_floor': the floor runs on under that line: another sheet, its full distance.
    """
    g = np.arange(0, 10, 0.5) + 0.25
    a, b = (x.ravel() for x in np.meshgrid(g, g))
    floor = np.column_stack([a, b, np.zeros(a.size)])
    wall = np.column_stack([np.zeros(a.size), a, b])
    line = np.column_stack([np.zeros(g.size), g, np.ones(g.size)])
    under = np.column_stack([-a, b, np.zeros(a.size)])
    return {"wall_with_hole": (np.vstack([floor, wall[wall[:, 2] > 1.0]]), 0.25),
            "plate": (np.vstack([floor, floor + [0, 0, 1.5]]), 1.5),
            "line_beyond_floor": (np.vstack([floor, line]), 0.25),
            "line_over_floor": (np.vstack([floor, under, line]), np.hypot(0.25, 1.0))}[name]


@pytest.mark.parametrize("name", ["wall_with_hole", "plate", "line_beyond_floor", "line_over_floor"])
def test_plane_distance_tells_a_crease_far_face_from_another_sheet(name):
    from fastfeat.kernels.plane import plane_distance

    pts, want = _floor_scene(name)
    pts = pts + np.random.default_rng(0).normal(0, 1e-4, pts.shape)
    q = np.argmin(np.abs(pts - [0.25, 5.25, 0.0]).sum(axis=1))
    idx, dist = fastfeat.neighbors(pts, 64)
    out = np.empty(len(pts))
    args = (0.1, 1.25, 0.015, 0.5, 0.05)  # 0.2 / 2.5 / 0.03 spacings of 0.5
    full_call(plane_distance, pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 64), 8, 64,
              *args, out)
    assert np.allclose(out, naive.plane_distance(pts, 8, 64, *args), rtol=1e-7, atol=1e-12)
    assert out[q] == pytest.approx(want, abs=0.01)


def test_plane_distance_fits_no_far_face_to_one_scan_line():
    # scan lines 3 along-line spacings apart: beyond a crease the off-plane neighbours within the
    # far-fit radius often lie on one line, and every plane through a line fits it exactly, so the
    # crease line drawn from such a fit landed anywhere (h < 1 spacing at 97 points of a cube more
    # than 4 spacings from any edge) and the kernel and the reference disagreed on it
    from fastfeat.kernels.plane import plane_distance

    v, f = datasets.cube_mesh()
    for n, k in ((20_000, 64), (1_500, 30)):
        s = datasets.sample_mesh(v, f, n, sampling="scanlines", line_ratio=3.0, seed=1)
        sp = s.spacing
        idx, dist = fastfeat.neighbors(s.points, k)
        far = s.edge_distance > 4 * sp
        lows = {}
        for spread in (0.05, 0.0):  # 0: fit any far face, as before
            out = np.empty(n)
            args = (0.2 * sp, 4.2 * sp, 0.03 * sp, 0.5, spread)
            full_call(plane_distance, s.points, np.arange(n), idx.astype(np.int32), dist ** 2, np.full(n, k), 8, k,
                      *args, out)
            lows[spread] = np.count_nonzero(out[far] < sp)
            if n < 5_000 and spread:
                assert np.allclose(out, naive.plane_distance(s.points, 8, k, *args), rtol=1e-7, atol=1e-12)
        assert lows[0.05] == 0 and lows[0.0] >= (50 if n > 5_000 else 2)


@pytest.mark.parametrize("angle", [35.0, 40.0])
def test_plane_distance_fits_a_far_face_of_scan_lines_a_line_gap_farther(angle):
    # a crease along y: a near face (z = 0, x < 0; a jittered unit grid) and a far face rising at
    # ``angle`` sampled only along lines parallel to the crease, 2 apart across them: within the
    # far-fit radius 1.5 of the nearest far point lies one line, which fixes no plane; twice that
    # reaches the next line, and the crease line is drawn instead of the first line's distance
    from fastfeat.kernels.plane import SPARSE_FACE_REACH, plane_distance

    rng = np.random.default_rng(4)
    gx, gy = np.meshgrid(-0.5 - np.arange(8.0), np.arange(30.0))
    near = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    near[:, :2] += rng.uniform(-0.3, 0.3, (gx.size, 2))
    s = np.repeat(1.2 + 2.0 * np.arange(3), 30)  # along the far face, from the crease
    t = np.radians(angle)
    far = np.column_stack([s * np.cos(t), np.tile(np.arange(30.0), 3) + rng.random(90) * 0.2, s * np.sin(t)])
    pts = np.vstack([near, far])
    k = 64
    idx, dist = fastfeat.neighbors(pts, k)
    args = (0.2, 1.5, 0.05, 0.5, 0.05)  # tau, far radius, far RMS, sin(30 deg), min spread
    out = np.empty(len(pts))
    full_call(plane_distance, pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), k), 8, k,
              *args, out)
    assert np.allclose(out, naive.plane_distance(pts, 8, k, *args, sparse_reach=SPARSE_FACE_REACH),
                       rtol=1e-7, atol=1e-12)
    one_look = naive.plane_distance(pts, 8, k, *args, sparse_reach=1.0)
    # near-face points within 2.5 of the crease, away from the strip's ends
    mid = (near[:, 0] > -2.5) & (near[:, 1] > 8) & (near[:, 1] < 22)
    err, before = (np.abs(h[:len(near)][mid] + near[mid, 0]) for h in (out, one_look))
    assert np.median(err) < 0.6 * np.median(before), (np.median(err), np.median(before))


@pytest.mark.parametrize("ratio", [1.0, 4.0, 6.0])
def test_along_line_matches_eigvalsh(ratio):
    from fastfeat.kernels.planefit import along_line

    v, f = datasets.cube_mesh()
    pts = datasets.sample_mesh(v, f, 3_000, sampling="scanlines", line_ratio=ratio, seed=2).points
    idx, _ = naive.knn(pts, 8)
    out = np.empty(len(pts), bool)
    along_line(pts, np.arange(len(pts)), idx, np.full(len(pts), 8), 8, 0.05, out)
    fit = np.concatenate([pts[:, None], pts[idx]], axis=1)  # each point and its 8 neighbours
    fit = fit - fit.mean(axis=1, keepdims=True)
    w = np.linalg.eigvalsh(np.einsum("mki,mkj->mij", fit, fit))
    want = (w[:, 2] > 0) & ~(w[:, 1] > 0.05 * w[:, 2])
    near = np.abs(w[:, 1] - 0.05 * w[:, 2]) < 1e-9 * w[:, 2]  # rounding decides right at the bound
    np.testing.assert_array_equal(out[~near], want[~near])
    assert (ratio > 3) == (out.mean() > 0.3)


def _plane_rows(name, k=30):
    """A small cloud, its k-neighbour distances, mean spacing and the plane_distance row arguments."""
    pts = CLOUDS[name]
    idx, dist = fastfeat.neighbors(pts, k)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    return pts, dist, sp, (pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), k), 8, k)


@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "volume"])
def test_plane_distance_angle_correction_matches_naive(name):
    from fastfeat.kernels.plane import plane_distance

    pts, dist, sp, rows = _plane_rows(name)
    args = (0.05 * sp, 2.5 * sp, 0.3 * sp, 0.5, 0.05)
    out, plain = np.empty(len(pts)), np.empty(len(pts))
    full_call(plane_distance, *rows, *args, out, None, 0.0, 0.0, 0, 1.4, 0.4 * sp)
    full_call(plane_distance, *rows, *args, plain, None, 0.0, 0.0, 0, 1.4, 0.0)
    ref = naive.plane_distance(pts, 8, 30, *args, angle_gain=0.4 * sp)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    assert (np.abs(out - plain) > 1e-6 * sp).mean() > 0.05  # the correction acts


def test_plane_fit_area_follows_the_density_like_naive():
    """Where the sampling is denser than typical the tangent plane takes proportionally more
    neighbours (the same area); the kernel matches the naive twin on a 9x density gradient."""
    from fastfeat.kernels.plane import plane_distance

    v, f = datasets.box_cylinder_mesh()
    pts = datasets.sample_mesh(v, f, 1500, seed=3, density_ratio=9.0).points
    idx, dist = fastfeat.neighbors(pts, 30)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    area_r2 = float(np.median(dist[:, 23] ** 2))
    args = (0.2 * sp, 2.5 * sp, 0.03 * sp, 0.5, 0.05)
    out, even = np.empty(len(pts)), np.empty(len(pts))
    rows = (pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30)
    full_call(plane_distance, *rows, *args, out, None, 0.0, area_r2, 24, 1.4)
    full_call(plane_distance, *rows, *args, even, None, 0.0)
    ref = naive.plane_distance(pts, 8, 30, *args, area_r2=area_r2, k_ref=24, dense=1.4)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    dense = area_r2 / dist[:, 23] ** 2 >= 1.4
    assert 0.1 < dense.mean() < 0.5
    assert np.array_equal(out[~dense], even[~dense]) and not np.allclose(out[dense], even[dense])


def test_plane_distance_sampling_gap_matches_naive():
    """Rows 1.2 times denser than typical or more whose h is their nearest off-plane neighbour's
    grow by the gap times the local spacing's shortfall (kernel == naive on a 9x density gradient,
    with and without the far fit); sparser rows, the crease line's and the k_max radius's do not
    move."""
    from fastfeat.kernels.plane import plane_distance

    v, f = datasets.box_cylinder_mesh()
    pts = datasets.sample_mesh(v, f, 1500, seed=3, density_ratio=9.0).points
    idx, dist = fastfeat.neighbors(pts, 30)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    area_r2 = float(np.median(dist[:, 23] ** 2))
    q = area_r2 / dist[:, 23] ** 2
    rows = (pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30)
    for far in ((0.0, 0.0), (2.5 * sp, 0.03 * sp)):
        args = (0.2 * sp, *far, 0.5, 0.05)
        out, plain = np.empty(len(pts)), np.empty(len(pts))
        full_call(plane_distance, *rows, *args, out, None, 0.0, area_r2, 24, 1.4, 0.0, sp)
        full_call(plane_distance, *rows, *args, plain, None, 0.0, area_r2, 24, 1.4, 0.0, 0.0)
        ref = naive.plane_distance(pts, 8, 30, *args, area_r2=area_r2, k_ref=24, dense=1.4, gap=sp)
        assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
        grown = out > plain + 1e-12
        assert 0.1 < grown.mean() and np.all(q[grown] >= 1.2)
        assert np.array_equal(out[q < 1.2], plain[q < 1.2])
        assert np.all(out - plain <= 0.75 * sp + 1e-12)
        assert np.array_equal(out[plain >= dist[:, -1]], plain[plain >= dist[:, -1]])


@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "volume"])
def test_plane_distance_with_a_minimum_rise_matches_naive(name):
    from fastfeat.kernels.plane import plane_distance

    pts, dist, sp, rows = _plane_rows(name)
    args = (0.05 * sp, 2.5 * sp, 0.03 * sp, 0.5, 0.05)
    out, plain = np.empty(len(pts)), np.empty(len(pts))
    rise = np.tan(np.radians(8.0))
    full_call(plane_distance, *rows, *args, out, None, 1.0 * sp, 0.0, 0, 1.4, 0.0, 0.0, 1.2, rise)
    full_call(plane_distance, *rows, *args, plain, None, 1.0 * sp)
    ref = naive.plane_distance(pts, 8, 30, *args, company=1.0 * sp, rise=rise)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    assert (np.abs(out - plain) > 1e-9).mean() > 0.01
    # without the crease line (which another nearest neighbour may place nearer) h only grows
    near = (0.05 * sp, 0.0, 0.0, 0.5, 0.05)
    full_call(plane_distance, *rows, *near, out, None, 1.0 * sp, 0.0, 0, 1.4, 0.0, 0.0, 1.2, rise)
    full_call(plane_distance, *rows, *near, plain, None, 1.0 * sp)
    assert np.all(out >= plain - 1e-12) and (out > plain + 1e-9).mean() > 0.01


def test_a_lone_point_off_the_plane_is_no_crease():
    """A flat grid with single points 1.5 spacings above it: without company every grid point
    within ~2.5 spacings of one reads it as the far side of a crease; with it none does."""
    from fastfeat.kernels.plane import plane_distance

    g = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0)), -1).reshape(-1, 2)
    flat = np.c_[g + np.random.default_rng(1).uniform(-0.1, 0.1, g.shape), np.zeros(len(g))]
    lone = np.array([[10.3, 10.4, 1.5], [25.6, 20.2, 1.5], [15.1, 30.7, -1.5]])
    pts = np.vstack([flat, lone])
    idx, dist = fastfeat.neighbors(pts, 64)
    q = np.arange(len(flat))
    args = (pts, q, idx[q].astype(np.int32), dist[q] ** 2, np.full(len(q), 64), 8, 64, 0.2, 2.5, 0.03, 0.5, 0.05)
    alone, accompanied = np.empty(len(q)), np.empty(len(q))
    full_call(plane_distance, *args, alone, None, 0.0)
    full_call(plane_distance, *args, accompanied, None, 3.0)
    inner = np.all((flat[:, :2] > 6) & (flat[:, :2] < 33), axis=1)  # clear of the grid's border
    assert (alone[inner] < 2.5).sum() >= 3 * 12  # rings around each lone point
    assert (accompanied[inner] < 2.5).sum() == 0
    np.testing.assert_allclose(accompanied, naive.plane_distance(pts, 8, 64, 0.2, 2.5, 0.03, 0.5, 0.05,
                                                                 company=3.0)[q], rtol=1e-9)


def test_plane_distance_on_moved_points_matches_naive():
    """With displacements (the denoising projection) the estimate sees the moved points through the
    original points' rows, as the naive twin does on a moved copy."""
    from fastfeat.kernels.plane import plane_distance

    pts = CLOUDS["box_cylinder_noisy"]
    rng = np.random.default_rng(3)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    disp = (rng.normal(size=pts.shape) * 0.2 * sp).astype(np.float32)
    idx, dist = fastfeat.neighbors(pts, 30)
    out = np.empty(len(pts))
    full_call(plane_distance, pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30,
              0.1 * sp, 2.5 * sp, 0.3 * sp, 0.5, 0.05, out, disp)
    moved = pts + disp.astype(np.float64)
    ref = naive.plane_distance(moved, 8, 30, 0.1 * sp, 2.5 * sp, 0.3 * sp, 0.5, 0.05, rows_from=pts)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    # the moved points' own distances, not the rows': a moved copy with the rows' d2 differs
    stale = np.empty(len(pts))
    full_call(plane_distance, moved, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30,
              0.1 * sp, 2.5 * sp, 0.3 * sp, 0.5, 0.05, stale)
    assert not np.allclose(stale, ref, rtol=1e-7, atol=1e-12)


def test_plane_distance_has_no_plane_along_a_line():
    """Points on scan lines (neighbours near-collinear): no tangent plane, so nothing leaves it --
    h is the k_max radius, however the lines twist (here: thin helices)."""
    from fastfeat.kernels.plane import plane_distance

    x = np.arange(400, dtype=np.float64) * 0.1
    lines = [np.c_[x, 30.0 * i + 0.05 * np.sin(3 * x), 0.05 * np.cos(3 * x)] for i in range(3)]
    pts = np.vstack(lines)
    idx, dist = fastfeat.neighbors(pts, 30)
    q = np.arange(len(pts))
    out = np.empty(len(pts))
    full_call(plane_distance, pts, q, idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30, 0.02, 2.5, 0.003,
              0.5, 0.05, out)
    np.testing.assert_array_equal(out, dist[:, -1])
    np.testing.assert_allclose(out, naive.plane_distance(pts, 8, 30, 0.02, 2.5, 0.003, 0.5, 0.05), rtol=1e-12)
    loose = np.empty(len(pts))  # without the guard the noisy "plane" of a line is left everywhere
    full_call(plane_distance, pts, q, idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30, 0.02, 2.5, 0.003,
              0.5, 0.0, loose)
    assert (loose < out).mean() > 0.5


def test_crease_line_estimate_on_a_dihedral():
    """Two half-planes meeting at 40 degrees, jittered grids: the crease-line estimate is the
    in-plane distance to the crease within a few hundredths of a spacing, where the nearest
    off-plane neighbour overshoots by the far face's height over its slope."""
    from fastfeat.kernels.plane import plane_distance

    rng = np.random.default_rng(3)
    g = np.stack(np.meshgrid(np.arange(-12.0, 12.0), np.arange(-12.0, 12.0)), -1).reshape(-1, 2)
    g = g + rng.uniform(-0.05, 0.05, g.shape) + 0.5
    left, right = g[g[:, 0] < 0], g[g[:, 0] >= 0]
    th = np.radians(40.0)
    pts = np.vstack([np.c_[left, np.zeros(len(left))],
                     np.c_[right[:, 0] * np.cos(th), right[:, 1], right[:, 0] * np.sin(th)]])
    idx, dist = fastfeat.neighbors(pts, 64)
    sel = np.flatnonzero((np.abs(pts[:, 1]) < 4) & (pts[:, 0] > -3.2) & (pts[:, 0] < -1.0))
    out = np.empty(len(sel))
    base = np.empty(len(sel))
    args = (pts, sel, idx[sel].astype(np.int32), dist[sel] ** 2, np.full(len(sel), 64), 8, 64, 0.2)
    full_call(plane_distance, *args, 2.5, 0.03, 0.5, 0.05, out)
    full_call(plane_distance, *args, 0.0, 0.0, 0.5, 0.05, base)
    truth = -pts[sel, 0]
    assert np.abs(out - truth).max() < 0.05
    assert np.median(base - truth) > 0.2
    # the angle correction: h moves by the gain times (40 - 65) degrees, the fitted angle of a clean
    # dihedral being its own
    moved = np.empty(len(sel))
    full_call(plane_distance, *args, 2.5, 0.03, 0.5, 0.05, moved, None, 0.0, 0.0, 0, 1.4, 0.5)
    np.testing.assert_allclose(moved - out, 0.5 * np.radians(40.0 - 65.0), atol=1e-3)


@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "wavy_grid"])
def test_plane_distance_trimmed_fit_matches_naive(name):
    from fastfeat.kernels.plane import plane_distance

    pts = CLOUDS[name]
    idx, dist = fastfeat.neighbors(pts, 30)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    args = (0.05 * sp, 2.5 * sp, 0.03 * sp, 0.5, 0.05)
    out = np.empty(len(pts))
    full_call(plane_distance, pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30,
              *args, out, None, 0.0, 0.0, 0, 1.4, 0.0, 0.0, 1.2, 0.0, None, 25, 0.0, 0.0, 0.0, 0.0, 3.0)
    ref = naive.plane_distance(pts, 8, 30, *args, trim=3.0)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    if name == "cube":  # beside its edges some plane neighbours lie on the next face
        assert not np.allclose(ref, naive.plane_distance(pts, 8, 30, *args), rtol=1e-7, atol=1e-12)


def test_trimmed_plane_fit_reads_less_short_beside_a_crease():
    """A right-angle crease sampled i.i.d.: within a k_min radius or so of it, the tangent plane
    fitted to the point and its 8 nearest neighbours leans towards the wall's points among them,
    and the floor's own points then leave it; refitting without the far ones reads short less."""
    from fastfeat.kernels.plane import plane_distance
    from fastfeat.spacing import robust_spacing

    rng = np.random.default_rng(0)
    n = 20_000
    floor, wall = rng.uniform([-6, -6], [0, 6], (n, 2)), rng.uniform([0, -6], [6, 6], (n, 2))
    pts = np.vstack([np.c_[floor, np.zeros(n)], np.c_[np.zeros(n), wall[:, 1], wall[:, 0]]])
    sp = robust_spacing(pts)
    idx, dist = fastfeat.neighbors(pts, 64)
    truth = -pts[:n, 0]
    sel = np.flatnonzero((np.abs(pts[:n, 1]) < 5.5) & (truth > sp) & (truth < 3 * sp))
    short = []
    for trim in (0.0, 3.0):
        out = np.empty(len(sel))
        full_call(plane_distance, pts, sel, idx[sel].astype(np.int32), dist[sel] ** 2, np.full(len(sel), 64), 8, 64,
                  0.2 * sp, 0.0, 0.0, 0.5, 0.05, out, None, 0.0, 0.0, 0, 1.4, 0.0, 0.0, 1.2, np.tan(np.radians(8.0)),
                  None, 25, 0.0, 0.0, 0.0, 0.0, trim)
        short.append(np.mean(out < truth[sel] - 0.5 * sp))
    assert len(sel) > 150 and short[0] > 0.2 and short[1] < 0.75 * short[0], short


def test_plane_estimate_keeps_the_zero_set_and_the_k_max_cap():
    pts = CLOUDS["cube"]
    a = fastfeat.distance_field(pts)
    b = fastfeat.distance_field(pts, distance_estimate="plane")
    assert np.array_equal(a.distance == 0, b.distance == 0)
    _, dist = fastfeat.neighbors(pts, 64)
    assert np.all(b.distance <= dist[:, -1] + 1e-12)
    assert np.array_equal(a.k_stop, b.k_stop) and np.array_equal(a.radius, b.radius)


@pytest.mark.parametrize("moved", [False, True], ids=["as given", "moved"])
@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "volume"])
@pytest.mark.parametrize("k_max", [12, 40, 64])
def test_scatter_from_the_growth_sums_equals_its_own_pass(name, k_max, moved):
    # the growth folds the scatter test into its pass: bit for bit the separate pass over the
    # points as given, also where the growth sees them moved (denoised)
    from fastfeat.kernels.grow import grow
    from fastfeat.eigenfeatures import scatter_mask

    pts = CLOUDS[name]
    params = fastfeat.Parameters(k_max=k_max, k_min=min(8, k_max))
    idx, dist = fastfeat.neighbors(pts, 64)
    q = np.arange(len(pts))
    cnt = np.full(len(pts), 64)
    cnt[::7] = 20  # short rows: the scatter size is then the row's count
    d2 = dist ** 2
    outs = (np.empty(len(pts)), np.empty(len(pts), np.int32), np.empty(len(pts), bool),
            np.empty((len(pts), 3)), np.empty((len(pts), 3)))
    folded = np.empty(len(pts), bool)
    disp = (np.random.default_rng(1).normal(0.0, 0.3 * dist[:, 0].mean(), (len(pts), 3)).astype(np.float32)
            if moved else None)
    full_call(grow, pts, q, idx.astype(np.int32), d2, cnt, params.k_min, k_max, 1, 0.1, 0, False, 0.0, *outs, 32, 0.3,
              folded, disp)
    sep = scatter_mask(np.ascontiguousarray(pts, np.float64), q, idx.astype(np.int32), d2, cnt, params)
    np.testing.assert_array_equal(folded, sep)
    if name == "volume":
        assert folded.mean() > 0.5


@pytest.mark.parametrize("name", ["cube", "box_cylinder_noisy", "volume"])
@pytest.mark.parametrize("per_sigma", [3.5, 20.0])
def test_plane_distance_local_tolerance_matches_naive(name, per_sigma):
    from fastfeat.kernels.plane import plane_distance

    pts = CLOUDS[name]
    idx, dist = fastfeat.neighbors(pts, 30)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    var = naive.plane_variance(pts, 8).astype(np.float32)  # as the pipeline keeps it
    t, fr, frms = 0.05 * sp, 2.5 * sp, 0.03 * sp
    out = np.empty(len(pts))
    full_call(plane_distance, pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), 30), 8, 30,
              t, fr, frms, 0.5, 0.05, out, local_var=var, local_n=25, tau_per_sigma=per_sigma, rms_per_sigma=1.2)
    v64 = var.astype(np.float64)
    tau = naive.local_tolerance(pts, v64, 25, t, per_sigma)
    ref = naive.plane_distance(pts, 8, 30, tau, fr, naive.local_tolerance(pts, v64, 25, frms, 1.2), 0.5, 0.05,
                               rough=tau > t)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    if per_sigma > 10:  # a tolerance that high sees fewer neighbours off the plane: h grows
        assert (out > naive.plane_distance(pts, 8, 30, t, fr, frms, 0.5, 0.05) + 1e-9).any()


def _rounded_crease(angle, radius, noise, seed=3, half=12):
    """Jittered unit grid over a half-plane z = 0 (x < 0) that turns down by ``angle`` degrees
    through a circular fillet of ``radius`` (a crease the denoising rounded off), noise sigma
    ``noise`` on every coordinate; and each point's signed x from the crease line of the two
    faces' planes."""
    rng = np.random.default_rng(seed)
    th = np.radians(angle)
    g = np.stack(np.meshgrid(np.arange(-half, half, 1.0), np.arange(-half, half, 1.0)), -1).reshape(-1, 2)
    s, y = (g + 0.5 + rng.uniform(-0.3, 0.3, g.shape)).T  # arc length along the profile
    a = np.clip(s, 0.0, radius * th) / radius
    rest = np.maximum(s - radius * th, 0.0)
    x = np.where(s < 0, s, radius * np.sin(a) + rest * np.cos(th))
    z = np.where(s < 0, 0.0, -radius * (1 - np.cos(a)) - rest * np.sin(th))
    pts = np.c_[x, y, z] + rng.normal(0.0, noise, (len(s), 3))
    return pts, pts[:, 0] - radius * np.tan(th / 2)


@pytest.mark.parametrize("floor", [0.0, 0.4])
@pytest.mark.parametrize("shape", ["rounded 45", "rounded 50", "cube", "box_cylinder_noisy", "volume"])
def test_plane_distance_two_faces_matches_naive(shape, floor):
    from fastfeat.kernels.plane import plane_distance

    if shape.startswith("rounded"):
        pts, _ = _rounded_crease(float(shape.split()[1]), 1.0, 0.05)
    else:
        pts = CLOUDS[shape]
    pts, dist, sp, rows = _plane_rows_of(pts, 64)
    if shape.startswith("rounded"):
        sp = 1.0  # the grid's step, not the noisy points' mean spacing
    args = (0.3 * sp, 2.5 * sp, 0.15 * sp, 0.5, 0.05)
    out, plain = np.empty(len(pts)), np.empty(len(pts))
    full_call(plane_distance, *rows, *args, out, None, 3.0 * sp, two_faces=0.5, two_faces_floor=floor * sp)
    full_call(plane_distance, *rows, *args, plain, None, 3.0 * sp)
    ref = naive.plane_distance(pts, 8, 64, *args, company=3.0 * sp, two_faces=0.5, two_faces_floor=floor * sp)
    assert np.allclose(out, ref, rtol=1e-7, atol=1e-12)
    assert (out <= plain).all()  # never more than without
    if shape.startswith("rounded"):  # it fires on the rounded crease
        assert (out < plain - 0.1 * sp).sum() >= 5


def test_two_faces_find_a_rounded_crease_and_leave_curved_faces():
    """On a 45-degree crease rounded over about a spacing, the bisector-like tangent planes of the
    points on it see each face leave at ~22 degrees: h was their nearest off-plane neighbour's,
    1.5+ spacings away; the two faces' intersection line is within a fraction of a spacing. A
    cylinder of radius 3-10 spacings leaves its tangent plane both ways too, but the planes
    tangent to it beyond meet well above it: nothing changes. A floor of the apex tolerance at
    1 tau (the denoising's sag) finds more of the crease and leaves cylinders of radius 3-6
    spacings alone (radius 10: a few points, by less than 0.1 spacings in the median)."""
    from fastfeat.kernels.plane import plane_distance

    pts, x = _rounded_crease(45.0, 1.0, 0.05)
    pts, dist, sp, rows = _plane_rows_of(pts, 64)
    args = (0.3, 2.5, 0.15, 0.5, 0.05)
    out, plain = np.empty(len(pts)), np.empty(len(pts))
    full_call(plane_distance, *rows, *args, out, None, 3.0, two_faces=0.5)
    full_call(plane_distance, *rows, *args, plain, None, 3.0)
    on = (np.abs(x) < 0.5) & (np.abs(pts[:, 1]) < 9)
    assert np.median(plain[on]) > 1.3
    assert np.median(out[on]) < 0.5
    floored = np.empty(len(pts))
    full_call(plane_distance, *rows, *args, floored, None, 3.0, two_faces=0.5, two_faces_floor=0.3)
    assert (floored <= out).all() and (floored[on] < 0.5).mean() > (out[on] < 0.5).mean() + 0.05
    for radius in (3.0, 6.0, 10.0):
        n_t = int(round(2 * np.pi * radius))
        t, y = np.meshgrid(np.arange(n_t) * 2 * np.pi / n_t, np.arange(-12.0, 12.0))
        cyl = np.c_[radius * np.cos(t.ravel()), y.ravel(), radius * np.sin(t.ravel())]
        cyl = cyl + np.random.default_rng(1).normal(0.0, 0.05, cyl.shape)
        cyl, _, _, rows = _plane_rows_of(cyl, 64)
        a, b = np.empty(len(cyl)), np.empty(len(cyl))
        full_call(plane_distance, *rows, *args, a, None, 3.0, two_faces=0.5)
        full_call(plane_distance, *rows, *args, b, None, 3.0)
        np.testing.assert_array_equal(a, b)
        full_call(plane_distance, *rows, *args, a, None, 3.0, two_faces=0.5, two_faces_floor=0.3)
        if radius < 8:
            np.testing.assert_array_equal(a, b)
        else:
            assert (a != b).mean() < 0.05 and abs(np.median(a) - np.median(b)) < 0.1


def _plane_rows_of(pts, k):
    """``pts`` as float64, its k-neighbour distances, mean spacing and the plane_distance row
    arguments."""
    pts = np.ascontiguousarray(pts, np.float64)
    idx, dist = fastfeat.neighbors(pts, k)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    return pts, dist, sp, (pts, np.arange(len(pts)), idx.astype(np.int32), dist ** 2, np.full(len(pts), k), 8, k)


def _open_patch(seed=0, n=900):
    """A square patch (open on all four sides) folded at a right angle: edges of surface and a crease."""
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-1.0, 1.0, (n, 2))
    fold = np.where(uv[:, 0] > 0.4, uv[:, 0] - 0.4, 0.0)
    return np.c_[np.minimum(uv[:, 0], 0.4), uv[:, 1], fold] + rng.normal(0.0, 0.002, (n, 3))


def _edge_kernel(pts, q, idx, dist, args, boundary=0.0):
    """kernels.plane.plane_distance of rows ``q`` (their full ``idx`` / ``dist`` rows, k_plane 8,
    k_max the rows' width; ``args``: tau, far_radius, far_rms, sin_min, min_spread) with ``boundary``."""
    from fastfeat.kernels.plane import plane_distance

    k = idx.shape[1]
    out = np.empty(len(q))
    full_call(plane_distance, pts, q, idx.astype(np.int32), dist ** 2, np.full(len(q), k), 8, k, *args, out,
              boundary=boundary)
    return out


@pytest.mark.parametrize("name", ["open_patch", "cube", "box_cylinder_noisy", "volume"])
@pytest.mark.parametrize("boundary", [0.5, 1.0])
def test_plane_distance_edge_of_surface_matches_naive(name, boundary):
    pts = _open_patch() if name == "open_patch" else CLOUDS[name]
    idx, dist = fastfeat.neighbors(pts, 30)
    sp = np.sqrt(naive.knn(pts, 1)[1]).mean()
    args = (0.05 * sp, 2.5 * sp, 0.03 * sp, 0.5, 0.05)
    q = np.arange(len(pts))
    out, off = _edge_kernel(pts, q, idx, dist, args, boundary), _edge_kernel(pts, q, idx, dist, args)
    np.testing.assert_allclose(out, naive.plane_distance(pts, 8, 30, *args, boundary=boundary), rtol=1e-7, atol=1e-12)
    assert np.all(out <= off)
    if name == "open_patch":  # its rim reads near 0, where without the edge it read the k_max radius
        rim = np.abs(pts[:, 1]) > 1.0 - 0.5 * sp
        assert np.median(out[rim]) < 0.5 * sp < 2.0 * sp < np.median(off[rim])


def test_edge_of_surface_overshoots_a_straight_edge_by_at_most_its_bound():
    """On an even grid cut by a straight edge at any angle, the least reach over 16 directions is
    the reach of the neighbours towards the edge (their distance from the point along its normal)
    plus at most sin(pi / 16) of the k_max radius: no neighbour lies farther than that along any of
    the 16 directions within pi / 16 of the edge's normal. It is not much less either (the grid's
    own steps: half a spacing)."""
    g = np.stack(np.meshgrid(np.arange(-20, 21), np.arange(-20, 21)), -1).reshape(-1, 2) * 1.0
    for angle in np.radians([0.0, 7.0, 11.25, 30.0, 61.0]):
        e = np.array([np.cos(angle), np.sin(angle)])
        pts2 = g[g @ e <= 3.3]  # the edge: samples up to 3.3 spacings along e
        pts = np.c_[pts2, np.zeros(len(pts2))]
        q = np.flatnonzero(np.linalg.norm(pts2, axis=1) < 1e-9)  # the origin: 3.3 from the edge
        idx, dist = fastfeat.neighbors(pts, 64)
        out = _edge_kernel(pts, q, idx[q], dist[q], (0.05, 0.0, 0.0, 0.5, 0.05), 1.0)
        last = (pts2[idx[q[0]]] @ e).max()  # the neighbours' reach towards the edge
        assert last - 0.5 <= out[0] <= last + np.sin(np.pi / 16) * dist[q[0], -1] + 1e-9


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi), st.floats(-1.0, 1.0),
       st.floats(-1e5, 1e5), st.sampled_from([0.0, 0.01]))
def test_edge_of_surface_any_pose_cut_and_noise_matches_naive(seed, tilt, cut_angle, cut_at, shift, noise):
    """A jittered patch cut by a straight edge at any angle and distance, in any pose and at
    UTM-sized offsets, with or without noise: the kernel's edge of surface equals the reference's,
    points beside the edge read it, and at most their distance to it plus the direction bound."""
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-6.0, 6.0, (700, 2))
    e = np.array([np.cos(cut_angle), np.sin(cut_angle)])
    uv = uv[uv @ e <= 6.0 * cut_at]
    if len(uv) < 100:
        return
    flat = np.c_[uv, rng.normal(0.0, noise, len(uv))]
    ct, stt = np.cos(tilt), np.sin(tilt)
    rot = np.array([[ct, 0.0, stt], [0.0, 1.0, 0.0], [-stt, 0.0, ct]])
    pts = np.ascontiguousarray(flat @ rot.T + shift)
    idx, dist = fastfeat.neighbors(pts, 30)
    out = _edge_kernel(pts, np.arange(len(pts)), idx, dist, (0.2, 0.0, 0.0, 0.5, 0.05), 1.0)
    # the reference at the origin: no digits lost
    ref = naive.plane_distance(pts - pts[0], 8, 30, 0.2, 0.0, 0.0, 0.5, 0.05, boundary=1.0)
    np.testing.assert_allclose(out, ref, rtol=1e-6, atol=1e-9)
    # each point's distance to the patch's edge: the cut or the square's sides
    border = np.minimum(6.0 * cut_at - uv @ e, (6.0 - np.abs(uv)).min(axis=1))
    radius = dist[:, -1]
    read = out < radius  # where an edge was read (not the k_max radius)
    assert np.all(out[read] <= border[read] + np.sin(np.pi / 16) * radius[read] + 0.05 + 3.0 * noise)
    assert read[border < 0.3 * radius].mean() > 0.9
