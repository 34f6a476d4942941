"""Triangle meshes: OFF / OBJ / PLY reading, face normals, sharp edges and their dihedral angles,
exact distances to edge segments, and cutting a closed mesh open."""
from __future__ import annotations

import math
import os

import numpy as np
from pykdtree.kdtree import KDTree


def load_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh from OFF, OBJ or PLY (polygons are fan-triangulated).

    Parameters
    ----------
    path : str or os.PathLike
        Mesh file; the format is chosen by the extension.

    Returns
    -------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".off":
        v, polys = _read_off(path)
    elif ext == ".obj":
        v, polys = _read_obj(path)
    elif ext == ".ply":
        v, polys = _read_ply(path)
    else:
        raise ValueError(f"{path}: unknown mesh format {ext!r} (use .off, .obj or .ply)")
    tris = [(p[0], p[i], p[i + 1]) for p in polys for i in range(1, len(p) - 1)]
    faces = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    if faces.size and (faces.min() < 0 or faces.max() >= len(v)):
        raise ValueError(f"{path}: face index out of range [0, {len(v)})")
    return np.asarray(v, dtype=np.float64).reshape(-1, 3), faces


def _tokens(path):
    with open(path) as fh:
        for line in fh:
            line = line.split("#", 1)[0].strip()
            if line:
                yield line


def _read_off(path):
    lines = _tokens(path)
    head = next(lines)
    if not head.upper().endswith("OFF"):
        raise ValueError(f"{path}: not an OFF file (first line {head!r})")
    rest = head[head.upper().index("OFF") + 3:].split()
    counts = rest if rest else next(lines).split()
    nv, nf = int(counts[0]), int(counts[1])
    v = [list(map(float, next(lines).split()[:3])) for _ in range(nv)]
    polys = []
    for _ in range(nf):
        t = next(lines).split()
        polys.append([int(x) for x in t[1:1 + int(t[0])]])
    return v, polys


def _read_obj(path):
    v, polys = [], []
    for line in _tokens(path):
        t = line.split()
        if t[0] == "v":
            v.append([float(x) for x in t[1:4]])
        elif t[0] == "f":
            ids = [int(x.split("/")[0]) for x in t[1:]]
            polys.append([i - 1 if i > 0 else len(v) + i for i in ids])
    return v, polys


def _read_ply(path):
    from plyfile import PlyData

    ply = PlyData.read(path)
    vert = ply["vertex"]
    v = np.column_stack([vert["x"], vert["y"], vert["z"]])
    face = ply["face"].data
    key = "vertex_indices" if "vertex_indices" in face.dtype.names else face.dtype.names[0]
    return v, [list(f) for f in face[key]]


