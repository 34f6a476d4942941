"""The 'plane' distance estimate (:func:`plane_distance`): h from the tangent plane of a point and
its nearest neighbours, where its neighbourhood leaves the plane, the far face's crease line or
two faces' intersection, and the edge of the sampled surface."""
import math

import numpy as np
from numba import njit, prange

from .local_noise import pooled_at_most, pooled_quantile
from .rows import row_blocks
from .moments import add_offset, moved_offset, point, query_disp
from .planefit import plane_of_sums, tangent_axes


# the angle correction of plane_distance (radians): h moves by the gain times the angle between the
# planes (at most ANGLE_HIGH) less ANGLE_REF; below ANGLE_LOW the move fades linearly to 0 at
# ANGLE_FADE (a far face that flat is as likely a curved face's bend as a crease)
ANGLE_FADE = math.radians(10.0)
ANGLE_LOW = math.radians(25.0)
ANGLE_HIGH = math.radians(90.0)
ANGLE_REF = math.radians(65.0)
# a nearest off-plane neighbour more than 45 degrees off the tangent plane is another sheet, unless
# the off-plane neighbours around it fit a plane steeper than this to the tangent plane: the far
# face of a crease seen from close to it (a thin part's far wall runs parallel)
STEEP_FACE_SIN = math.sin(math.radians(45.0))
# ... and it is another sheet (its full distance) only where p's own surface reaches past it: a
# neighbour no steeper than 45 degrees lies beyond its in-plane position, in its direction, by this
# many tolerances. A thin part's far wall lies over p's own face; a crease's far face, seen steeply
# from beside the crease where its samples are sparse (scan lines, i.i.d. holes), lies beyond where
# that face ends, and its in-plane distance is the one to keep (the steep-face fit needs 5 points of
# it). Points within tau of the plane alone would not do: a thin wall's curved face leaves the plane
# within a few spacings and its far wall then read as a crease (casting: 458 new false positives)
SHEET_MARGIN = 2.0
TRIM_PASSES = 2  # refits of the tangent plane without its far neighbours (plane_distance's trim) ...
TRIM_KEEP = 5  # ... each keeping at least this many of them
# a far face along a line (middle eigenvalue at most min_spread times the largest) fixes its plane
# only where its RMS across the line exceeds this many off-plane tolerances: 31 of the 20,000 points
# of a clean Poisson-disk cube fit 5 far-face points 0.6-0.8 tau across (the exact crease), while a
# scan line's points spread across by their noise alone (at most tau / 3.5)
LINE_WIDTH = 0.5
# a far face along one line within far_radius of the nearest off-plane neighbour is fitted again
# within this many times far_radius: where scan lines run beside a crease, its far face holds one
# line that near and the next a line gap beyond. So is one of fewer than 5 points (a scan line
# crossing the far face obliquely, an i.i.d. sample's hole) where the point's tolerance is the
# cloud's own: where the noise around it raised the tolerance (vegetation), so few points off the
# plane are more likely scatter, and a plane fitted farther out flagged more of it (MixedConifer's
# class 1 16.5% -> 18.4%). Scan lines R = 2 / 3 along-line spacings apart, nine models clean: median
# F1 0.752 / 0.624 -> 0.766 / 0.681; i.i.d. 0.855 -> 0.867; Poisson-disk within 0.002
SPARSE_FACE_REACH = 2.0
# the edge of the sampled surface (plane_distance's boundary): how far p and its neighbours reach,
# projected on the tangent plane, in this many directions evenly around it (the least over them
# overshoots the distance to a straight edge by at most the k_max radius times sin(pi / 16), 0.2)
EDGE_DIRECTIONS = 16
_EDGE_COS = np.cos(np.arange(EDGE_DIRECTIONS) * (2.0 * np.pi / EDGE_DIRECTIONS))
_EDGE_SIN = np.sin(np.arange(EDGE_DIRECTIONS) * (2.0 * np.pi / EDGE_DIRECTIONS))


