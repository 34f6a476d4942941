"""Slow, obviously-right references for every stage (plain numpy, explicit loops).

Each function mirrors the documented semantics of its fastfeat counterpart:
neighbours exclude the point itself and are ordered by (d2, x, y, z); the
covariance is rebuilt from scratch at every k and solved with
``np.linalg.eigvalsh``; the filter is a double loop.
"""
import math

import numpy as np


def knn(points, k):
    """Brute-force sorted kNN: (indices (N, k), squared distances (N, k))."""
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    idx = np.empty((n, k), dtype=np.int64)
    d2 = np.empty((n, k))
    for i in range(n):
        d = p - p[i]
        dist2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]
        others = np.delete(np.arange(n), i)
        near = others
        if 0 < k < others.size:  # those as near as the k-th nearest (ties too) hold the first k
            near = others[dist2[others] <= np.partition(dist2[others], k - 1)[k - 1]]
        o = np.lexsort((p[near, 2], p[near, 1], p[near, 0], dist2[near]))
        idx[i] = near[o[:k]]
        d2[i] = dist2[idx[i]]
    return idx, d2


def tested_sizes(k_min, k_max, k_step):
    ks = list(range(k_min, k_max + 1, k_step))
    if ks[-1] != k_max:
        ks.append(k_max)
    return ks


def ratio(evals, kind):
    a, b, c = evals
    den = c if kind == "a/c" else a + b + c
    return 0.0 if den <= 0 else max(a, 0.0) / den


def distance_field(points, k_min=8, k_max=64, k_step=1, ratio_threshold=0.1, ratio_kind="a/c",
                   center="point", derivative_weight=0.0, table=None, positions=None):
    """Per point: (h, radius, k_stop, fired) from eigvalsh at every tested k.

    Neighbours are ordered by ``points`` (or ``table``); ``positions`` (default
    ``points``) are the coordinates the covariances and radii are computed from, or a
    ``(base, displacement)`` pair (see :func:`denoise`) whose offsets are taken as
    ``(base_j - base_i) + (disp_j - disp_i)``.
    """
    idx, d2 = knn(points, k_max) if table is None else table
    if isinstance(positions, tuple):
        base, disp = (np.asarray(a, dtype=np.float64) for a in positions)
    else:
        base = np.asarray(points if positions is None else positions, dtype=np.float64)
        disp = np.zeros_like(base)

    def offsets(i, j):
        return (base[j] - base[i]) + (disp[j] - disp[i])
    p = base
    n = p.shape[0]
    h = np.empty(n)
    radius = np.empty(n)
    k_stop = np.empty(n, dtype=np.int64)
    fired = np.zeros(n, dtype=bool)
    ks = tested_sizes(k_min, k_max, k_step)
    for i in range(n):
        stop = k_max
        f_prev, k_prev = None, None
        for k in ks:
            d = offsets(i, idx[i, :k])
            if center == "mean":
                d = d - d.mean(axis=0)
            f = ratio(np.linalg.eigvalsh(d.T @ d), ratio_kind)
            score = f
            if derivative_weight and k_prev is not None:
                score = f + derivative_weight * (f - f_prev) / (k - k_prev)
            f_prev, k_prev = f, k
            if score > ratio_threshold:
                stop = k
                fired[i] = True
                break
        k_stop[i] = stop
        radius[i] = np.sqrt(d2[i, stop - 1]) if positions is None else np.linalg.norm(offsets(i, idx[i, stop - 1]))
        h[i] = 0.0 if (fired[i] and stop == k_min) else radius[i]
    return h, radius, k_stop, fired


