"""A tile's data: its core box, halo and fetched balls, the points it loads, how far around each
loaded point the cloud is complete, and the request a tile makes when a row is not proven exact."""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from fastfeat.kernels.balls import in_any_ball
from fastfeat.sources import ArraySource
from fastfeat.tile_plan import finite_mask

_REL_SAFETY = 1e-9  # a row counts as exact only when its reach is this far inside what was loaded

@dataclass
class Tile:
    """One tile: its core box, halo and the extra balls fetched to make its rows exact.

    Attributes
    ----------
    index : int
    box : tuple of 4 floats
        Core box ``x0 <= x < x1, y0 <= y < y1`` (outer sides infinite).
    halo : float
        Points within this x-y distance of the box are loaded too (input units).
    ball_gi, ball_r : arrays
        Points (global indices) whose rows needed more than the halo, and the
        radius around each that has been loaded completely.
    extra_gi : array
        Global indices of the points fetched for those balls.
    files : tuple or None
        ``(xyz_path, gi_path)`` of the tile's points in a scratch folder (file
        sources); None for array sources (indices are taken from the array).
    """

    index: int
    box: tuple
    halo: float
    ball_gi: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    ball_r: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ball_xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    extra_gi: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    files: tuple | None = None


def in_box(xyz, box, pad):
    x0, x1, y0, y1 = box
    return (xyz[:, 0] >= x0 - pad) & (xyz[:, 0] < x1 + pad) & (xyz[:, 1] >= y0 - pad) & (xyz[:, 1] < y1 + pad)


def _balls_mask(xyz, tile):
    if tile.ball_gi.size == 0:
        return np.zeros(xyz.shape[0], bool)
    order = np.argsort(tile.ball_xyz[:, 0], kind="stable")
    c = tile.ball_xyz[order]
    r = tile.ball_r[order]
    out = np.empty(xyz.shape[0], np.bool_)
    in_any_ball(np.ascontiguousarray(xyz, np.float64), np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1:]),
                r * r, float(r.max()), out)
    return out


def load_tile(tile: Tile, points=None):
    """``(xyz float64 (m, 3), gi int64 (m,))`` of a tile: box + halo members in point order, then extras."""
    if tile.files is not None:
        xyz = np.fromfile(tile.files[0], dtype=np.float64).reshape(-1, 3)
        gi = np.fromfile(tile.files[1], dtype=np.int64)
        return xyz, gi
    member = in_box(points, tile.box, tile.halo)
    gi = np.concatenate([np.flatnonzero(member), tile.extra_gi]).astype(np.int64)
    return np.ascontiguousarray(points[gi], dtype=np.float64), gi


def exterior(xyz, gi, tile):
    """Per loaded point: a distance within which every point of the cloud has been loaded."""
    x0, x1, y0, y1 = tile.box
    h = tile.halo
    m = np.full(xyz.shape[0], np.inf)
    for bound, coord, sign in ((x0, 0, 1), (x1, 0, -1), (y0, 1, 1), (y1, 1, -1)):
        if np.isfinite(bound):
            edge = bound - h if sign > 0 else bound + h
            m = np.minimum(m, sign * (xyz[:, coord] - edge))
    m = np.maximum(m, 0.0)
    if tile.ball_gi.size:
        srt = np.argsort(tile.ball_gi, kind="stable")
        sorted_gi = tile.ball_gi[srt]
        pos = np.minimum(np.searchsorted(sorted_gi, gi), sorted_gi.size - 1)
        hit = sorted_gi[pos] == gi
        m[hit] = np.maximum(m[hit], tile.ball_r[srt][pos[hit]])
    scale = float(np.abs(xyz).max()) if xyz.size else 1.0
    return m * (1.0 - _REL_SAFETY) - 8.0 * np.spacing(max(scale, 1.0))


@dataclass
class Retry:
    """A tile's request: load everything within ``radius`` of these points, then run again."""

    gi: np.ndarray
    xyz: np.ndarray
    radius: np.ndarray


