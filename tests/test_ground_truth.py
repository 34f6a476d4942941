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