def denoise(points, k, sigma=0.0, gate=4.0, tol=2.2, local=False, lone=3.5):
    """Each point projected onto the plane (eigh, smallest eigenvector) of it and its k
    nearest neighbours about their mean, as (point, float32 displacement): the moved point
    is their sum (fastfeat keeps the displacement in float32).  With ``sigma`` > 0 and k >= 5,
    a point more than lone * sigma from that plane and farther from it than each of its
    neighbours takes instead the plane of its neighbours alone (its residual variance: sum of
    squares over k - 3), where that variance is at most gate * sigma^2.  With ``sigma`` > 0, a point
    whose plane's residual variance (sum of squares over k - 2) exceeds gate * sigma^2 is
    projected instead onto the plane with the smallest residual variance among its own and its
    k neighbours' planes that it lies within tol * sigma of.  With ``local``, sigma^2 is each
    point's own: over it and its k neighbours, the median of each one's lower quartile (rank
    floor(k / 4) of k + 1) of the variances over its own k neighbours and itself."""
    p = np.asarray(points, dtype=np.float64)
    idx, _ = knn(p, k)
    mu = np.empty_like(p)
    normal = np.empty_like(p)
    var = np.empty(len(p))
    for i in range(p.shape[0]):
        nb = np.vstack([p[i], p[idx[i]]])
        mu[i] = nb.mean(axis=0)
        w, v = np.linalg.eigh((nb - mu[i]).T @ (nb - mu[i]))
        normal[i], var[i] = v[:, 0], max(w[0], 0.0) / (k - 2)
        dist = np.abs((nb - mu[i]) @ normal[i])
        if sigma > 0 and k >= 5 and dist[0] > lone * sigma and dist[0] >= dist[1:].max():
            mu_n = p[idx[i]].mean(axis=0)
            w_n, v_n = np.linalg.eigh((p[idx[i]] - mu_n).T @ (p[idx[i]] - mu_n))
            if max(w_n[0], 0.0) / (k - 3) <= gate * float(sigma) ** 2:
                mu[i], normal[i], var[i] = mu_n, v_n[:, 0], max(w_n[0], 0.0) / (k - 3)
    var = var.astype(np.float32).astype(np.float64)  # fastfeat keeps the planes in float32
    pools = np.column_stack([np.arange(len(p)), idx])
    if local:
        low = np.sort(var[pools], axis=1)[:, k // 4].astype(np.float32).astype(np.float64)
        s2 = np.sort(low[pools], axis=1)[:, k // 2]
    else:
        s2 = np.full(len(p), float(sigma) ** 2)
    # a neighbour's plane is read as kept: its mean's offset and normal in float32
    mu32 = (mu - p).astype(np.float32).astype(np.float64)
    n32 = normal.astype(np.float32).astype(np.float64)
    out = np.empty_like(p)
    for i in range(p.shape[0]):
        best = i
        if sigma > 0 and var[i] > gate * s2[i]:
            for c in idx[i]:
                if var[c] < var[best] and abs(((p[c] - p[i]) + mu32[c]) @ n32[c]) <= tol * np.sqrt(s2[i]):
                    best = c
        if best == i:
            out[i] = -np.dot(p[i] - mu[i], normal[i]) * normal[i]
        else:
            out[i] = ((p[best] - p[i]) + mu32[best]) @ n32[best] * n32[best]
    return p, out.astype(np.float32)


def bilateral(points, values, nbr, sigma_spatial, sigma_range, alpha, iterations=1):
    """Explicit double loop of the paper's filter over each point and its neighbours."""
    p = np.asarray(points, dtype=np.float64)
    h = np.asarray(values, dtype=np.float64).copy()
    for _ in range(iterations):
        out = np.empty_like(h)
        for j in range(len(h)):
            num, den = h[j], 1.0
            for i in nbr[j]:
                w = np.exp(-np.sum((p[i] - p[j]) ** 2) / (2 * sigma_spatial ** 2)
                           - (h[j] - h[i]) ** 2 / (2 * sigma_range ** 2))
                num += w * h[i]
                den += w
            out[j] = (1 - alpha) * h[j] + alpha * num / den
        h = out
    return h


def detect(points, k_min=8, k_max=64, k_step=1, ratio_threshold=0.1, ratio_kind="a/c", center="point",
           derivative_weight=0.0, replace_zeros=True, filter_alpha=0.5, filter_sigma_spatial=1.0,
           filter_sigma_range=1.0, filter_neighbors=16, filter_iterations=1):
    """The whole pipeline: returns (h, filtered, k_stop, spacing, max_h)."""
    p = np.asarray(points, dtype=np.float64)
    table = knn(p, max(k_max, filter_neighbors))
    h, radius, k_stop, _ = distance_field(p, k_min, k_max, k_step, ratio_threshold, ratio_kind, center,
                                          derivative_weight, table=table)
    # nearest neighbour at a non-zero distance (duplicates do not shrink the spacing)
    spacing = np.mean([np.sqrt(row[row > 0][0]) if (row > 0).any() else 0.0 for row in table[1]])
    max_h = radius.max()
    vals = h.copy()
    if replace_zeros:
        vals[h == 0] = -max_h
    filtered = bilateral(p, vals, table[0][:, :filter_neighbors], filter_sigma_spatial * spacing,
                         filter_sigma_range * spacing, filter_alpha, filter_iterations)
    return h, filtered, k_stop, spacing, max_h


def plane_distance(points, k_plane, k_max, tau, far_radius=0.0, far_rms=0.0, sin_min=0.5, min_spread=0.0,
                   rows_from=None, company=0.0, area_r2=0.0, k_ref=0, dense=1.4, angle_gain=0.0, gap=0.0,
                   gap_dense=1.2, rise=0.0, two_faces=0.0, two_faces_floor=0.0, trim=0.0, sparse_reach=2.0,
                   rough=None, boundary=0.0):
    """In-plane distance to the nearest of the k_max neighbours farther than tau from the
    plane fitted (about the mean) to the point and its k_plane neighbours, or the full distance
    for a neighbour more than 45 degrees off the plane where one no steeper lies beyond its
    in-plane position, in its direction, by 2 tau (another sheet over the point's own surface,
    not a crease's far face beyond where that surface ends); at most the k_max radius.  Where that
    nearest neighbour q is no such sheet and the off-plane, non-sheet neighbours within
    far_radius of q (5 or more) fit a plane with RMS residual <= far_rms at more than
    asin(sin_min) to the tangent plane: the smaller of that and the in-plane distance from the
    point to the planes' intersection line.  Where the tangent fit's middle eigenvalue is at most
    min_spread times its largest (near-collinear neighbours): the k_max radius.
    ``rows_from``: the points whose nearest neighbours are taken (the same indices; default
    ``points``), as the pipeline takes the original points' rows for the denoised ones.
    ``company`` > 0: an off-plane neighbour counts only if another off-plane neighbour lies
    within ``company`` of it.  ``area_r2`` > 0: where the k_ref-th neighbour's squared distance
    is at most area_r2 / dense, the plane is fitted to round(k_plane * area_r2 / d2) neighbours
    (at most k_max) instead.  ``angle_gain`` > 0: where that far face has 5 or more points (tests
    passed or not), the result moves by angle_gain x (the angle between the planes, at most 90
    degrees, less 65 degrees, in radians; below 25 degrees fading linearly to 0 at 10), and
    stays >= 0.  ``gap`` > 0 (with ``area_r2``): where the density q = area_r2 / d2 of the
    k_ref-th neighbour is at least gap_dense and the result is the nearest off-plane neighbour's
    distance (below the k_max radius, not the crease line), it grows by gap x (1 - max(1/4,
    1/sqrt(q))).  ``rise`` > 0: a neighbour is a candidate only if its offset from the plane also
    exceeds rise x its in-plane distance (the far face and the company still take every neighbour
    beyond tau).  ``two_faces`` > 0: where that far face is a plane (the RMS test) too flat for the
    crease line (at most asin(sin_min) to the tangent plane) and the nearest candidate on the other
    side of the point (in-plane offset pointing away from q's, on the same side of the tangent
    plane) also has such a far face, meeting the first at more than asin(sin_min), and the point
    of their intersection line nearest the point lies within two_faces x tau (at least
    two_faces_floor) of it along the normal: the smaller of h and the in-plane distance to that
    point (before the angle correction).  Where the points within far_radius of q lie along a line
    (below), or are fewer than 5 and the point is not ``rough`` (a per-point bool array: its tau
    raised over the cloud's by the noise around it; default none), q's far face is those within
    sparse_reach times that (kernels.plane.SPARSE_FACE_REACH; 1: no second look).  A far face
    whose middle eigenvalue is at most min_spread times its largest and whose RMS across its line
    is at most tau / 2 (points along one scan line) is no fit for any of these.  Where q is such a sheet, the off-plane neighbours within
    far_radius of q (steep ones too, 5 or more) may fit a plane (RMS <= far_rms) at more than 45
    degrees to the tangent plane: then the smaller of h and the in-plane distance to the planes'
    intersection line (a crease's far face seen from close to it; no angle correction).  ``tau``
    and ``far_rms`` may be per-point arrays (:func:`local_tolerance`).  ``trim`` > 0: the plane is
    fitted again to the point and those of its k_plane neighbours within trim x tau of the last
    fit, at most twice, while that leaves some out and at least 5.  ``boundary`` > 0: where the
    tangent plane is no line's and passes within tau of the point, h is at most
    :func:`edge_of_surface` of the point and its k_max neighbours, where that is under boundary x
    the k_max radius.
    """
    out = np.empty(len(points))
    for i, (h, nearest, q, edge) in enumerate(_plane_distance_parts(points, k_plane, k_max, tau, far_radius, far_rms,
                                                                     sin_min, min_spread, rows_from, company, area_r2,
                                                                     k_ref, dense, angle_gain, rise, two_faces,
                                                                     two_faces_floor, trim, sparse_reach, rough,
                                                                     boundary)):
        out[i] = h + gap * (1.0 - max(0.25, 1.0 / np.sqrt(q))) if gap > 0 and nearest and q >= gap_dense else h
        out[i] = min(out[i], edge)
    return out


def tangent_axes(n):
    """The in-plane unit axes (u, v) kernels.planefit.tangent_axes builds across the unit normal n."""
    if abs(n[0]) <= min(abs(n[1]), abs(n[2])):
        u = np.array([0.0, -n[2], n[1]])
    elif abs(n[1]) <= abs(n[2]):
        u = np.array([-n[2], 0.0, n[0]])
    else:
        u = np.array([-n[1], n[0], 0.0])
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def edge_of_surface(offsets, n, directions=16):
    """Least, over ``directions`` evenly spaced directions in the plane across the unit normal n
    (from tangent_axes' u), of the farthest projection of the origin and ``offsets`` (m, 3) on it."""
    u, v = tangent_axes(n)
    t = 2.0 * np.pi * np.arange(directions) / directions
    e = np.outer(np.cos(t), u) + np.outer(np.sin(t), v)
    return float(np.maximum((offsets @ e.T).max(axis=0, initial=0.0), 0.0).min())


def _plane_distance_parts(points, k_plane, k_max, tau, far_radius, far_rms, sin_min, min_spread, rows_from, company,
                          area_r2, k_ref, dense, angle_gain, rise, two_faces=0.0, two_faces_floor=0.0, trim=0.0,
                          sparse_reach=2.0, rough=None, boundary=0.0):
    """Per point of :func:`plane_distance`: (h before the gap, whether h is the nearest
    off-plane neighbour's distance, the row's density q, 0 where not read, the
    :func:`edge_of_surface` of its k_max neighbours across the tangent plane's normal where
    that is under ``boundary`` x the k_max radius, else inf)."""
    idx, d2 = knn(points if rows_from is None else rows_from, k_max)
    rows_d2 = d2  # the density reads the rows' own distances
    if rows_from is not None:
        d2 = ((points[idx] - points[:, None, :]) ** 2).sum(axis=2)
    dist = np.sqrt(d2)
    taus, rmss = np.broadcast_to(tau, len(points)), np.broadcast_to(far_rms, len(points))
    roughs = np.zeros(len(points), bool) if rough is None else np.asarray(rough, bool)
    for i, p in enumerate(points):
        tau, far_rms = taus[i], rmss[i]
        kp = k_plane
        q_dense = area_r2 / rows_d2[i, k_ref - 1] if area_r2 > 0 and rows_d2[i, k_ref - 1] > 0 else 0.0
        if q_dense >= dense:
            kp = min(k_max, int(k_plane * q_dense + 0.5))
        nb = np.vstack([p, points[idx[i, :kp]]])
        c = nb.mean(axis=0)
        w, v = np.linalg.eigh((nb - c).T @ (nb - c))
        n = v[:, 0]
        for _ in range(2 if trim > 0 else 0):
            keep = np.abs((nb[1:] - c) @ n) <= trim * tau
            if keep.all() or keep.sum() < 5:
                break
            fit = np.vstack([p, nb[1:][keep]])
            c = fit.mean(axis=0)
            w, v = np.linalg.eigh((fit - c).T @ (fit - c))
            n = v[:, 0]
        q = points[idx[i]]
        # only a point on its own plane (within tau: a stray off the surface reads no edge of it)
        edge = edge_of_surface(q - p, n) if boundary > 0 and abs((c - p) @ n) <= tau else np.inf
        edge = edge if edge < boundary * dist[i, -1] else np.inf
        if not w[1] > min_spread * w[2]:
            yield dist[i, -1], False, q_dense, np.inf
            continue
        height = (q - c) @ n
        off = np.abs(height) > tau
        along2 = ((q - p) @ n) ** 2
        sheet = along2 > dist[i] ** 2 - along2
        flat2 = np.maximum(dist[i] ** 2 - along2, 0.0)  # squared in-plane distance
        # a steep neighbour is another sheet (its full distance) where p's own surface reaches past it
        inpl = (q - p) - np.outer((q - p) @ n, n)  # in-plane offsets from p
        on = ~sheet  # p's own surface: every neighbour no steeper than 45 degrees
        reach = np.sqrt(flat2)
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = inpl / reach[:, None]
        past = (inpl[on] @ unit.T >= reach + 2.0 * tau).any(axis=0)  # kernels.plane.SHEET_MARGIN
        own = sheet & ((reach == 0) | past)
        inplane = np.sqrt(np.where(own, dist[i] ** 2, flat2))
        seen = off & (height ** 2 > rise ** 2 * flat2)  # the off-plane neighbours that count
        if company > 0:
            apart2 = ((q[:, None, :] - q[None, :, :]) ** 2).sum(axis=2)
            near = (apart2 <= company ** 2) & off[None, :] & ~np.eye(len(q), dtype=bool)
            seen &= near.any(axis=1)
        h = min(dist[i, -1], inplane[seen].min()) if seen.any() else dist[i, -1]
        nearest = h < dist[i, -1]
        j = np.flatnonzero(seen)[np.argmin(inplane[seen])] if seen.any() else -1
        if far_radius > 0 and nearest and sheet[j]:  # a crease's steep far face, or another sheet?
            far = q[off & (((q - q[j]) ** 2).sum(axis=1) < far_radius ** 2)]
            if len(far) >= 5 and _spread(far, min_spread, tau):
                m = far.mean(axis=0)
                w2, v2 = np.linalg.eigh((far - m).T @ (far - m))
                f = v2[:, 0]
                u = f - (f @ n) * n
                if w2[0] <= far_rms ** 2 * len(far) and np.linalg.norm(u) > np.sin(np.radians(45.0)):
                    p0 = p + ((c - p) @ n) * n
                    line = abs((p0 - m) @ f) / np.linalg.norm(u)
                    if line < h:
                        h, nearest = line, False
            yield h, nearest, q_dense, edge
            continue
        far = q[off & ~sheet & (((q - q[j]) ** 2).sum(axis=1) < far_radius ** 2)] if j >= 0 else q[:0]
        line = len(far) >= 5 and not _spread(far, min_spread, tau)
        if j >= 0 and (line or (len(far) < 5 and not roughs[i])):  # one line, or too few: look farther
            far = q[off & ~sheet & (((q - q[j]) ** 2).sum(axis=1) < (sparse_reach * far_radius) ** 2)]
        if far_radius <= 0 or not nearest or len(far) < 5 or not _spread(far, min_spread, tau):
            yield h, nearest, q_dense, edge
            continue
        m = far.mean(axis=0)
        w2, v2 = np.linalg.eigh((far - m).T @ (far - m))
        f = v2[:, 0]
        u = f - (f @ n) * n  # the far normal within the tangent plane, length sin(angle)
        if not (w2[0] > far_rms ** 2 * len(far) or np.linalg.norm(u) <= sin_min):
            p0 = p + ((c - p) @ n) * n  # the point on its tangent plane
            line = abs((p0 - m) @ f) / np.linalg.norm(u)
            if line < h:
                h, nearest = line, False
        flat = w2[0] <= far_rms ** 2 * len(far) and np.linalg.norm(u) <= sin_min  # a plane, too flat for the line
        if two_faces > 0 and flat:
            inpl = (q - p) - np.outer((q - p) @ n, n)  # in-plane offsets
            other = seen & ~sheet & (height * height[j] > 0) & (inpl @ inpl[j] < 0)
            if other.any():
                j2 = np.flatnonzero(other)[np.argmin(flat2[other])]
                faces = [far, q[off & ~sheet & (((q - q[j2]) ** 2).sum(axis=1) < far_radius ** 2)]]
                fits = [np.linalg.eigh((fc - fc.mean(axis=0)).T @ (fc - fc.mean(axis=0))) for fc in faces]
                if all(len(fc) >= 5 and w[0] <= far_rms ** 2 * len(fc) and _spread(fc, min_spread, tau)
                       for fc, (w, _) in zip(faces, fits)):
                    f1, f2 = fits[0][1][:, 0], fits[1][1][:, 0]
                    if np.linalg.norm(np.cross(f1, f2)) > sin_min:
                        # the point of the planes' intersection line nearest p (offsets from p)
                        d = [f @ (fc.mean(axis=0) - p) for f, fc in zip((f1, f2), faces)]
                        ab = np.linalg.solve([[1.0, f1 @ f2], [f1 @ f2, 1.0]], d)
                        x = ab[0] * f1 + ab[1] * f2
                        if abs(x @ n) <= max(two_faces * tau, two_faces_floor):
                            two = np.sqrt(max(x @ x - (x @ n) ** 2, 0.0))
                            if two < h:
                                h, nearest = two, False
        angle = np.degrees(np.arccos(min(1.0, abs(f @ n))))
        if angle_gain > 0 and angle > 10.0:
            move = min(angle, 90.0) - 65.0 if angle >= 25.0 else (25.0 - 65.0) * (angle - 10.0) / 15.0
            h = max(0.0, h + angle_gain * np.radians(move))
        yield h, nearest, q_dense, edge


def _spread(points, min_spread, tau):
    """Whether ``points`` spread in two directions: the middle eigenvalue of their scatter over
    ``min_spread`` times the largest, or their RMS across their line over tau / 2 (points along
    a line fix no plane)."""
    w = np.linalg.eigvalsh((points - points.mean(axis=0)).T @ (points - points.mean(axis=0)))
    return w[1] > min_spread * w[2] or w[1] > len(points) * (0.5 * tau) ** 2


def quadric_variance(points, k):
    """Per point: the residual sum of squares of the least-squares quadric height field (u^2, uv,
    v^2, u, v, 1 in the frame of the eigvalsh plane about the mean) fitted to it and its k - 1
    nearest neighbours, times (k - 3) / (k - 6), over k; the plane's smallest eigenvalue over k
    where the fit is not well determined (k < 10, middle eigenvalue at most 1e-6 of the largest,
    or lstsq's rank below 6)."""
    p = np.asarray(points, dtype=np.float64)
    idx, _ = knn(p, k - 1)
    out = np.empty(len(p))
    for i in range(len(p)):
        nb = np.vstack([p[i], p[idx[i]]])
        c = nb - nb.mean(axis=0)
        w, v = np.linalg.eigh(c.T @ c)
        out[i] = max(w[0], 0.0) / k
        if k < 10 or not w[1] > 1e-6 * w[2]:
            continue
        z, u, t = c @ v[:, 0], c @ v[:, 1], c @ v[:, 2]
        a = np.column_stack([u * u, u * t, t * t, u, t, np.ones(k)])
        x, _, rank, _ = np.linalg.lstsq(a, z, rcond=None)
        if rank == 6:
            out[i] = ((a @ x - z) ** 2).sum() * (k - 3) / (k - 6) / k
    return out


def plane_variance(points, k):
    """Per point: the smallest eigenvalue (eigvalsh) of the scatter of it and its k nearest
    neighbours about their mean, over k - 2 (the plane fit's residual degrees of freedom): the
    residual variance the denoising keeps of each point's plane."""
    p = np.asarray(points, dtype=np.float64)
    idx, _ = knn(p, k)
    out = np.empty(len(p))
    for i in range(len(p)):
        nb = np.vstack([p[i], p[idx[i]]])
        out[i] = max(np.linalg.eigvalsh((nb - nb.mean(axis=0)).T @ (nb - nb.mean(axis=0)))[0], 0.0) / (k - 2)
    return out


def local_tolerance(points, var, pool, tau, per_sigma):
    """Per point: max(tau, per_sigma x sqrt(the median of ``var`` over the point and its
    pool - 1 nearest neighbours)), the lower middle value for an even pool."""
    idx, _ = knn(points, pool - 1)
    pooled = np.sort(np.column_stack([var, var[idx]]), axis=1)[:, (pool - 1) // 2]
    return np.maximum(tau, per_sigma * np.sqrt(pooled))


def sphericity(points, k):
    """a/c of each point's k nearest neighbours (the point excluded) about their mean."""
    idx, _ = knn(points, k)
    out = np.empty(len(points))
    for i in range(len(points)):
        q = points[idx[i]] - points[idx[i]].mean(axis=0)
        w = np.linalg.eigvalsh(q.T @ q)
        out[i] = max(w[0], 0.0) / w[2] if w[2] > 0 else 0.0
    return out


def coordinate_sample(points, fraction):
    """Plain numpy splitmix64 chain over the float64 bits of (x, y, z) (-0.0 as +0.0), below fraction * 2**64."""
    def mix(x):
        x = x + np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))
    bits = np.ascontiguousarray(np.asarray(points, dtype=np.float64) + 0.0).view(np.uint64)
    with np.errstate(over="ignore"):
        h = mix(mix(mix(bits[:, 0]) ^ bits[:, 1]) ^ bits[:, 2])
    return h < np.uint64(int(fraction * 2.0 ** 64) if fraction > 0 else 0)


def inplane_nearest(points, k):
    """Distance to the nearest of the k neighbours (the point excluded, zero distances skipped)
    within the tangent plane fitted to the point and those k neighbours about their mean."""
    idx, d2 = knn(points, k)
    out = np.zeros(len(points))
    for i in range(len(points)):
        q = np.vstack([points[i], points[idx[i]]])
        w, v = np.linalg.eigh((q - q.mean(axis=0)).T @ (q - q.mean(axis=0)))
        d = points[idx[i]] - points[i]
        z = d @ v[:, 0]
        ip2 = np.maximum((d * d).sum(axis=1) - z * z, 0.0)[d2[i] > 0]
        out[i] = np.sqrt(ip2.min()) if ip2.size else 0.0
    return out


def line_projection(points, radius, k=24):
    """Each point moved onto the line through the mean of itself and its k nearest neighbours
    within radius, along their largest principal axis (np.linalg.eigh)."""
    idx, d2 = knn(points, k)
    out = points.astype(np.float64).copy()
    for i in range(len(points)):
        near = idx[i][np.sqrt(d2[i]) <= radius]
        if near.size == 0:
            continue
        q = np.vstack([points[i], points[near]])
        m = q.mean(axis=0)
        w, v = np.linalg.eigh((q - m).T @ (q - m))
        u = v[:, 2]
        out[i] = m + ((points[i] - m) @ u) * u
    return out


def spanning_forest_weight(n, u, v, w):
    """Total weight of a minimum spanning forest (Prim from every unvisited node, dense)."""
    big = np.full((n, n), np.inf)
    for a, b, x in zip(u, v, w):
        big[a, b] = big[b, a] = min(big[a, b], x)
    seen = np.zeros(n, bool)
    total = 0.0
    for s in range(n):
        if seen[s]:
            continue
        best = np.full(n, np.inf)
        best[s] = 0.0
        while True:
            cand = np.where(~seen & np.isfinite(best))[0]
            if cand.size == 0:
                break
            c = cand[np.argmin(best[cand])]
            seen[c] = True
            total += best[c]
            best = np.minimum(best, np.where(seen, np.inf, big[c]))
    return total


def supported_distance(nbr, h, radius, seed, hops, company=0, lone_cap=0.0):
    """h where a seed lies within ``hops`` hops over the rows ``nbr`` ((N, k) neighbour indices, self
    excluded), else max(h, radius): the plane estimate's zero-set support. A seed is a point of
    h <= seed (a candidate; seed per point or one for all) with at least ``company`` candidates in
    its row; with company and ``lone_cap`` > 0, where only candidates lie within reach, h is raised to
    min(radius, lone_cap * seed) instead."""
    h = np.asarray(h, dtype=np.float64)
    low = h <= seed
    seeds = np.array([low[i] and int(low[nbr[i]].sum()) >= company for i in range(len(low))], dtype=bool)

    def reach(marked):
        for _ in range(hops):
            marked = np.array([marked[i] or bool(marked[nbr[i]].any()) for i in range(len(marked))], dtype=bool)
        return marked

    near, near_low = reach(seeds), reach(low)
    out = np.where(near, h, np.maximum(h, radius))
    if company and lone_cap > 0:
        cap = np.minimum(radius, lone_cap * np.broadcast_to(seed, h.shape))
        out = np.where(near_low & ~near, np.maximum(h, cap), out)
    return out


def seed_sparseness(points, k, area_r2):
    """Per point: the distance of its k-th nearest other point (the farthest where there are fewer)
    over sqrt(area_r2), at least 1; 1 everywhere where area_r2 is 0 or there is no other point."""
    p = np.asarray(points, dtype=np.float64)
    out = np.ones(p.shape[0])
    for i in range(p.shape[0]):
        d = np.sort(np.linalg.norm(np.delete(p, i, axis=0) - p[i], axis=1))
        if area_r2 > 0 and d.size:
            out[i] = max(1.0, d[min(k, d.size) - 1] / math.sqrt(area_r2))
    return out


def merge_groups(points, tolerance):
    """Groups of points within ``tolerance`` of each other, chains included (all pairwise
    distances, then a breadth-first walk): a frozenset of frozensets of indices."""
    pts = np.asarray(points, dtype=np.float64)
    close = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2) <= tolerance
    seen, groups = np.zeros(len(pts), bool), []
    for start in range(len(pts)):
        if seen[start]:
            continue
        todo, group = [start], set()
        seen[start] = True
        while todo:
            i = todo.pop()
            group.add(i)
            for j in np.flatnonzero(close[i] & ~seen):
                seen[j] = True
                todo.append(j)
        groups.append(frozenset(group))
    return frozenset(groups)


