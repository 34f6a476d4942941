"""The plane estimate's zero-set support (pipeline.supported_distance): a small h needs points
of the feature (h near 0) within two row hops, else it is the growth's radius."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import fastfeat
import naive
from fastfeat import datasets, pipeline
from fastfeat.metrics import mask_scores


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 40), k=st.integers(0, 6), hops=st.integers(0, 3), seed=st.floats(-1.0, 2.0),
       data=st.data())
def test_support_matches_naive(n, k, hops, seed, data):
    k = min(k, n - 1)
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 31)))
    pts = rng.normal(size=(n, 3))
    h = rng.uniform(0.0, 2.0, n)
    h[rng.random(n) < 0.2] = 0.0  # points where the growth fired at k_min
    radius = rng.uniform(0.0, 3.0, n)
    nbr, _ = naive.knn(pts, k) if k else (np.zeros((n, 0), np.int64), None)
    count = np.full(n, k, np.int64)
    got = pipeline.supported_distance(h.copy(), radius, (nbr, count), seed, hops)
    assert np.array_equal(got, naive.supported_distance(nbr, h, radius, seed, hops))
    assert np.all(got >= h)


def test_support_reads_only_each_rows_count():
    # row 0 lists point 2 but counts one neighbour: only point 1 is read
    h = np.array([1.5, 1.5, 0.0])
    nbr = np.array([[1, 2], [0, 2], [1, 0]])
    got = pipeline.supported_distance(h.copy(), np.full(3, 9.0), (nbr, np.array([1, 2, 2])), 0.5, 1)
    assert got.tolist() == [9.0, 1.5, 0.0]


def _prism(fillet_spacings, n):
    v, f = datasets.prism_mesh(0)
    area = datasets.face_normals(v, f)[1].sum()
    return datasets.prism_mesh(0, fillet=fillet_spacings * 0.77 * math.sqrt(area / n)) if fillet_spacings else (v, f)


@pytest.fixture(scope="module")
def filleted():
    v, f = _prism(4, 20_000)
    return datasets.sample_mesh(v, f, 20_000, seed=3)


def test_fillets_are_not_read_as_creases(filleted, monkeypatch):
    s = filleted
    truth = s.edge_distance <= 2 * s.spacing
    with_support = fastfeat.detect(s.points)
    field = fastfeat.distance_field(s.points)  # the stage on its own: the same h
    monkeypatch.setattr(pipeline, "SUPPORT_SEED", 0.0)  # the rule off
    without = fastfeat.detect(s.points)
    far = s.edge_distance > 4 * s.spacing  # the fillets and the walls between them, far from the rims
    assert without.is_feature[far].mean() > 0.02  # the plane estimate alone reads the fillets as creases
    assert with_support.is_feature[far].mean() < 0.6 * without.is_feature[far].mean()
    assert mask_scores(with_support.is_feature, truth)["f1"] > mask_scores(without.is_feature, truth)["f1"] + 0.03
    # only raised, never lowered, and never above the growth's radius
    assert np.all(with_support.distance >= without.distance)
    assert np.array_equal(field.distance, with_support.distance)
    assert np.all(field.distance <= np.maximum(without.distance, field.radius))


def test_sharp_creases_keep_their_distance(monkeypatch):
    v, f = _prism(0, 20_000)
    s = datasets.sample_mesh(v, f, 20_000, seed=3)
    with_support = fastfeat.detect(s.points)
    monkeypatch.setattr(pipeline, "SUPPORT_SEED", 0.0)
    without = fastfeat.detect(s.points)
    near = s.edge_distance <= 3 * s.spacing
    assert np.array_equal(with_support.distance[near], without.distance[near])
    assert np.array_equal(with_support.is_feature, without.is_feature)


def test_radius_estimate_and_the_paper_have_no_support_test(filleted, monkeypatch):
    s = filleted
    for kw in ({"method": "paper"}, {"distance_estimate": "radius"}):
        a = fastfeat.detect(s.points, **kw)
        monkeypatch.setattr(pipeline, "SUPPORT_SEED", 0.0)
        b = fastfeat.detect(s.points, **kw)
        monkeypatch.undo()
        assert np.array_equal(a.distance, b.distance)


def test_tiles_keep_the_support_exact(filleted):
    from test_tiles import assert_same
    from fastfeat.tiles import detect_tiled

    ref = fastfeat.detect(filleted.points)
    run = detect_tiled(filleted.points, tile_points=3_000)
    assert run.tiles >= 4
    assert_same(ref, run.result)
