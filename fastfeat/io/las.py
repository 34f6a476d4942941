"""LAS/LAZ through laspy (LAZ via the lazrs backend).

Every dimension, the header, VLRs/EVLRs and the CRS are kept; new fields are
added as extra-bytes dimensions, the detection's global quantities as a VLR
(:mod:`fastfeat.io.metadata`).
"""
from __future__ import annotations

import copy
import math

import numpy as np

from fastfeat.io.base import InputError, PointFile, check_numeric_fields, own_type, stored_type
from fastfeat.io.metadata import las_vlrs


def read(path) -> PointFile:
    import laspy

    las = laspy.read(path)
    if las.header.point_count != len(las.points):
        raise InputError(f"{path}: header says {las.header.point_count} points, file holds {len(las.points)}")
    xyz = np.column_stack([np.asarray(las.x, dtype=np.float64), np.asarray(las.y, dtype=np.float64),
                           np.asarray(las.z, dtype=np.float64)])
    fields = {name: np.asarray(las[name]) for name in las.point_format.dimension_names
              if name not in ("X", "Y", "Z")}
    return PointFile(xyz, fields, str(path), las)


def check(path, cloud: PointFile) -> None:
    """Refuse what a LAS file cannot hold: a cloud not read from LAS/LAZ gets a new header, whose
    integer coordinates have no NaN or infinity, and its fields become extra-bytes dimensions, which
    are numbers, one per point."""
    if cloud.source is None:
        bad = np.flatnonzero(~np.isfinite(cloud.xyz).all(axis=1))
        if bad.size:
            raise InputError(f"{path}: LAS/LAZ cannot store NaN or infinite coordinates ({bad.size:,} such "
                             f"points, the first is point {bad[0]}); write PLY, NPY or text, or drop them")
        check_numeric_fields(path, cloud.fields, "LAS/LAZ")
        _check_dimensions(path, cloud.fields)


def _check_dimensions(path, fields: dict) -> None:
    """A new header's fields: a name of point format 6's own dimensions is stored in that dimension,
    so its values must be whole numbers in its range (they would wrap); any other becomes an
    extra-bytes dimension, whose name has 32 bytes."""
    import laspy

    fmt = laspy.PointFormat(6)
    for name, arr in fields.items():
        if name in ("X", "Y", "Z"):
            raise InputError(f"{path}: field {name!r} would overwrite LAS/LAZ's integer coordinates; rename it")
        if name not in fmt.dimension_names:
            if len(name.encode("utf-8", "replace")) > 32:
                raise InputError(f"{path}: field name {name!r} is longer than LAS/LAZ's 32 bytes; rename it")
            continue
        dim = fmt.dimension_by_name(name)
        if dim.kind == laspy.DimensionKind.FloatingPoint:
            continue
        signed = dim.kind == laspy.DimensionKind.SignedInteger
        lo, hi = (-(2 ** (dim.num_bits - 1)), 2 ** (dim.num_bits - 1) - 1) if signed else (0, 2 ** dim.num_bits - 1)
        v = np.asarray(arr)
        bad = np.flatnonzero(~np.isfinite(v) | (v != np.round(v)) | (v < lo) | (v > hi)) if v.dtype.kind == "f" \
            else np.flatnonzero((v < lo) | (v > hi))
        if bad.size:
            raise InputError(f"{path}: field {name!r} is LAS/LAZ's own {dim.num_bits}-bit dimension, which holds "
                             f"whole numbers {lo}..{hi}; point {bad[0]} has {v[bad[0]].item()} ({bad.size:,} such "
                             "points); rename the field or write PLY, NPY or text")


def coordinate_scale(xyz) -> float:
    """Scale of a new header's integer coordinates: 1e-4 as long as that keeps a millionth of the
    extent (0.1 mm on a 100 m cloud), finer on smaller clouds, and coarse enough that the extent
    fits the 32-bit integers (a power of ten)."""
    extent = float(np.ptp(xyz, axis=0).max()) if xyz.shape[0] else 0.0
    if extent <= 0.0:
        return 1e-4
    return 10.0 ** math.ceil(math.log10(max(extent / 2e9, min(1e-4, extent * 1e-6))))


def write(tmp, cloud: PointFile, fields: dict, metadata: dict | None = None) -> None:
    import laspy

    las = cloud.source
    if las is None:
        header = laspy.LasHeader(point_format=6, version="1.4")
        header.offsets = cloud.xyz.min(axis=0) if len(cloud) else np.zeros(3)
        header.scales = np.full(3, coordinate_scale(cloud.xyz))
        las = laspy.LasData(header)
        las.x, las.y, las.z = cloud.xyz[:, 0], cloud.xyz[:, 1], cloud.xyz[:, 2]
        for name, arr in cloud.fields.items():  # the file's own fields (check: numbers), in their types
            if name in fields:
                continue
            if name not in las.point_format.dimension_names:
                las.add_extra_dims([laspy.ExtraBytesParams(name=name, type=own_type(np.asarray(arr).dtype))])
            las[name] = np.asarray(arr).astype(las[name].dtype, copy=False)
    else:
        las = laspy.LasData(copy.deepcopy(las.header), las.points.copy())
        las.evlrs = cloud.source.evlrs
    if metadata is not None:
        las.header.vlrs = las_vlrs(las.header.vlrs, metadata)
    existing = set(las.point_format.dimension_names)
    new = []
    for name, arr in fields.items():
        arr = np.asarray(arr)
        if name not in existing:
            new.append(laspy.ExtraBytesParams(name=name, type=stored_type(name, arr.dtype)))
    if new:
        las.add_extra_dims(new)
    for name, arr in fields.items():
        las[name] = np.asarray(arr).astype(las[name].dtype, copy=False)
    do_compress = str(tmp).lower().endswith(".laz")
    las.write(tmp, do_compress=do_compress)
