"""method='robust': the noise estimate, the denoised growth against the naive reference, and its gain."""
import numpy as np
import pytest
from pykdtree.kdtree import KDTree

import fastfeat
import naive
from fastfeat import datasets
from fastfeat.metrics import best_threshold, f1_score, mask_scores


@pytest.mark.parametrize("noise", [0.2, 0.4, 0.6])
def test_noise_estimate(noise):
    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 30000, seed=2, noise=noise)
    r = fastfeat.detect(s.points, method="robust")
    assert r.noise_sigma / s.spacing == pytest.approx(noise, rel=0.15)


@pytest.mark.parametrize("noise_model", ["normal", "range"])
def test_denoised_growth_matches_naive(noise_model):
    v, f = datasets.box_cylinder_mesh()
    s = datasets.sample_mesh(v, f, 900, seed=3, noise=0.3, noise_model=noise_model)
    r = fastfeat.detect(s.points, method="robust", k_max=40, distance_estimate="radius")
    k = r.denoise_neighbors
    assert 8 <= k <= 32, k  # (the rule itself: test_denoising_neighbours_follow_the_noise)
    moved = naive.denoise(s.points, k, r.noise_sigma, local=r.local_noise)
    h, radius, k_stop, fired = naive.distance_field(s.points, k_max=40, positions=moved)
    np.testing.assert_array_equal(r.k_stop, k_stop)
    np.testing.assert_allclose(r.distance, h, rtol=1e-9, atol=0)
    df = fastfeat.distance_field(s.points, method="robust", k_max=40, distance_estimate="radius")
    np.testing.assert_array_equal(df.k_stop, k_stop)
    np.testing.assert_allclose(df.radius, radius, rtol=1e-9, atol=0)


@pytest.mark.parametrize("k", [8, 12])
def test_denoising_keeps_points_on_their_face_like_naive(k):
    """Points whose own plane straddles a crease take a neighbour's plane (the naive twin's rule);
    on a noisy cube they end nearer their true face than the plain projection leaves them."""
    from fastfeat.denoise import denoise_points

    s = datasets.sample_mesh(*datasets.cube_mesh(), 4000, seed=7, noise=0.3)
    sigma = 0.3 * s.spacing
    idx, dist = fastfeat.neighbors(s.points, k)
    idx = idx.astype(np.int32)  # the pipeline's row dtype: its compiled kernels
    disp, _, _ = denoise_points(s.points, lambda q, w: (idx[q, :w], dist[q, :w] ** 2, np.full(q.size, w)), k, sigma)
    _, ref = naive.denoise(s.points, k, sigma)
    _, plain = naive.denoise(s.points, k)
    shifted = (ref != plain).any(axis=1)
    assert 0.02 < shifted.mean() < 0.5, shifted.mean()  # the points near edges and corners
    close = np.abs(disp - ref).max(axis=1) <= 1e-5 * s.spacing  # float32 planes: ties may flip
    assert close.mean() >= 0.999, close.mean()
    # the cube [0, 1]^3: distance to the nearest face plane, before and after
    def off_face(p):
        return np.minimum(np.abs(p - 0.0), np.abs(p - 1.0)).min(axis=1)
    moved, flat = s.points + disp, s.points + plain
    assert off_face(moved[shifted]).mean() < 0.7 * off_face(flat[shifted]).mean()


def test_lone_heavy_tailed_points_take_their_neighbours_plane_like_naive(monkeypatch):
    """A point far off its K-plane, and farther than any neighbour (a mixed pixel), moves onto
    its neighbours' plane, not onto the plane it tilted; the kernel follows the naive twin."""
    from fastfeat import denoise
    from fastfeat.denoise import denoise_points

    rng = np.random.default_rng(4)
    n, k = 4000, 8
    spacing = 1 / np.sqrt(n)
    sigma = 0.1 * spacing
    z = rng.normal(0, sigma, n)
    lone = rng.choice(n, 40, replace=False)
    z[lone] = 8 * sigma * rng.choice([-1, 1], lone.size)
    pts = np.column_stack([rng.random((n, 2)), z])
    idx, dist = fastfeat.neighbors(pts, k)
    idx = idx.astype(np.int32)  # the pipeline's row dtype: its compiled kernels

    def rows(q, w):
        return idx[q, :w], dist[q, :w] ** 2, np.full(q.size, w)

    disp, _, _ = denoise_points(pts, rows, k, sigma)
    _, ref = naive.denoise(pts, k, sigma)
    assert (np.abs(disp - ref).max(axis=1) <= 1e-5 * spacing).mean() >= 0.999
    off = np.abs(pts[lone, 2] + disp[lone, 2]) / sigma
    assert np.median(off) < 1.0 and (off < 2.0).mean() >= 0.9, np.sort(off)
    monkeypatch.setattr(denoise, "DENOISE_LONE", 0.0)  # the plane each one tilted
    disp0, _, _ = denoise_points(pts, rows, k, sigma)
    assert np.median(np.abs(pts[lone, 2] + disp0[lone, 2]) / sigma) > 1.5


