"""Point clouds with ground truth: samples of triangle meshes and their sharp edges.

Every sample carries its exact (Euclidean) distance to the nearest sharp edge
of the mesh, so feature masks and distance functions can be scored.  A sharp
edge is one whose two faces' normals differ by more than ``angle`` degrees, an
open boundary edge, or a non-manifold edge.
"""
from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass

import numpy as np
from pykdtree.kdtree import KDTree

from fastfeat.kernels.sampling import poisson_thin, thin_in_cells

NOISE_MODELS = ("normal", "isotropic", "range", "wavy")
WAVY_WAVES = 12  # plane waves summed into the 'wavy' noise field
NOISE_DISTRIBUTIONS = ("gaussian", "laplace", "student-t", "uniform")
SAMPLINGS = ("poisson", "uniform", "scanlines")
SCANLINE_RATIO = 3.0  # default line spacing / along-line spacing of sampling="scanlines"


@dataclass(frozen=True)
class Sample:
    """A sampled cloud with ground truth.

    Attributes
    ----------
    points : (N, 3) float64
        Sample positions, noise included.
    normals : (N, 3) float64
        Unit normals of the faces the samples were drawn from.
    edge_distance : (N,) float64
        Distance of each clean (noise-free) sample to the nearest sharp edge; an outlier's is
        measured from where it was moved to (it is no longer a sample of the surface).
    spacing : float
        Mean nearest-neighbour distance of the clean samples.
    outlier : (N,) bool
        The samples moved into the bounding box (``outliers``).
    edge_angle : (N,) float64
        Dihedral angle, degrees, of the sharp edge nearest each sample (the one
        ``edge_distance`` measures to; :func:`edge_angles`): how gentle the crease a
        sample lies by is, to score detection per crease angle.  nan where that edge
        is an open boundary or non-manifold, or where the mesh has no sharp edge.
    """

    points: np.ndarray
    normals: np.ndarray
    edge_distance: np.ndarray
    spacing: float
    outlier: np.ndarray = None
    edge_angle: np.ndarray = None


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
    """Unit normals and areas of triangles (zero normal for degenerate faces)."""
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
    return _sharp_edges_and_angles(vertices, faces, angle)[0]


def _sharp_edges_and_angles(vertices, faces, angle):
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
    """Mean nearest-neighbour distance of a cloud (input units)."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    d, _ = KDTree(pts).query(pts, k=2)
    return float(d[:, 1].mean())


def _uniform_on_mesh(vertices, faces, n, rng):
    normals, area = face_normals(vertices, faces)
    fid = rng.choice(len(faces), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    wa, wb, wc = 1 - s, s * (1 - r2), s * r2
    tri = vertices[faces[fid]]
    pts = wa[:, None] * tri[:, 0] + wb[:, None] * tri[:, 1] + wc[:, None] * tri[:, 2]
    return pts, normals[fid], float(area.sum())


def _density_weight(vertices, density_ratio):
    """Relative sampling density at given points: 1 at the low end of the bounding box's longest
    axis, falling log-linearly to 1 / ``density_ratio`` at the high end."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    axis = int(np.argmax(hi - lo))
    span = max(float(hi[axis] - lo[axis]), np.finfo(float).tiny)

    def weight(points):
        t = np.clip((points[:, axis] - lo[axis]) / span, 0.0, 1.0)
        return density_ratio ** -t
    return weight


def _uniform_with_density(vertices, faces, n, rng, density_ratio):
    """About ``n`` i.i.d. samples whose density follows :func:`_density_weight` (uniform by area for
    a ratio of 1): a uniform sample thinned by the weight, sized from a pilot sample's mean weight."""
    if density_ratio == 1.0:
        return _uniform_on_mesh(vertices, faces, n, rng)
    weight = _density_weight(vertices, density_ratio)
    mean_w = float(weight(_uniform_on_mesh(vertices, faces, 20_000, rng)[0]).mean())
    pts, nrm, area = _uniform_on_mesh(vertices, faces, int(math.ceil(n / mean_w)), rng)
    keep = rng.random(len(pts)) < weight(pts)
    return pts[keep], nrm[keep], area * mean_w  # the area weighted by the density