@njit(parallel=True, cache=True)
def plane_distance(pts, query, nbr, d2, count, k_plane, k_max, tau, far_radius, far_rms, sin_min, min_spread,
                   out, disp=None, company=0.0, area_r2=0.0, k_ref=0, dense=1.4, angle_gain=0.0,
                   gap=0.0, gap_dense=1.2, rise=0.0, local_var=None, local_n=25, tau_per_sigma=0.0,
                   rms_per_sigma=0.0, two_faces=0.0, two_faces_floor=0.0, trim=0.0, boundary=0.0):
    """In-plane distance from each query to the nearest neighbour that leaves its tangent plane,
    or to the crease line where the surface beyond is a plane.

    The plane is fitted (about the mean) to the query and its first
    ``k_plane`` neighbours (less those ``trim`` leaves out).  Among the first ``k_max`` neighbours, those whose
    distance to the plane exceeds ``tau`` are "off the plane"; the result is
    the smallest distance, measured within the plane, from the query to one of
    them, and at most the distance to the ``k_max``-th neighbour (the largest
    neighbourhood: nothing farther can be seen).  A neighbour more than 45
    degrees off the plane counts with its full distance where the query's own
    surface reaches past it (a neighbour at most 45 degrees off the plane lies
    beyond its in-plane position, in its direction, by SHEET_MARGIN x ``tau``): that is
    another sheet (the far wall of a thin part), whose in-plane distance would be
    about 0, not a crease, beyond which the surface leaves the plane gradually.
    Where the own surface ends short of it, it is a crease's far face seen steeply
    (sparse far-face samples: scan lines that cross a face at a grazing angle, the
    holes of i.i.d. samples) and counts with its in-plane distance.

    Where that neighbour is more than 45 degrees off the plane, the off-plane
    neighbours (steep ones too) within ``far_radius`` of it may still fit a plane
    (the RMS test below) that meets the tangent plane at more than 45 degrees: the
    far face of a crease seen from close to it, not a parallel sheet; then the
    result is the in-plane distance to their intersection line, if that is smaller.
    On i.i.d. samples the far face has holes, and the nearest far-face point above
    a point beside a right-angle crease was often 2-3 spacings up.

    That nearest off-plane neighbour q lies past the crease by its height
    over the slope of the far face: for a 35 degree crease and ``tau`` = 0.2
    spacings about 0.3 spacings, plus the sampling gap, against about 0 for a
    90 degree one.  So where the off-plane neighbours within ``far_radius`` of
    q (at least 5 of them) fit a plane with an RMS residual below ``far_rms``
    that meets the tangent plane at more than asin(``sin_min``), the distance
    is instead the in-plane distance to the two planes' intersection line, if
    that is smaller.  Curved surfaces fit no plane that well and keep the
    nearest-neighbour distance.

    Parameters
    ----------
    pts : (N, 3) float array
    query : (m,) int array
    nbr, d2 : (m, W) arrays
        Sorted neighbour rows (self excluded) and squared distances.
    count : (m,) int array
        Valid neighbours per row.
    k_plane, k_max : int
        Neighbours fitting the plane; neighbours searched.
    tau : float
        Off-plane tolerance (input units).
    far_radius, far_rms : float
        Radius around q of the far-face fit, and its largest RMS residual
        (input units); ``far_radius`` 0 turns the crease-line estimate off. Where
        the points that near lie along one line (or are fewer than 5, where the
        point's tolerance is ``tau`` itself), the fit takes those within
        SPARSE_FACE_REACH x ``far_radius``.
    sin_min : float
        Sine of the smallest angle between the planes for the crease-line estimate.
    min_spread : float
        Where the middle eigenvalue of the tangent-plane fit is at most this
        fraction of the largest (near-collinear neighbours, as along the scan
        lines of a sparse airborne strip), there is no plane to leave: the
        result is the ``k_max``-th neighbour's distance.  A far face (crease line,
        two faces, steep face) whose points spread no more than that, and no more
        than LINE_WIDTH x ``tau`` across, is no fit either: the off-plane points
        beyond a crease that one scan line crosses lie along it, and every plane
        through that line fits them.
    out : (m,) float64
    disp : (N, 3) float32 array, optional
        Per-point displacement (the denoising projection): the estimate sees
        ``pts + disp`` (neighbour rows stay those of ``pts``; ``d2`` is then
        not read but recomputed from the moved offsets).
    company : float, default 0
        Where positive: an off-plane neighbour counts only if another one lies within
        ``company`` of it (input units).  A lone point just off the plane (an outlier) is
        no far side of a crease.
    area_r2, k_ref, dense : float, int, float
        Where ``area_r2`` is positive, the squared distance of the ``k_ref``-th neighbour at
        the cloud's typical density: a row whose ``k_ref``-th neighbour is nearer, the density
        q = area_r2 / d2 times the typical with q >= ``dense``, fits its plane to
        round(q k_plane) neighbours (at most k_max), so the plane spans the same area as
        elsewhere (a curved face then leaves it as far away where the sampling is denser).
    angle_gain : float, default 0
        Where positive (input units per radian) and the far face could be fitted (5 or more
        points, whether or not it passed the tests above), the result moves by ``angle_gain``
        times the angle between the planes (at most 90 degrees) less 65 degrees, and stays
        >= 0; below 25 degrees the move fades linearly to 0 at 10 (:func:`_angle_move`). Under
        noise the estimate overshoots at gentle creases and falls short at steep ones (see
        ``fastfeat.plane_estimate.PLANE_ANGLE_GAIN``).
    gap, gap_dense : float, default 0, 1.2
        Where ``gap`` is positive (input units) and ``area_r2`` is given: in a row at least
        ``gap_dense`` times denser than typical (q as above; near creases q reads up to ~1.2
        on even samples, the 3-D ball there holding more surface) whose result is its nearest
        off-plane neighbour's distance (not the ``k_max`` radius, not the crease line), the
        result grows by ``gap`` times (1 - max(1/4, 1/sqrt(q))).  That neighbour lies beyond
        where the surface leaves the plane by about a sampling gap, which shrinks with the
        local spacing: without this a curved face reads nearer a feature where the sampling
        is denser (see ``fastfeat.plane_estimate.PLANE_GAP``).
    rise : float, default 0
        Where positive, a neighbour is off the plane only if it also rises above it more steeply
        than this slope as seen from the query: its offset exceeds ``rise`` times its in-plane
        distance.  A bend gentler than about twice atan(``rise``) then leaves no neighbour off
        the plane, nor does a curved face within about its radius times ``rise``; the far-face
        fit and the company test still take every neighbour beyond ``tau``.
    local_var : (N,) float array, optional
        Per-point noise variance (input units squared: the residual variance of each point's
        denoising plane, :func:`project_to_plane`'s ``fits``).  Where given,
        each row's ``tau`` is at least ``tau_per_sigma`` and its ``far_rms`` at least
        ``rms_per_sigma`` times the square root of the median of ``local_var`` over the query
        and its first ``local_n - 1`` neighbours (:func:`fastfeat.kernels.local_noise.pooled_quantile`):
        the tolerances follow noise that differs across the cloud.
    local_n : int, default 25
    tau_per_sigma, rms_per_sigma : float, default 0
    two_faces : float, default 0
        Where positive and the far face beyond the nearest off-plane neighbour is a plane (the
        ``far_rms`` test) too flat for the crease line (at most asin(``sin_min``) to the tangent
        plane): if the nearest off-plane neighbour on the other side of the query (the
        same side of the tangent plane) has such a far face too, the two far planes meet at more
        than asin(``sin_min``) and the point of their intersection line nearest the query lies
        within ``two_faces`` x ``tau`` (at least ``two_faces_floor``) of it along the normal, the
        result is at most the in-plane distance to that point (:func:`_two_faces`; before the
        angle correction). A point on a crease that denoising rounded off fits the bisector plane,
        which each face leaves at half the crease's angle: too flat for the crease-line estimate.
    two_faces_floor : float, default 0
        The least of that tolerance along the normal (input units): the denoising lowers a
        crease's apex by an amount that grows with its neighbourhood, not with the noise left.
    trim : float, default 0
        Where positive, the plane is fitted again (up to ``TRIM_PASSES`` times) to the query
        and those of its ``k_plane`` neighbours within ``trim`` x ``tau`` of the last fit, while
        that leaves some out and at least ``TRIM_KEEP``: beside a crease the first fit leans
        towards the far face's points among them, and the near face then leaves the tilted
        plane as if it were the far side (clumped, i.i.d. samples, whose ``k_plane``
        neighbours reach farther in mean spacings).
    boundary : float, default 0
        Where positive, the result is at most the distance from the query to the edge of the
        sampled surface (an open boundary: a mesh's hole or rim), where that is under ``boundary``
        times the ``k_max``-th neighbour's distance: the least, over EDGE_DIRECTIONS directions in
        the tangent plane, of how far the query and its first ``k_max`` neighbours, projected on
        it, reach in that direction (:func:`_edge_of_surface`; inside the surface every direction
        reaches about that distance). Only where the tangent plane passes within ``tau`` of the
        query: a stray off the surface (an outlier) has all its neighbours to one side too.
    """
    m = query.shape[0]
    # a pooled variance at most this raises neither tolerance (a hair under the bound, so that the
    # test below never skips a median that would have raised one)
    keeps = min(_variance_bound(tau, tau_per_sigma), _variance_bound(far_rms, rms_per_sigma)) * (1.0 - 1e-9)
    # rows in blocks, each with scratch for its rows' moved offsets (no allocation per row)
    nblocks, per = row_blocks(m)
    for b in prange(0, nblocks):
        off = np.empty((nbr.shape[1], 5), np.float64)
        pool = np.empty(local_n, np.float64)
        reach = np.empty(EDGE_DIRECTIONS, np.float64)
        for r in range(b * per, min(m, (b + 1) * per)):
            t, rms = tau, far_rms
            n_pool = min(local_n, count[r] + 1)
            # the tolerances follow the noise around the query, where its median raises them (most
            # rows of a smooth face: no median needed, ahn3_cropped_2 72% of them)
            if local_var is not None and not pooled_at_most(local_var, query[r], nbr, r, n_pool, 0.5, keeps):
                s = np.sqrt(pooled_quantile(local_var, query[r], nbr, r, n_pool, 0.5, pool))
                t = max(t, tau_per_sigma * s)
                rms = max(rms, rms_per_sigma * s)
            out[r] = _row_distance(pts, query, nbr, d2, count, r, k_plane, k_max, t, far_radius, rms,
                                   sin_min, min_spread, disp, company, area_r2, k_ref, dense, angle_gain, gap,
                                   gap_dense, rise, off, two_faces, two_faces_floor, trim, t > tau, boundary,
                                   reach)