@pytest.mark.parametrize("shift, local", [(False, False), (True, False), (True, True)])
def test_denoising_a_subset_moves_it_as_the_whole_cloud_does(shift, local):
    """``only``: the planes the wanted points read are fitted, and nothing else; their displacements
    (and residual variances) are those of the whole cloud's denoising, bit for bit."""
    from fastfeat.denoise import denoise_points

    s = datasets.sample_mesh(*datasets.box_cylinder_mesh(), 6000, seed=3, noise=0.3, noise_model="range")
    k = 10
    idx, dist = fastfeat.neighbors(s.points, k)
    idx = idx.astype(np.int32)  # the pipeline's row dtype: its compiled kernels

    def rows(q, w):
        return idx[q, :w], dist[q, :w] ** 2, np.full(q.size, w)

    sigma = 0.3 * s.spacing if shift else 0.0
    full, var, reach = denoise_points(s.points, rows, k, sigma, reach=True, local=local)
    want = np.random.default_rng(0).choice(s.points.shape[0], 300, replace=False)
    part, part_var, part_reach = denoise_points(s.points, rows, k, sigma, reach=True, local=local, only=want)
    assert np.array_equal(part[want], full[want]) and np.array_equal(part_reach[want], reach[want])
    if local:
        assert np.array_equal(part_var[want], var[want]) and np.isnan(np.delete(part_var, want)).all()
    rest = np.setdiff1d(np.arange(s.points.shape[0]), want)
    assert np.abs(full[rest]).max() > 0.0 and not part[rest].any() and np.isinf(part_reach[rest]).all()
    if shift:  # the crease test moved some of them onto a neighbour's plane, which was fitted for them
        plain, _, _ = denoise_points(s.points, rows, k)
        assert (np.abs(full[want] - plain[want]).max(axis=1) > 1e-6 * s.spacing).any()


# K = 25 per spacing of the noise read, 50 per spacing above 0.4 read (1.0 reads 0.67: K 24, not 17)
@pytest.mark.parametrize("noise, k", [(0.2, 8), (0.4, 10), (0.6, 15), (0.8, 20), (1.0, 24)])
def test_denoising_neighbours_follow_the_noise(noise, k):
    v, f = datasets.load_mesh(__import__("conftest").shared_file("fandisk.off"))
    s = datasets.sample_mesh(v, f, 30000, seed=2, noise=noise)
    r = fastfeat.detect(s.points)
    assert abs(r.denoise_neighbors - k) <= 1, r.denoise_neighbors


def test_robust_survives_noise(fandisk_sample):
    v, f = datasets.load_mesh(__import__("conftest").shared_file("fandisk.off"))
    s = datasets.sample_mesh(v, f, 40000, seed=5, noise=0.4)
    truth = s.edge_distance <= 2 * s.spacing
    paper = f1_score(fastfeat.detect(s.points, method="paper").is_feature, truth)
    res = fastfeat.detect(s.points, method="robust")
    # 'auto': Gaussian noise reads alike everywhere, so h is the plane estimate on the denoised points,
    # with the threshold lowered for the noise (0.4 spacings, read as ~0.36: 2.15 - 1.5 x 0.26)
    assert res.denoise_neighbors > 0 and res.distance_estimate == "plane"
    assert 1.6 * res.spacing < res.threshold < 1.9 * res.spacing
    robust = f1_score(res.is_feature, truth)
    assert robust >= 0.8 and robust >= paper + 0.4, (paper, robust)
    clean = f1_score(fastfeat.detect(fandisk_sample.points, method="robust").is_feature,
                     fandisk_sample.edge_distance <= 2 * fandisk_sample.spacing)
    assert clean >= 0.88, clean


def _lathe_f1_with_and_without(monkeypatch, noise, knob):
    """F1 on 20,000 points of the turned part lathe_mesh(1) at ``noise`` spacings along the normal,
    by default and with the plane estimate's constant ``knob`` set to 0."""
    import fastfeat.plane_estimate as plane_estimate

    v, f = datasets.lathe_mesh(1)
    s = datasets.sample_mesh(v, f, 20000, seed=2, noise=noise)
    truth = s.edge_distance <= 2 * s.spacing
    default = f1_score(fastfeat.detect(s.points).is_feature, truth)
    monkeypatch.setattr(plane_estimate, knob, 0.0)
    return default, f1_score(fastfeat.detect(s.points).is_feature, truth)


def test_two_faces_find_rounded_gentle_creases_under_noise(monkeypatch):
    # a turned part's 42-48 degree creases at 0.4 spacings of noise, rounded off by the denoising:
    # the points on them fit the bisector plane, which neither face leaves steeply enough for the
    # crease line; the two faces' intersection finds them (F1 0.768 without, 0.835 with)
    both, one = _lathe_f1_with_and_without(monkeypatch, 0.4, "PLANE_TWO_FACES")
    assert both >= 0.8 and both >= one + 0.04, (both, one)


def test_two_faces_allow_for_the_denoisings_sag_at_a_crease(monkeypatch):
    # the projection onto each point's K-plane lowers a rounded crease's apex by a sag that grows
    # with K's neighbourhood, not with the noise left: at 0.6 spacings the two faces' planes meet a
    # median ~0.9 tau above the point on the crease, past 0.5 tau (F1 0.717 without the floor of
    # 0.1 x sqrt(K + 1) spacings, 0.777 with it)
    floored, plain = _lathe_f1_with_and_without(monkeypatch, 0.6, "PLANE_TWO_FACES_ROUNDING")
    assert floored >= 0.75 and floored >= plain + 0.04, (floored, plain)