def _poisson_on_mesh(vertices, faces, n, rng, density_ratio=1.0):
    # dart throwing on a 6x oversample (of the target density); radius set for ~1.1 n survivors
    # (a 6x oversample thinned this way covers ~0.4 of the area with disks of diameter r); with a
    # density ratio the oversample follows the density and each disk's radius scales as
    # density^-1/2, so every disk still holds ~8 oversample points
    pts, nrm, area = _uniform_with_density(vertices, faces, 6 * n, rng, density_ratio)
    r = math.sqrt(0.38 * 4 * area / (math.pi * 1.1 * n))
    tree = KDTree(pts)
    if density_ratio == 1.0:
        d2, nb = tree.query(pts, k=24, sqr_dists=True, distance_upper_bound=r)
        r2 = r * r
    else:  # distances in units of each point's own radius
        rad = r / np.sqrt(_density_weight(vertices, density_ratio)(pts))
        d2, nb = tree.query(pts, k=24, sqr_dists=True, distance_upper_bound=float(rad.max()))
        d2 = d2 / (rad * rad)[:, None]
        r2 = 1.0
    nb = nb.astype(np.int64)
    nb[~np.isfinite(d2)] = -1
    keep = np.flatnonzero(poisson_thin(rng.permutation(len(pts)), nb, d2, r2))
    if keep.size > n:
        keep = np.sort(rng.choice(keep, n, replace=False))
    return pts[keep], nrm[keep]


def _scanlines_on_mesh(vertices, faces, n, rng, line_ratio):
    """About ``n`` samples on parallel scan lines: the mesh cut by planes normal to a random
    direction ``line_ratio`` along-line spacings apart (random phase), each cut sampled
    Poisson-disk along its length (a 1-D dart throwing on a 6x oversample)."""
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    normals, area = face_normals(vertices, faces)
    # planes meet a face in lines |u_t| / line spacing apart, u_t the face's share of u
    cut_area = float(np.sum(area * np.sqrt(np.clip(1.0 - (normals @ u) ** 2, 0.0, 1.0))))
    along = math.sqrt(cut_area / (line_ratio * n))
    level = (vertices @ u - rng.random() * line_ratio * along) / (line_ratio * along)
    lv = level[faces]
    first = np.ceil(lv.min(axis=1)).astype(np.int64)
    count = np.maximum(np.floor(lv.max(axis=1)).astype(np.int64) - first + 1, 0)
    tri = np.repeat(np.arange(len(faces)), count)
    k = (np.repeat(first, count) + np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
         ).astype(np.float64)
    ends = []
    crossed = np.zeros(len(tri), np.int64)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        ha, hb = lv[tri, a], lv[tri, b]
        hit = (np.minimum(ha, hb) <= k) & (k < np.maximum(ha, hb))  # half-open: each crossing once
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(hit, (k - ha) / (hb - ha), np.nan)
        va, vb = vertices[faces[tri, a]], vertices[faces[tri, b]]
        ends.append((va + t[:, None] * (vb - va), hit))
        crossed += hit
    # a plane through a face crosses two of its edges (a vertex exactly on it: a.s. never)
    two = crossed == 2
    pts = np.stack([e[0] for e in ends], axis=1)[two]
    hits = np.stack([e[1] for e in ends], axis=1)[two]
    seg = pts[hits].reshape(-1, 2, 3)
    tri = tri[two]
    length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    total = float(length.sum())
    m = int(math.ceil(6 * total / along))
    pick = rng.choice(len(seg), size=m, p=length / total)
    t = rng.random(m)[:, None]
    over = seg[pick, 0] + t * (seg[pick, 1] - seg[pick, 0])
    # 1-D dart throwing on a 6x oversample fills ~0.68 of a line with gaps of r: r for ~1.1 n
    r = 0.68 * total / (1.1 * n)
    cells = np.floor((over - over.min(axis=0)) / r).astype(np.int64)
    keep = np.flatnonzero(thin_in_cells(over, rng.permutation(m), cells, r * r))
    if keep.size > n:
        keep = np.sort(rng.choice(keep, n, replace=False))
    return over[keep], normals[tri[pick[keep]]]