@njit(cache=True)
def _variance_bound(tol, per_sigma):
    """The largest variance whose sigma times ``per_sigma`` stays within ``tol`` (inf where
    ``per_sigma`` is 0: none raises it)."""
    return (tol / per_sigma) ** 2 if per_sigma > 0.0 else np.inf


@njit(cache=True)
def _row_distance(pts, query, nbr, d2, count, r, k_plane, k_max, tau, far_radius, far_rms, sin_min, min_spread,
                  disp, company, area_r2, k_ref, dense, angle_gain, gap, gap_dense, rise, off, two_faces,
                  two_faces_floor, trim, rough, boundary, reach):
    """:func:`plane_distance` of row ``r``; ``off`` (W, 5) scratch: each neighbour's moved
    offset from the query, its squared distance and its offset along the tangent plane's normal,
    computed once and reused by every test; ``rough``: whether the noise around the query raised
    its tolerance ``tau`` over the cloud's; ``reach`` (EDGE_DIRECTIONS,) scratch of
    :func:`_edge_of_surface`."""
    q = query[r]
    px, py, pz = point(pts, q)
    qdx, qdy, qdz = query_disp(disp, q)
    kmax = min(k_max, count[r])
    kp = min(k_plane, count[r])
    q_dense = 0.0  # the row's density against the typical (0: not read)
    if area_r2 > 0.0 and count[r] >= k_ref and d2[r, k_ref - 1] > 0.0:
        q_dense = area_r2 / d2[r, k_ref - 1]
        if q_dense >= dense:  # compared as floats first: q_dense may be inf (a subnormal d2)
            kp = kmax if kp * q_dense + 0.5 >= kmax else int(kp * q_dense + 0.5)
    for j in range(max(kmax, kp)):
        dx, dy, dz = moved_offset(pts, disp, nbr[r, j], px, py, pz, qdx, qdy, qdz)
        off[j, 0] = dx
        off[j, 1] = dy
        off[j, 2] = dz
        off[j, 3] = _dist2(d2, r, j, disp, dx, dy, dz)
    # the tangent plane: moments of p (a zero offset) and its first kp neighbours about p
    s00 = s01 = s02 = s11 = s12 = s22 = sx = sy = sz = 0.0
    for j in range(kp):
        s00, s01, s02, s11, s12, s22, sx, sy, sz = add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz,
                                                              off[j, 0], off[j, 1], off[j, 2])
    mx, my, mz, a, b, c, nx, ny, nz = plane_of_sums(s00, s01, s02, s11, s12, s22, sx, sy, sz, kp + 1.0)
    off0 = mx * nx + my * ny + mz * nz  # the plane's offset from p along the normal
    for _ in range(TRIM_PASSES if trim > 0.0 else 0):
        s00 = s01 = s02 = s11 = s12 = s22 = sx = sy = sz = 0.0
        n_in = 0
        for j in range(kp):
            if abs(off[j, 0] * nx + off[j, 1] * ny + off[j, 2] * nz - off0) <= trim * tau:
                n_in += 1
                s00, s01, s02, s11, s12, s22, sx, sy, sz = add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz,
                                                                      off[j, 0], off[j, 1], off[j, 2])
        if n_in == kp or n_in < TRIM_KEEP:
            break
        mx, my, mz, a, b, c, nx, ny, nz = plane_of_sums(s00, s01, s02, s11, s12, s22, sx, sy, sz, n_in + 1.0)
        off0 = mx * nx + my * ny + mz * nz
    best = off[kmax - 1, 3] if kmax > 0 else 0.0
    cap2 = best
    if not b > min_spread * c:  # neighbours along a line (a scan line): no tangent plane to leave
        return np.sqrt(best)
    company2 = company * company
    # np.int64, not a literal -1: see fastfeat.kernels
    bj = np.int64(-1)  # the nearest off-plane neighbour, if it is not on another sheet
    bs = np.int64(-1)  # ... if it is
    for j in range(kmax):
        off[j, 4] = off[j, 0] * nx + off[j, 1] * ny + off[j, 2] * nz  # offset from p along the normal
    for j in range(kmax):
        along = off[j, 4]
        dd = off[j, 3]
        ip2 = dd - along * along
        height = along - off0
        if _leaves(height, ip2, tau, rise):
            sheet = along * along > ip2  # steeper than 45 deg: another sheet, or a crease's far face
            if sheet and not (ip2 < best and _beyond_own_surface(off, kmax, j, nx, ny, nz, tau, ip2)):
                ip2 = dd
            if ip2 < 0.0:
                ip2 = 0.0
            if ip2 < best and (company2 <= 0.0 or _has_company(off, kmax, j, off0, tau, company2)):
                best = ip2
                bj = -1 if sheet else j
                bs = j if sheet else -1
    h = np.sqrt(best)
    nearest = best < cap2  # h is an off-plane neighbour's distance
    if bj >= 0 and far_radius > 0.0:
        face = _far_face(off, kmax, off0, tau, bj, far_radius, min_spread, np.bool_(False))
        if face[0] == 0 or (face[0] < 5 and not rough):  # along a line, or too few: look farther
            face = _far_face(off, kmax, off0, tau, bj, SPARSE_FACE_REACH * far_radius, min_spread, np.bool_(False))
        line, angle, flat = _crease_line(face, nx, ny, nz, off0, far_rms, sin_min)
        if line < h:
            h = line
            nearest = False
        if two_faces > 0.0 and flat:  # a crease the denoising rounded off, between two planar faces?
            two = _two_faces(off, kmax, nx, ny, nz, off0, tau, bj, face, far_radius, far_rms, sin_min, min_spread, rise,
                             company2, max(two_faces * tau, two_faces_floor))
            if two < h:
                h = two
                nearest = False
        if angle_gain > 0.0 and angle > ANGLE_FADE:
            h = max(0.0, h + angle_gain * _angle_move(angle))
    if bs >= 0 and far_radius > 0.0:  # a crease's steep far face, or a sheet?
        steep = _far_face(off, kmax, off0, tau, bs, far_radius, min_spread, np.bool_(True))
        line = _crease_line(steep, nx, ny, nz, off0, far_rms, STEEP_FACE_SIN)[0]
        if line < h:
            h = line
            nearest = False
    if gap > 0.0 and nearest and q_dense >= gap_dense:
        h += gap * (1.0 - max(0.25, 1.0 / np.sqrt(q_dense)))
    if boundary > 0.0 and abs(off0) <= tau:  # a stray off the surface reads no edge of it
        limit = boundary * np.sqrt(cap2)
        edge = _edge_of_surface(off, kmax, nx, ny, nz, limit, reach)
        if edge < limit and edge < h:
            h = edge
    return h


