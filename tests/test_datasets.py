"""Generated CAD shapes and their ground truth."""
import numpy as np
import pytest
from pykdtree.kdtree import KDTree

import fastfeat
from fastfeat.metrics import best_threshold, mask_scores
from fastfeat import datasets as ds


def _signed_volume(v, f):
    return np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0


@pytest.mark.parametrize("seed", range(8))
def test_convex_polyhedron_is_a_closed_convex_solid_with_sharp_edges(seed):
    v, f = ds.convex_polyhedron_mesh(faces=12, seed=seed)
    assert v.shape == (20, 3) and f.shape == (36, 3)  # 2F - 4 corners, fans of the 12 polygons
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # closed, no edge used more than twice
    assert _signed_volume(v, f) > 0  # outward triangles
    normals, _ = ds.face_normals(v, f)
    for n, t in zip(normals, f):  # convex: every corner on the inner side of every face
        assert np.all((v - v[t[0]]) @ n <= 1e-9)
    assert np.all(np.linalg.norm(v, axis=1) > 1.0 - 1e-9)  # planes tangent to the unit sphere
    assert len(ds.sharp_edges(v, f)) == 30  # 3F - 6 polygon edges, all at least 35 degrees


@pytest.mark.parametrize("major, minor, segments", [(1.0, 0.3, 192), (2.0, 0.5, 64)])
def test_torus_is_a_closed_smooth_surface_of_the_right_area(major, minor, segments):
    v, f = ds.torus_mesh(major, minor, segments)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2) and _signed_volume(v, f) > 0
    # facets 360 / segments apart around the axis, four times that around the tube
    tube_step = 360.0 / (segments // 4)
    assert len(ds.sharp_edges(v, f, angle=tube_step * 1.01)) == 0
    assert len(ds.sharp_edges(v, f, angle=tube_step * 0.99)) > 0
    # every vertex at the tube's radius from the centre line
    ring = np.hypot(v[:, 0], v[:, 1])
    np.testing.assert_allclose(np.hypot(ring - major, v[:, 2]), minor)
    area = ds.face_normals(v, f)[1].sum()  # the inscribed facets fall short of 4 pi^2 R r by under 1%
    assert 0.99 * 4 * np.pi ** 2 * major * minor < area < 4 * np.pi ** 2 * major * minor
    s = ds.sample_mesh(v, f, 2000, seed=0)
    assert np.all(np.isinf(s.edge_distance)) and np.all(np.isnan(s.edge_angle))


def test_convex_polyhedron_is_reproducible_and_seeded():
    a = ds.convex_polyhedron_mesh(seed=3)
    b = ds.convex_polyhedron_mesh(seed=3)
    c = ds.convex_polyhedron_mesh(seed=4)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    assert ds.generated_mesh("convex", seed=3)[0].shape == a[0].shape


@pytest.mark.parametrize("make, kwargs, message", [
    (ds.convex_polyhedron_mesh, {"faces": 3}, "faces"),
    (ds.convex_polyhedron_mesh, {"min_angle": 70}, "min_angle"),
    (ds.convex_polyhedron_mesh, {"faces": 40, "min_angle": 40}, "cannot place 40 face normals"),
    (ds.lathe_mesh, {"segments": 8}, "segments"),
    (ds.prism_mesh, {"seed": 1.5}, "seed"),
    (ds.prism_mesh, {"fillet": -0.1}, "fillet"),
    (ds.prism_mesh, {"fillet": float("nan")}, "fillet"),
    (ds.generated_mesh, {"name": "sphere"}, "'convex', 'lathe', 'prism'"),
    (ds.torus_mesh, {"minor": 1.0}, "minor < major"),
    (ds.torus_mesh, {"minor": 0.0}, "minor < major"),
    (ds.torus_mesh, {"major": float("inf")}, "minor < major"),
    (ds.torus_mesh, {"segments": 32}, "segments"),
    (ds.torus_mesh, {"segments": 100.0}, "segments"),
])
def test_generated_shapes_name_the_bad_argument(make, kwargs, message):
    with pytest.raises(ValueError, match=message):
        make(**kwargs)


def test_features_found_on_a_convex_polyhedron():
    v, f = ds.convex_polyhedron_mesh(seed=1)
    s = ds.sample_mesh(v, f, 30_000, seed=0)
    truth = s.edge_distance <= 2 * s.spacing
    r = fastfeat.detect(s.points)
    # what is flagged is on an edge; the gentler (35-50 degree) creases are found only in part
    # at the default Th (recall ~0.5), the distance estimate 'plane' finds far more of them
    assert mask_scores(r.is_feature, truth)["precision"] > 0.9
    assert best_threshold(r.filtered, truth)[0] > 0.7
    plane = fastfeat.detect(s.points, distance_estimate="plane", feature_threshold=2.0)
    assert best_threshold(plane.filtered, truth)[0] > 0.88


@pytest.mark.parametrize("sampling", ["poisson", "uniform"])
def test_density_ratio_thins_the_sample_along_the_longest_axis(sampling):
    v, f = ds.cube_mesh()
    v = v * [3.0, 1.0, 1.0]  # x is the longest axis
    plain = ds.sample_mesh(v, f, 20_000, seed=2, sampling=sampling)
    same = ds.sample_mesh(v, f, 20_000, seed=2, sampling=sampling, density_ratio=1.0)
    np.testing.assert_array_equal(plain.points, same.points)
    s = ds.sample_mesh(v, f, 20_000, seed=2, sampling=sampling, density_ratio=9.0)
    assert abs(len(s.points) - 20_000) < 600
    x = s.points[:, 0] / 3.0
    side = (x > 1e-9) & (x < 1 - 1e-9)  # the four long faces, not the two ends
    # samples per unit area fall 9x from one end to the other, log-linearly: 9^(1/3) per third
    counts = np.histogram(x[side], bins=3, range=(0, 1))[0]
    np.testing.assert_allclose(counts[:-1] / counts[1:], 9 ** (1 / 3), rtol=0.1)
    # and the spacing widens with the square root (slab centres 0.9 apart: 9^0.45)
    nn = KDTree(s.points).query(s.points, k=2)[0][:, 1]
    assert nn[side & (x > 0.9)].mean() / nn[side & (x < 0.1)].mean() == pytest.approx(9 ** 0.45, rel=0.12)
    for bad in (0.5, np.nan, np.inf):
        with pytest.raises(ValueError, match="density_ratio"):
            ds.sample_mesh(v, f, 1000, density_ratio=bad)


def _lines_across(points, direction, gap):
    """Positions across ``direction`` (in the z = 0 plane) and a line label per point: a new
    line wherever sorted positions jump by more than ``gap``."""
    across = np.cross([0.0, 0.0, 1.0], direction)
    pos = points @ across
    order = np.argsort(pos)
    label = np.empty(len(pos), np.int64)
    label[order] = np.cumsum(np.r_[0, np.diff(pos[order]) > gap])
    return pos, label


@pytest.mark.parametrize("ratio", [1.5, 3.0, 5.0])
def test_scanlines_lie_on_evenly_spaced_parallel_lines(ratio):
    # a flat square: its samples lie on straight parallel lines at least `ratio` along-line
    # spacings apart (ratio / |u_t| for a direction u at an angle to the plane), evenly spaced
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    s = ds.sample_mesh(v, f, 5_000, sampling="scanlines", line_ratio=ratio, seed=3)
    assert 4_500 <= len(s.points) <= 5_000
    np.testing.assert_array_equal(s.normals, np.tile([0.0, 0.0, 1.0], (len(s.points), 1)))
    # most nearest neighbours lie along the lines: their offsets' mean doubled angle
    i = KDTree(s.points).query(s.points, k=2)[1][:, 1]
    off = s.points[i] - s.points
    theta = 0.5 * np.angle(np.exp(2j * np.arctan2(off[:, 1], off[:, 0])).mean())
    gap = 0.5 * ratio * s.spacing
    _, label = _lines_across(s.points, np.array([np.cos(theta), np.sin(theta), 0.0]), gap)
    # refined: the principal axis of the points' scatter within their lines
    within = s.points - np.array([s.points[label == k].mean(axis=0) for k in range(label.max() + 1)])[label]
    direction = np.linalg.eigh(within.T @ within)[1][:, 2]
    pos, label = _lines_across(s.points, direction, gap)
    centre = np.array([pos[label == k].mean() for k in range(label.max() + 1)])
    assert np.abs(pos - centre[label]).max() < 1e-9  # straight lines
    np.testing.assert_allclose(np.diff(centre), np.diff(centre).mean(), rtol=1e-6)  # evenly spaced
    assert np.diff(centre).min() >= 0.95 * ratio * s.spacing
    # nearly all points' nearest neighbour is on their own line
    assert np.mean(label[i] == label) > 0.97
    same = ds.sample_mesh(v, f, 5_000, sampling="scanlines", line_ratio=ratio, seed=3)
    np.testing.assert_array_equal(s.points, same.points)


@pytest.mark.parametrize("kwargs, message", [
    (dict(sampling="scanlines", line_ratio=0.5), "line_ratio"),
    (dict(sampling="scanlines", line_ratio=np.nan), "line_ratio"),
    (dict(sampling="poisson", line_ratio=3.0), "line_ratio applies only"),
    (dict(sampling="scanlines", density_ratio=4.0), "density_ratio"),
])
def test_scanline_arguments_are_checked(kwargs, message):
    v, f = ds.cube_mesh()
    with pytest.raises(ValueError, match=message):
        ds.sample_mesh(v, f, 1000, **kwargs)


def test_scanline_sample_scores_against_the_truth():
    # a cube cut into scan lines 1.5 along-line spacings apart carries the exact truth, and
    # fastfeat finds its edges (F1 0.91-0.95 over seeds 1-3; 0.81-0.85 at 2, README: scan lines)
    v, f = ds.cube_mesh()
    s = ds.sample_mesh(v, f, 20_000, sampling="scanlines", line_ratio=1.5, seed=1)
    edges = ds.sharp_edges(v, f)
    np.testing.assert_array_equal(s.edge_distance, ds.distance_to_segments(s.points, v[edges[:, 0]], v[edges[:, 1]]))
    truth = s.edge_distance <= 2.0 * s.spacing
    assert mask_scores(fastfeat.detect(s.points).is_feature, truth)["f1"] > 0.85


def _closed_and_outward(v, f):
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return np.all(counts == 2) and _signed_volume(v, f) > 0


def _turns(points):
    """Turning angles (degrees) at the inner corners of an open 2-D polyline."""
    d = np.diff(points, axis=0)
    a = np.arctan2(d[:, 1], d[:, 0])
    return np.degrees(np.abs((np.diff(a) + np.pi) % (2 * np.pi) - np.pi))


@pytest.mark.parametrize("seed", range(6))
def test_lathe_part_is_closed_and_its_sharp_rings_are_the_profile_turns(seed):
    v, f = ds.lathe_mesh(seed=seed, segments=64)
    assert _closed_and_outward(v, f)
    profile = v[(np.abs(v[:, 1]) < 1e-12) & (v[:, 0] >= 0)][:, [0, 2]]  # the theta = 0 vertices, in order
    assert profile[0, 0] == 0 and profile[-1, 0] == 0 and np.all(np.diff(profile[:, 1]) >= 0)
    sharp = int(np.count_nonzero(_turns(profile) > 30.0))
    assert len(ds.sharp_edges(v, f)) == 64 * sharp and sharp >= 2  # a ring of 64 edges per sharp turn
    assert np.array_equal(ds.generated_mesh("lathe", seed=seed)[0][:, 2].max(), v[:, 2].max())


@pytest.mark.parametrize("seed", range(6))
def test_prism_is_closed_and_its_sharp_edges_are_the_rims_and_the_sharp_corners(seed):
    v, f = ds.prism_mesh(seed=seed)
    n = (len(v) - 2) // 2
    assert f.shape == (4 * n, 3) and _closed_and_outward(v, f)
    corners = v[2:2 + n, :2]
    ring = np.vstack([corners[-1], corners, corners[0]])
    sharp_corners = int(np.count_nonzero(_turns(ring) > 30.0))
    assert len(ds.sharp_edges(v, f)) == 2 * n + sharp_corners
    assert np.array_equal(ds.generated_mesh("prism", seed=seed)[0], v)


def _cross2(a, b):
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("fillet", [0.02, 0.1, 1.0])
def test_filleted_prism_has_only_its_rims_sharp_and_keeps_the_outline(seed, fillet):
    v0, _ = ds.prism_mesh(seed=seed)
    v, f = ds.prism_mesh(seed=seed, fillet=fillet)
    n = (len(v) - 2) // 2
    assert f.shape == (4 * n, 3) and _closed_and_outward(v, f)
    outline = v[2:2 + n, :2]
    ring = np.vstack([outline[-1], outline, outline[0]])
    assert _turns(ring).max() <= 5.625 + 1e-9  # fillets of facets 16 per right angle: no sharp vertical edge
    assert len(ds.sharp_edges(v, f)) == 2 * n  # the rims alone
    # star-shaped about the axis (the caps' fans stay flat) and inside the sharp outline's corners
    assert np.all(_cross2(outline, np.roll(outline, -1, axis=0)) > 0)
    assert np.hypot(*outline.T).max() <= np.hypot(*v0[2:, :2].T).max() + 1e-12
    assert np.allclose(v[:, 2].max(), v0[:, 2].max())
    # the fillets are arcs of radius at most `fillet`: three consecutive points of one arc lie on it
    # (a triple reaching into a straight side lies on a wider circle; there are two per corner)
    a, b, c = outline, np.roll(outline, -1, axis=0), np.roll(outline, -2, axis=0)
    area2 = np.abs(_cross2(b - a, c - a))
    circum = np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1) * np.linalg.norm(c - a, axis=1) / (
        2 * area2)
    corners = (len(v0) - 2) // 2
    assert np.count_nonzero(circum <= fillet * (1 + 1e-6)) >= n - 2 * corners


