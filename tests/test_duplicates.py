"""Near-duplicates: merge_duplicates against the pairwise reference, and detect's warning."""
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pykdtree.kdtree import KDTree

import fastfeat
from fastfeat import datasets
from fastfeat.duplicates import near_duplicate_fraction
from fastfeat.metrics import mask_scores
import naive


def _groups(keep, inverse):
    return frozenset(frozenset(np.flatnonzero(inverse == g).tolist()) for g in range(keep.size))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 60), st.floats(0.0, 0.3))
def test_groups_match_the_pairwise_reference(seed, n, tolerance):
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 3)).round(1)  # a coarse lattice: exact ties and chains are common
    keep, inverse = fastfeat.merge_duplicates(pts, tolerance)
    assert _groups(keep, inverse) == naive.merge_groups(pts, tolerance)
    assert np.all(inverse[keep] == np.arange(keep.size)) and np.all(np.diff(keep) > 0)


def test_kept_points_do_not_depend_on_order():
    rng = np.random.default_rng(1)
    base = rng.random((300, 3))
    pts = np.concatenate([base, base + rng.normal(0, 1e-6, base.shape), base[:50]])
    keep, inverse = fastfeat.merge_duplicates(pts, 1e-4)
    assert keep.size == 300
    perm = rng.permutation(len(pts))
    keep_p, inverse_p = fastfeat.merge_duplicates(pts[perm], 1e-4)
    got = {tuple(p) for p in pts[perm][keep_p]}
    assert got == {tuple(p) for p in pts[keep]}
    np.testing.assert_array_equal(pts[perm][keep_p][inverse_p], pts[keep][inverse][perm])


def test_tolerance_zero_merges_exact_duplicates_only_and_is_validated():
    pts = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1e-9], [1, 0, 0]], float)
    keep, inverse = fastfeat.merge_duplicates(pts, 0.0)
    assert keep.tolist() == [0, 2, 3] and inverse.tolist() == [0, 0, 1, 2]
    for bad in (-1.0, np.nan, True):
        with pytest.raises(ValueError, match="tolerance must be a finite distance >= 0"):
            fastfeat.merge_duplicates(pts, bad)


def _cube(n, sampling="poisson"):
    return datasets.sample_mesh(*datasets.cube_mesh(), n, seed=3, sampling=sampling)


def test_detect_warns_of_near_duplicates_and_merging_restores_the_result():
    s = _cube(20_000)
    truth = s.edge_distance <= 2 * s.spacing
    rng = np.random.default_rng(4)
    twin = rng.random(len(s.points)) < 0.3
    pts = np.concatenate([s.points, s.points[twin] + rng.normal(0, 1e-3 * s.spacing, (twin.sum(), 3))])
    both = np.concatenate([truth, truth[twin]])
    with pytest.warns(fastfeat.NearDuplicateWarning, match=r"\d+% of the sampled points have another point"):
        res = fastfeat.detect(pts)
    keep, inverse = fastfeat.merge_duplicates(pts)
    assert keep.size == len(s.points)  # every twin merged, nothing else
    with warnings.catch_warnings():
        warnings.simplefilter("error", fastfeat.NearDuplicateWarning)
        merged = fastfeat.detect(pts[keep])
    f1_plain = mask_scores(fastfeat.detect(s.points).is_feature, truth)["f1"]
    f1_merged = mask_scores(merged.is_feature[inverse], both)["f1"]
    assert f1_merged > f1_plain - 0.01 and mask_scores(res.is_feature, both)["f1"] < f1_plain - 0.05


@pytest.mark.parametrize("sampling", ["poisson", "uniform"])
def test_no_warning_for_ordinary_samples(sampling):
    # an i.i.d. sample has ~2% of its points that close to another by chance: below the 5% warned of
    with warnings.catch_warnings():
        warnings.simplefilter("error", fastfeat.NearDuplicateWarning)
        fastfeat.detect(_cube(20_000, sampling).points)


@pytest.mark.parametrize("gap, warned", [(0.015, True), (0.3, False)])
def test_warning_reads_twins_against_the_nearest_distances_percentile(gap, warned):
    # 10% of the points twinned 0.01-0.03 spacings away break the spacing (fandisk: F1 0.971 ->
    # 0.88); at 0.015 the old unit (0.002 x the 24th-neighbour distance, ~0.007 spacings) read 2.3%
    # of this cloud, the 90th percentile's 13.5%
    s = _cube(20_000)
    rng = np.random.default_rng(5)
    twin = rng.random(len(s.points)) < 0.1
    pts = np.concatenate([s.points, s.points[twin] + rng.normal(0, gap / 3 ** 0.5 * s.spacing, (twin.sum(), 3))])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fastfeat.detect(pts)
    assert any(issubclass(w.category, fastfeat.NearDuplicateWarning) for w in caught) == warned


def test_no_warning_for_an_iid_line():
    # a line's i.i.d. points are close by chance far more often than a surface's (3.7% within the
    # unit; the old unit, stretched by the line's 24th neighbour, read 5.0%)
    x = np.sort(np.random.default_rng(1).random(20_000))
    line = np.column_stack([x, np.sin(3 * x) * 0.01, np.zeros_like(x)])
    assert near_duplicate_fraction(KDTree(line).query(line, k=2)[0][:, 1]) < 0.05


def test_fraction_leaves_out_points_without_a_distinct_neighbour():
    # coincident points (no distinct neighbour: inf) are the extent check's error, not near-duplicates
    assert near_duplicate_fraction(np.full(10, np.inf)) == 0.0
    assert near_duplicate_fraction(np.r_[np.full(10, np.inf), np.ones(10)]) == 0.0
    assert near_duplicate_fraction(np.r_[np.full(4, 1e-6), np.ones(16)]) == 0.2