def sample_mesh(vertices, faces, n: int, *, angle: float = 30.0, noise: float = 0.0,
                noise_model: str = "normal", outliers: float = 0.0, sampling: str = "poisson",
                density_ratio: float = 1.0, viewpoint=None, seed: int = 0,
                noise_distribution: str = "gaussian", wavelength: float = 20.0,
                line_ratio: float = None) -> Sample:
    """Sample about ``n`` points from a triangle mesh, with ground truth.

    Parameters
    ----------
    vertices, faces : arrays
        The mesh (see :func:`load_mesh`).
    n : int
        Number of samples.
    angle : float, default 30
        Dihedral angle (degrees) above which an edge is sharp.
    noise : float, default 0
        Noise standard deviation in mean spacings of the clean sample.
    noise_model : {'normal', 'isotropic', 'range', 'wavy'}, default 'normal'
        Noise along the face normal, in all three directions, along the ray from
        ``viewpoint`` (a scanner's range noise: its part along the normal follows the
        incidence angle, so it differs from face to face; no occlusion is modelled), or a
        smooth field along the normal, correlated over ``wavelength`` (the waviness that a
        misregistration or a drifting calibration leaves: a sum of WAVY_WAVES plane waves
        in random directions and phases, scaled to RMS ``noise``).
    outliers : float, default 0
        Fraction of samples displaced uniformly within the bounding box (their distance to
        the nearest sharp edge is then measured from there: ``Sample.outlier`` marks them).
    sampling : {'poisson', 'uniform', 'scanlines'}, default 'poisson'
        'poisson': blue-noise (Poisson-disk) samples with the even spacing of
        scanners and remeshed models (exactly ``n`` points, or slightly fewer
        if the packing saturates); 'uniform': ``n`` i.i.d. samples uniform by
        area, whose clumps make the mean nearest-neighbour distance about half
        the typical spacing; 'scanlines': about ``n`` samples on parallel scan
        lines (the mesh cut by planes normal to a direction drawn from ``seed``,
        ``line_ratio`` times the along-line spacing apart, Poisson-disk along each
        line), the anisotropic sampling of a line scanner or an airborne sweep.
        Faces nearly normal to the direction get few lines or none, as walls do
        under a flight line.
    density_ratio : float, default 1
        Non-uniform density: the samples per unit area fall log-linearly along
        the bounding box's longest axis, from the low end to ``density_ratio``
        times fewer at the high end (spacing sqrt(density_ratio) times wider;
        as a terrestrial scan thins with range).  1: uniform.
    viewpoint : (3,) array_like, optional
        The scanner's position for ``noise_model='range'`` (default: the bounding box's
        centre plus its largest extent times (2.0, 1.3, 1.7), a view from above one corner).
    seed : int, default 0
        Random seed (the sample is a pure function of its arguments).
    noise_distribution : {'gaussian', 'laplace', 'student-t', 'uniform'}, default 'gaussian'
        The noise's distribution, each with standard deviation ``noise``: heavy-tailed
        Laplace, Student's t with 3 degrees of freedom (a scanner's mixed pixels and
        multipath: a few points far off the surface), or bounded uniform (within
        sqrt(3) standard deviations: coordinates rounded or dithered to a grid). Only
        'gaussian' with ``noise_model='wavy'``.
    wavelength : float, default 20
        The 'wavy' field's wavelength, in mean spacings of the clean sample.
    line_ratio : float, optional
        With ``sampling='scanlines'``: line spacing over along-line spacing, >= 1
        (default SCANLINE_RATIO, 3).  The mean spacing (and so ``noise``) is then
        about the along-line spacing.
    """
    if noise_model not in NOISE_MODELS:
        raise ValueError(f"noise_model must be one of {NOISE_MODELS}, got {noise_model!r}")
    if noise_distribution not in NOISE_DISTRIBUTIONS:
        raise ValueError(f"noise_distribution must be one of {NOISE_DISTRIBUTIONS}, got {noise_distribution!r}")
    if noise_model == "wavy" and noise_distribution != "gaussian":
        raise ValueError(f"noise_distribution applies to independent noise; noise_model 'wavy' is a "
                         f"smooth field (got noise_distribution={noise_distribution!r})")
    if not (np.isfinite(wavelength) and wavelength > 0):
        raise ValueError(f"wavelength must be a positive number of mean spacings, got {wavelength}")
    if not 0 <= outliers <= 1:
        raise ValueError(f"outliers must be a fraction in [0, 1], got {outliers}")
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling must be one of {SAMPLINGS}, got {sampling!r}")
    if not (np.isfinite(density_ratio) and density_ratio >= 1):
        raise ValueError(f"density_ratio must be a finite number >= 1, got {density_ratio}")
    density_ratio = float(density_ratio)
    if sampling == "scanlines":
        line_ratio = SCANLINE_RATIO if line_ratio is None else line_ratio
        if not (np.isfinite(line_ratio) and line_ratio >= 1):
            raise ValueError(f"line_ratio must be a finite number >= 1 (line spacing over along-line "
                             f"spacing), got {line_ratio}")
        if density_ratio != 1.0:
            raise ValueError(f"density_ratio applies to area samples, not sampling='scanlines' "
                             f"(got density_ratio={density_ratio})")
    elif line_ratio is not None:
        raise ValueError(f"line_ratio applies only to sampling='scanlines' (got sampling={sampling!r})")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    view = _viewpoint(vertices, viewpoint) if noise_model == "range" else None
    rng = np.random.default_rng(seed)
    if sampling == "uniform":
        clean, nrm, _ = _uniform_with_density(vertices, faces, n, rng, density_ratio)
    elif sampling == "scanlines":
        clean, nrm = _scanlines_on_mesh(vertices, faces, n, rng, float(line_ratio))
    else:
        clean, nrm = _poisson_on_mesh(vertices, faces, n, rng, density_ratio)
    n = len(clean)
    edges, edge_angle = _sharp_edges_and_angles(vertices, faces, angle)
    ends = vertices[edges[:, 0]], vertices[edges[:, 1]]
    dist, nearest = distance_to_segments(clean, *ends, return_index=True)
    spacing = mean_spacing(clean)
    pts = clean.copy()
    if noise > 0:
        sigma = noise * spacing
        if noise_model == "normal":
            pts += nrm * _noise_draw(rng, noise_distribution, sigma, n)[:, None]
        elif noise_model == "range":
            ray = pts - view
            ray /= np.linalg.norm(ray, axis=1)[:, None]
            pts += ray * _noise_draw(rng, noise_distribution, sigma, n)[:, None]
        elif noise_model == "wavy":
            pts += nrm * _wavy_field(rng, clean, wavelength * spacing, sigma)[:, None]
        else:
            pts += _noise_draw(rng, noise_distribution, sigma, (n, 3))
    outlier = np.zeros(n, bool)
    if outliers > 0:
        m = int(round(outliers * n))
        pick = rng.choice(n, m, replace=False)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        pts[pick] = lo + rng.random((m, 3)) * (hi - lo)
        outlier[pick] = True
        # an outlier keeps no clean position: "within r of a sharp edge" is where it now lies
        dist[pick], nearest[pick] = distance_to_segments(pts[pick], *ends, return_index=True)
    angles = np.r_[edge_angle, np.nan]  # index -1: no sharp edge
    return Sample(points=pts, normals=nrm, edge_distance=dist, spacing=spacing, outlier=outlier,
                  edge_angle=angles[nearest])


