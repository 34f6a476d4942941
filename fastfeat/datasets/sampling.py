"""Samples of triangle meshes with ground truth (:class:`Sample`): Poisson-disk, i.i.d. or scan-line
sampling, non-uniform density, and the noise models (along the normal, isotropic, a scanner's
range, smooth waves; four distributions; outliers)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pykdtree.kdtree import KDTree

from fastfeat.datasets.meshes import distance_to_segments, face_normals, mean_spacing, sharp_edges_with_angles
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
    edges, edge_angle = sharp_edges_with_angles(vertices, faces, angle)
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
