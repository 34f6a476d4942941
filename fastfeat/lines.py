"""Feature lines: polylines along the creases that the feature points mark (the paper's
"feature lines instead of feature points").

The feature points form a band a few spacings wide around each crease. Each is moved onto
the principal line of its feature neighbours (a few rounds collapse the band onto its
centre line), the moved points are thinned to one node per cell of a grid, the nodes are
joined by their minimum spanning forest, side twigs are pruned, and the forest is cut into
polylines at its corners and ends.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from fastfeat.kernels.lines import line_projection, prune_spurs, spanning_forest, trace_polylines
from fastfeat.knn import neighbors
from fastfeat.params import _check_real
from fastfeat.threads import using_threads
from fastfeat.validate import as_points

LINE_NEIGHBORS = 24  # feature neighbours a line fit may use (those within `radius`)
LINK_NEIGHBORS = 8  # candidate edges per node of the spanning forest
# Lengths are in spacings times the feature points' unevenness (see unevenness()): the median distance
# to the 4th feature neighbour reads 1.6 mean spacings on Poisson-disk samples (1.51-1.69 over
# eleven models, clean and at 0.2 spacings of noise) and ~2.4 on i.i.d. ones, whose mean spacing is
# 0.65 of an even sample's of the same density and whose bands have holes; the link reach grows with
# it once more. Nine models, i.i.d. samples (seed 1, 50k), line F1 within one even-sample spacing,
# median clean / 0.2 / 0.4: 0.358 / 0.329 / 0.367 before, 0.713 / 0.656 / 0.586 with the unit,
# 0.878 / 0.844 / 0.692 with the link too (a fixed link of 3.5 or 5: 0.854 / 0.797 / 0.657, 0.881 /
# 0.854 / 0.731, but 5 cost Poisson-disk samples at 0.4 0.851 -> 0.818); Poisson-disk samples
# unchanged (0.968 / 0.925 / 0.851 -> 0.972 / 0.928 / 0.849, means within 0.001).
SAMPLING_K = 4
SAMPLING_D = 1.6
# a corner's band of feature points is no line, so the lines stop about 2 spacings short of it (or
# meet inside it): ends within CORNER_REACH spacings of each other meet at the point nearest to all
# their lines, if it lies ahead of each end, within that reach and within CORNER_OFF_LINE spacings
# of every line (_snap_corners); each end's direction comes from its vertices CORNER_SKIP and
# CORNER_SKIP + CORNER_TANGENT in
CORNER_REACH = 6.0
CORNER_OFF_LINE = 1.5
CORNER_SKIP = 4
CORNER_TANGENT = 8
# (five clouds, mean line F1 at 1 spacing: 0.916 without; skip / tangent / off / reach 2 / 4 / 1 /
# 5: 0.929, 3 / 6 / 1 / 5: 0.938, 4 / 8 / 1.5 / 6: 0.944, 5 / 6: 0.931, 6 / 6 / 1.5 / 7: 0.935)
# A polyline may also bend through a corner (the forest joined two of its edges there) and round it
# off the same way: where its directions over CORNER_TANGENT vertices CORNER_SKIP before and after
# a vertex turn by more than BEND_ANGLE degrees, each of those windows straight (its halves turn
# by less than BEND_LEG_TURN: an arc sharp enough to turn by BEND_ANGLE turns by 15 degrees or
# more within a window), it is cut at the middle of that run of vertices and the two ends meet
# like the rest (_bends). A cube (20k points, seeds 1-3)
# had one or two of its 8 corners 2 spacings off the nearest line vertex, now none over 1.2; line
# F1 (benchmarks/lines.py's nine models plus four lathe and two prism parts, Poisson-disk, 0 / 0.2
# / 0.4 spacings) means +0.0005 / +0.0007 / +0.0003, i.i.d. +0.0005 / +0.0004 / 0, medians within
# 0.001; a lathe part's circles at
# 2,000 points (12 spacings in radius) stay whole. At 45 degrees, with a straightness test by the
# windows' chords (0.5 spacings), joint at 0.4 lost 0.008 to noisy wiggles cut as bends
BEND_ANGLE = 60.0
BEND_LEG_TURN = 12.0


@dataclass(frozen=True)
class FeatureLines:
    """Polylines along sharp features.

    Attributes
    ----------
    vertices : (m, 3) float64 ndarray
        Polyline vertices (input units).
    polylines : list of int64 ndarrays
        Vertex indices of each polyline, in order along it. Polylines meet at
        shared vertices (corners, junctions).
    """

    vertices: np.ndarray
    polylines: list

    @property
    def edges(self) -> np.ndarray:
        """(e, 2) int64 vertex index pairs: every segment of every polyline."""
        if not self.polylines:
            return np.zeros((0, 2), np.int64)
        return np.concatenate([np.column_stack([p[:-1], p[1:]]) for p in self.polylines])

    @property
    def length(self) -> float:
        """Total length of the polylines (input units)."""
        e = self.edges
        return float(np.linalg.norm(self.vertices[e[:, 0]] - self.vertices[e[:, 1]], axis=1).sum())


def _check_length(name, value):
    """``value`` as a float, checked to be a finite real > 0 (in input units)."""
    return float(_check_real(name, value, 0.0, math.inf, low_open=True))


def feature_lines(points, features, spacing: float, *, radius: float = 2.5, step: float = 1.0,
                  link: float = 3.0, min_length: float = 8.0, iterations: int = 2,
                  threads: int | None = None) -> FeatureLines:
    """Polylines along the sharp features marked by a feature mask.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        The cloud (as passed to :func:`fastfeat.detect`).
    features : (N,) bool array_like
        Which points are feature points (``FeatureResult.is_feature``).
    spacing : float
        Mean nearest-neighbour spacing (input units; ``FeatureResult.spacing``).
        Every length below is in these, times the feature points' :func:`unevenness`
        (1 on even, Poisson-disk-like samples; about 1.5 on i.i.d. ones, whose mean
        spacing is 0.65 of an even sample's of the same density).
    radius : float, default 2.5
        Feature neighbours within this many spacings fit each point's local line.
    step : float, default 1
        Edge length of the grid cells that thin the moved points to one node
        each: about the spacing of the polyline vertices.
    link : float, default 3
        Nodes at most ``link * step`` spacings apart may be joined, times the
        unevenness once more (the holes in an uneven sample's band grow with it).
    min_length : float, default 8
        Side branches and whole polylines shorter than this (spacings) are
        dropped: a band of feature points is a few spacings wide, its
        spanning tree sprouts twigs that long.
    iterations : int, default 2
        Rounds of the line projection.
    threads : int, optional
        Threads for the kernels and neighbour queries (default: Numba's current
        setting); the result does not depend on it.

    Notes
    -----
    The defaults are the best of a grid (radius 1.5-4, step 1-2, min_length 4-10,
    iterations 1-5) on five clouds (cube and a convex polyhedron, 20k points; fandisk
    50k clean and at 0.4 spacings of noise; block at 0.2): mean line F1 at 1 spacing
    0.916; radius 3 and 3 rounds 0.884, radius 2 0.891, one round 0.887 (wider fits
    and more rounds pull the lines off the corners and into the faces' curvature).
    The link was 2.5 until the unevenness (see ``SAMPLING_K``), which made 3 as good on
    Poisson-disk samples and better on i.i.d. ones.

    Returns
    -------
    FeatureLines
    """
    pts = as_points(points)
    mask = np.asarray(features)
    if mask.dtype != np.bool_ or mask.shape != (pts.shape[0],):
        raise ValueError(f"features must be a boolean array of shape ({pts.shape[0]},), got "
                         f"{mask.dtype} {mask.shape}")
    spacing = _check_length("spacing", spacing)
    radius, step = _check_length("radius", radius), _check_length("step", step)
    link, min_length = _check_length("link", link), _check_length("min_length", min_length)
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
        raise ValueError(f"iterations must be an integer >= 0, got {iterations!r}")
    with using_threads(threads):
        return _lines(np.ascontiguousarray(pts[mask], dtype=np.float64), spacing, radius, step, link,
                      min_length, int(iterations))


def unevenness(q, spacing, dist=None):
    """How much more sparsely or unevenly the feature points ``q`` are sampled than a Poisson-disk
    sample of mean spacing ``spacing``: max(1, median distance to each one's SAMPLING_K-th feature
    neighbour / (SAMPLING_D x spacing)); 1 where there are too few. ``dist``: their sorted
    neighbour distances (at least SAMPLING_K columns), if already found."""
    if q.shape[0] <= SAMPLING_K:
        return 1.0
    if dist is None:
        dist = neighbors(q, SAMPLING_K)[1]
    return max(1.0, float(np.median(dist[:, SAMPLING_K - 1])) / (SAMPLING_D * spacing))


def _lines(q, spacing, radius, step, link, min_length, iterations):
    empty = FeatureLines(np.zeros((0, 3)), [])
    if q.shape[0] < 2:
        return empty
    idx, dist = neighbors(q, min(LINE_NEIGHBORS, q.shape[0] - 1))
    uneven = unevenness(q, spacing, dist)
    spacing *= uneven  # the unit follows the feature points' own sampling
    link *= uneven  # ... and so do the holes in their band, which the links must bridge
    for it in range(iterations):
        if it:
            idx, dist = neighbors(q, min(LINE_NEIGHBORS, q.shape[0] - 1))
        moved = np.empty_like(q)
        line_projection(q, idx, dist, radius * spacing, moved)
        q = moved
    nodes = _grid_nodes(q, step * spacing)
    if nodes.shape[0] < 2:
        return empty
    u, v, w = _candidate_edges(nodes, link * step * spacing)
    keep = np.zeros(u.size, np.bool_)
    spanning_forest(nodes.shape[0], u, v, keep)
    u, v, w = u[keep], v[keep], w[keep]
    alive = np.ones(u.size, np.bool_)
    prune_spurs(nodes.shape[0], u, v, w, min_length * spacing, alive)
    chain, offsets = trace_polylines(nodes.shape[0], u, v, alive)
    lines = [chain[offsets[i]:offsets[i + 1]] for i in range(offsets.size - 1)]
    lines = _drop_short_pieces(nodes, lines, min_length * spacing)
    if not lines:
        return empty
    lines, bends = _cut_at_bends(nodes, lines)
    nodes, lines = _snap_corners(nodes, lines, CORNER_REACH * spacing, CORNER_OFF_LINE * spacing, bends)
    used = np.unique(np.concatenate(lines))
    new = np.full(nodes.shape[0], -1, np.int64)
    new[used] = np.arange(used.size)
    return FeatureLines(nodes[used], [new[p] for p in lines])


def _grid_nodes(q, cell):
    """One node per occupied grid cell: the mean of its points, summed in a fixed order (by
    cell, then coordinates) so the nodes depend on the set of points, not on their order."""
    key = np.floor((q - q.min(axis=0)) / cell).astype(np.int64)
    order = np.lexsort((q[:, 2], q[:, 1], q[:, 0], key[:, 2], key[:, 1], key[:, 0]))
    key, q = key[order], q[order]
    first = np.flatnonzero(np.r_[True, (np.diff(key, axis=0) != 0).any(axis=1)])
    counts = np.diff(np.r_[first, q.shape[0]])
    return np.add.reduceat(q, first, axis=0) / counts[:, None]


def _candidate_edges(nodes, reach):
    """Node pairs at most ``reach`` apart among each node's nearest, shortest first (ties by
    index), each pair once: ``(u, v, length)``."""
    idx, dist = neighbors(nodes, min(LINK_NEIGHBORS, nodes.shape[0] - 1))
    a = np.repeat(np.arange(nodes.shape[0]), idx.shape[1])
    b, d = idx.ravel(), dist.ravel()
    ok = d <= reach
    a, b, d = a[ok], b[ok], d[ok]
    u, v = np.minimum(a, b), np.maximum(a, b)
    pair = np.unique(np.column_stack([u, v]), axis=0, return_index=True)[1]
    u, v, d = u[pair], v[pair], d[pair]
    order = np.lexsort((v, u, d))
    return u[order], v[order], d[order]


def _end_ray(nodes, line, side):
    """Anchor and unit direction (outwards) of a polyline at one end, from its vertices
    CORNER_SKIP and CORNER_SKIP + CORNER_TANGENT in: the last few bend towards where the
    band of feature points ended, which at a corner is inside it."""
    n = len(line)
    near, far = min(CORNER_SKIP, n - 1), min(CORNER_SKIP + CORNER_TANGENT, n - 1)
    if far == near:
        near, far = 0, n - 1
    a = nodes[line[near] if side == 0 else line[-1 - near]]
    b = nodes[line[far] if side == 0 else line[-1 - far]]
    u = a - b
    return a, u / max(float(np.linalg.norm(u)), 1e-300), near


def _meet(anchors, dirs, reach, off_line):
    """The point nearest (least squares) to the lines ``anchors + t * dirs``, or None where they
    are parallel, or it lies behind an anchor, farther than ``reach`` from one, or farther than
    ``off_line`` from one of the lines."""
    proj = np.eye(3)[None] - dirs[:, :, None] * dirs[:, None, :]  # onto each line's normal plane
    a_mat = proj.sum(axis=0)
    if np.linalg.cond(a_mat) > 1e8:
        return None
    x = np.linalg.solve(a_mat, np.einsum("gij,gj->i", proj, anchors))
    off = np.linalg.norm(np.einsum("gij,gj->gi", proj, x - anchors), axis=1)
    ahead = np.einsum("gi,gi->g", x - anchors, dirs)
    if (ahead < -off_line).any() or (np.linalg.norm(x - anchors, axis=1) > reach).any() or (off > off_line).any():
        return None
    return x


def _bends(nodes, line):
    """Positions along ``line`` where it bends through a corner (see BEND_ANGLE), in order."""
    n, s, t = len(line), CORNER_SKIP, CORNER_TANGENT
    if n < 2 * (s + t) + 1:
        return []
    p = nodes[line]
    i = np.arange(s + t, n - s - t)
    before, after = p[i - s] - p[i - s - t], p[i + s + t] - p[i + s]
    cos = np.einsum("ij,ij->i", before, after) / np.maximum(
        np.linalg.norm(before, axis=1) * np.linalg.norm(after, axis=1), 1e-300)
    sharp = cos < math.cos(math.radians(BEND_ANGLE))
    out = []
    for run in np.split(np.flatnonzero(sharp), np.flatnonzero(np.diff(np.flatnonzero(sharp)) > 1) + 1):
        if run.size == 0:
            continue
        k = int(i[run[run.size // 2]])
        if _straight(p[k - s - t:k - s + 1]) and _straight(p[k + s:k + s + t + 1]):
            out.append(k)
    return out


def _straight(p):
    """Whether the vertices ``p`` run straight on: the directions over their first and second
    halves differ by less than BEND_LEG_TURN degrees."""
    h = len(p) // 2
    a, b = p[h] - p[0], p[-1] - p[h]
    cos = float(a @ b) / max(float(np.linalg.norm(a) * np.linalg.norm(b)), 1e-300)
    return cos > math.cos(math.radians(BEND_LEG_TURN))


def _cut_at_bends(nodes, lines):
    """Polylines cut at their bends (:func:`_bends`), and the nodes they were cut at."""
    out, bends = [], []
    for p in lines:
        ks = _bends(nodes, p)
        bends += [int(p[k]) for k in ks]
        out += [p[a:b + 1] for a, b in zip([0] + ks, ks + [len(p) - 1])]
    return out, bends


def _snap_corners(nodes, lines, reach, off_line, bends=()):
    """Corners and junctions where the lines stop short of them: a junction node (the shared end
    of three or more polylines, or of two cut at a bend: ``bends``) moves to the point nearest to
    all its lines, and free ends (an end no other polyline shares) within ``reach`` of each other
    are extended to the point nearest to theirs; each joined end's last CORNER_SKIP bent vertices
    are dropped. Returns (nodes, lines)."""
    nodes = nodes.copy()
    lines = list(lines)
    ends = np.concatenate([[p[0], p[-1]] for p in lines])
    count = np.bincount(ends, minlength=nodes.shape[0])
    at_end = {}
    for i, p in enumerate(lines):
        for side in (0, -1):
            at_end.setdefault(int(p[side]), []).append((i, side))
    bent = set(bends)
    groups = [ends_ for node, ends_ in sorted(at_end.items()) if count[node] >= 3 or node in bent]
    free = [e for node, ends_ in sorted(at_end.items()) if count[node] == 1 for e in ends_]
    if len(free) >= 2:  # free ends within reach of each other, single link
        tip = np.array([nodes[lines[i][side]] for i, side in free])
        idx, dist = neighbors(tip, min(LINK_NEIGHBORS, len(free) - 1))
        parent = np.arange(len(free))
        for a in range(len(free)):
            for b in idx[a][dist[a] <= reach]:
                ra, rb = _find(parent, a), _find(parent, b)
                parent[max(ra, rb)] = min(ra, rb)
        roots = np.array([_find(parent, a) for a in range(len(free))])
        groups += [[free[g] for g in np.flatnonzero(roots == r)] for r in np.unique(roots)
                   if np.count_nonzero(roots == r) >= 2]
    for group in groups:
        rays = [_end_ray(nodes, lines[i], side) for i, side in group]
        x = _meet(np.array([r[0] for r in rays]), np.array([r[1] for r in rays]), reach, off_line)
        if x is None:
            continue
        shared = [int(lines[i][side]) for i, side in group]
        if len(set(shared)) == 1:  # a junction: move it
            k = shared[0]
            nodes[k] = x
        else:  # a new vertex, at once: a later group may walk a line that reaches it
            k = nodes.shape[0]
            nodes = np.vstack([nodes, x[None]])
        for (i, side), (_, _, skip) in zip(group, rays):
            p = lines[i]
            cut = skip + 1 if len(set(shared)) == 1 else skip  # a junction itself stays the end
            lines[i] = np.r_[k, p[cut:]] if side == 0 else np.r_[p[:len(p) - cut], k]
    # a stub shorter than the bent vertices its ends dropped is left as the corner vertex alone
    return nodes, [p for p in lines if len(p) >= 2 and np.any(p != p[0])]


def _find(parent, i):
    while parent[i] != i:
        i = parent[i]
    return i


def _drop_short_pieces(nodes, lines, min_length):
    """Drop the connected pieces of polylines whose total length is below ``min_length``."""
    parent = np.arange(nodes.shape[0])
    for p in lines:
        ra, rb = _find(parent, int(p[0])), _find(parent, int(p[-1]))
        parent[max(ra, rb)] = min(ra, rb)
    total = {}
    for p in lines:
        r = _find(parent, int(p[0]))
        total[r] = total.get(r, 0.0) + float(np.linalg.norm(np.diff(nodes[p], axis=0), axis=1).sum())
    return [p for p in lines if total[_find(parent, int(p[0]))] >= min_length]


def write_lines(path, lines: FeatureLines, *, overwrite: bool = False) -> None:
    """Write feature lines to ``.obj`` (``v`` and ``l`` records: Blender, MeshLab,
    CloudCompare) or ``.ply`` (binary, ``vertex`` and ``edge`` elements), atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its extension picks the format.
    lines : FeatureLines
    overwrite : bool, default False
        An existing file is replaced only if set (never left half-written).
    """
    from fastfeat.io import check_output
    from fastfeat.io.base import InputError, atomic_output

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".obj", ".ply"):
        raise InputError(f"{path}: feature lines are written as .obj or .ply, not {ext or 'no extension'!r}")
    check_output(path, overwrite=overwrite)
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as fh:
            (_write_obj if ext == ".obj" else _write_ply)(fh, lines)


def _write_obj(fh, lines):
    fh.write(b"# fastfeat feature lines\n")
    np.savetxt(fh, lines.vertices, fmt="v %.17g %.17g %.17g")
    for p in lines.polylines:
        fh.write(("l " + " ".join(str(int(i) + 1) for i in p) + "\n").encode("ascii"))


def _write_ply(fh, lines):
    e = lines.edges
    fh.write(("ply\nformat binary_little_endian 1.0\ncomment fastfeat feature lines\n"
              f"element vertex {lines.vertices.shape[0]}\nproperty double x\nproperty double y\n"
              f"property double z\nelement edge {e.shape[0]}\nproperty int vertex1\nproperty int vertex2\n"
              "end_header\n").encode("ascii"))
    fh.write(np.ascontiguousarray(lines.vertices, "<f8").tobytes())
    fh.write(np.ascontiguousarray(e, "<i4").tobytes())
