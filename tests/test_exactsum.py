"""The streaming exact sum equals math.fsum on all the values, in any chunking."""
import math

import numpy as np
from hypothesis import given, settings, strategies as st

from fastfeat.exactsum import ExactSum

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)


@settings(max_examples=80, deadline=None)
@given(st.lists(finite, max_size=200), st.integers(1, 50))
def test_equals_fsum_for_any_chunking(values, chunk):
    s = ExactSum()
    a = np.array(values, dtype=np.float64)
    for i in range(0, len(a), chunk):
        s.add(a[i:i + chunk])
    assert s.value() == math.fsum(values) and s.n == len(values)


def test_many_spacings():
    d = np.random.default_rng(0).lognormal(-3, 2, 1_000_003)
    s = ExactSum()
    for i in range(0, d.size, 32768):
        s.add(d[i:i + 32768])
    assert s.value() == math.fsum(d.tolist())


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 1e6), st.booleans()), max_size=200), st.integers(1, 50),
       st.floats(0.0, 1e6) | st.just(math.inf))
def test_spacing_sum_leaves_out_flagged_points_unless_all_are(rows, chunk, cut):
    # the mean spacing: distances within the cut, less the flagged ones (volumetric scatter)
    # unless that leaves none; the same for any chunking
    from fastfeat.spacing import SpacingSum
    d = np.array([r[0] for r in rows], dtype=np.float64)
    flag = np.array([r[1] for r in rows], dtype=bool)
    s = SpacingSum(cut)
    for i in range(0, len(d), chunk):
        s.add(d[i:i + chunk], flag[i:i + chunk])
    kept = [x for x, f in rows if x <= cut and not f]
    rest = [x for x, f in rows if x <= cut and f]
    use = kept or rest
    assert s.value() == (math.fsum(use) / len(use) if use else 0.0)
