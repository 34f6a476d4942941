"""Closed-form eigen-analysis of symmetric 3x3 matrices.

A matrix is passed as its six unique entries ``m00, m01, m02, m11, m12, m22``.
Everything is scaled by the largest absolute entry first, so matrices from
1e-30 to 1e30 in size neither underflow nor overflow.
"""
import math

from numba import njit

_TWO_PI_3 = 2.0 * math.pi / 3.0
_BIG = 2.0 ** 600


@njit(cache=True)
def _trig_eigvals(a00, a01, a02, a11, a12, a22):
    """Trigonometric (Smith 1961) eigenvalues of a matrix with entries of order 1.

    Accurate to ~1e-16 for well-separated eigenvalues, but only ~1e-8 next to
    a double eigenvalue (acos is ill-conditioned at +-1): see eigvalsh3.
    """
    q = (a00 + a11 + a22) / 3.0
    d0 = a00 - q
    d1 = a11 - q
    d2 = a22 - q
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * p1
    if p2 <= 0.0:
        return q, q, q
    p = math.sqrt(p2 / 6.0)
    ip = 1.0 / p
    b00 = d0 * ip
    b11 = d1 * ip
    b22 = d2 * ip
    b01 = a01 * ip
    b02 = a02 * ip
    b12 = a12 * ip
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12)
               - b01 * (b01 * b22 - b12 * b02)
               + b02 * (b01 * b12 - b11 * b02))
    if r <= -1.0:
        phi = math.pi / 3.0
    elif r >= 1.0:
        phi = 0.0
    else:
        phi = math.acos(r) / 3.0
    c = q + 2.0 * p * math.cos(phi)
    a = q + 2.0 * p * math.cos(phi + _TWO_PI_3)
    b = 3.0 * q - a - c
    return a, b, c


@njit(cache=True)
def _quad(a00, a01, a02, a11, a12, a22, ux, uy, uz, vx, vy, vz):
    # u^T M v for symmetric M
    mx = a00 * vx + a01 * vy + a02 * vz
    my = a01 * vx + a11 * vy + a12 * vz
    mz = a02 * vx + a12 * vy + a22 * vz
    return ux * mx + uy * my + uz * mz


@njit(cache=True)
def _orthogonal(ux, uy, uz):
    """A (non-normalised) vector orthogonal to u: u crossed with its least aligned axis."""
    ax, ay, az = abs(ux), abs(uy), abs(uz)
    if ax <= ay and ax <= az:
        return 0.0, -uz, uy
    if ay <= az:
        return uz, 0.0, -ux
    return -uy, ux, 0.0


@njit(cache=True)
def _scaled(inv, m00, m01, m02, m11, m12, m22):
    """The six entries times ``inv``."""
    return m00 * inv, m01 * inv, m02 * inv, m11 * inv, m12 * inv, m22 * inv