def test_angle_correction_finds_gentle_creases_under_noise(monkeypatch, fandisk_sample):
    # a convex polyhedron's 35-100 degree creases at 0.4 spacings of noise: without the correction
    # the nearest off-plane neighbour overshoots the gentle ones (F1 0.834 without, 0.866 with it;
    # 0.745 / 0.846 before the two-faces estimate found the points on the rounded creases)
    import fastfeat.plane_estimate as plane_estimate

    v, f = datasets.convex_polyhedron_mesh(seed=3)
    s = datasets.sample_mesh(v, f, 20000, seed=2, noise=0.4)
    truth = s.edge_distance <= 2 * s.spacing
    corrected = f1_score(fastfeat.detect(s.points).is_feature, truth)
    clean = fastfeat.detect(fandisk_sample.points)
    monkeypatch.setattr(plane_estimate, "PLANE_ANGLE_GAIN", 0.0)
    plain = f1_score(fastfeat.detect(s.points).is_feature, truth)
    assert corrected >= 0.8 and corrected >= plain + 0.02, (corrected, plain)
    # no noise above 0.1 spacings read: no correction, bit for bit
    np.testing.assert_array_equal(fastfeat.detect(fandisk_sample.points).filtered, clean.filtered)


def test_noise_correlated_over_a_few_spacings_is_what_the_denoising_left(monkeypatch):
    # waves of 5 spacings (0.4 spacings RMS) survive the denoising, whose planes span less: the
    # plane's tolerances follow the noise read again on the denoised points, or the waves' bumps
    # read as far faces (box with cylinder: F1 0.862 with, 0.641 without; more than 8 spacings
    # from every edge 0.8% flagged, 10.6% without)
    import fastfeat.plane_estimate as plane_estimate

    s = datasets.sample_mesh(*datasets.box_cylinder_mesh(), 20000, seed=2, noise=0.4, noise_model="wavy",
                             wavelength=5.0)
    truth, far = s.edge_distance <= 2 * s.spacing, s.edge_distance > 8 * s.spacing
    lifted = fastfeat.detect(s.points)
    iid = datasets.sample_mesh(*datasets.box_cylinder_mesh(), 20000, seed=2, noise=0.4)
    iid_mask = fastfeat.detect(iid.points).is_feature
    monkeypatch.setattr(plane_estimate, "NOISE_LEFT_GAIN", 0.0)
    plain = fastfeat.detect(s.points)
    assert lifted.denoise_neighbors > 0 and lifted.distance_estimate == "plane"
    assert f1_score(lifted.is_feature, truth) >= f1_score(plain.is_feature, truth) + 0.1
    assert lifted.is_feature[far].mean() <= 0.04 < plain.is_feature[far].mean()
    # noise drawn independently at every point: the denoising left what the tolerances assume
    np.testing.assert_array_equal(fastfeat.detect(iid.points).is_feature, iid_mask)


def test_robust_is_the_papers_test_without_real_noise_on_curved_parts():
    # a plane's a/k at 24 neighbours reads 0.07 spacings on clean casting (its curvature), the
    # quadric's residual 0.04; at 12 neither reads noise enough to denoise
    v, f = datasets.load_mesh(__import__("conftest").shared_file("casting.off"))
    s = datasets.sample_mesh(v, f, 30000, seed=1)
    paper = fastfeat.detect(s.points, method="paper")
    robust = fastfeat.detect(s.points, method="robust", distance_estimate="radius")
    assert robust.noise_sigma < 0.05 * s.spacing and robust.denoise_neighbors == 0
    np.testing.assert_array_equal(robust.k_stop, paper.k_stop)
    # the same up to the spacing: robust's leaves out the few points whose 32 neighbours the
    # scatter test reads as round (thin parts, corners: 0.15% of the mean), which moves Th by as much
    assert robust.spacing == pytest.approx(paper.spacing, rel=0.005)
    assert np.count_nonzero(robust.is_feature != paper.is_feature) <= 1e-3 * len(s.points)
    # 'auto' (the default): the same growth; h from the plane estimate where the noise leaves the
    # plane test its base tolerance (clean: casting reads 0.027 spacings), 0 where the test fired at
    # k_min and the plane estimate agrees (FIRST_FIRE_UNITS: here all but 121 of 3,353)
    auto = fastfeat.detect(s.points, method="robust")
    assert paper.distance_estimate == "radius"
    assert auto.distance_estimate == "plane"
    np.testing.assert_array_equal(auto.k_stop, paper.k_stop)
    zero, paper_zero = auto.distance == 0, paper.distance == 0
    assert np.all(zero <= paper_zero) and zero.sum() >= 0.95 * paper_zero.sum()


def _plane_cloud(n, noise_of_x, seed=0):
    """n points on z = 0 in a square of side sqrt(n), Gaussian noise along z with standard
    deviation ``noise_of_x(x)`` (about the unit spacing)."""
    rng = np.random.default_rng(seed)
    side = np.sqrt(n)
    xy = rng.random((n, 2)) * side
    return np.column_stack([xy, rng.normal(size=n) * noise_of_x(xy[:, 0] / side)])