def test_lathe_part_is_seeded():
    a, b, c = (ds.lathe_mesh(seed=s)[0] for s in (2, 2, 3))
    assert np.array_equal(a, b) and not (a.shape == c.shape and np.array_equal(a, c))


def test_features_found_on_a_turned_part_at_the_default_threshold():
    # cylinders, cones and a gentle (22 degree) turn that is no feature: the default threshold is
    # within 0.03 of the best one, and the curved faces are not flagged
    v, f = ds.lathe_mesh(seed=0)
    s = ds.sample_mesh(v, f, 30_000, seed=0)
    truth = s.edge_distance <= 2 * s.spacing
    r = fastfeat.detect(s.points)
    f1 = mask_scores(r.is_feature, truth)["f1"]
    assert f1 > 0.9 and f1 > best_threshold(r.filtered, truth)[0] - 0.03
    assert np.mean(r.is_feature[s.edge_distance > 6 * s.spacing]) < 0.01


def test_range_noise_runs_along_the_rays_from_the_viewpoint():
    v, f = ds.cube_mesh()
    clean = ds.sample_mesh(v, f, 5000, seed=4)
    view = np.array([3.0, -2.0, 4.0])
    s = ds.sample_mesh(v, f, 5000, seed=4, noise=0.3, noise_model="range", viewpoint=view)
    move = s.points - clean.points
    ray = clean.points - view
    ray /= np.linalg.norm(ray, axis=1)[:, None]
    along = np.einsum("ij,ij->i", move, ray)
    np.testing.assert_allclose(move, along[:, None] * ray, atol=1e-12)  # only along the ray
    assert np.std(along) == pytest.approx(0.3 * clean.spacing, rel=0.05)
    # along the normal, the incidence angle's cosine of it: the cube's faces read different noise
    normal_part = np.abs(np.einsum("ij,ij->i", move, clean.normals))
    per_face = [normal_part[np.abs(clean.normals[:, a]) > 0.5].std() for a in range(3)]
    assert max(per_face) > 1.3 * min(per_face)
    # the default viewpoint is outside the part too; a viewpoint inside it is refused
    assert ds.sample_mesh(v, f, 500, noise=0.3, noise_model="range").points.shape == (500, 3)
    with pytest.raises(ValueError, match="viewpoint"):
        ds.sample_mesh(v, f, 500, noise=0.3, noise_model="range", viewpoint=(0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match="viewpoint"):
        ds.sample_mesh(v, f, 500, noise=0.3, noise_model="range", viewpoint=(1.0, np.nan, 2.0))


@pytest.mark.parametrize("distribution, kurtosis", [("gaussian", 0.0), ("laplace", 3.0), ("student-t", None),
                                                    ("uniform", -1.2)])
def test_noise_distributions_keep_the_standard_deviation(distribution, kurtosis):
    v, f = ds.cube_mesh()
    clean = ds.sample_mesh(v, f, 20_000, seed=5)
    s = ds.sample_mesh(v, f, 20_000, seed=5, noise=0.3, noise_distribution=distribution)
    along = np.einsum("ij,ij->i", s.points - clean.points, clean.normals)
    z = along / (0.3 * clean.spacing)
    assert np.std(z) == pytest.approx(1.0, rel=0.1 if distribution == "student-t" else 0.03)
    excess = np.mean(z ** 4) / np.mean(z ** 2) ** 2 - 3.0
    if kurtosis is None:  # t(3): infinite kurtosis; its tails reach far beyond a Gaussian's
        assert np.mean(np.abs(z) > 4.0) > 20 * 6.3e-5
    else:
        assert excess == pytest.approx(kurtosis, abs=0.4)
    if distribution == "uniform":  # bounded: nothing beyond sqrt(3) standard deviations
        assert np.abs(z).max() <= np.sqrt(3.0) + 1e-9
    with pytest.raises(ValueError, match="noise_distribution"):
        ds.sample_mesh(v, f, 500, noise=0.3, noise_distribution="cauchy")


def test_distance_to_segments_is_exact():
    import naive

    rng = np.random.default_rng(11)
    a, b = rng.random((40, 3)), rng.random((40, 3))
    pts = rng.random((500, 3)) * 1.4 - 0.2
    np.testing.assert_allclose(ds.distance_to_segments(pts, a, b), naive.segment_distance(pts, a, b),
                               rtol=0, atol=1e-12)


def test_distance_to_segments_names_the_nearest_segment():
    import naive

    rng = np.random.default_rng(12)
    a, b = rng.random((40, 3)), rng.random((40, 3))
    pts = rng.random((500, 3)) * 1.4 - 0.2
    d, i = ds.distance_to_segments(pts, a, b, return_index=True)
    all_d = naive.segment_distances(pts, a, b)
    np.testing.assert_array_equal(d, ds.distance_to_segments(pts, a, b))
    np.testing.assert_allclose(all_d[np.arange(len(pts)), i], all_d.min(axis=1), rtol=0, atol=1e-12)
    d, i = ds.distance_to_segments(pts, a[:0], b[:0], return_index=True)
    assert np.all(np.isinf(d)) and np.all(i == -1)


def _regular_prism(sides, height=2.0):
    """A prism over a regular polygon: its vertical edges turn by 360 / sides degrees, its rims
    by 90."""
    t = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = np.column_stack([np.cos(t), np.sin(t)])
    v = np.vstack([np.column_stack([ring, np.zeros(sides)]), np.column_stack([ring, np.full(sides, height)]),
                   [[0.0, 0.0, 0.0], [0.0, 0.0, height]]])
    i = np.arange(sides)
    j = (i + 1) % sides
    f = np.concatenate([np.column_stack([i, j, sides + j]), np.column_stack([i, sides + j, sides + i]),
                        np.column_stack([np.full(sides, 2 * sides), j, i]),
                        np.column_stack([np.full(sides, 2 * sides + 1), sides + i, sides + j])])
    return v, f


@pytest.mark.parametrize("sides", [5, 8, 11])
def test_edge_angles_are_the_dihedral_angles(sides):
    import naive

    v, f = _regular_prism(sides)
    e = ds.sharp_edges(v, f, angle=10.0)
    got = ds.edge_angles(v, f, e)
    assert len(e) == 3 * sides
    np.testing.assert_allclose(got, [naive.dihedral_angle(v, f, x) for x in e], atol=1e-9)
    vertical = (v[e[:, 0], 2] != v[e[:, 1], 2])
    np.testing.assert_allclose(got[vertical], 360.0 / sides, atol=1e-9)
    np.testing.assert_allclose(got[~vertical], 90.0, atol=1e-9)
    np.testing.assert_array_equal(ds.edge_angles(v, f, e[:, ::-1]), got)  # either order
    # the flat fan edges are edges too; a pair that is not one is named
    assert ds.edge_angles(v, f, [[2 * sides, 0]])[0] == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match=r"edges: \(0, 2\) is not an edge"):
        ds.edge_angles(v, f, [[0, 2]])
    # a sheet's boundary has one face: nan
    square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
    assert np.isnan(ds.edge_angles(*square, [[0, 1]])[0]) and ds.edge_angles(*square, [[0, 2]])[0] == 0.0