@njit(cache=True)
def _edge_of_surface(off, kmax, nx, ny, nz, limit, reach):
    """Distance from p to the edge of its sampled surface, as far as its first ``kmax``
    neighbours (``off``: offsets from p, sorted by distance) show it: the least, over
    EDGE_DIRECTIONS directions evenly around p's tangent plane (unit normal n), of the farthest
    projection of p (0) and its neighbours on that direction; ``limit`` where that is at least
    ``limit`` (``reach``: scratch for the EDGE_DIRECTIONS reaches)."""
    ux, uy, uz, vx, vy, vz = tangent_axes(nx, ny, nz)
    reach[:] = 0.0
    short = EDGE_DIRECTIONS  # directions whose reach is still under the limit
    # the farthest first: inside a surface the outer ring's few points reach the limit every way,
    # and no nearer neighbour (none reaches farther than its distance) could then matter
    for j in range(kmax - 1, -1, -1):
        wu = off[j, 0] * ux + off[j, 1] * uy + off[j, 2] * uz
        wv = off[j, 0] * vx + off[j, 1] * vy + off[j, 2] * vz
        for i in range(EDGE_DIRECTIONS):
            s = wu * _EDGE_COS[i] + wv * _EDGE_SIN[i]
            if s > reach[i]:
                if reach[i] < limit <= s:
                    short -= 1
                reach[i] = s
        if short == 0:
            return limit
    return reach.min()