@njit(cache=True)
def eigvalsh3(m00, m01, m02, m11, m12, m22):
    """Eigenvalues ``a <= b <= c`` of a symmetric 3x3 matrix, in closed form.

    The trigonometric formula locates the eigenvalue farthest from the other
    two; its eigenvector (well conditioned, since it is isolated) deflates the
    matrix to a 2x2 block whose eigenvalues have a cancellation-free closed
    form.  Absolute error ~1e-15 times the largest |eigenvalue|, also for
    repeated eigenvalues and rank 0/1/2 matrices, where the plain
    trigonometric form loses half the digits.  Entries are scaled by the
    largest magnitude first, so any finite scale works.
    """
    scale = max(abs(m00), abs(m01), abs(m02), abs(m11), abs(m12), abs(m22))
    if not (scale > 0.0) or not math.isfinite(scale):
        if scale == 0.0:
            return 0.0, 0.0, 0.0
        return math.nan, math.nan, math.nan
    if scale < 1e-290:
        # 1/scale would overflow: rescale by an exact power of two first
        a, b, c = eigvalsh3(m00 * _BIG, m01 * _BIG, m02 * _BIG, m11 * _BIG, m12 * _BIG, m22 * _BIG)
        return a / _BIG, b / _BIG, c / _BIG
    a00, a01, a02, a11, a12, a22 = _scaled(1.0 / scale, m00, m01, m02, m11, m12, m22)
    a, b, c = _trig_eigvals(a00, a01, a02, a11, a12, a22)
    if c - a <= 0.0:
        return a * scale, a * scale, a * scale
    lam = c if (c - b) >= (b - a) else a
    vx, vy, vz = _nullvec(a00 - lam, a01, a02, a11 - lam, a12, a22 - lam)
    # orthonormal basis (u, w) of the plane orthogonal to v
    ux, uy, uz = _orthogonal(vx, vy, vz)
    s = 1.0 / math.sqrt(ux * ux + uy * uy + uz * uz)
    ux *= s
    uy *= s
    uz *= s
    wx = vy * uz - vz * uy
    wy = vz * ux - vx * uz
    wz = vx * uy - vy * ux
    iso = _quad(a00, a01, a02, a11, a12, a22, vx, vy, vz, vx, vy, vz)
    p11 = _quad(a00, a01, a02, a11, a12, a22, ux, uy, uz, ux, uy, uz)
    p22 = _quad(a00, a01, a02, a11, a12, a22, wx, wy, wz, wx, wy, wz)
    p12 = _quad(a00, a01, a02, a11, a12, a22, ux, uy, uz, wx, wy, wz)
    mid = 0.5 * (p11 + p22)
    half = 0.5 * (p11 - p22)
    rad = math.sqrt(half * half + p12 * p12)
    lo = mid - rad
    hi = mid + rad
    if lam == c:
        a, b, c = lo, hi, iso
    else:
        a, b, c = iso, lo, hi
    # sort (the isolated value can cross a neighbour only by rounding)
    if b < a:
        a, b = b, a
    if c < b:
        b, c = c, b
        if b < a:
            a, b = b, a
    return a * scale, b * scale, c * scale


@njit(cache=True)
def _nullvec(r00, r01, r02, r11, r12, r22):
    """Unit vector spanning (as far as possible) the null space of symmetric R.

    Largest cross product of two rows; where R has rank <= 1, a deterministic
    unit vector orthogonal to its largest row (or e_z for R = 0).
    """
    c0x = r01 * r12 - r02 * r11
    c0y = r02 * r01 - r00 * r12
    c0z = r00 * r11 - r01 * r01
    c1x = r01 * r22 - r02 * r12
    c1y = r02 * r02 - r00 * r22
    c1z = r00 * r12 - r01 * r02
    c2x = r11 * r22 - r12 * r12
    c2y = r12 * r02 - r01 * r22
    c2z = r01 * r12 - r11 * r02
    n0 = c0x * c0x + c0y * c0y + c0z * c0z
    n1 = c1x * c1x + c1y * c1y + c1z * c1z
    n2 = c2x * c2x + c2y * c2y + c2z * c2z
    best = max(n0, n1, n2)
    if best > 1e-24:
        if n0 == best:
            x, y, z, nn = c0x, c0y, c0z, n0
        elif n1 == best:
            x, y, z, nn = c1x, c1y, c1z, n1
        else:
            x, y, z, nn = c2x, c2y, c2z, n2
    else:
        q0 = r00 * r00 + r01 * r01 + r02 * r02
        q1 = r01 * r01 + r11 * r11 + r12 * r12
        q2 = r02 * r02 + r12 * r12 + r22 * r22
        if max(q0, q1, q2) <= 1e-24:
            return 0.0, 0.0, 1.0
        if q0 >= q1 and q0 >= q2:
            ux, uy, uz = r00, r01, r02
        elif q1 >= q2:
            ux, uy, uz = r01, r11, r12
        else:
            ux, uy, uz = r02, r12, r22
        x, y, z = _orthogonal(ux, uy, uz)
        nn = x * x + y * y + z * z
    s = 1.0 / math.sqrt(nn)
    return x * s, y * s, z * s


