"""Default parameters on clean CAD samples find the sharp edges (F1 >= 0.9)."""
import numpy as np

import fastfeat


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


def test_plane_estimate_distance_rmse_on_clean_fandisk(fandisk_sample):
    from fastfeat.metrics import distance_rmse

    s = fandisk_sample
    cap = fastfeat.neighbors(s.points, 64)[1][:, -1]
    radius = fastfeat.distance_field(s.points).distance
    plane = fastfeat.distance_field(s.points, distance_estimate="plane").distance
    r_radius = distance_rmse(radius, s.edge_distance, cap) / s.spacing
    r_plane = distance_rmse(plane, s.edge_distance, cap) / s.spacing
    assert r_plane <= 0.6 < r_radius, (r_plane, r_radius)
    res = fastfeat.detect(s.points, distance_estimate="plane", feature_threshold=2.0)
    assert f1(res.is_feature, s.edge_distance <= 2 * s.spacing) >= 0.9