@njit(cache=True)
def _beyond_own_surface(off, kmax, j, nx, ny, nz, tau, ip2):
    """Whether neighbour ``j`` (squared in-plane distance ``ip2`` from p) lies beyond where p's own
    surface ends in its direction: no neighbour at most 45 degrees off p's plane (normal n) reaches
    past j's in-plane position by SHEET_MARGIN x ``tau`` (``off``: offsets from p, squared
    distances in column 3, offsets along the normal in column 4)."""
    x = np.sqrt(max(ip2, 0.0))
    if not x > 0.0:
        return False
    wx = off[j, 0] - off[j, 4] * nx  # j's in-plane offset, length x
    wy = off[j, 1] - off[j, 4] * ny
    wz = off[j, 2] - off[j, 4] * nz
    reach = (x + SHEET_MARGIN * tau) * x  # in-plane projections compared times x
    for i in range(kmax - 1, -1, -1):  # the farthest first: those reach past j soonest
        along = off[i, 4]
        if along * along <= off[i, 3] - along * along and off[i, 0] * wx + off[i, 1] * wy + off[i, 2] * wz >= reach:
            return False
    return True


@njit(cache=True)
def _leaves(height, ip2, tau, rise):
    """Whether a neighbour at ``height`` over the tangent plane and squared in-plane distance
    ``ip2`` counts as off the plane: beyond ``tau`` and rising more steeply than ``rise``."""
    return abs(height) > tau and height * height > rise * rise * max(ip2, 0.0)