def _noise_draw(rng, distribution, sigma, size):
    """Noise of standard deviation ``sigma`` from ``distribution`` (see :func:`sample_mesh`)."""
    if distribution == "laplace":
        return rng.laplace(0.0, sigma / np.sqrt(2.0), size)
    if distribution == "student-t":
        return rng.standard_t(3, size) * (sigma / np.sqrt(3.0))  # t(3) has variance 3
    if distribution == "uniform":
        return rng.uniform(-np.sqrt(3.0) * sigma, np.sqrt(3.0) * sigma, size)
    return rng.normal(0.0, sigma, size)


def _wavy_field(rng, pts, wavelength, rms):
    """A smooth random field over ``pts``: WAVY_WAVES plane waves of ``wavelength`` (input
    units) in uniformly random directions and phases, scaled to RMS ``rms`` over the points."""
    k = rng.normal(size=(WAVY_WAVES, 3))
    k *= 2.0 * np.pi / (wavelength * np.linalg.norm(k, axis=1))[:, None]
    field = np.cos(pts @ k.T + rng.uniform(0.0, 2.0 * np.pi, WAVY_WAVES)).sum(axis=1)
    return field * (rms / np.sqrt(np.mean(field ** 2)))


def _viewpoint(vertices, viewpoint):
    """The range noise's viewpoint (see :func:`sample_mesh`), validated: outside the mesh's
    bounding box, so no sample lies on it."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    if viewpoint is None:
        return (lo + hi) / 2 + (hi - lo).max() * np.array([2.0, 1.3, 1.7])
    v = np.asarray(viewpoint, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"viewpoint must be 3 finite coordinates, got {viewpoint!r}")
    if np.all((v >= lo) & (v <= hi)):
        raise ValueError(f"viewpoint {v.tolist()} lies within the mesh's bounding box {lo.tolist()} - "
                         f"{hi.tolist()}; a scanner sees the part from outside")
    return v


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


def cube_mesh(size: float = 1.0):
    """Axis-aligned cube [0, size]^3 as 8 vertices and 12 outward triangles."""
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64) * size
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [(q[0], q[1], q[2]) for q in quads] + [(q[0], q[2], q[3]) for q in quads]
    return v, np.array(f, dtype=np.int64)


def box_cylinder_mesh(segments: int = 64, radius: float = 0.5, height: float = 0.6):
    """A 2 x 2 x 1 box with a cylinder standing on its top face (closed CAD-like surface).

    Sharp edges: the box's 12 edges, the cylinder's top rim and the concave
    ring where it meets the box.  ``segments`` must be a multiple of 4.
    """
    if segments % 4:
        raise ValueError(f"segments must be a multiple of 4, got {segments}")
    th = 2 * np.pi * np.arange(segments) / segments + np.pi / 4
    c, s = np.cos(th), np.sin(th)
    sq = np.column_stack([c, s]) / np.maximum(np.abs(c), np.abs(s))[:, None]
    verts = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    faces = [(0, 2, 1), (0, 3, 2)]
    base = len(verts)
    verts += [[x, y, 1.0] for x, y in sq]                      # square ring on top
    ring = len(verts)
    verts += [[radius * x, radius * y, 1.0] for x, y in zip(c, s)]  # circle on top
    rim = len(verts)
    verts += [[radius * x, radius * y, 1.0 + height] for x, y in zip(c, s)]
    centre = len(verts)
    verts.append([0.0, 0.0, 1.0 + height])
    corner = {0: 2, segments // 4: 3, segments // 2: 0, 3 * segments // 4: 1}  # bottom corner below
    for i in range(segments):
        j = (i + 1) % segments
        faces += [(base + i, ring + j, ring + i), (base + i, base + j, ring + j)]   # annulus
        faces += [(ring + i, rim + j, rim + i), (ring + i, ring + j, rim + j)]      # cylinder side
        faces += [(rim + i, rim + j, centre)]                                      # cap
    # box sides: bottom corner k and top ring points between the corners
    corners_top = sorted(corner)
    for a_i, ci in enumerate(corners_top):
        cj = corners_top[(a_i + 1) % 4]
        bi, bj = corner[ci], corner[cj]
        span = list(range(ci, cj + 1)) if cj > ci else list(range(ci, segments)) + [0]
        for t in range(len(span) - 1):
            faces.append((bi, base + span[t + 1] % segments, base + span[t]))
        faces.append((bi, bj, base + span[-1] % segments))
    return np.array(verts, dtype=np.float64), np.array(faces, dtype=np.int64)


def torus_mesh(major: float = 1.0, minor: float = 0.3, segments: int = 192):
    """A torus about the z axis: a closed smooth surface with no sharp edge, whose curvature
    changes sign (the outer side is convex, the inner saddle-shaped).

    A negative control for detectors: every point flagged on it is a false positive.

    Parameters
    ----------
    major : float, default 1
        Distance from the axis to the tube's centre line (model units).
    minor : float, default 0.3
        Radius of the tube (model units); 0 < minor < major.
    segments : int, default 192
        Facets around the axis (at least 64); the tube gets a quarter as many, so adjacent facets
        meet at 360 / segments degrees around the axis and four times that around the tube
        (1.9 and 7.5 degrees by default; 22.5 at most: never a sharp edge at 30).

    Returns
    -------
    vertices : (segments * tube, 3) float64 array
    faces : (2 * segments * tube, 3) int64 array, outward
    """
    if not (minor > 0 and major > minor and np.isfinite(major)):
        raise ValueError(f"need 0 < minor < major (finite), got major={major}, minor={minor}")
    if isinstance(segments, bool) or not (isinstance(segments, (int, np.integer)) and segments >= 64):
        raise ValueError(f"segments must be an integer >= 64, got {segments!r}")
    tube = segments // 4
    u = 2 * np.pi * np.arange(segments) / segments
    w = 2 * np.pi * np.arange(tube) / tube
    uu, ww = np.meshgrid(u, w, indexing="ij")
    rad = major + minor * np.cos(ww)
    v = np.column_stack([(rad * np.cos(uu)).ravel(), (rad * np.sin(uu)).ravel(), (minor * np.sin(ww)).ravel()])
    i, j = np.meshgrid(np.arange(segments), np.arange(tube), indexing="ij")
    a = i * tube + j
    b = ((i + 1) % segments) * tube + j
    c = ((i + 1) % segments) * tube + (j + 1) % tube
    d = i * tube + (j + 1) % tube
    f = np.concatenate([np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
                        np.column_stack([a.ravel(), c.ravel(), d.ravel()])])
    return _outward(v, f)


def convex_polyhedron_mesh(faces: int = 12, seed: int = 0, min_angle: float = 35.0):
    """A random convex polyhedron: ``faces`` planes tangent to the unit sphere.

    The outward face normals are random directions at least ``min_angle``
    degrees apart (dart throwing), so every edge between two faces has a
    dihedral angle of at least ``min_angle`` and, at the default, is sharp at
    :func:`sharp_edges`' 30 degrees.  Generic directions make every corner a
    meeting of three faces: ``2 * faces - 4`` corners and ``3 * faces - 6``
    edges.  Each face is a convex polygon, triangulated as a fan (those inner
    edges are flat).

    Parameters
    ----------
    faces : int, default 12
        Number of faces, at least 4.
    seed : int, default 0
        Seed of the directions; the same seed gives the same solid.
    min_angle : float, default 35.0
        Smallest angle between two face normals, degrees, in (0, 60].

    Returns
    -------
    vertices : (2 * faces - 4, 3) float64
        Corners (inscribed sphere of radius 1 about the origin).
    triangles : (N, 3) int64
        Outward-oriented triangles.
    """
    if isinstance(faces, bool) or not isinstance(faces, (int, np.integer)) or faces < 4:
        raise ValueError(f"faces must be an integer >= 4, got {faces!r}")
    if not 0.0 < min_angle <= 60.0:
        raise ValueError(f"min_angle must be in (0, 60] degrees, got {min_angle!r}")
    rng = np.random.default_rng(seed)
    cos_min = np.cos(np.radians(min_angle))
    for _ in range(1000):  # restart when the directions leave a face unbounded or crowd out
        dirs = []
        for _ in range(200 * faces):
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            if all(d @ e < cos_min for e in dirs):
                dirs.append(d)
                if len(dirs) == faces:
                    break
        if len(dirs) < faces:
            raise ValueError(f"cannot place {faces} face normals {min_angle} degrees apart; "
                             "use fewer faces or a smaller min_angle")
        n = np.array(dirs)
        corners = _hull_triangles(n)  # facets of the normals' hull = corners of the solid
        if corners is not None:
            break
    verts = np.array([np.linalg.solve(n[list(t)], np.ones(3)) for t in corners])
    tris = []
    for i in range(faces):
        ring = [c for c, t in enumerate(corners) if i in t]
        u = np.cross(n[i], [1.0, 0.0, 0.0] if abs(n[i][0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(n[i], u)
        rel = verts[ring] - verts[ring].mean(axis=0)
        ring = [ring[j] for j in np.argsort(np.arctan2(rel @ w, rel @ u))]  # counter-clockwise about n
        tris += [(ring[0], ring[j], ring[j + 1]) for j in range(1, len(ring) - 1)]
    return verts, np.array(tris, dtype=np.int64)


def _outward(vertices, triangles):
    """The triangles of a closed, consistently oriented mesh turned outward (positive volume)."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum()
    return vertices, (triangles if volume > 0 else np.ascontiguousarray(triangles[:, ::-1]))


