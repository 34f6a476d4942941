"""Pictures like the paper's Figures 3 and 4: the distance function as a colour map
and the detected features, from a few viewing directions (matplotlib, no display)."""
from __future__ import annotations

import math

import numpy as np

from fastfeat.io.base import atomic_output

# (azimuth, elevation) in degrees of the viewing direction
VIEWS = {"front": (-90.0, 0.0), "side": (0.0, 0.0), "top": (-90.0, 90.0), "iso": (-60.0, 30.0)}
# the coordinate axis that points up in the pictures -> the (x, y, z) of a z-up frame (right-handed)
UP_AXES = {"z": ((0, 1.0), (1, 1.0), (2, 1.0)), "y": ((0, 1.0), (2, -1.0), (1, 1.0)),
           "x": ((1, 1.0), (2, 1.0), (0, 1.0))}
DRAWN_POINTS = 400_000  # larger clouds are subsampled for drawing
_COLORBAR_PX = 110  # right margin: bar (12 px), tick labels and the bar's label
# splat diameter, times the median distance from a drawn point to its SPLAT_K-th nearest: each
# splat then covers about twice a point's share of the surface, evenly or randomly sampled
SPLAT_K = 6
SPLAT_WIDTH = 1.5
FEATURE_LIFT = 1.0  # features are drawn as if this many splat widths nearer: a face seen obliquely
# hides the points behind it, but not the crease it ends at


def _project(points, azim, elev, center):
    """Screen ``x, y`` and depth (growing away from the camera) of ``points`` seen from the
    direction (azimuth, elevation) in degrees, as matplotlib's view_init: the camera sits that way
    from ``center``."""
    a, e = math.radians(azim), math.radians(elev)
    toward = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])  # the camera
    up0 = np.array([0.0, 0.0, 1.0]) if abs(elev) < 89.0 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up0, toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    c = points - center
    return c @ right, c @ up, -(c @ toward)


def _up_is_z(points, up):
    """``points`` (N, 3) turned so that axis ``up`` is z (a rotation: nothing mirrored)."""
    if up == "z":
        return points
    return np.column_stack([sign * points[:, axis] for axis, sign in UP_AXES[up]])


def _splat_width(points):
    """Splat diameter (input units) for ``points``: SPLAT_WIDTH times the median distance to
    the SPLAT_K-th nearest neighbour (0 for fewer than SPLAT_K + 1 points)."""
    from fastfeat.knn import neighbors

    if len(points) <= SPLAT_K:
        return 0.0
    return SPLAT_WIDTH * float(np.median(neighbors(points, SPLAT_K)[1][:, -1]))


def _splat_size(x, y, width, panel_w, panel_h, dpi):
    """Marker area (points^2) of a splat ``width`` wide (input units) in a panel of ``panel_w``
    x ``panel_h`` pixels showing the projected ``x, y`` at equal aspect: nearer surfaces then
    cover what lies behind them (clamped to 0.05-16)."""
    extent = max(np.ptp(x) / panel_w, np.ptp(y) / panel_h)
    if not (width > 0.0 and extent > 0.0):
        return 1.0
    diameter_pt = width / extent * 72.0 / dpi
    return float(min(16.0, max(0.05, diameter_pt * diameter_pt)))