@njit(cache=True)
def _angle_move(angle):
    """The angle correction's move per unit gain for a far face at ``angle`` (radians) to the
    tangent plane: ``min(angle, ANGLE_HIGH) - ANGLE_REF`` from ``ANGLE_LOW`` up, fading linearly
    to 0 at ``ANGLE_FADE`` below it."""
    if angle >= ANGLE_LOW:
        return min(angle, ANGLE_HIGH) - ANGLE_REF
    return (ANGLE_LOW - ANGLE_REF) * (angle - ANGLE_FADE) / (ANGLE_LOW - ANGLE_FADE)


@njit(cache=True)
def _has_company(off, kmax, j, off0, tau, company2):
    """Whether another of the first ``kmax`` neighbours (``off``: offsets from p, and along p's
    normal in column 4) within sqrt(``company2``) of neighbour ``j`` is off p's plane too
    (offset off0 from p, tolerance tau)."""
    for c in range(kmax):
        if c == j or not abs(off[c, 4] - off0) > tau:  # the cheaper test first: most are on the plane
            continue
        ex = off[c, 0] - off[j, 0]
        ey = off[c, 1] - off[j, 1]
        ez = off[c, 2] - off[j, 2]
        if ex * ex + ey * ey + ez * ez <= company2:
            return True
    return False


