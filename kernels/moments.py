"""Running 3x3 moment sums of a point's neighbours, relative to the point."""
import numpy as np
from numba import njit


@njit(cache=True)
def point(pts, q):
    """Coordinates of point ``q`` in float64 (the origin of its neighbours' offsets)."""
    return np.float64(pts[q, 0]), np.float64(pts[q, 1]), np.float64(pts[q, 2])


@njit(cache=True)
def offset(pts, c, px, py, pz):
    """Offset of point ``c`` from ``(px, py, pz)`` in float64 (small numbers whatever the
    coordinates' magnitude, when the two are near)."""
    return np.float64(pts[c, 0]) - px, np.float64(pts[c, 1]) - py, np.float64(pts[c, 2]) - pz


@njit(cache=True)
def moved_offset(pts, disp, c, px, py, pz, qdx, qdy, qdz):
    """Offset of point ``c`` from the query ``(px, py, pz)``, both moved by their displacements
    where ``disp`` is given (``(qdx, qdy, qdz)``: the query's, see :func:`query_disp`):
    ``(pts[c] - p) + (disp[c] - disp[q])``, small numbers whatever the coordinates."""
    dx, dy, dz = offset(pts, c, px, py, pz)
    if disp is not None:
        dx += np.float64(disp[c, 0]) - qdx
        dy += np.float64(disp[c, 1]) - qdy
        dz += np.float64(disp[c, 2]) - qdz
    return dx, dy, dz


@njit(cache=True)
def query_disp(disp, q):
    """Displacement of point ``q`` in float64 (zeros without ``disp``)."""
    if disp is None:
        return 0.0, 0.0, 0.0
    return np.float64(disp[q, 0]), np.float64(disp[q, 1]), np.float64(disp[q, 2])


@njit(cache=True)
def add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz, dx, dy, dz):
    """The nine running sums with one offset ``(dx, dy, dz)`` added: its six products and itself
    (a rank-one add to the 3x3 moment matrix)."""
    return (s00 + dx * dx, s01 + dx * dy, s02 + dx * dz, s11 + dy * dy, s12 + dy * dz, s22 + dz * dz,
            sx + dx, sy + dy, sz + dz)


@njit(cache=True)
def about_mean(s00, s01, s02, s11, s12, s22, sx, sy, sz, n):
    """From the raw sums of ``n`` offsets (products and coordinates): their mean and the six
    entries of their scatter matrix about it, ``(mx, my, mz, m00, m01, m02, m11, m12, m22)``."""
    mx = sx / n
    my = sy / n
    mz = sz / n
    return (mx, my, mz, s00 - n * mx * mx, s01 - n * mx * my, s02 - n * mx * mz, s11 - n * my * my,
            s12 - n * my * mz, s22 - n * mz * mz)


@njit(cache=True)
def add_moments(pts, disp, nbr, r, j0, j1, px, py, pz, qdx, qdy, qdz, s00, s01, s02, s11, s12, s22, sx, sy, sz):
    """The sums ``(s00, s01, s02, s11, s12, s22, sx, sy, sz)`` with neighbours ``j0 .. j1 - 1``
    of row ``r`` added one at a time, each as its offset from ``(px, py, pz)`` (small
    numbers, no cancellation; moved by ``disp`` where given, see :func:`moved_offset`)."""
    for j in range(j0, j1):
        dx, dy, dz = moved_offset(pts, disp, nbr[r, j], px, py, pz, qdx, qdy, qdz)
        s00, s01, s02, s11, s12, s22, sx, sy, sz = add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz,
                                                              dx, dy, dz)
    return s00, s01, s02, s11, s12, s22, sx, sy, sz
