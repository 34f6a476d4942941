"""The pooled quantiles of the local noise map against numpy."""
import numpy as np
from hypothesis import given, settings, strategies as st

from fastfeat.kernels.local_noise import pooled_at_most, pooled_quantile, pooled_quantiles


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2 ** 32 - 1), st.booleans(), st.sampled_from([0.0, 0.25, 0.5, 1.0]))
def test_pooled_quantile_is_the_sorted_pools_value_of_that_rank(n, seed, ties, frac):
    rng = np.random.default_rng(seed)
    var = rng.integers(0, 4, 60).astype(np.float64) if ties else rng.random(60) * 10.0 ** rng.integers(-12, 3)
    row = rng.permutation(60)[:max(n - 1, 1)].reshape(1, -1).astype(np.int32)
    q = int(rng.integers(60))
    got = pooled_quantile(var, q, row, 0, n, frac, np.empty(n))
    pool = np.sort(np.concatenate([[var[q]], var[row[0, :n - 1]]]))
    assert got == pool[int(frac * (n - 1))]
    if frac == 0.5:
        assert got == np.sort(pool)[(n - 1) // 2]  # the lower median
    # the one-pass test agrees with the quantile at limits around and at each of the pool's values
    for limit in np.concatenate([pool, np.nextafter(pool, -np.inf), [-1.0, np.inf]]):
        assert pooled_at_most(var, q, row, 0, n, frac, limit) == (got <= limit)


def test_pooled_quantiles_take_short_rows_as_they_are():
    var = np.array([5.0, 1.0, 4.0, 2.0, 3.0])
    nbr = np.array([[1, 2, 3, 4], [0, 2, 0, 0], [0, 0, 0, 0]], np.int32)
    out = np.empty(3)
    pooled_quantiles(var, np.array([0, 1, 2]), nbr, np.array([4, 2, 0]), 5, 0.5, out)
    assert out.tolist() == [3.0, 4.0, 4.0]  # median of all five; of 1, 5, 4; of point 2 alone