def test_auto_reads_whether_the_noise_is_alike_everywhere():
    # uniform Gaussian noise of 0.2 units: homogeneous, one tolerance for the whole cloud ...
    alike = fastfeat.detect(_plane_cloud(40_000, lambda x: np.full(x.shape, 0.2)))
    assert alike.denoise_neighbors > 0 and alike.distance_estimate == "plane" and not alike.local_noise
    # ... a smooth half beside a rough one (as roofs beside ground and low vegetation) is not: each
    # point's tolerances follow its surroundings' noise, and the rough half, a plane, is no crease
    # (with the cloud's one tolerance, or the radius, 15-16% of it was flagged)
    pts = _plane_cloud(40_000, lambda x: np.where(x < 0.5, 0.05, 0.3))
    mixed = fastfeat.detect(pts)
    assert mixed.distance_estimate == "plane" and mixed.local_noise and mixed.denoise_neighbors > 0
    rough = pts[:, 0] >= 0.5 * np.sqrt(40_000)
    assert mixed.is_feature[rough].mean() < 0.05 and mixed.is_feature[~rough].mean() < 0.01
    ramp = fastfeat.detect(_plane_cloud(40_000, lambda x: 0.4 * x))  # noise growing with range
    assert ramp.local_noise and ramp.is_feature.mean() < 0.03
    # the paper's method keeps its radius whatever the noise
    paper = fastfeat.detect(_plane_cloud(20_000, lambda x: np.full(x.shape, 0.2)), method="paper")
    assert paper.distance_estimate == "radius" and not paper.local_noise


def test_light_noise_is_denoised_where_it_reads_alike_or_is_read_per_point():
    # ~0.1 spacings of noise either way: alike everywhere, so denoised (the crease-keeping projection
    # gains there) and the plane estimate with one tolerance ...
    alike = fastfeat.detect(_plane_cloud(40_000, lambda x: np.full(x.shape, 0.06)))
    assert 0.09 < alike.noise_sigma / alike.spacing < 0.13
    assert alike.denoise_neighbors >= 8 and alike.distance_estimate == "plane" and not alike.local_noise
    assert {"denoise", "plane"} <= set(alike.timings)  # each stage timed on its own
    # ... a smoother third beside rougher two thirds (whose ~0.11 spacings the median reads, not a
    # value between the two, as an even split could) is read point by point: denoised too, each
    # point's crease test and tolerances its surroundings'; a plane, so nothing is a crease
    mixed = fastfeat.detect(_plane_cloud(40_000, lambda x: np.where(x < 0.35, 0.02, 0.07)))
    assert 0.09 < mixed.noise_sigma / mixed.spacing < 0.13
    assert mixed.denoise_neighbors >= 8 and mixed.distance_estimate == "plane" and mixed.local_noise
    assert mixed.is_feature.mean() < 0.005
    # below 0.04 spacings read (QUADRIC_LOCAL_NOISE) nothing is denoised; 0.048 is, point by point
    faint = fastfeat.detect(_plane_cloud(40_000, lambda x: np.where(x < 0.35, 0.004, 0.022)))
    assert faint.denoise_neighbors == 0 and not faint.local_noise and "denoise" not in faint.timings
    assert faint.noise_sigma < 0.04 * faint.spacing
    above = fastfeat.detect(_plane_cloud(40_000, lambda x: np.where(x < 0.35, 0.005, 0.03)))
    assert above.denoise_neighbors >= 8 and above.local_noise and above.is_feature.mean() < 0.005
    # Gaussian noise of 0.1 spacings on a CAD part reads alike too
    v, f = datasets.load_mesh(__import__("conftest").shared_file("casting.off"))
    light = fastfeat.detect(datasets.sample_mesh(v, f, 30000, seed=1, noise=0.1).points)
    assert light.denoise_neighbors >= 8 and light.distance_estimate == "plane"


def test_range_noise_is_read_point_by_point():
    # a scanner's range noise: along the rays from one viewpoint, so along the normal it differs from
    # face to face with the incidence angle and does not read alike; with the cloud's one tolerance
    # (and the radius) this part scored 0.54 at default parameters, 0.69 at its best threshold
    s = datasets.sample_mesh(*datasets.convex_polyhedron_mesh(seed=1), 30000, noise=0.3, noise_model="range",
                             seed=1)
    truth = s.edge_distance <= 2 * s.spacing
    res = fastfeat.detect(s.points)
    assert res.local_noise and res.denoise_neighbors > 0
    f1 = mask_scores(res.is_feature, truth)["f1"]
    assert f1 >= 0.8 and best_threshold(res.filtered, truth)[0] - f1 <= 0.03


def test_auto_on_real_scans():
    from fastfeat.io import read_points
    conftest = __import__("conftest")
    for name, local in [("autzen_trim.las", True), ("ahn3_cropped_2.laz", True),
                        ("sample_c.las", False)]:  # sample_c: building scans, noise alike
        res = fastfeat.detect(read_points(conftest.shared_file("scans/" + name)).xyz)
        assert res.distance_estimate == "plane" and res.local_noise == local, name
    # AHN3: roofs' edges and ridges, not the ground (with the cloud's one tolerance the plane test read
    # rough ground as creases; the radius flagged 11.7% of it)
    c = read_points(conftest.shared_file("scans/ahn3_cropped_2.laz"))
    cls = np.asarray(c.fields["classification"])
    flagged = fastfeat.detect(c.xyz).is_feature
    assert flagged.mean() < 0.2
    assert flagged[cls == 2].mean() < 0.07 and flagged[cls == 6].mean() > 3 * flagged[cls == 2].mean()