def _check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")


def lathe_mesh(seed: int = 0, segments: int = 160):
    """A random turned part: a profile of 3 to 5 random cylinders, cones and shoulders, in
    the (r, z) half-plane, revolved about the z axis.

    The profile starts on the axis (a flat bottom disc), rises monotonically in z and ends on
    the axis (a flat top disc), so the surface is closed and simple.  A sharp edge is a ring
    where the profile turns by more than :func:`sharp_edges`' angle: right-angled shoulders
    and discs, and cone junctions of any angle -- gentle turns (below 30 degrees) are rings
    that are no feature, and the curved faces (radius 0.25 to 1) test curvature against
    creases.  Typical size: 1-2 units; every seed is a different part.

    Parameters
    ----------
    seed : int, default 0
        Seed of the profile; the same seed gives the same part.
    segments : int, default 160
        Facets around the axis (2.25 degrees each at 160: the facets' own edges are flat);
        at least 16.

    Returns
    -------
    vertices : (V, 3) float64
    triangles : (F, 3) int64
        Outward-oriented triangles of the closed surface.
    """
    _check_seed(seed)
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or segments < 16:
        raise ValueError(f"segments must be an integer >= 16, got {segments!r}")
    rng = np.random.default_rng(seed)
    r, z = rng.uniform(0.5, 1.0), 0.0
    profile = [(0.0, 0.0), (r, 0.0)]
    for step in range(int(rng.integers(3, 6))):
        # a shoulder (radial step, then a cylinder) never first: it would fold back over the bottom disc
        op = rng.choice(["cylinder", "cone"] if step == 0 else ["cylinder", "cone", "shoulder"])
        if op == "cylinder":
            z += rng.uniform(0.2, 0.6)
        elif op == "cone":
            z += rng.uniform(0.15, 0.5)
            r = rng.uniform(0.25, 1.0)
        else:
            r = rng.uniform(0.25, 1.0)
            profile.append((r, z))
            z += rng.uniform(0.2, 0.5)
        profile.append((r, z))
    profile.append((0.0, z))
    theta = 2 * np.pi * np.arange(segments) / segments
    vertices, rings = [], []
    for r, z in profile:
        if r == 0.0:  # a point on the axis: every "ring" index is that one vertex
            rings.append(np.full(segments, len(vertices)))
            vertices.append([0.0, 0.0, z])
        else:
            rings.append(np.arange(len(vertices), len(vertices) + segments))
            vertices += np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full(segments, z)]).tolist()
    triangles = []
    for a, b in zip(rings[:-1], rings[1:]):
        a1, b1 = np.roll(a, -1), np.roll(b, -1)
        for t in (np.column_stack([a, a1, b1]), np.column_stack([a, b1, b])):
            keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])  # fans at the axis
            triangles.append(t[keep])
    return _outward(np.array(vertices, dtype=np.float64), np.concatenate(triangles).astype(np.int64))