def test_samples_know_the_angle_of_their_nearest_edge():
    import naive

    v, f = _regular_prism(8, height=1.0)
    s = ds.sample_mesh(v, f, 4_000, seed=3, outliers=0.05)  # no noise: points are where truth is measured
    e = ds.sharp_edges(v, f)
    all_d = naive.segment_distances(s.points, v[e[:, 0]], v[e[:, 1]])
    angle = ds.edge_angles(v, f, e)
    nearest = all_d.argmin(axis=1)
    clear = np.sort(all_d, axis=1)[:, 1] - all_d.min(axis=1) > 1e-9  # no tie between two edges
    np.testing.assert_allclose(s.edge_angle[clear], angle[nearest[clear]], atol=1e-9)
    assert set(np.round(np.unique(s.edge_angle), 6)) == {45.0, 90.0}
    square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
    assert np.all(np.isnan(ds.sample_mesh(*square, 500, seed=0).edge_angle))  # open boundaries


def test_outliers_are_scored_where_they_lie():
    # an outlier kept its clean sample's distance: one moved from a crease into the open still
    # counted as "within 2 spacings of a sharp edge"
    v, f = ds.cube_mesh()
    clean = ds.sample_mesh(v, f, 5_000, seed=2)
    s = ds.sample_mesh(v, f, 5_000, seed=2, outliers=0.1)
    assert s.outlier.sum() == 500 and not clean.outlier.any()
    np.testing.assert_array_equal(s.edge_distance[~s.outlier], clean.edge_distance[~s.outlier])
    edges = ds.sharp_edges(v, f)
    import naive

    np.testing.assert_allclose(s.edge_distance[s.outlier],
                               naive.segment_distance(s.points[s.outlier], v[edges[:, 0]], v[edges[:, 1]]), atol=1e-12)
    assert np.mean(s.edge_distance[s.outlier] <= 2 * s.spacing) < 0.1  # few lie that near an edge


