"""Running 3x3 moment sums of a point's neighbours, relative to the point."""
import numpy as np
from numba import njit


@njit(cache=True)
def offset(pts, c, px, py, pz):
    """Offset of point ``c`` from ``(px, py, pz)`` in float64 (small numbers whatever the
    coordinates' magnitude, when the two are near)."""
    return np.float64(pts[c, 0]) - px, np.float64(pts[c, 1]) - py, np.float64(pts[c, 2]) - pz


@njit(cache=True)
def add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz, dx, dy, dz):
    """The nine running sums with one offset ``(dx, dy, dz)`` added: its six products and itself
    (a rank-one add to the 3x3 moment matrix)."""
    return (s00 + dx * dx, s01 + dx * dy, s02 + dx * dz, s11 + dy * dy, s12 + dy * dz, s22 + dz * dz,
            sx + dx, sy + dy, sz + dz)


@njit(cache=True)
def add_moments(pts, nbr, r, j0, j1, px, py, pz, s00, s01, s02, s11, s12, s22, sx, sy, sz):
    """The sums ``(s00, s01, s02, s11, s12, s22, sx, sy, sz)`` with neighbours ``j0 .. j1 - 1``
    of row ``r`` added one at a time, each as its offset from ``(px, py, pz)`` (small
    numbers, no cancellation)."""
    for j in range(j0, j1):
        dx, dy, dz = offset(pts, nbr[r, j], px, py, pz)
        s00, s01, s02, s11, s12, s22, sx, sy, sz = add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz,
                                                              dx, dy, dz)
    return s00, s01, s02, s11, s12, s22, sx, sy, sz