def prism_mesh(seed: int = 0, fillet: float = 0.0):
    """A random prism: a star-shaped polygon of 5 to 9 corners (radii 0.4 to 1 about the
    origin, corners 20 to 150 degrees apart) extruded by a random height (0.3 to 1), its
    vertical edges optionally rounded.

    Its sharp edges are the rims of the two caps (right angles) and the vertical edges whose
    polygon corner turns by more than 30 degrees, convex or concave (reflex corners: concave
    creases, which the convex polyhedra do not have). With ``fillet`` > 0 every vertical edge is
    a fillet instead, a circular arc in the polygon tangent to both sides (facets of at most
    5.625 degrees: no sharp edge), so the sharp edges are the rims alone -- curved faces a few
    spacings across that a detector should not read as creases.

    Parameters
    ----------
    seed : int, default 0
        Seed of the polygon and height; the same seed gives the same prism, with or without
        fillets.
    fillet : float, default 0
        Radius of the fillets (model units; typical polygon sides are 0.3-1). At a corner whose
        sides are too short for it the radius shrinks until each arc takes at most 45% of
        either side.

    Returns
    -------
    vertices : (2 n + 2, 3) float64
        The two caps' centres, then the n bottom and the n top outline points (the corners, or
        the fillets' arc points).
    triangles : (4 n, 3) int64
        Outward-oriented triangles (the caps as fans about their centres).
    """
    _check_seed(seed)
    if isinstance(fillet, bool) or not isinstance(fillet, (int, float, np.integer, np.floating)) \
            or not math.isfinite(fillet) or fillet < 0:
        raise ValueError(f"fillet must be a finite radius >= 0, got {fillet!r}")
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 10))
    while True:
        angle = np.sort(rng.uniform(0.0, 2 * np.pi, n))
        gaps = np.diff(np.r_[angle, angle[0] + 2 * np.pi])
        if gaps.min() > math.radians(20.0) and gaps.max() < math.radians(150.0):  # the caps' fans stay flat
            break
    radius = rng.uniform(0.4, 1.0, n)
    height = rng.uniform(0.3, 1.0)
    xy = np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])
    if fillet > 0:
        xy = _rounded_polygon(xy, fillet)
    n = len(xy)
    vertices = np.vstack([[0.0, 0.0, 0.0], [0.0, 0.0, height],
                          np.column_stack([xy, np.zeros(n)]), np.column_stack([xy, np.full(n, height)])])
    i = np.arange(n)
    j = (i + 1) % n
    bottom_i, bottom_j, top_i, top_j = 2 + i, 2 + j, 2 + n + i, 2 + n + j
    triangles = np.concatenate([
        np.column_stack([np.zeros(n, np.int64), bottom_j, bottom_i]),
        np.column_stack([np.ones(n, np.int64), top_i, top_j]),
        np.column_stack([bottom_i, bottom_j, top_j]),
        np.column_stack([bottom_i, top_j, top_i])])
    return _outward(vertices, triangles.astype(np.int64))