def _in_front(sx, sy, sdepth, x, y, depth, cell, tol):
    """Whether each of the projected positions ``sx, sy`` at ``sdepth`` is within ``tol`` of
    the nearest drawn point (``x, y, depth``) in its square of side ``cell``: a depth buffer of
    the splats, so that lines behind a surface are not drawn over it (more depth = farther;
    all in front where ``cell`` is 0: too few points, or most coincident)."""
    if not cell > 0.0:
        return np.ones(sx.shape, bool)
    x0, y0 = x.min(), y.min()
    nx = int(np.ptp(x) / cell) + 2
    ny = int(np.ptp(y) / cell) + 2
    near = np.full(nx * ny, np.inf)
    np.minimum.at(near, ((x - x0) // cell).astype(np.int64) * ny + ((y - y0) // cell).astype(np.int64), depth)
    i = np.clip(((sx - x0) // cell).astype(np.int64), 0, nx - 1)
    j = np.clip(((sy - y0) // cell).astype(np.int64), 0, ny - 1)
    return sdepth <= near[i * ny + j] + tol


def render(points, values, path, *, is_feature=None, scatter=None, width: int = 1600, height: int = 900,
           views=("front", "side", "top", "iso"), title: str | None = None, max_points: int = DRAWN_POINTS,
           seed: int = 0, lines=None, up: str = "z") -> None:
    """Write a PNG: top row the distance function, bottom row the features.

    Points are drawn as splats about 2 mean spacings wide, farthest first, so nearer surfaces hide
    what lies behind them (features and feature lines included: a closed part shows its front).

    Parameters
    ----------
    points : (N, 3) array
        Coordinates.
    values : (N,) array
        Distance function (e.g. ``FeatureResult.filtered``); shown clipped at 0
        (features) and its 99th percentile.  NaN values are not drawn.
    path : str or os.PathLike
        Output PNG (written atomically).
    is_feature : (N,) bool array, optional
        Feature mask for the bottom row (red); without it only the top row is drawn.
    scatter : (N,) bool array, optional
        Volumetric scatter (``feature_type == 2``, e.g. vegetation), drawn green
        in the bottom row.
    width, height : int, default 1600 x 900
        Picture size in pixels (exact).
    views : sequence of str, default all four
        Names from ``VIEWS`` ('front', 'side', 'top', 'iso').
    title : str, optional
        Figure title.
    max_points : int, default 400000
        Larger clouds are randomly subsampled for drawing.
    seed : int, default 0
        Subsampling seed.
    lines : FeatureLines, optional
        Feature lines (:func:`fastfeat.feature_lines`), drawn over the features of
        the bottom row in dark blue (needs ``is_feature``).
    up : {'z', 'y', 'x'}, default 'z'
        The coordinate axis that points up (scans and GIS: z; most meshes from graphics, such as
        the Stanford models: y).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not (isinstance(width, int) and isinstance(height, int) and width >= 64 and height >= 64):
        raise ValueError(f"width and height must be integers >= 64, got {width}x{height}")
    unknown = [v for v in views if v not in VIEWS]
    if unknown or not views:
        raise ValueError(f"views must be a non-empty subset of {sorted(VIEWS)}, got {list(views)}")
    if up not in UP_AXES:
        raise ValueError(f"up must be one of {sorted(UP_AXES)}, got {up!r}")
    pts = np.asarray(points, dtype=np.float64)
    vals = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(vals) & np.isfinite(pts).all(axis=1)
    idx = np.flatnonzero(ok)
    if idx.size > max_points:
        idx = np.sort(np.random.default_rng(seed).choice(idx, max_points, replace=False))
    if idx.size == 0:
        raise ValueError("nothing to draw: no point has a finite value")
    pts, vals = _up_is_z(pts[idx], up), vals[idx]
    feat = None if is_feature is None else np.asarray(is_feature, dtype=bool)[idx]
    scat = None if scatter is None or feat is None else np.asarray(scatter, dtype=bool)[idx]
    rows = 1 if feat is None else 2
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    vmax = float(np.percentile(np.maximum(vals, 0), 99)) or 1.0
    splat = _splat_width(pts)
    panel_w = width * (1.0 - _COLORBAR_PX / width - 0.01) / len(views)
    panel_h = height * 0.9 / rows
    mappable = None
    center = pts.mean(axis=0)
    seg = None if lines is None or feat is None else _up_is_z(lines.vertices, up)[lines.edges]  # (e, 2, 3)
    for col, name in enumerate(views):
        x, y, depth = _project(pts, *VIEWS[name], center)
        size = _splat_size(x, y, splat, panel_w, panel_h, dpi)
        order = np.argsort(-depth, kind="stable")  # far first, so near points cover them
        ax = fig.add_subplot(rows, len(views), col + 1)
        mappable = ax.scatter(x[order], y[order], c=np.clip(vals[order], 0, vmax), s=size, cmap="viridis",
                              vmin=0, vmax=vmax, linewidths=0, rasterized=True)
        ax.set_title(name, fontsize=9)
        if feat is not None:
            ax2 = fig.add_subplot(rows, len(views), len(views) + col + 1)
            # one call in depth order: grey, green and red points hide what lies behind them
            order = np.argsort(-(depth - FEATURE_LIFT * splat * feat), kind="stable")
            colour = np.tile([0.8, 0.8, 0.8], (order.size, 1))
            if scat is not None:
                colour[scat] = (0.6, 0.8, 0.2)
            colour[feat] = (0.86, 0.08, 0.24)  # crimson
            ax2.scatter(x[order], y[order], c=colour[order], s=size,
                        linewidths=0, rasterized=True)
            if seg is not None and len(seg):
                from matplotlib.collections import LineCollection

                sx, sy, sd = _project(seg.mean(axis=1), *VIEWS[name], center)
                shown = _in_front(sx, sy, sd, x, y, depth, splat, FEATURE_LIFT * splat)
                ex, ey, _ = _project(seg[shown].reshape(-1, 3), *VIEWS[name], center)
                ax2.add_collection(LineCollection(np.stack([ex, ey], axis=1).reshape(-1, 2, 2),
                                                  colors="navy", linewidths=1.2))
        for a in fig.axes[-2:] if feat is not None else fig.axes[-1:]:
            a.set_aspect("equal")
            a.set_xticks([])
            a.set_yticks([])
    # the colour bar, its tick labels and its label get a fixed strip of pixels at the right
    # (a fraction of the width cut the label off narrow pictures)
    right = 1.0 - _COLORBAR_PX / width
    fig.subplots_adjust(left=0.01, right=right, top=0.92, bottom=0.02, wspace=0.02, hspace=0.08)
    cax = fig.add_axes([right + 10 / width, 0.55 if feat is not None else 0.1, 12 / width,
                        0.35 if feat is not None else 0.8])
    fig.colorbar(mappable, cax=cax, label="distance to nearest feature")
    if title:
        fig.suptitle(title, fontsize=11)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