def face_normals(vertices, faces):
    """Unit normals and areas of triangles.

    Parameters
    ----------
    vertices : (V, 3) float array
        Vertex coordinates (any unit).
    faces : (F, 3) int array
        Vertex indices of each triangle, counter-clockwise seen from outside.

    Returns
    -------
    normals : (F, 3) float64
        Unit normals (zero for degenerate faces).
    areas : (F,) float64
        Areas, in the vertices' unit squared.
    """
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    cr = np.cross(b - a, c - a)
    norm = np.linalg.norm(cr, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.where(norm[:, None] > 0, cr / norm[:, None], 0.0)
    return n, 0.5 * norm


def _edge_cosines(vertices, faces):
    """Every edge of a triangle mesh once, as (E, 2) sorted vertex index pairs, with the cosine of
    the angle between its two faces' normals (orientation-corrected; nan where the edge does not
    have exactly two faces: an open boundary or a non-manifold edge) and whether one of those
    faces is degenerate (zero area: no normal)."""
    normals, area = face_normals(vertices, faces)
    f = np.repeat(np.arange(len(faces)), 3)
    u = faces.reshape(-1)
    w = faces[:, [1, 2, 0]].reshape(-1)
    lo, hi = np.minimum(u, w), np.maximum(u, w)
    forward = u < w
    key = lo * (len(vertices) + 1) + hi
    order = np.argsort(key, kind="stable")
    key, f, forward, lo, hi = key[order], f[order], forward[order], lo[order], hi[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    counts = np.diff(np.r_[starts, key.size])
    two = starts[counts == 2]
    f1, f2 = f[two], f[two + 1]
    cos = np.full(len(starts), np.nan)
    # consistently oriented faces traverse a shared edge in opposite directions
    same_dir = forward[two] == forward[two + 1]
    c = np.einsum("ij,ij->i", normals[f1], normals[f2])
    cos[counts == 2] = np.where(same_dir, -c, c)
    degenerate = np.zeros(len(starts), bool)
    degenerate[counts == 2] = (area[f1] == 0) | (area[f2] == 0)
    return np.column_stack([lo[starts], hi[starts]]), cos, degenerate


def sharp_edges(vertices, faces, angle: float = 30.0) -> np.ndarray:
    """Sharp edges of a triangle mesh as (E, 2) vertex index pairs.

    Parameters
    ----------
    vertices : (V, 3) float array
    faces : (F, 3) int array
    angle : float, default 30
        An interior edge is sharp when its faces' normals differ by more than
        this many degrees (orientation-corrected).  Open boundary and
        non-manifold edges are always sharp.
    """
    return sharp_edges_with_angles(vertices, faces, angle)[0]


def sharp_edges_with_angles(vertices, faces, angle):
    """:func:`sharp_edges` and their :func:`edge_angles`, from one pass over the mesh's edges."""
    pairs, cos, degenerate = _edge_cosines(vertices, faces)
    with np.errstate(invalid="ignore"):
        sharp = np.isnan(cos) | ((cos < math.cos(math.radians(angle))) & ~degenerate)
    return pairs[sharp], _angles(cos, degenerate)[sharp]


def _angles(cos, degenerate):
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    angle[degenerate] = 0.0
    return angle


def edge_angles(vertices, faces, edges) -> np.ndarray:
    """Dihedral angle of each of ``edges`` (as from :func:`sharp_edges`): the angle between its
    two faces' normals, in degrees (0: flat, 90: a right-angled crease, near 180: a knife edge),
    nan for an open boundary or non-manifold edge, 0 where a face is degenerate.

    Parameters
    ----------
    vertices : (V, 3) float array
    faces : (F, 3) int array
    edges : (E, 2) int array
        Vertex index pairs of edges of the mesh, in either order.

    Returns
    -------
    (E,) float64, degrees.
    """
    pairs, cos, degenerate = _edge_cosines(vertices, faces)
    angle = _angles(cos, degenerate)
    edges = np.sort(np.asarray(edges, dtype=np.int64).reshape(-1, 2), axis=1)
    n = len(vertices) + 1
    key = pairs[:, 0] * n + pairs[:, 1]  # sorted: _edge_cosines lists edges by this key
    want = edges[:, 0] * n + edges[:, 1]
    at = np.searchsorted(key, want)
    if len(want) and (at.max() >= len(key) or np.any(key[at] != want)):
        missing = edges[np.flatnonzero((at >= len(key)) | (key[np.minimum(at, len(key) - 1)] != want))[0]]
        raise ValueError(f"edges: ({missing[0]}, {missing[1]}) is not an edge of the mesh")
    return angle[at]


def distance_to_segments(points, a, b, return_index: bool = False):
    """Exact Euclidean distance of each point to the nearest segment ``a[i] -> b[i]``.

    Candidates come from a kd-tree over points spaced along the segments; the
    answer is certified (candidates widen until no unseen segment can be
    nearer), so it is exact, not approximate.

    Parameters
    ----------
    points : (N, 3) float array
    a, b : (S, 3) float arrays
        The segments' ends.
    return_index : bool, default False
        Also return, for each point, the index of its nearest segment (-1 where
        there is none; a tie goes to one of the nearest).

    Returns
    -------
    distance : (N,) float64
        Input units; infinity where there is no segment.
    index : (N,) int64
        Only with ``return_index``.
    """
    points = np.asarray(points, dtype=np.float64)
    if len(a) == 0:
        far = np.full(len(points), np.inf)
        return (far, np.full(len(points), -1, np.int64)) if return_index else far
    seg = b - a
    length = np.linalg.norm(seg, axis=1)
    step = max(float(np.median(length[length > 0])) / 8 if np.any(length > 0) else 1.0, 1e-12)
    per = np.maximum(1, np.ceil(length / step).astype(np.int64))
    sid = np.repeat(np.arange(len(a)), per + 1)
    t = np.concatenate([np.linspace(0, 1, m + 1) for m in per])
    samples = a[sid] + t[:, None] * seg[sid]
    half = 0.5 * float((length / per).max())
    tree = KDTree(samples)
    out = np.empty(len(points))
    nearest = np.empty(len(points), np.int64)
    todo = np.arange(len(points))
    k = min(16, len(samples))
    while todo.size:
        dist, idx = tree.query(points[todo], k=k)
        dist, idx = dist.reshape(todo.size, k), idx.reshape(todo.size, k)
        cand = sid[idx]
        x = points[todo][:, None, :]
        s0, sv = a[cand], seg[cand]
        den = np.einsum("ijk,ijk->ij", sv, sv)
        with np.errstate(invalid="ignore", divide="ignore"):
            tt = np.clip(np.where(den > 0, np.einsum("ijk,ijk->ij", x - s0, sv) / den, 0.0), 0, 1)
        dc = np.linalg.norm(x - (s0 + tt[..., None] * sv), axis=2)
        best = dc.argmin(axis=1)
        d = dc[np.arange(todo.size), best]
        ok = (dist[:, -1] > d + half) | (k >= len(samples))
        out[todo[ok]] = d[ok]
        nearest[todo[ok]] = cand[np.arange(todo.size), best][ok]
        todo = todo[~ok]
        k = min(2 * k, len(samples))
    return (out, nearest) if return_index else out


def mean_spacing(points) -> float:
    """Mean nearest-neighbour distance of a cloud (exact kNN, duplicates counted as 0).

    Parameters
    ----------
    points : (N, 3) array_like
        Coordinates, N >= 2.

    Returns
    -------
    float
        The mean distance, in the points' unit.
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    d, _ = KDTree(pts).query(pts, k=2)
    return float(d[:, 1].mean())


def cut_open(vertices, faces, keep: float = 0.75):
    """The mesh with the triangles whose centroid lies above ``keep`` of its height (along z)
    removed: a closed surface cut open, whose cut is an open boundary (an edge of the truth of
    :func:`sample_mesh`, as a scan's hole or a mesh's open rim would be).

    Parameters
    ----------
    vertices : (V, 3) float array
    faces : (F, 3) int array
    keep : float, default 0.75
        Fraction of the height (from the lowest vertex) whose triangles stay, in (0, 1].

    Returns
    -------
    (vertices, faces) : the same vertices and the kept triangles.
    """
    v, f = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    if not 0.0 < keep <= 1.0:
        raise ValueError(f"keep must be a fraction in (0, 1], got {keep}")
    z = v[:, 2]
    cz = z[f].mean(axis=1)
    kept = f[cz <= z.min() + keep * (z.max() - z.min())]
    if not len(kept):
        raise ValueError(f"keep={keep} leaves no triangle of the mesh")
    return v, kept
