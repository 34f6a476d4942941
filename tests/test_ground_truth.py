"""Default parameters on clean CAD samples find the sharp edges (F1 >= 0.9)."""
import numpy as np

import fastfeat
from fastfeat import datasets


def f1(mask, truth):
    tp = np.count_nonzero(mask & truth)
    return 2 * tp / max(np.count_nonzero(mask) + np.count_nonzero(truth), 1)


def _score(sample):
    res = fastfeat.detect(sample.points)
    return f1(res.is_feature, sample.edge_distance <= 2 * sample.spacing), res


def test_cube_f1(cube_sample):
    score, res = _score(cube_sample)
    assert score >= 0.9, score
    # the faces' centres are far from any edge and never flagged
    far = cube_sample.edge_distance > 6 * cube_sample.spacing
    assert not res.is_feature[far].any()


def test_fandisk_f1(fandisk_sample):
    score, _ = _score(fandisk_sample)
    assert score >= 0.9, score


def test_plane_has_no_features():
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.random((5000, 2)), np.zeros(5000)])
    res = fastfeat.detect(pts)
    assert not res.is_feature[(np.abs(pts[:, :2] - 0.5) < 0.3).all(axis=1)].any()


def test_default_distance_rmse_on_clean_fandisk(fandisk_sample):
    """Clean, so 'auto' is the plane estimate: RMSE <= 0.6 spacings, where the radius overshoots."""
    from fastfeat.metrics import distance_rmse

    s = fandisk_sample
    cap = fastfeat.neighbors(s.points, 64)[1][:, -1]
    radius = fastfeat.distance_field(s.points, distance_estimate="radius").distance
    default = fastfeat.distance_field(s.points).distance
    plane = fastfeat.distance_field(s.points, distance_estimate="plane").distance
    assert np.array_equal(default, plane)
    r_radius = distance_rmse(radius, s.edge_distance, cap) / s.spacing
    r_plane = distance_rmse(plane, s.edge_distance, cap) / s.spacing
    assert r_plane <= 0.6 < r_radius, (r_plane, r_radius)
    res = fastfeat.detect(s.points)
    # clean: Th is 2.15 in-plane spacings, within a few % of the mean spacing
    assert res.distance_estimate == "plane" and 2.05 * res.spacing <= res.threshold <= 2.15 * res.spacing
    assert f1(res.is_feature, s.edge_distance <= 2 * s.spacing) >= 0.9


def test_gentle_creases_of_a_convex_polyhedron():
    """35-50 degree creases barely fire the paper's ratio test; the crease-line estimate finds them."""
    v, f = datasets.convex_polyhedron_mesh(seed=1)
    s = datasets.sample_mesh(v, f, 30_000, seed=2)
    truth = s.edge_distance <= 2 * s.spacing
    default = f1(fastfeat.detect(s.points).is_feature, truth)
    radius = f1(fastfeat.detect(s.points, distance_estimate="radius").is_feature, truth)
    assert default >= 0.9 and radius < 0.8, (default, radius)
