"""Compact filter rows give back exactly the rows they were given."""
import numpy as np
import pytest

import fastfeat
from fastfeat import datasets
from fastfeat.rowstore import CompactRows


def _rows(n, width, seed):
    rng = np.random.default_rng(seed)
    idx = np.empty((n, width + 4), np.int32)
    near = np.arange(n)[:, None] + rng.integers(-40_000, 40_000, (n, width + 4))  # many beyond int16
    idx[:] = np.clip(near, 0, n - 1)
    cnt = rng.integers(0, width + 5, n)  # short rows too
    return idx, cnt


def _filled_store(n, width, seed, chunk):
    """(CompactRows put chunk by chunk, the rows it was given, their counts)."""
    idx, cnt = _rows(n, width, seed)
    store = CompactRows(n, width)
    for s in range(0, n, chunk):
        store.put(s, idx[s:s + chunk], cnt[s:s + chunk])
    return store, idx, cnt


@pytest.mark.parametrize("width", [16, 3, 0])
def test_compact_rows_round_trip_with_far_entries(width):
    n = 100_003
    store, idx, cnt = _filled_store(n, width, 1, 7000)
    used = np.arange(width)[None, :] < np.minimum(cnt, width)[:, None]
    if width:
        assert (np.abs(idx[:, :width].astype(np.int64) - np.arange(n)[:, None]) > 32767)[used].mean() > 0.1
    for s in range(0, n, 32768):
        q = np.arange(s, min(n, s + 32768))
        got, _, c = store(q, width)
        np.testing.assert_array_equal(c, np.minimum(cnt[q], width))
        np.testing.assert_array_equal(np.where(used[q], got, -1), np.where(used[q], idx[q, :width], -1))
    assert store.nbytes <= n * (2 * width + 1) + 16 * (used & (np.abs(idx[:, :width] - np.arange(n)[:, None]) > 32767)).sum()
    with pytest.raises(ValueError, match="wide"):
        store(np.arange(10), width + 1)


def test_detect_filters_over_exactly_the_16_nearest():
    v, f = datasets.box_cylinder_mesh()
    pts = datasets.sample_mesh(v, f, 120_000, seed=3, noise=0.2).points  # > 65k: far entries occur
    r = fastfeat.detect(pts, scatter_threshold=1.0)
    vals = np.where(r.distance == 0, -r.max_distance, r.distance)
    sigma_range, alpha = r.filter_settings
    ref = fastfeat.bilateral_filter(pts, vals, alpha=alpha, sigma_spatial=r.spacing,
                                    sigma_range=sigma_range * r.spacing,
                                    n_neighbors=16, iterations=1)
    np.testing.assert_array_equal(r.filtered, ref)


@pytest.mark.parametrize("width", [16, 3, 0])
def test_dilate_marks_every_entry_of_every_marked_row(width):
    n = 100_003
    store, idx, cnt = _filled_store(n, width, 4, 9000)
    mask = np.random.default_rng(5).random(n) < 0.05
    want = mask.copy()
    for i in np.flatnonzero(mask):
        want[idx[i, :min(cnt[i], width)]] = True
    got = store.dilate(mask)
    np.testing.assert_array_equal(got, want)
    assert got.sum() > mask.sum() or width == 0
    assert mask.sum() == (np.random.default_rng(5).random(n) < 0.05).sum()  # the input is left as it was


def test_filled_equals_rows_put_by_hand():
    n, width = 70_001, 5
    idx, cnt = _rows(n, width, 6)

    def rows_fn(q, w):
        return idx[q, :w], None, np.minimum(cnt[q], w)

    by_hand = CompactRows(n, width)
    by_hand.put(0, idx, cnt)
    filled = CompactRows.filled(rows_fn, n, width, chunk=4096)
    q = np.arange(n)
    a, _, ca = by_hand(q, width)
    b, _, cb = filled(q, width)
    np.testing.assert_array_equal(ca, cb)
    used = np.arange(width)[None, :] < ca[:, None]
    np.testing.assert_array_equal(np.where(used, a, -1), np.where(used, b, -1))