def test_plane_threshold_follows_the_noise():
    from fastfeat.thresholds import plane_threshold
    p = fastfeat.Parameters()
    # without a unit from the sample: in mean spacings
    assert plane_threshold(0.0, 1.0) == plane_threshold(0.15, 1.0) == 2.15
    assert plane_threshold(0.4, 1.0) == pytest.approx(2.15 - 0.7 * 0.25)
    assert plane_threshold(2.0, 1.0) == plane_threshold(50.0, 1.0) == 1.5
    assert plane_threshold(0.8, 2.0) == pytest.approx(2.15 - 0.7 * 0.25)  # noise and Th scale with the spacing
    # an even sample: in-plane and density spacings agree, the unit is theirs
    assert plane_threshold(0.4, 1.1, 1.0, 1.0) == pytest.approx((2.15 - 0.7 * 0.25) / 1.1)
    assert fastfeat.resolve_threshold(p, 2.0, 9.0, plane=True, default=1.9) == pytest.approx(2 * 1.9)
    assert fastfeat.resolve_threshold(p, 2.0, 9.0, plane=True) == pytest.approx(2 * 2.15)
    assert fastfeat.resolve_threshold(p, 2.0, 9.0, plane=False) == 2 * 3.25
    # an explicit threshold is what the user asked for, whatever the default
    p = fastfeat.Parameters(feature_threshold=2.5)
    assert fastfeat.resolve_threshold(p, 2.0, 9.0, plane=True, default=1.9) == 5.0


def test_threshold_spacing_tells_jitter_from_sampling():
    from fastfeat.thresholds import threshold_spacing
    assert threshold_spacing(0.0, 0.0, 1.0) == threshold_spacing(0.1, 1.0, 0.0) == 0.0  # nothing read
    # in-plane jitter (isotropic noise) clumps an even sample: the density spacing, up to what
    # the noise explains (0.4 spacings: 1 + 1.05 x 0.35)
    assert threshold_spacing(0.4, 0.75, 1.0) == pytest.approx(1.0)
    assert threshold_spacing(0.4, 0.5, 1.0) == pytest.approx(0.5 * (1 + 1.05 * 0.35))
    # clumps without noise are the sampling's own (i.i.d.): the in-plane spacing; a grid too
    assert threshold_spacing(0.0, 1.0, 1.53) == 1.0
    assert threshold_spacing(0.3, 1.0, 0.8) == 1.0


def test_isotropic_noise_and_iid_samples_get_a_threshold_near_their_best():
    """The default threshold's unit follows what the sample's spacing means: isotropic noise
    (in-plane jitter) and i.i.d. samples read a mean spacing that the old schedule, in mean
    spacings, mistook (box with cylinder, 20k points at 0.4 spacings: isotropic 0.764 against a
    best of 0.858, i.i.d. 0.698 against 0.761; now 0.857 and 0.753)."""
    from fastfeat.metrics import best_threshold, f1_score
    v, f = datasets.box_cylinder_mesh()
    for kw in (dict(noise_model="isotropic"), dict(sampling="uniform")):
        s = datasets.sample_mesh(v, f, 20_000, seed=2, noise=0.4, **kw)
        res = fastfeat.detect(s.points)
        truth = s.edge_distance <= 2 * s.spacing
        best, _ = best_threshold(np.where(res.feature_type == 2, np.inf, res.filtered), truth)
        assert f1_score(res.is_feature, truth) >= best - 0.03, kw


def test_filter_settings_follow_the_distance_estimate_and_the_denoising():
    from fastfeat.tiles import detect_tiled
    v, f = datasets.box_cylinder_mesh()
    clean = datasets.sample_mesh(v, f, 6000, seed=5).points
    r = fastfeat.detect(clean)
    assert r.distance_estimate == "plane" and r.denoise_neighbors == 0
    assert np.array_equal(r.filtered, fastfeat.detect(clean, filter_sigma_range=2.5, filter_alpha=0.5).filtered)
    assert not np.array_equal(r.filtered, fastfeat.detect(clean, filter_sigma_range=1.0).filtered)
    assert np.array_equal(r.filtered, detect_tiled(clean, tile_points=2000).result.filtered)
    radius = fastfeat.detect(clean, distance_estimate="radius")
    assert np.array_equal(radius.filtered, fastfeat.detect(clean, distance_estimate="radius",
                                                           filter_sigma_range=1.0).filtered)
    noisy = datasets.sample_mesh(v, f, 6000, seed=5, noise=0.3).points
    r = fastfeat.detect(noisy)
    assert r.distance_estimate == "plane" and r.denoise_neighbors > 0
    assert np.array_equal(r.filtered, fastfeat.detect(noisy, filter_sigma_range=2.5, filter_alpha=0.7).filtered)
    assert not np.array_equal(r.filtered, fastfeat.detect(noisy, filter_alpha=0.5).filtered)
    assert np.array_equal(r.filtered, detect_tiled(noisy, tile_points=2000).result.filtered)
    assert r.filter_settings == (2.5, 0.7)
    paper = fastfeat.detect(noisy, method="paper")
    assert paper.params.filter_alpha is None and paper.filter_settings == (1.0, 0.5)  # resolved, not rewritten