@njit(cache=True)
def _dist2(d2, r, j, disp, dx, dy, dz):
    """Squared distance of neighbour ``j`` of row ``r``: the row's own, or, for moved points, that
    of the moved offset ``(dx, dy, dz)``."""
    if disp is None:
        return d2[r, j]
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def _far_face(off, kmax, off0, tau, bj, far_radius, min_spread, steep):
    """Plane of the off-plane, not-another-sheet neighbours (with ``steep``, those more than 45
    degrees off the plane too) within ``far_radius`` of neighbour ``bj`` (``off``: the
    neighbours' offsets from p, squared distances and offsets along p's normal; ``off0``: the
    tangent plane's offset from p): their count, their mean's offset from p, the residual sum of
    squares and the unit normal (count < 5: no fit; count 0 too where the middle eigenvalue of
    their scatter is at most ``min_spread`` times the largest and their RMS across their line at
    most LINE_WIDTH x ``tau``: points along a line fix no plane)."""
    fr2 = far_radius * far_radius
    # moments of the far face about q = neighbour bj (small offsets)
    s00 = s01 = s02 = s11 = s12 = s22 = sx = sy = sz = 0.0
    cnt = 0
    for j in range(kmax):
        ex = off[j, 0] - off[bj, 0]
        ey = off[j, 1] - off[bj, 1]
        ez = off[j, 2] - off[bj, 2]
        if ex * ex + ey * ey + ez * ez >= fr2:
            continue
        along = off[j, 4]
        ip2 = off[j, 3] - along * along
        if abs(along - off0) <= tau or (along * along > ip2 and not steep):
            continue
        s00, s01, s02, s11, s12, s22, sx, sy, sz = add_offset(s00, s01, s02, s11, s12, s22, sx, sy, sz, ex, ey, ez)
        cnt += 1
    if cnt < 5:
        return cnt, 0.0, 0.0, 0.0, np.inf, 0.0, 0.0, 1.0
    mx, my, mz, a, b, cc, fx, fy, fz = plane_of_sums(s00, s01, s02, s11, s12, s22, sx, sy, sz, float(cnt))
    # along a line (one scan line beyond a crease), which any plane through it fits; a thin strip
    # that spreads across by more than the noise (a few Poisson-disk points) still fixes its plane
    if not (b > min_spread * cc or b > cnt * (LINE_WIDTH * tau) ** 2):
        return 0, 0.0, 0.0, 0.0, np.inf, 0.0, 0.0, 1.0
    return cnt, off[bj, 0] + mx, off[bj, 1] + my, off[bj, 2] + mz, a, fx, fy, fz


@njit(cache=True)
def _planar(cnt, a, far_rms):
    """Whether a far face of ``cnt`` points with residual sum of squares ``a`` (:func:`_far_face`)
    is a plane: 5 points or more, RMS residual at most ``far_rms``."""
    return cnt >= 5 and a <= far_rms * far_rms * cnt