def test_wavy_noise_is_a_smooth_field_along_the_normal():
    v, f = ds.cube_mesh()
    clean = ds.sample_mesh(v, f, 20_000, seed=5)
    s = ds.sample_mesh(v, f, 20_000, seed=5, noise=0.3, noise_model="wavy", wavelength=10.0)
    move = s.points - clean.points
    along = np.einsum("ij,ij->i", move, clean.normals)
    np.testing.assert_allclose(move, along[:, None] * clean.normals, atol=1e-12)  # only along the normal
    assert np.sqrt(np.mean(along ** 2)) == pytest.approx(0.3 * clean.spacing, rel=1e-9)
    # neighbours a spacing apart move nearly alike (i.i.d. noise: not at all)
    idx, _ = fastfeat.neighbors(clean.points, 1)
    assert np.corrcoef(along, along[idx[:, 0]])[0, 1] > 0.9
    iid = ds.sample_mesh(v, f, 20_000, seed=5, noise=0.3)
    a_iid = np.einsum("ij,ij->i", iid.points - clean.points, clean.normals)
    assert abs(np.corrcoef(a_iid, a_iid[idx[:, 0]])[0, 1]) < 0.05
    with pytest.raises(ValueError, match="noise_distribution"):
        ds.sample_mesh(v, f, 500, noise=0.3, noise_model="wavy", noise_distribution="laplace")
    with pytest.raises(ValueError, match="wavelength"):
        ds.sample_mesh(v, f, 500, noise=0.3, noise_model="wavy", wavelength=0.0)


def test_cut_open_leaves_an_open_rim_in_the_truth():
    v, f = ds.cube_mesh()
    vo, fo = ds.cut_open(v, f, keep=0.75)
    assert len(fo) == 10  # the top's two triangles go (their centroids at z = 1)
    s = ds.sample_mesh(vo, fo, 5_000, seed=0)
    top = s.points[:, 2] > 1.0 - 1e-9
    assert not top.any()
    rim = s.points[:, 2] > 1.0 - 0.5 * s.spacing
    # the rim is an edge of the truth: its samples lie within half a spacing of one
    assert rim.any() and np.all(s.edge_distance[rim] <= 0.5 * s.spacing + 1e-12)
    with pytest.raises(ValueError, match="keep must be a fraction"):
        ds.cut_open(v, f, keep=0.0)