@njit(cache=True)
def smallest_eigvec3(m00, m01, m02, m11, m12, m22, lam):
    """Unit eigenvector of eigenvalue ``lam`` (the smallest) of a symmetric 3x3 matrix.

    Uses the largest cross product of two rows of ``M - lam*I``.  Where the
    eigenspace is not one-dimensional (rank <= 1 of ``M - lam*I``), a
    deterministic unit vector of the eigenspace is returned.  The sign is fixed:
    the first non-zero of (z, y, x) components is positive.
    """
    scale = max(abs(m00), abs(m01), abs(m02), abs(m11), abs(m12), abs(m22))
    if not (scale > 0.0) or not math.isfinite(scale):
        return 0.0, 0.0, 1.0
    if scale < 1e-290:
        return smallest_eigvec3(m00 * _BIG, m01 * _BIG, m02 * _BIG, m11 * _BIG, m12 * _BIG, m22 * _BIG,
                                lam * _BIG)
    inv = 1.0 / scale
    l = lam * inv
    x, y, z = _nullvec(m00 * inv - l, m01 * inv, m02 * inv, m11 * inv - l, m12 * inv, m22 * inv - l)
    if z < 0.0 or (z == 0.0 and (y < 0.0 or (y == 0.0 and x < 0.0))):
        x, y, z = -x, -y, -z
    return x, y, z


@njit(cache=True)
def plane_eigh3(m00, m01, m02, m11, m12, m22):
    """Eigenvalues ``a <= b <= c`` and the unit eigenvector of ``a`` of a positive
    semi-definite 3x3 matrix, fast where ``a`` is isolated, as in a plane fit's scatter.

    ``a`` is the smallest root of the characteristic cubic, by Newton's method from
    ``det / m2`` (a lower bound: ``1 / (1/a + 1/b + 1/c)``; the cubic is convex below ``a``, so
    the iterates rise monotonically and converge fast where ``b`` is well above ``a``); ``b``
    and ``c`` are the roots of the remaining quadratic, the vector the largest cross product
    of two rows of ``M - a I`` (sign as :func:`smallest_eigvec3`).  About a third of the time
    of :func:`eigvalsh3` plus :func:`smallest_eigvec3`, to ~1e-15 of ``a`` and ~1e-12 of
    ``c``; where Newton does not settle within 8 steps, ``b - a <= 1e-3 c``, ``c - b <= 1e-3
    (b + c)``, or the matrix is zero, non-finite or tiny, it returns exactly their result
    instead.  (Iterative, unlike :func:`eigvalsh3`: the growth's ratio test keeps the closed form;
    this serves the plane fits of :mod:`fastfeat.kernels.plane`.)
    """
    scale = max(m00, m11, m22)  # the largest |entry| of a PSD matrix is on its diagonal
    if not (scale > 1e-290) or not math.isfinite(scale):
        return _eigh3_general(m00, m01, m02, m11, m12, m22)
    a00, a01, a02, a11, a12, a22 = _scaled(1.0 / scale, m00, m01, m02, m11, m12, m22)
    tr = a00 + a11 + a22
    c00 = a11 * a22 - a12 * a12
    m2 = c00 + (a00 * a22 - a02 * a02) + (a00 * a11 - a01 * a01)
    det = a00 * c00 - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02)
    lam = 0.0
    settled = True
    if det > 0.0 and m2 > 0.0:
        lam = det / m2
        settled = False
        for _ in range(8):
            p = det - lam * (m2 - lam * (tr - lam))
            dp = m2 - lam * (2.0 * tr - 3.0 * lam)
            if not dp > 0.0:
                break
            step = p / dp
            lam += step
            if abs(step) <= 1e-14 * lam:
                settled = True
                break
    s = tr - lam
    q = m2 - lam * s  # b c
    disc = s * s - 4.0 * q  # (c - b)^2: near 0 its square root would cost half the digits
    c = 0.5 * (s + math.sqrt(max(disc, 0.0)))
    b = q / c if c > 0.0 else 0.0
    if not settled or not (b - lam > 1e-3 * c) or not disc > 1e-6 * s * s:
        return _eigh3_general(m00, m01, m02, m11, m12, m22)
    x, y, z = _nullvec(a00 - lam, a01, a02, a11 - lam, a12, a22 - lam)
    if z < 0.0 or (z == 0.0 and (y < 0.0 or (y == 0.0 and x < 0.0))):
        x, y, z = -x, -y, -z
    return lam * scale, b * scale, c * scale, x, y, z


@njit(cache=True)
def _eigh3_general(m00, m01, m02, m11, m12, m22):
    a, b, c = eigvalsh3(m00, m01, m02, m11, m12, m22)
    x, y, z = smallest_eigvec3(m00, m01, m02, m11, m12, m22, a)
    return a, b, c, x, y, z