@njit(cache=True)
def _crease_line(face, nx, ny, nz, off0, far_rms, sin_min):
    """In-plane distance from p to where the far face ``face`` (:func:`_far_face`) meets p's
    tangent plane (normal n, offset off0 from p), the angle between the two planes (nan without
    a fit) and whether the far face is a plane too parallel for that; the distance is infinity
    where the far face is no plane or too parallel (see plane_distance)."""
    cnt, cx, cy, cz, a, fx, fy, fz = face
    if cnt < 5:
        return np.inf, np.nan, False
    # u: the far normal's part within p's plane; |u| = sine of the angle between the planes
    cos = fx * nx + fy * ny + fz * nz
    ux = fx - cos * nx
    uy = fy - cos * ny
    uz = fz - cos * nz
    sin = np.sqrt(ux * ux + uy * uy + uz * uz)
    angle = np.arctan2(sin, abs(cos))
    if not _planar(cnt, a, far_rms):  # not a plane: a curved surface, a corner
        return np.inf, angle, False
    if sin <= sin_min:
        return np.inf, angle, True
    # p projected onto its plane and its height over the far plane (offsets from p: no cancellation
    # at UTM-sized coordinates), and the slope along u
    hx = off0 * nx - cx
    hy = off0 * ny - cy
    hz = off0 * nz - cz
    return abs(hx * fx + hy * fy + hz * fz) / sin, angle, False


@njit(cache=True)
def _two_faces(off, kmax, nx, ny, nz, off0, tau, bj, face, far_radius, far_rms, sin_min, min_spread, rise, company2,
               gap_tol):
    """In-plane distance from p to the line where two planar far faces meet, ``face`` beyond the
    nearest off-plane neighbour ``bj`` (:func:`_far_face`, a plane) and one beyond the nearest
    off-plane neighbour on the other side of p (the same side of the tangent plane), where they
    meet at more than asin(``sin_min``) and that line passes within ``gap_tol`` of p along the
    normal; else inf.

    A point on a crease that denoising rounded off fits the bisector as its tangent plane: each
    face leaves it at half the crease's angle, too flat for :func:`_crease_line`, and its
    nearest off-plane neighbour lies tau / tan(half the angle) away on either side, while the
    faces' intersection line passes through p (the apex). A curved face leaves the plane both ways
    too, but the planes fitted to it beyond meet about as far above p as those faces lie below
    p's tangent plane: tau or more.
    """
    hb = off[bj, 4] - off0
    ux = off[bj, 0] - off[bj, 4] * nx
    uy = off[bj, 1] - off[bj, 4] * ny
    uz = off[bj, 2] - off[bj, 4] * nz
    b2 = np.int64(-1)  # not a literal -1 (see _row_distance)
    best2 = np.inf
    for j in range(kmax):
        along = off[j, 4]
        height = along - off0
        ip2 = off[j, 3] - along * along
        if height * hb <= 0.0 or along * along > ip2 or not _leaves(height, ip2, tau, rise):
            continue
        vx = off[j, 0] - along * nx
        vy = off[j, 1] - along * ny
        vz = off[j, 2] - along * nz
        if vx * ux + vy * uy + vz * uz >= 0.0 or ip2 >= best2:
            continue
        if company2 > 0.0 and not _has_company(off, kmax, j, off0, tau, company2):
            continue
        best2 = ip2
        b2 = j
    if b2 < 0:
        return np.inf
    n1, c1x, c1y, c1z, a1, f1x, f1y, f1z = face
    n2, c2x, c2y, c2z, a2, f2x, f2y, f2z = _far_face(off, kmax, off0, tau, b2, far_radius, min_spread, np.bool_(False))
    if not _planar(n2, a2, far_rms):
        return np.inf
    c = f1x * f2x + f1y * f2y + f1z * f2z
    s2 = 1.0 - c * c  # squared sine of the angle between the far planes
    if s2 <= sin_min * sin_min:
        return np.inf
    # the point of their intersection line nearest p: a f1 + b f2 on both planes
    d1 = f1x * c1x + f1y * c1y + f1z * c1z
    d2 = f2x * c2x + f2y * c2y + f2z * c2z
    a = (d1 - c * d2) / s2
    b = (d2 - c * d1) / s2
    x = a * f1x + b * f2x
    y = a * f1y + b * f2y
    z = a * f1z + b * f2z
    along = x * nx + y * ny + z * nz  # the line's height over p (the apex of a crease's V)
    if abs(along) > gap_tol:
        return np.inf
    return np.sqrt(max(x * x + y * y + z * z - along * along, 0.0))
