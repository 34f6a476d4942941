"""Closed-form 3x3 eigenvalues and eigenvectors against np.linalg.eigvalsh."""
import numpy as np
import pytest
from hypothesis import given, strategies as st

from fastfeat.kernels.eig3 import (approx_normal3, eigvalsh3, plane_eigh3, ratio_at_most, ratio_from_eigvals,
                                   rayleigh_at_most, smallest_eigvec3)


def _rotation(q):
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _rotated(q, lam):
    """The symmetric matrix with eigenvalues ``lam`` in the frame of quaternion ``q``."""
    r = _rotation(q)
    m = r @ np.diag(lam) @ r.T
    return 0.5 * (m + m.T)


def _entries(m):
    return m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]


quat = st.tuples(*[st.floats(-1, 1) for _ in range(4)]).filter(lambda q: sum(x * x for x in q) > 0.01)
# eigenvalues: an overall scale over 12 orders of magnitude, relative spreads down to exact zeros
rel = st.one_of(st.just(0.0), st.just(1.0), st.floats(1e-8, 1.0))


@given(quat, rel, rel, st.integers(-6, 6))
def test_eigvals_match_eigvalsh(q, r1, r2, exp):
    scale = 10.0 ** exp
    m = _rotated(q, np.array([r1 * r2, r2, 1.0]) * scale)
    got = np.array(eigvalsh3(*_entries(m)))
    ref = np.linalg.eigvalsh(m)
    assert np.all(np.diff(got) >= 0)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * scale * 8)


@given(st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6), st.integers(-6, 6))
def test_eigvals_any_symmetric(e, exp):
    m = np.array([[e[0], e[1], e[2]], [e[1], e[3], e[4]], [e[2], e[4], e[5]]]) * 10.0 ** exp
    got = np.array(eigvalsh3(*_entries(m)))
    ref = np.linalg.eigvalsh(m)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * max(np.abs(ref).max(), 1e-300))


@pytest.mark.parametrize("lam", [(0, 0, 0), (0, 0, 1), (0, 1, 1), (1, 1, 1), (2, 2, 5), (0, 3, 3),
                                 (1e-300, 1e-300, 1e-300), (1e300, 1e300, 2e300)])
def test_repeated_and_rank_deficient(lam):
    r = _rotation((0.3, -0.5, 0.7, 0.1))
    m = r @ np.diag(lam) @ r.T
    got = np.array(eigvalsh3(*_entries(m)))
    np.testing.assert_allclose(got, sorted(lam), rtol=1e-12, atol=1e-13 * max(lam))
    assert np.all(np.isfinite(got))


@given(quat, st.floats(0.0, 0.5), st.floats(0.6, 1.0), st.integers(-6, 6))
def test_smallest_eigvec(q, a, b, exp):
    scale = 10.0 ** exp
    r = _rotation(q)
    m = r @ np.diag([a, b, 1.0]) @ r.T * scale
    lam = eigvalsh3(*_entries(m))[0]
    v = np.array(smallest_eigvec3(*_entries(m), lam))
    assert abs(np.linalg.norm(v) - 1) < 1e-12
    # well-separated smallest eigenvalue: the eigenvector is determined up to sign
    assert abs(abs(v @ r[:, 0]) - 1) < 1e-8 / (b - a)


@given(quat, rel, rel, st.integers(-12, 12))
def test_plane_eigh_matches_eigh(q, r1, r2, exp):
    # PSD matrices of every spread: a plane fit's (a << b), near-repeated and zero eigenvalues
    scale = 10.0 ** exp
    m = _rotated(q, np.array([r1 * r2, r2, 1.0]) * scale)
    a, b, c, *v = plane_eigh3(*_entries(m))
    w, vecs = np.linalg.eigh(m)
    np.testing.assert_allclose([a, b, c], w, rtol=0, atol=1e-12 * scale * 8)
    v = np.array(v)
    assert abs(np.linalg.norm(v) - 1) < 1e-12
    if w[1] - w[0] > 1e-6 * w[2]:  # a well-separated smallest eigenvalue: its vector up to sign
        assert abs(abs(v @ vecs[:, 0]) - 1) < 1e-9 * w[2] / (w[1] - w[0])
    # the same vector (sign included) as the general path where that is well defined
    ref = np.array(smallest_eigvec3(*_entries(m), eigvalsh3(*_entries(m))[0]))
    if w[1] - w[0] > 1e-3 * w[2]:
        np.testing.assert_allclose(v, ref, atol=1e-8 * w[2] / (w[1] - w[0]))


