"""The parallel radix sort behind the Morton order equals numpy's stable argsort; the results
scattered back from that order equal numpy's fancy assignment."""
import numpy as np
from hypothesis import given, settings, strategies as st

from fastfeat.kernels.order import radix_argsort, scatter_back


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 2 ** 64 - 1), max_size=300), st.integers(1, 9), st.integers(0, 63))
def test_radix_argsort_is_numpys_stable_argsort(values, blocks, drop_bits):
    codes = np.array(values, dtype=np.uint64) >> np.uint64(drop_bits)  # shared high digits get skipped
    codes = np.concatenate([codes, codes[::2]])  # ties: equal codes keep their input order
    perm, keys = radix_argsort(codes, blocks)
    ref = np.argsort(codes, kind="stable")
    np.testing.assert_array_equal(perm, ref)
    np.testing.assert_array_equal(keys, codes[ref])


def test_radix_argsort_large_random():
    codes = np.random.default_rng(0).integers(0, 2 ** 63, 200_003, dtype=np.uint64)
    codes[::7] = codes[3]
    np.testing.assert_array_equal(radix_argsort(codes, 8)[0], np.argsort(codes, kind="stable"))


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 500), st.sampled_from([1, 2, 3, 5]), st.integers(0, 2 ** 16))
def test_scatter_back_is_fancy_assignment(n, width, seed):
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n).astype(np.int32)
    values = rng.random((n, width))
    out = np.full((n, width), np.nan)
    scatter_back(values, perm, out)
    want = np.empty_like(values)
    want[perm] = values
    np.testing.assert_array_equal(out, want)