def segment_distances(points, a, b):
    """(N, S) distance of each point to each segment a[i] -> b[i]."""
    p = np.asarray(points, dtype=np.float64)[:, None, :]
    seg = (b - a)[None, :, :]
    t = np.clip(np.sum((p - a[None]) * seg, axis=2) / np.maximum(np.sum(seg * seg, axis=2), 1e-300), 0.0, 1.0)
    return np.linalg.norm(p - (a[None] + t[..., None] * seg), axis=2)


def segment_distance(points, a, b):
    """Distance of each point to the nearest segment a[i] -> b[i], every segment tried."""
    return segment_distances(points, a, b).min(axis=1)


def dihedral_angle(vertices, faces, edge):
    """Angle in degrees between the normals of the two faces holding ``edge`` (u, v), each normal
    oriented by its face's winding; nan unless exactly two faces hold it."""
    u, v = edge
    normals = []
    for tri in faces:
        if u in tri and v in tri:
            a, b, c = vertices[tri]
            n = np.cross(b - a, c - a)
            normals.append(n / np.linalg.norm(n))
    if len(normals) != 2:
        return np.nan
    return float(np.degrees(np.arccos(np.clip(normals[0] @ normals[1], -1.0, 1.0))))


def greedy_thin(points, order, radius):
    """Points in ``order`` kept unless a kept point lies within ``radius`` (all pairs)."""
    keep = np.zeros(len(points), bool)
    kept = []
    for i in order:
        if not kept or np.min(((points[kept] - points[i]) ** 2).sum(axis=1)) >= radius ** 2:
            kept.append(i)
            keep[i] = True
    return keep