def test_isolated_outliers_do_not_swing_the_spacing(fandisk_sample):
    # 2% of the points scattered over the bounding box: their nearest neighbours are ~8x the
    # median away, so the paper's plain mean grows 9%; 'robust' leaves out what is > 6x the median
    v, f = datasets.box_cylinder_mesh()
    s = datasets.sample_mesh(v, f, 30000, seed=3, noise=0.1, outliers=0.02)
    paper = fastfeat.detect(s.points, method="paper")
    robust = fastfeat.detect(s.points)
    assert paper.spacing > 1.08 * s.spacing
    assert robust.spacing < 1.05 * s.spacing
    nn = KDTree(s.points).query(s.points, k=2)[0][:, 1]
    assert paper.spacing == pytest.approx(nn.mean(), rel=1e-12)
    assert robust.spacing == pytest.approx(nn[nn <= 6 * np.median(nn)].mean(), rel=0.01)
    # Th in spacings is then the clean cloud's (F1 0.849 -> 0.875), and the plane estimate does
    # not take a lone outlier just off the plane for the far side of a crease (-> 0.907, best 0.930)
    assert f1_score(robust.is_feature, s.edge_distance <= 2 * s.spacing) >= 0.89
    # nothing on a clean sample is that far: the paper's mean, less a few corner points whose 32
    # neighbours the growth's scatter test reads as round (fandisk: 1e-5 of the mean)
    clean = fandisk_sample.points
    assert fastfeat.detect(clean).spacing == pytest.approx(fastfeat.detect(clean, method="paper").spacing, rel=1e-4)


def test_far_face_fit_spans_density_spacings_on_clumped_samples():
    """i.i.d. samples and isotropic noise clump the points: their mean spacing is well below their
    density's, and a far-face fit 2.5 mean spacings wide failed at gentle creases (convex
    polyhedron, 20k points: i.i.d. clean 0.825 against a best of 0.850, isotropic 0.4 spacings
    0.731 against 0.784; now 0.869 / 0.874 and 0.775 / 0.799)."""
    from fastfeat.metrics import best_threshold
    v, f = datasets.convex_polyhedron_mesh(seed=1)
    for kw, least in ((dict(sampling="uniform"), 0.85), (dict(noise_model="isotropic", noise=0.4), 0.75)):
        s = datasets.sample_mesh(v, f, 20_000, seed=2, **kw)
        res = fastfeat.detect(s.points)
        truth = s.edge_distance <= 2 * s.spacing
        best, _ = best_threshold(np.where(res.feature_type == 2, np.inf, res.filtered), truth)
        score = f1_score(res.is_feature, truth)
        assert score >= least and score >= best - 0.03, (kw, score, best)


@pytest.mark.parametrize("noise, most", [(0.0, 0.0), (0.3, 0.002), (0.6, 0.01)])
def test_a_smooth_torus_has_almost_no_features_under_noise(noise, most):
    # no sharp edge anywhere (tube radius ~20 spacings at 30k points, curvature of both signs):
    # every flag is false; the paper's method flags a third of it at 0.3 spacings, 94% at 0.6
    s = datasets.sample_mesh(*datasets.torus_mesh(), 30000, seed=0, noise=noise)
    assert fastfeat.detect(s.points).is_feature.mean() <= most
    if noise:
        assert fastfeat.detect(s.points, method="paper").is_feature.mean() > 0.2


def test_denser_sampling_does_not_turn_curved_faces_into_features(monkeypatch):
    # fandisk with a 30x density ratio, clean: where the sampling is denser the nearest off-plane
    # neighbour sits a smaller sampling gap past where a curved face leaves the plane; without the
    # gap term 17% of the densest fifth's points far (> 6 spacings) from any crease were flagged
    from fastfeat import plane_estimate, support

    v, f = datasets.load_mesh(__import__("conftest").shared_file("fandisk.off"))
    s = datasets.sample_mesh(v, f, 40000, seed=0, density_ratio=30.0)
    truth = s.edge_distance <= 2 * s.spacing
    nn = fastfeat.neighbors(s.points, 1)[1][:, 0]
    far_dense = (s.edge_distance > 6 * s.spacing) & (nn <= np.quantile(nn, 0.2))
    monkeypatch.setattr(plane_estimate, "PLANE_RISE", 0.0)  # the gap alone (the minimum rise helps there too,
    monkeypatch.setattr(support, "SUPPORT_SEED", 0.0)  # and so does the zero-set support)
    r = fastfeat.detect(s.points)
    monkeypatch.setattr(plane_estimate, "PLANE_GAP", 0.0)
    plain = fastfeat.detect(s.points)
    assert r.is_feature[far_dense].mean() < 0.07 < 0.12 < plain.is_feature[far_dense].mean()
    assert f1_score(r.is_feature, truth) > f1_score(plain.is_feature, truth) + 0.04


def test_a_gentle_bend_is_no_crease_on_clean_clouds(monkeypatch):
    # a turned part whose profile turns by 25 degrees twice (no sharp edge at 30): without the
    # minimum rise the plane estimate reads the bends as creases
    from fastfeat import plane_estimate, support

    v, f = datasets.lathe_mesh(seed=2)
    s = datasets.sample_mesh(v, f, 30000, seed=0)
    bends = datasets.sample_mesh(v, f, 30000, seed=0, angle=20.0).edge_distance
    gentle = (bends <= 2 * s.spacing) & (s.edge_distance > 4 * s.spacing)
    truth = s.edge_distance <= 2 * s.spacing
    monkeypatch.setattr(support, "SUPPORT_SEED", 0.0)  # the rise alone (the zero-set support helps too)
    r = fastfeat.detect(s.points)
    monkeypatch.setattr(plane_estimate, "PLANE_RISE", 0.0)
    plain = fastfeat.detect(s.points)
    assert gentle.sum() > 1000
    assert r.is_feature[gentle].mean() < 0.05 < 0.07 < plain.is_feature[gentle].mean()
    assert f1_score(r.is_feature, truth) > f1_score(plain.is_feature, truth) + 0.02
    assert r.denoise_neighbors == 0  # clean: the rise applies; denoised clouds keep tau alone


