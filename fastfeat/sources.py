"""Point sources read in chunks, for clouds larger than memory.

A source yields its coordinates as ``(start, xyz)`` chunks in the file's
point order, any number of times (each pass re-reads the file), and with
``chunks_with`` named per-point fields beside them (``field_names`` lists them).  LAS/LAZ are
streamed with laspy's chunk iterator, binary PLY through a memory map of its
vertex element, NPY through a memory map of its array; other formats (text, NPZ) and in-memory
arrays are held whole.
"""
from __future__ import annotations

import os

import numpy as np

from fastfeat.io import InputError, npy, read_points
from fastfeat.validate import as_points

STREAMED = (".las", ".laz", ".ply", ".npy")


class ArraySource:
    """An (N, 3) array (validated, kept as float64 without copying when possible)."""

    def __init__(self, points, name: str = "points"):
        self.points = np.ascontiguousarray(as_points(points, min_points=1, finite=False), dtype=np.float64)
        self.count = int(self.points.shape[0])
        self.name = name
        self.path = None
        self.field_names = ()

    def chunks(self, size: int):
        for start in range(0, self.count, size):
            yield start, self.points[start:start + size]

    def chunks_with(self, size: int, names=()):
        """``(start, xyz, {})`` chunks: an array has no named fields."""
        if names:
            raise InputError(f"{self.name}: has no fields {', '.join(names)}")
        for start, xyz in self.chunks(size):
            yield start, xyz, {}


class LasSource:
    """A LAS/LAZ file streamed with laspy (coordinates with scale and offset applied)."""

    def __init__(self, path):
        import laspy

        self.path = os.fspath(path)
        self.name = self.path
        try:
            with laspy.open(self.path) as reader:
                self.count = int(reader.header.point_count)
                names = reader.header.point_format.dimension_names
        except Exception as exc:
            raise InputError(f"{self.path}: cannot read as LAS/LAZ file: {exc}") from exc
        self.field_names = tuple(n for n in names if n not in ("X", "Y", "Z"))

    def chunks(self, size: int):
        for start, xyz, _ in self.chunks_with(size):
            yield start, xyz

    def chunks_with(self, size: int, names=()):
        """``(start, xyz, {name: values})`` chunks: the coordinates and the named dimensions."""
        import laspy

        start = 0
        with laspy.open(self.path) as reader:
            for pts in reader.chunk_iterator(size):
                xyz = np.column_stack([np.asarray(pts.x, np.float64), np.asarray(pts.y, np.float64),
                                       np.asarray(pts.z, np.float64)])
                yield start, xyz, {n: np.asarray(pts[n]) for n in names}
                start += xyz.shape[0]
        if start != self.count:
            raise InputError(f"{self.path}: header says {self.count} points, file holds {start}")


class PlySource:
    """A PLY file; binary vertex data is memory-mapped and read a chunk at a time."""

    def __init__(self, path):
        from plyfile import PlyData

        self.path = os.fspath(path)
        self.name = self.path
        try:
            self._ply = PlyData.read(self.path, mmap=True)
            v = self._ply["vertex"].data
        except Exception as exc:
            raise InputError(f"{self.path}: cannot read as PLY file: {exc}") from exc
        for c in "xyz":
            if c not in v.dtype.names:
                raise InputError(f"{self.path}: PLY vertex element has no '{c}' property")
        self.count = int(v.shape[0])
        self.field_names = tuple(n for n in v.dtype.names if n not in ("x", "y", "z"))

    def chunks(self, size: int):
        for start, xyz, _ in self.chunks_with(size):
            yield start, xyz

    def chunks_with(self, size: int, names=()):
        """``(start, xyz, {name: values})`` chunks: the coordinates and the named properties."""
        v = self._ply["vertex"].data
        for start in range(0, self.count, size):
            part = v[start:start + size]
            yield (start, np.column_stack([part["x"], part["y"], part["z"]]).astype(np.float64),
                   {n: np.asarray(part[n]) for n in names})


class NpySource:
    """A .npy file (an (N, 3+) array or a structured one with x y z) read a chunk of rows at a time
    from its file (a Fortran-ordered one through a memory map); fields are named as
    :func:`fastfeat.io.read_points` names them."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self.name = self.path
        try:
            arr = np.load(self.path, mmap_mode="r", allow_pickle=False)
        except Exception as exc:
            raise InputError(f"{self.path}: cannot read as NPY file: {exc}") from exc
        self.field_names = npy.field_names(self.path, arr)
        self.dtype, self.shape = arr.dtype, arr.shape
        self._offset = arr.offset  # where the rows begin, after the header
        self._fortran = arr.ndim > 1 and not arr.flags.c_contiguous
        self.count = int(arr.shape[0])

    def _rows(self, start, stop):
        """Rows ``start:stop`` read from the file (not mapped: pages of a mapping stay resident)."""
        if self._fortran:
            return np.array(np.load(self.path, mmap_mode="r")[start:stop])
        width = int(np.prod(self.shape[1:], dtype=np.int64))
        with open(self.path, "rb") as fh:
            fh.seek(self._offset + start * width * self.dtype.itemsize)
            flat = np.fromfile(fh, dtype=self.dtype, count=(stop - start) * width)
        return flat.reshape((stop - start,) + tuple(self.shape[1:]))

    def chunks(self, size: int):
        for start, xyz, _ in self.chunks_with(size):
            yield start, xyz

    def chunks_with(self, size: int, names=()):
        """``(start, xyz, {name: values})`` chunks: the coordinates and the named fields."""
        structured = self.dtype.names is not None
        for start in range(0, self.count, size):
            part = self._rows(start, min(self.count, start + size))
            if structured:
                xyz = np.column_stack([part["x"], part["y"], part["z"]]).astype(np.float64)
                fields = {n: np.asarray(part[n]) for n in names}
            else:
                xyz = np.asarray(part[:, :3], dtype=np.float64)
                fields = {n: np.asarray(part[:, 3 + self.field_names.index(n)]) for n in names}
            yield start, xyz, fields


def open_source(source):
    """A chunked source for an array, a path (LAS/LAZ/PLY/NPY streamed, others read whole) or a source."""
    if hasattr(source, "chunks") and hasattr(source, "count"):
        return source
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        if not os.path.exists(path):
            raise InputError(f"{path}: no such file")
        ext = os.path.splitext(path)[1].lower()
        if ext in (".las", ".laz"):
            return LasSource(path)
        if ext == ".ply":
            return PlySource(path)
        if ext == ".npy":
            return NpySource(path)
        cloud = read_points(path)
        out = ArraySource(cloud.xyz, name=path)
        out.path = path
        return out
    return ArraySource(source)