def retry(tile, gi, xyz, reach2, ext, mask):
    r = np.sqrt(reach2[mask])
    short = ~np.isfinite(r)
    prev = np.zeros(mask.sum())
    if tile.ball_gi.size:
        look = dict(zip(tile.ball_gi.tolist(), tile.ball_r.tolist()))
        prev = np.array([look.get(int(g), 0.0) for g in gi[mask]])
    grow_r = np.maximum(2.0 * np.maximum(prev, np.maximum(ext[mask], 0.0)), max(tile.halo, 1e-300))
    r = np.where(short, grow_r, r * (1.0 + 1e-6) + 8.0 * np.spacing(np.abs(xyz[mask]).max(axis=1) + 1.0))
    return Retry(gi[mask], xyz[mask], np.maximum(r, prev * (1 + 1e-6)))


class TileSet:
    """Tiles of a source plus their data (scratch files for file sources)."""

    def __init__(self, source, boxes, halo, scratch, chunk):
        self.source = source
        self.scratch = scratch
        self.chunk = chunk
        self.points = source.points if isinstance(source, ArraySource) else None
        self.tiles = [Tile(i, b, halo) for i, b in enumerate(boxes)]
        if self.points is None:
            self._distribute()

    def _distribute(self):
        folder = os.path.join(self.scratch, "tiles")
        os.makedirs(folder, exist_ok=True)
        handles = []
        for t in self.tiles:
            t.files = (os.path.join(folder, f"t{t.index:05d}.xyz"), os.path.join(folder, f"t{t.index:05d}.gi"))
            handles.append((open(t.files[0], "wb"), open(t.files[1], "wb")))
        try:
            for start, xyz in self.source.chunks(self.chunk):
                gi = np.arange(start, start + xyz.shape[0], dtype=np.int64)
                for t, (fx, fg) in zip(self.tiles, handles):
                    m = in_box(xyz, t.box, t.halo)
                    if m.any():
                        fx.write(np.ascontiguousarray(xyz[m]).tobytes())
                        fg.write(gi[m].tobytes())
        finally:
            for fx, fg in handles:
                fx.close()
                fg.close()

    def add_balls(self, requests: dict):
        """Load, for each tile in ``requests`` (index -> Retry), every point within its balls."""
        for i, req in requests.items():
            t = self.tiles[i]
            order = {int(g): k for k, g in enumerate(t.ball_gi.tolist())}
            gi = t.ball_gi.tolist()
            r = t.ball_r.tolist()
            c = [tuple(v) for v in t.ball_xyz.tolist()]
            for g_, x_, r_ in zip(req.gi.tolist(), req.xyz.tolist(), req.radius.tolist()):
                if g_ in order:
                    r[order[g_]] = max(r[order[g_]], r_)
                else:
                    order[g_] = len(gi)
                    gi.append(g_)
                    r.append(r_)
                    c.append(tuple(x_))
            t.ball_gi = np.array(gi, np.int64)
            t.ball_r = np.array(r)
            t.ball_xyz = np.array(c, np.float64).reshape(-1, 3)
        found = {i: [] for i in requests}
        for start, xyz in self.source.chunks(self.chunk):
            for i in requests:
                t = self.tiles[i]
                m = _balls_mask(xyz, t) & ~in_box(xyz, t.box, t.halo) & finite_mask(xyz)
                if m.any():
                    found[i].append(start + np.flatnonzero(m))
        for i, parts in found.items():
            t = self.tiles[i]
            new = np.concatenate(parts) if parts else np.zeros(0, np.int64)
            new = new[~np.isin(new, t.extra_gi)]
            if t.files is not None and new.size:
                xyz_new = self._gather(new)
                with open(t.files[0], "ab") as fx, open(t.files[1], "ab") as fg:
                    fx.write(np.ascontiguousarray(xyz_new).tobytes())
                    fg.write(new.astype(np.int64).tobytes())
            t.extra_gi = np.concatenate([t.extra_gi, new]).astype(np.int64)

    def _gather(self, gi):
        out = np.empty((gi.size, 3))
        srt = np.argsort(gi)
        sg = gi[srt]
        for start, xyz in self.source.chunks(self.chunk):
            lo, hi = np.searchsorted(sg, [start, start + xyz.shape[0]])
            out[srt[lo:hi]] = xyz[sg[lo:hi] - start]
        return out