_FILLET_STEP = math.radians(5.625)  # largest turn between a fillet's facets (16 per right angle)


def _rounded_polygon(xy, fillet):
    """The outline of a closed counter-clockwise polygon with each corner replaced by a circular
    arc of radius ``fillet`` tangent to both sides (smaller where the sides are short)."""
    out = []
    n = len(xy)
    for k in range(n):
        prev, corner, nxt = xy[k - 1], xy[k], xy[(k + 1) % n]
        d1, d2 = corner - prev, nxt - corner
        l1, l2 = np.hypot(*d1), np.hypot(*d2)
        d1, d2 = d1 / l1, d2 / l2
        turn = math.atan2(d1[0] * d2[1] - d1[1] * d2[0], d1 @ d2)  # > 0: a convex corner
        half = math.tan(abs(turn) / 2)
        r = min(fillet, 0.45 * min(l1, l2) / half) if half > 0 else 0.0
        if r <= 0:
            out.append(corner)
            continue
        side = math.copysign(1.0, turn)
        start = corner - d1 * r * half
        normal = np.array([-d1[1], d1[0]])  # left of d1
        centre = start + side * r * normal
        steps = max(2, math.ceil(abs(turn) / _FILLET_STEP))
        for a in np.linspace(0.0, turn, steps + 1):
            c, s = math.cos(a), math.sin(a)
            v = -side * normal
            out.append(centre + r * np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]]))
    return np.array(out)


