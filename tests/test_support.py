"""The plane estimate's zero-set support (fastfeat.support.supported_distance): a small h needs points
of the feature (h near 0) within two row hops, else it is the growth's radius."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import fastfeat
import naive
from fastfeat import datasets, pipeline, support
from fastfeat.metrics import mask_scores


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 40), k=st.integers(0, 6), hops=st.integers(0, 3), seed=st.floats(-1.0, 2.0),
       company=st.integers(0, 3), lone_cap=st.sampled_from([0.0, 0.5, 3.0]), data=st.data())
def test_support_matches_naive(n, k, hops, seed, company, lone_cap, data):
    k = min(k, n - 1)
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 31)))
    pts = rng.normal(size=(n, 3))
    h = rng.uniform(0.0, 2.0, n)
    h[rng.random(n) < 0.2] = 0.0  # points where the growth fired at k_min
    radius = rng.uniform(0.0, 3.0, n)
    nbr, _ = naive.knn(pts, k) if k else (np.zeros((n, 0), np.int64), None)
    count = np.full(n, k, np.int64)
    if data.draw(st.booleans()):  # a seed per point, as the local sparseness scales it
        seed = seed * rng.uniform(1.0, 3.0, n)
    got = support.supported_distance(h.copy(), radius, (nbr, count), seed, hops, company, lone_cap)
    assert np.array_equal(got, naive.supported_distance(nbr, h, radius, seed, hops, company, lone_cap))
    assert np.all(got >= h)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 30), width=st.integers(0, 8), k=st.integers(1, 10), area=st.sampled_from([0.0, 0.01, 0.3, 4.0]),
       dup=st.booleans(), data=st.data())
def test_seed_sparseness_matches_naive(n, width, k, area, dup, data):
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 31)))
    pts = rng.normal(size=(n, 3))
    if dup and n > 1:
        pts[1] = pts[0]  # a repeated point: a zero distance in the row
    width = min(width, n - 1)
    _, d2 = naive.knn(pts, width)
    got = support.seed_sparseness(d2, np.full(n, width), k, area)
    assert got.dtype == np.float32
    want = naive.seed_sparseness(pts, min(k, width), area) if width else np.ones(n)
    assert np.allclose(got, want, rtol=1e-6)


def test_support_reads_only_each_rows_count():
    # row 0 lists point 2 but counts one neighbour: only point 1 is read
    h = np.array([1.5, 1.5, 0.0])
    nbr = np.array([[1, 2], [0, 2], [1, 0]])
    got = support.supported_distance(h.copy(), np.full(3, 9.0), (nbr, np.array([1, 2, 2])), 0.5, 1)
    assert got.tolist() == [9.0, 1.5, 0.0]


def test_a_lone_seed_has_no_company():
    # points 0-1 read h 0, point 3 alone; rows of one neighbour: 0 <-> 1, 2 -> 3, 3 -> 2
    h = np.array([0.0, 0.0, 1.5, 0.0])
    nbr = np.array([[1], [0], [3], [2]])
    got = support.supported_distance(h.copy(), np.full(4, 9.0), (nbr, np.ones(4, np.int64)), 0.5, 1, 1)
    assert got.tolist() == [0.0, 0.0, 9.0, 9.0]  # 3 is no seed, so neither it nor 2 is supported
    # with a cap, points that reach only the lone candidate rise to min(radius, cap x seed)
    got = support.supported_distance(h.copy(), np.full(4, 9.0), (nbr, np.ones(4, np.int64)), 0.5, 1, 1, 3.0)
    assert got.tolist() == [0.0, 0.0, 1.5, 1.5]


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
    monkeypatch.setattr(support, "SUPPORT_SEED", 0.0)  # the rule off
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
    monkeypatch.setattr(support, "SUPPORT_SEED", 0.0)
    without = fastfeat.detect(s.points)
    near = s.edge_distance <= 3 * s.spacing
    assert np.array_equal(with_support.distance[near], without.distance[near])
    assert np.array_equal(with_support.is_feature, without.is_feature)


def test_radius_estimate_and_the_paper_have_no_support_test(filleted, monkeypatch):
    s = filleted
    for kw in ({"method": "paper"}, {"distance_estimate": "radius"}):
        a = fastfeat.detect(s.points, **kw)
        monkeypatch.setattr(support, "SUPPORT_SEED", 0.0)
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


def test_sparse_regions_keep_their_crease_seeds(monkeypatch):
    # density falling 10x across the part: on the sparse side a crease's raw h is larger in absolute
    # terms, so a seed of one typical spacing misses points of it; scaled with the local spacing it
    # keeps them (recall up, precision as before)
    v, f = datasets.generated_mesh("convex", 2)
    s = datasets.sample_mesh(v, f, 20_000, seed=3, density_ratio=10.0)
    truth = s.edge_distance <= 2 * s.spacing
    local = mask_scores(fastfeat.detect(s.points).is_feature, truth)
    monkeypatch.setattr(pipeline, "seed_sparseness", lambda d2, cnt, k, area_r2: np.ones(d2.shape[0], np.float32))
    one = mask_scores(fastfeat.detect(s.points).is_feature, truth)
    assert local["recall"] > one["recall"] + 0.01
    assert local["precision"] > one["precision"] - 0.005


def test_lone_seeds_on_a_fillet_support_nothing(filleted, monkeypatch):
    # a fillet's plateau of h dips to near 0 at a few scattered points; without company each
    # would support its surroundings (2.3% of the points far from the rims flagged, not 1.2%)
    s = filleted
    truth = s.edge_distance <= 2 * s.spacing
    far = s.edge_distance > 4 * s.spacing
    with_company = fastfeat.detect(s.points)
    monkeypatch.setattr(support, "SUPPORT_COMPANY", 0)
    alone = fastfeat.detect(s.points)
    assert with_company.is_feature[far].mean() < 0.7 * alone.is_feature[far].mean()
    assert mask_scores(with_company.is_feature, truth)["f1"] > mask_scores(alone.is_feature, truth)["f1"] + 0.02
