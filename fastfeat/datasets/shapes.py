"""Generated CAD parts that need no files: a cube, a box with a cylinder, a smooth torus, random
convex polyhedra, turned (lathe) parts and extruded prisms with optional fillets."""
from __future__ import annotations

import itertools
import math

import numpy as np


def cube_mesh(size: float = 1.0):
    """Axis-aligned cube [0, size]^3 as 8 vertices and 12 outward triangles.

    Parameters
    ----------
    size : float, default 1.0
        Edge length.

    Returns
    -------
    (vertices (8, 3) float64, faces (12, 3) int64)
    """
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64) * size
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = [(q[0], q[1], q[2]) for q in quads] + [(q[0], q[2], q[3]) for q in quads]
    return v, np.array(f, dtype=np.int64)


def box_cylinder_mesh(segments: int = 64, radius: float = 0.5, height: float = 0.6):
    """A 2 x 2 x 1 box with a cylinder standing on its top face (closed CAD-like surface).

    Sharp edges: the box's 12 edges, the cylinder's top rim and the concave
    ring where it meets the box.

    Parameters
    ----------
    segments : int, default 64
        Facets around the cylinder; a multiple of 4.
    radius : float, default 0.5
        Cylinder radius (the box is 2 wide).
    height : float, default 0.6
        Cylinder height above the box's top face.

    Returns
    -------
    (vertices (V, 3) float64, faces (F, 3) int64)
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
    turned part, :func:`lathe_mesh`) and 'prism' (an extruded star polygon, :func:`prism_mesh`).

    Parameters
    ----------
    name : str
        One of :data:`GENERATED`.
    seed : int, default 0
        The member of a random family ('convex', 'lathe', 'prism'); ignored for the others.

    Returns
    -------
    (vertices (V, 3) float64, faces (F, 3) int64)
    """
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
