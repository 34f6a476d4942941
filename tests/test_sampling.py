"""The coordinate-hash sample (noise estimate, tile halo sample) against its plain numpy reference."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import naive
from fastfeat.spatial import coordinate_sample

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 300), st.just(3)), elements=finite),
       st.floats(0.0, 0.999))
def test_mask_equals_numpy_reference(pts, fraction):
    np.testing.assert_array_equal(coordinate_sample(pts, fraction), naive.coordinate_sample(pts, fraction))


def test_order_free_signed_zero_and_float32():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(20000, 3))
    pts[:10] = 0.0
    m = coordinate_sample(pts, 0.3)
    perm = rng.permutation(len(pts))
    assert np.array_equal(coordinate_sample(pts[perm], 0.3), m[perm])
    assert np.array_equal(coordinate_sample(-0.0 * np.abs(pts[:10]), 0.3), m[:10])  # -0.0 hashes as +0.0
    f32 = pts.astype(np.float32)
    assert np.array_equal(coordinate_sample(f32, 0.3), naive.coordinate_sample(f32, 0.3))
    assert m.mean() == pytest.approx(0.3, abs=0.02)
    assert not coordinate_sample(pts, 0.0).any() and coordinate_sample(pts, 1.0).all()
