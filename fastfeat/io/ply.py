"""PLY through plyfile: ascii or binary, every vertex property and element (faces) kept; the
detection's global quantities go in a header comment (:mod:`fastfeat.io.metadata`)."""
from __future__ import annotations

import numpy as np

from fastfeat.io.base import InputError, PointFile, check_numeric_fields, own_type, stored_type
from fastfeat.io.metadata import ply_comments


def read(path) -> PointFile:
    from plyfile import PlyData

    ply = PlyData.read(path)
    if "vertex" not in ply:
        raise InputError(f"{path}: PLY file has no 'vertex' element")
    v = ply["vertex"].data
    for c in "xyz":
        if c not in v.dtype.names:
            raise InputError(f"{path}: PLY vertex element has no '{c}' property")
    xyz = np.column_stack([v["x"], v["y"], v["z"]]).astype(np.float64)
    fields = {name: np.asarray(v[name]) for name in v.dtype.names if name not in ("x", "y", "z")}
    return PointFile(xyz, fields, str(path), ply)


def check(path, cloud: PointFile) -> None:
    """A cloud not read from PLY gets a new vertex element: its fields must be numbers, their names
    ASCII without spaces (a PLY header is words)."""
    if cloud.source is None:
        check_numeric_fields(path, cloud.fields, "PLY")
        for name in cloud.fields:
            if not name or not name.isascii() or any(c.isspace() for c in name):
                raise InputError(f"{path}: field name {name!r} cannot be a PLY property name (ASCII without "
                                 "spaces); rename it")


def write(tmp, cloud: PointFile, fields: dict, metadata: dict | None = None) -> None:
    from plyfile import PlyData, PlyElement

    src = cloud.source
    if src is not None:
        base = src["vertex"].data
    else:  # the coordinates and the file's own fields (check: numbers), in their own types
        own = {k: np.asarray(v) for k, v in cloud.fields.items() if k not in fields}
        base = np.empty(len(cloud), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8")]
                        + [(k, np.dtype(own_type(v.dtype)).newbyteorder("<")) for k, v in own.items()])
        for i, c in enumerate("xyz"):
            base[c] = cloud.xyz[:, i]
        for k, v in own.items():
            base[k] = v
    names = list(base.dtype.names)
    dtype = [(nm, base.dtype[nm]) for nm in names]
    for name, arr in fields.items():
        if name not in names:
            arr = np.asarray(arr)
            dtype.append((name, stored_type(name, arr.dtype)))
    out = np.empty(len(cloud), dtype=dtype)
    for nm in names:
        out[nm] = base[nm]
    for name, arr in fields.items():
        out[name] = arr
    elements = [PlyElement.describe(out, "vertex")]
    comments = list(src.comments) if src is not None else []
    if metadata is not None:
        comments = ply_comments(comments, metadata)
    if src is not None:
        elements += [e for e in src.elements if e.name != "vertex"]
        ply = PlyData(elements, text=src.text, byte_order=src.byte_order, comments=comments,
                      obj_info=src.obj_info)
    else:
        ply = PlyData(elements, text=False, comments=comments)
    ply.write(tmp)