def test_lattice_steps_find_las_rounding_and_nothing_else():
    from fastfeat.noise import lattice_steps, rounding_sigma
    rng = np.random.default_rng(3)
    cont = rng.random((5000, 3)) * 100
    np.testing.assert_array_equal(lattice_steps(cont), 0.0)
    # LAS-style: UTM offsets plus integers times 0.01 in x and y, 0.001 in z
    ints = rng.integers(0, 20_000, (5000, 3))
    las = np.array([512_345.0, 5_701_234.0, 12.0]) + ints * np.array([0.01, 0.01, 0.001])
    np.testing.assert_allclose(lattice_steps(las), [0.01, 0.01, 0.001], rtol=1e-6)
    assert rounding_sigma(las) == pytest.approx(np.sqrt((2 * 0.01 ** 2 + 0.001 ** 2) / 3 / 12), rel=1e-6)
    # one axis continuous, one with too few values
    mixed = np.column_stack([las[:, 0], cont[:, 1], np.round(cont[:, 2] / 50) * 50])
    got = lattice_steps(mixed)
    assert got[0] == pytest.approx(0.01, rel=1e-6) and got[1] == 0.0 and got[2] == 0.0


def test_coordinates_rounded_to_half_a_spacing_read_as_alike_noise():
    # rounding is zero along axis-aligned faces and ~step/sqrt(12) on oblique ones: not alike by
    # the quantiles, but storage noise; a turned part's cones and cylinders then keep the plane
    # estimate, not the radius, whose threshold misses them
    v, f = datasets.lathe_mesh(seed=1)
    s = datasets.sample_mesh(v, f, 40_000, seed=1)
    step = 0.5 * s.spacing
    pts = np.round(s.points / step) * step
    truth = s.edge_distance <= 2 * s.spacing
    res = fastfeat.detect(pts)
    assert res.distance_estimate == "plane"
    radius = fastfeat.detect(pts, distance_estimate="radius")
    f1 = mask_scores(res.is_feature, truth)["f1"]
    assert f1 > 0.85 and f1 > mask_scores(radius.is_feature, truth)["f1"] + 0.05
    # the same sample unrounded is untouched by the rule
    assert fastfeat.detect(s.points).distance_estimate == "plane"


def test_rounding_floors_the_noise_where_exact_faces_read_none():
    # a prism's top and bottom are axis-aligned, so rounding leaves them exact and the median sample
    # reads no noise; the walls' rounding error must still be tolerated, not read as creases
    v, f = datasets.prism_mesh(seed=1)
    s = datasets.sample_mesh(v, f, 40_000, seed=1)
    step = 0.5 * s.spacing
    res = fastfeat.detect(np.round(s.points / step) * step)
    assert res.noise_sigma >= step / np.sqrt(12) * 0.99 and res.distance_estimate == "plane"
    assert mask_scores(res.is_feature, s.edge_distance <= 2 * s.spacing)["f1"] > 0.85


def test_a_rasters_grid_is_sampling_not_rounding():
    # points on a 1-unit x/y grid (a raster: one point a node) with mixed roughness in z: the grid
    # step is the spacing itself, so the lattice rule leaves the reading as it is (not alike: read
    # point by point)
    side = 200
    gx, gy = np.meshgrid(np.arange(side, dtype=float), np.arange(side, dtype=float))
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    rng = np.random.default_rng(0)
    z = rng.normal(size=len(xy)) * np.where(xy[:, 0] < 0.35 * side, 0.04, 0.14)
    res = fastfeat.detect(np.column_stack([xy, z]))
    assert 0.09 < res.noise_sigma / res.spacing < 0.15
    assert res.local_noise and res.denoise_neighbors >= 8


def test_a_stray_point_fires_no_feature(monkeypatch):
    # the paper's h = 0 where the test fires at k_min is also what a stray does: among a surface
    # point's 8 neighbours it lifts a/c over T, and in open space it fires among the strays around it
    from fastfeat import support

    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 20_000, seed=5, outliers=0.03)
    truth = s.edge_distance <= 2 * s.spacing
    beside = ~s.outlier & ~truth & s.outlier[KDTree(s.points).query(s.points, k=9)[1][:, 1:]].any(axis=1)
    res = fastfeat.detect(s.points)
    monkeypatch.setattr(support, "FIRST_FIRE_UNITS", 0.0)  # the paper's rule
    every = fastfeat.detect(s.points)
    assert beside.sum() > 300
    assert res.is_feature[beside].mean() < 0.7 * every.is_feature[beside].mean()  # 0.26 vs 0.47
    assert res.is_feature[s.outlier].mean() < 0.3 * every.is_feature[s.outlier].mean()  # 0.04 vs 0.30
    assert f1_score(res.is_feature, truth) > f1_score(every.is_feature, truth) + 0.03  # 0.924 vs 0.864
    # at a crease the plane estimate agrees with the firing: nearly every such point keeps h = 0
    clean = datasets.sample_mesh(v, f, 20_000, seed=5)
    monkeypatch.undo()
    zero = fastfeat.detect(clean.points).distance == 0
    monkeypatch.setattr(support, "FIRST_FIRE_UNITS", 0.0)
    zero_every = fastfeat.detect(clean.points).distance == 0
    assert zero_every.sum() > 500 and np.all(zero <= zero_every) and zero.sum() >= 0.95 * zero_every.sum()


