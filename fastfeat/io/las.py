"""LAS/LAZ through laspy (LAZ via the lazrs backend).

Every dimension, the header, VLRs/EVLRs and the CRS are kept; new fields are
added as extra-bytes dimensions, the detection's global quantities as a VLR
(:mod:`fastfeat.io.metadata`).
"""
from __future__ import annotations

import copy

import numpy as np

from fastfeat.io.base import InputError, PointFile, stored_type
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


def write(tmp, cloud: PointFile, fields: dict, metadata: dict | None = None) -> None:
    import laspy

    las = cloud.source
    if las is None:
        header = laspy.LasHeader(point_format=6, version="1.4")
        header.offsets = cloud.xyz.min(axis=0)
        header.scales = np.array([1e-4, 1e-4, 1e-4])
        las = laspy.LasData(header)
        las.x, las.y, las.z = cloud.xyz[:, 0], cloud.xyz[:, 1], cloud.xyz[:, 2]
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