def _hull_triangles(p):
    """Facets (i, j, k) of the convex hull of unit vectors ``p`` (brute force over triples;
    a few dozen points), or None unless the origin is strictly inside and there are
    exactly ``2 m - 4`` facets (otherwise a face of the dual solid would be unbounded
    or four directions are degenerate)."""
    m = len(p)
    out = []
    for i, j, k in itertools.combinations(range(m), 3):
        w = np.cross(p[j] - p[i], p[k] - p[i])
        side = np.delete((p - p[i]) @ w, [i, j, k])
        if not (np.all(side < 0) or np.all(side > 0)):
            continue  # points on both sides: not a facet
        if -(p[i] @ w) * side[0] <= 1e-9 * np.linalg.norm(w):
            return None  # the origin is not strictly on the inner side of this facet
        out.append((i, j, k))
    return out if len(out) == 2 * m - 4 else None


GENERATED = ("box_cylinder", "cube", "convex", "lathe", "prism")


def generated_mesh(name: str, seed: int = 0):
    """A generated CAD shape by name: 'box_cylinder', 'cube', or one of the random families
    'convex' (a convex polyhedron with 12 faces, :func:`convex_polyhedron_mesh`), 'lathe' (a
    turned part, :func:`lathe_mesh`) and 'prism' (an extruded star polygon, :func:`prism_mesh`),
    whose member ``seed`` picks."""
    if name == "cube":
        return cube_mesh()
    if name == "box_cylinder":
        return box_cylinder_mesh()
    if name == "convex":
        return convex_polyhedron_mesh(seed=seed)
    if name == "lathe":
        return lathe_mesh(seed=seed)
    if name == "prism":
        return prism_mesh(seed=seed)
    raise ValueError(f"unknown generated shape {name!r}; use one of {', '.join(map(repr, GENERATED))}")