def test_strays_do_not_widen_the_threshold():
    # the threshold's unit is the in-plane spacing of the noise sample; strays in open space have
    # one too (their neighbours' "tangent plane"), 10% of them widened it by 10%: left out as scatter
    v, f = datasets.box_cylinder_mesh()
    clean = datasets.sample_mesh(v, f, 30_000, seed=2)
    s = datasets.sample_mesh(v, f, 30_000, seed=2, outliers=0.1)
    th_clean = fastfeat.detect(clean.points).threshold
    th = fastfeat.detect(s.points).threshold
    assert abs(th / th_clean - 1) < 0.04


def test_volumetric_scatter_does_not_set_the_spacing():
    # an even grid of spacing 1 beside a dense volumetric clump (a crown, a cloud of strays): the
    # clump's nearest distances (~0.2) are not the surface's, and 'robust' leaves its points out
    from fastfeat.tiles import detect_tiled
    g = np.arange(60.0)
    grid = np.column_stack([np.repeat(g, 60), np.tile(g, 60), np.zeros(3600)])
    clump = np.random.default_rng(4).uniform(0, 4, size=(2000, 3)) + [80.0, 30.0, 0.0]
    pts = np.vstack([grid, clump])
    paper = fastfeat.detect(pts, method="paper")
    robust = fastfeat.detect(pts)
    nn = KDTree(pts).query(pts, k=2)[0][:, 1]
    assert paper.spacing == pytest.approx(nn.mean(), rel=1e-12) and paper.spacing < 0.8
    assert (robust.feature_type[3600:] == 2).mean() > 0.9 and not (robust.feature_type[:3600] == 2).any()
    # the grid's 1, less the clump points the growth's test did not type scatter (18%: the type is
    # voted over the filter's rows later, 96%)
    assert 0.9 < robust.spacing <= 1.0
    assert robust.spacing == detect_tiled(pts, tile_points=1500).result.spacing  # in tiles too
    # nothing but scatter (a volume, every point typed so): the mean over every point, not none
    cube = np.random.default_rng(5).uniform(0, 10, size=(3000, 3))
    r = fastfeat.detect(cube, scatter_threshold=0.01)
    assert (r.feature_type == 2).all()
    nn = KDTree(cube).query(cube, k=2)[0][:, 1]
    assert r.spacing == pytest.approx(nn.mean(), rel=1e-12)


@pytest.mark.parametrize("band", [1.0, 1.5, 3.0])
def test_feature_band_matches_the_default_threshold_to_the_truth_convention(fandisk_sample, band):
    # scored against "within b spacings" the best Th is about Th(2) x (1 + 0.375 (b - 2)), not b:
    # fandisk 40k at b = 1 / 1.5 / 3, the band-2 default 0.655 / 0.849 / 0.792, Th = b spacings
    # 0.849 / 0.903 / 0.977, feature_band=b 0.854 / 0.931 / 0.971, the best 0.869 / 0.932 / 0.977
    s = fandisk_sample
    truth = s.edge_distance <= band * s.spacing
    default = fastfeat.detect(s.points)
    matched = fastfeat.detect(s.points, feature_band=band)
    assert matched.threshold == pytest.approx(default.threshold * (1 + 0.375 * (band - 2)), rel=1e-12)
    np.testing.assert_array_equal(matched.filtered, default.filtered)  # only Th moves
    if band == 1.0:  # and in tiles alike
        from fastfeat.tiles import detect_tiled
        tiled = detect_tiled(s.points, tile_points=15_000, feature_band=band).result
        assert tiled.threshold == matched.threshold and np.array_equal(tiled.is_feature, matched.is_feature)
    best, _ = best_threshold(np.where(matched.feature_type == 2, np.inf, matched.filtered), truth)
    f1 = f1_score(matched.is_feature, truth)
    assert f1 >= best - 0.03
    assert f1 > f1_score(default.is_feature, truth) + 0.02
    assert f1 >= f1_score(fastfeat.detect(s.points, feature_threshold=band).is_feature, truth) - 0.01


def test_samples_along_a_line_are_left_out_of_the_alike_test():
    from fastfeat.noise import noise_statistic

    rng = np.random.default_rng(0)
    n = 4000
    plane = rng.chisquare(10, n) / 10  # a/k of Gaussian noise: alike
    values = np.column_stack([plane, plane, plane, np.zeros(n)])
    assert noise_statistic(values).homogeneous
    line = rng.random(n) < 0.25  # a quarter along a line, their plane reading low
    values[line, 2] *= 0.3
    values[line, 3] = 1.0
    assert noise_statistic(values).homogeneous and noise_statistic(values).line_share > 0.2
    values[:, 3] = 1.0  # every sample along a line: all of them are read
    assert not noise_statistic(values).homogeneous
    # a cube scanned in lines 3 spacings apart, Gaussian noise: one tolerance for the whole cloud (with
    # the line samples in, it read unalike and followed each point's noise)
    v, f = datasets.cube_mesh()
    s = datasets.sample_mesh(v, f, 20000, seed=1, noise=0.2, sampling="scanlines", line_ratio=3)
    r = fastfeat.detect(s.points)
    assert r.denoise_neighbors >= 8 and not r.local_noise
