"""The growth kernel's shortcuts (Rayleigh bounds, blocks of sizes settled at once) against
the naive test at every size, on creases of any angle and noise."""
import numpy as np
from hypothesis import given, strategies as st

import naive
from conftest import full_call
from fastfeat.kernels.grow import BLOCK, grow


def _crease(n, angle_deg, noise, seed):
    """Two half-planes meeting at ``angle_deg`` (180 = flat), jittered, Gaussian noise in spacings."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    u, v = np.meshgrid(np.arange(side) - side / 2, np.arange(side) - side / 2)
    u = (u.ravel() + rng.uniform(-0.3, 0.3, side * side))[:n]
    v = (v.ravel() + rng.uniform(-0.3, 0.3, side * side))[:n]
    t = np.radians(180.0 - angle_deg)
    x = np.where(u < 0, u, u * np.cos(t))
    z = np.where(u < 0, 0.0, u * np.sin(t))
    pts = np.column_stack([x, v, z]) + rng.normal(0.0, noise, (n, 3))
    return pts[rng.permutation(n)]


@given(angle=st.floats(60.0, 180.0), noise=st.sampled_from([0.0, 0.02, 0.1, 0.3]),
       seed=st.integers(0, 2**16), k_step=st.integers(1, 3), center_mean=st.booleans(),
       kind=st.sampled_from(["a/c", "a/(a+b+c)"]), threshold=st.sampled_from([0.02, 0.05, 0.1, 0.2]))
def test_k_stop_equals_the_test_at_every_size(angle, noise, seed, k_step, center_mean, kind, threshold):
    pts = _crease(240, angle, noise, seed)
    k_min, k_max = 5, 3 * BLOCK + 7  # several blocks per row, the last one cut at k_max
    idx, d2 = naive.knn(pts, k_max)
    _, radius, k_stop, fired = naive.distance_field(
        pts, k_min, k_max, k_step, threshold, kind, "mean" if center_mean else "point", table=(idx, d2))
    n = len(pts)
    outs = (np.empty(n), np.empty(n, np.int32), np.empty(n, bool), np.empty((n, 3)), np.empty((n, 3)))
    scatter = np.empty(n, bool)
    full_call(grow, pts, np.arange(n), idx.astype(np.int32), d2, np.full(n, k_max), k_min, k_max, k_step, threshold,
              0 if kind == "a/c" else 1, center_mean, 0.0, *outs, BLOCK + 3, 0.3, scatter)
    np.testing.assert_array_equal(outs[1], k_stop)
    np.testing.assert_array_equal(outs[2], fired)
    np.testing.assert_array_equal(outs[0], radius)
    # the scatter snapshot at a size inside a block is the one the sums had there
    d = pts[idx[:, :BLOCK + 3]] - pts[idx[:, :BLOCK + 3]].mean(axis=1, keepdims=True)
    ev = np.linalg.eigvalsh(np.einsum("nki,nkj->nij", d, d))
    sure = np.abs(np.maximum(ev[:, 0], 0) - 0.3 * ev[:, 2]) > 1e-9 * ev[:, 2]
    np.testing.assert_array_equal(scatter[sure], (np.maximum(ev[:, 0], 0) > 0.3 * ev[:, 2])[sure])


def test_zero_displacements_read_as_none():
    """The kernels' moved-points path (``disp``, the denoised cloud) with every displacement 0
    gives what the points as given give: the same sizes, radii, normals, eigenvalues, scatter
    flags, plane distances and noise readings."""
    from fastfeat.kernels.plane import plane_distance
    from fastfeat.kernels.quadric import quadric_variance

    pts = _crease(300, 100.0, 0.1, 5)
    n, k = len(pts), 24
    idx, d2 = naive.knn(pts, k)
    rows = (pts, np.arange(n), idx.astype(np.int32), d2, np.full(n, k))
    got = []
    for disp in (None, np.zeros((n, 3), np.float32)):
        outs = (np.empty(n), np.empty(n, np.int32), np.empty(n, bool), np.empty((n, 3)), np.empty((n, 3)))
        scatter, h, var = np.empty(n, bool), np.empty(n), np.empty(n)
        full_call(grow, *rows, 5, k, 1, 0.1, 0, False, 0.0, *outs, 12, 0.3, scatter, disp)
        full_call(plane_distance, *rows, 8, k, 0.05, 0.5, 0.01, 0.5, 0.05, h, disp)
        full_call(quadric_variance, pts, rows[1], rows[2], rows[4], 12, var, disp)
        got.append((*outs, scatter, h, var))
    for a, b in zip(*got):
        np.testing.assert_array_equal(a, b)