@njit(cache=True)
def ratio_from_eigvals(a, b, c, kind, offset=0.0):
    """Flatness ratio of eigenvalues ``a <= b <= c``.

    ``kind`` 0: ``(a - offset) / c`` (the paper, offset 0); 1:
    ``(a - offset) / (a + b + c)`` (Pauly et al.).  A zero denominator (no
    spread at all) gives 0: such a neighbourhood is treated as flat.  The
    numerator is clipped at 0 (rounding noise, or a below the noise offset).
    """
    den = c if kind == 0 else a + b + c
    if den <= 0.0:
        return 0.0
    num = a - offset
    if num <= 0.0:
        return 0.0
    return num / den


@njit(cache=True)
def ratio_at_most(m00, m01, m02, m11, m12, m22, threshold, kind, offset=0.0):
    """Cheap proof that the flatness ratio is at most ``threshold``.

    The ratio is ``(a - offset) / c`` (kind 0) or ``(a - offset) / (a+b+c)``
    (kind 1), ``offset >= 0`` being the part of ``a`` that noise explains (0
    for the paper).  Returns True only when the matrix invariants (trace, sum
    of principal minors, determinant) prove ``ratio <= threshold``; False
    means "unknown, solve".  With ``m2/det = 1/a + 1/b + 1/c <= 3/a`` the
    smallest eigenvalue obeys ``a <= A = 3 det / m2``; with
    ``c >= (tr - A) / 2``, ``(a - o)/c <= 2(A - o) / (tr - A)``; and
    ``(a - o)/(a+b+c) <= (A - o) / tr``.  A relative margin of 1e-9 covers
    rounding, so the answer never contradicts a full solve.
    """
    tr = m00 + m11 + m22
    m2 = (m00 * m11 - m01 * m01) + (m00 * m22 - m02 * m02) + (m11 * m22 - m12 * m12)
    if m2 <= 0.0:
        return True  # rank <= 1 (to rounding): a = 0
    det = (m00 * (m11 * m22 - m12 * m12)
           - m01 * (m01 * m22 - m12 * m02)
           + m02 * (m01 * m12 - m11 * m02))
    if kind == 0:
        return 3.0 * det * (2.0 + threshold) <= (threshold * tr + 2.0 * offset) * m2 * (1.0 - 1e-9)
    return 3.0 * det <= (threshold * tr + offset) * m2 * (1.0 - 1e-9)


@njit(cache=True)
def approx_normal3(m00, m01, m02, m11, m12, m22):
    """A unit vector close to the smallest eigenvector of a positive semi-definite matrix.

    The largest cross product of two rows (a column of the adjugate, dominated
    by the smallest eigenvector when ``a << b``); no eigenvalue is solved for.
    Any unit vector ``v`` gives the rigorous bound ``a <= v^T M v`` that
    :func:`rayleigh_at_most` uses, so a poor ``v`` costs time, never
    correctness.
    """
    scale = max(m00, m11, m22)  # the largest |entry| of a PSD matrix is on its diagonal
    if not (scale > 0.0) or not math.isfinite(scale):
        return 0.0, 0.0, 1.0
    inv = 1.0 / scale
    return _nullvec(m00 * inv, m01 * inv, m02 * inv, m11 * inv, m12 * inv, m22 * inv)


@njit(cache=True)
def rayleigh_at_most(q, tr, threshold, kind, offset=0.0):
    """Proof from a Rayleigh quotient that the flatness ratio is at most ``threshold``.

    ``q = v^T M v`` for a unit vector v bounds the smallest eigenvalue, ``a <=
    q``, and then ``c >= (tr - q) / 2``; so ``(a - o)/c <= 2 (q - o) / (tr -
    q)`` (kind 0) and ``(a - o)/(a+b+c) <= (q - o) / tr`` (kind 1).  Costs a
    few flops where :func:`ratio_at_most` needs the determinant; with v the
    previous neighbourhood's normal it settles nearly every step on a
    surface.  A relative margin of 1e-9 covers rounding.
    """
    if kind == 0:
        return q * (2.0 + threshold) <= (threshold * tr + 2.0 * offset) * (1.0 - 1e-9)
    return q <= (threshold * tr + offset) * (1.0 - 1e-9)