def test_plane_eigh_falls_back_on_degenerate_input():
    for m in [np.zeros((3, 3)), np.eye(3), np.diag([1.0, 0, 0]), np.diag([0.0, 0, 5]), np.diag([2.0, 2.0, 2.0 + 1e-9]),
              np.full((3, 3), np.nan), np.diag([1e-300, 2e-300, 3e-300])]:
        got = plane_eigh3(*_entries(m))
        ref = (*eigvalsh3(*_entries(m)), *smallest_eigvec3(*_entries(m), eigvalsh3(*_entries(m))[0]))
        np.testing.assert_array_equal(got, ref)


def test_eigvec_degenerate_is_unit_and_deterministic():
    for m in [np.zeros((3, 3)), np.eye(3), np.diag([1.0, 0, 0]), np.diag([0.0, 0, 5])]:
        v = np.array(smallest_eigvec3(*_entries(m), eigvalsh3(*_entries(m))[0]))
        assert abs(np.linalg.norm(v) - 1) < 1e-12
        np.testing.assert_allclose(m @ v, eigvalsh3(*_entries(m))[0] * v, atol=1e-12)


def test_ratio_zero_denominator_is_zero():
    assert ratio_from_eigvals(0.0, 0.0, 0.0, 0) == 0.0
    assert ratio_from_eigvals(0.0, 0.0, 0.0, 1) == 0.0
    assert ratio_from_eigvals(-1e-20, 0.5, 1.0, 0) == 0.0


@given(quat, st.floats(0, 1), st.floats(0, 1), st.floats(0.01, 0.5), st.integers(0, 1), st.integers(-6, 6))
def test_invariant_bound_never_contradicts_solve(q, r1, r2, t, kind, exp):
    r = _rotation(q)
    m = r @ np.diag([r1 * r2, r2, 1.0]) @ r.T * 10.0 ** exp
    e = _entries(m)
    if ratio_at_most(*e, t, kind):
        assert ratio_from_eigvals(*eigvalsh3(*e), kind) <= t


@given(quat, quat, st.floats(0, 1), st.floats(0, 1), st.floats(0.01, 0.5), st.integers(0, 1), st.integers(-6, 6),
       st.floats(0, 0.2))
def test_rayleigh_bound_never_contradicts_solve(q, qv, r1, r2, t, kind, exp, off):
    r = _rotation(q)
    m = r @ np.diag([r1 * r2, r2, 1.0]) @ r.T * 10.0 ** exp
    e = _entries(m)
    o = off * 10.0 ** exp
    for v in (np.array(approx_normal3(*e)), _rotation(qv)[:, 0]):  # the estimate, and any unit vector
        if rayleigh_at_most(v @ m @ v, np.trace(m), t, kind, o):
            assert ratio_from_eigvals(*np.linalg.eigvalsh(m), kind, o) <= t * (1 + 1e-12)


@given(quat, st.floats(0, 1e-3), st.floats(0.1, 1), st.integers(-6, 6))
def test_approx_normal_is_close_to_the_smallest_eigenvector_when_flat(q, r1, r2, exp):
    r = _rotation(q)
    m = r @ np.diag([r1, r2, 1.0]) @ r.T * 10.0 ** exp
    v = np.array(approx_normal3(*_entries(m)))
    assert abs(np.linalg.norm(v) - 1) < 1e-12
    if r1 < 1e-4 * r2:
        assert abs(v @ r[:, 0]) > 0.999
