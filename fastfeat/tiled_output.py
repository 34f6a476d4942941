"""Writing a tiled run's result beside the source's own fields, chunk by chunk, in point order.

LAS/LAZ are streamed through laspy (header, VLRs, EVLRs and CRS kept, the
result fields added as extra bytes); binary PLY is streamed too (other
elements such as faces are copied), and NPY to NPY.  Other formats are written whole with
:func:`fastfeat.io.write_points`.  Always to a temporary file, then renamed.
"""
from __future__ import annotations

import copy
import os

import numpy as np

from fastfeat.io import PointFile, read_points, rename_normals, write_points
from fastfeat.io.base import atomic_output, stored_type
from fastfeat.io.metadata import las_vlrs, ply_comments
from fastfeat.result import FIELD_DTYPES, result_fields


def _fields(arrays: dict) -> dict:
    return result_fields(arrays["distance"], arrays["filtered"], arrays["is_feature"], arrays["feature_type"],
                         arrays["k_stop"], arrays["normal"])


def _type_counts(arrays):
    return np.bincount(arrays["feature_type"], minlength=3)[:3].astype(np.int64)


def write_streamed(src, output, sink, bucket: int, metadata: dict | None = None) -> int:
    """Write ``src`` plus the sink's fields (and, where the format has a header for it, the
    detection's ``metadata``: :mod:`fastfeat.io.metadata`) to ``output``; return the points per
    feature_type (surface, edge, scatter)."""
    ext = os.path.splitext(os.fspath(output))[1].lower()
    in_ext = os.path.splitext(src.path or "")[1].lower()
    if ext in (".las", ".laz") and in_ext in (".las", ".laz"):
        return _write_las(src, output, sink, bucket, metadata)
    if ext == ".ply" and in_ext == ".ply":
        return _write_ply(src, output, sink, bucket, metadata)
    if ext == ".npy" and in_ext == ".npy" and src.count:
        return _write_npy(src, output, sink, bucket)
    # different formats or non-streamed ones: whole file (the points are in memory anyway)
    cloud = read_points(src.path) if src.path else PointFile.from_xyz(src.points)
    parts = [arr for _, arr in sink.chunks(bucket)]
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    write_points(output, cloud, _fields(arrays), overwrite=True, metadata=metadata)
    return _type_counts(arrays)


def _write_las(src, output, sink, bucket, metadata):
    import laspy

    counts = np.zeros(3, np.int64)
    with laspy.open(src.path) as reader, atomic_output(output) as tmp:
        header = copy.deepcopy(reader.header)
        existing = set(header.point_format.dimension_names)
        names = rename_normals(FIELD_DTYPES, existing)
        new = [laspy.ExtraBytesParams(name=n, type=stored_type(n, t)) for n, t in names.items() if n not in existing]
        if new:
            header.add_extra_dims(new)
        if metadata is not None:
            header.vlrs = las_vlrs(header.vlrs, metadata)
        evlrs = reader.evlrs if reader.evlrs is not None else reader.read_evlrs()
        with laspy.open(tmp, mode="w", header=header, do_compress=str(output).lower().endswith(".laz")) as writer:
            chunks = sink.chunks(bucket)
            for pts in reader.chunk_iterator(bucket):
                start, arrays = next(chunks)
                rec = laspy.ScaleAwarePointRecord.zeros(len(pts), header=header)
                for dim in pts.point_format.dimension_names:
                    rec[dim] = pts[dim]
                for name, arr in rename_normals(_fields(arrays), existing).items():
                    rec[name] = np.asarray(arr).astype(rec[name].dtype)
                writer.write_points(rec)
                counts += _type_counts(arrays)
            if evlrs:
                writer.write_evlrs(evlrs)
    return counts


def _write_ply(src, output, sink, bucket, metadata):
    from plyfile import PlyData

    ply = PlyData.read(src.path, mmap=True)
    vertex = ply["vertex"]
    base = vertex.data
    existing = set(base.dtype.names)
    types = {n: stored_type(n, t) for n, t in rename_normals(FIELD_DTYPES, existing).items()}
    dtype = [(n, base.dtype[n].newbyteorder("<")) for n in base.dtype.names]
    dtype += [(n, np.dtype(t).newbyteorder("<")) for n, t in types.items() if n not in existing]
    out_dtype = np.dtype(dtype)
    counts = np.zeros(3, np.int64)
    with atomic_output(output) as tmp, open(tmp, "wb") as fh:
        lines = ["ply", "format binary_little_endian 1.0"]
        comments = ply_comments(ply.comments, metadata) if metadata is not None else ply.comments
        lines += [f"comment {c}" for c in comments] + [f"obj_info {c}" for c in ply.obj_info]
        for el in ply.elements:
            if el.name == "vertex":
                lines.append(f"element vertex {el.count}")
                for n in out_dtype.names:
                    lines.append(f"property {_ply_type(out_dtype[n])} {n}")
            else:
                lines += str(el.header).splitlines()
        lines.append("end_header")
        fh.write(("\n".join(lines) + "\n").encode("ascii"))
        chunks = sink.chunks(bucket)
        for start in range(0, len(base), bucket):
            part = base[start:start + bucket]
            _, arrays = next(chunks)
            rec = np.empty(len(part), dtype=out_dtype)
            for n in base.dtype.names:
                rec[n] = part[n]
            for name, arr in rename_normals(_fields(arrays), existing).items():
                rec[name] = arr
            fh.write(rec.tobytes())
            counts += _type_counts(arrays)
        for el in ply.elements:
            if el.name != "vertex":
                el._write(fh, False, "<")
    return counts


def _write_npy(src, output, sink, bucket):
    """A structured array as :func:`fastfeat.io.write_points` writes it (x y z as float64, the
    file's own fields, ours replacing or after them), a chunk of rows at a time; NPY has no header
    for the metadata."""
    own = list(src.field_names)
    counts = np.zeros(3, np.int64)
    chunks = sink.chunks(bucket)
    with atomic_output(output) as tmp, open(tmp, "wb") as fh:
        dtype = None
        for _, xyz, fields in src.chunks_with(bucket, own):
            _, arrays = next(chunks)
            fields.update(rename_normals(_fields(arrays), own))
            if dtype is None:
                dtype = np.dtype([(c, "f8") for c in "xyz"] + [(n, np.asarray(v).dtype) for n, v in fields.items()])
                header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False,
                          "shape": (src.count,)}
                try:  # the header np.save writes: version 1.0 where it fits
                    np.lib.format.write_array_header_1_0(fh, header)
                except ValueError:
                    np.lib.format.write_array_header_2_0(fh, header)
            rec = np.empty(xyz.shape[0], dtype=dtype)
            for i, c in enumerate("xyz"):
                rec[c] = xyz[:, i]
            for n, v in fields.items():
                rec[n] = v
            fh.write(rec.tobytes())
            counts += _type_counts(arrays)
    return counts


_PLY_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int", "u4": "uint",
              "f4": "float", "f8": "double"}


def _ply_type(dt):
    return _PLY_NAMES[f"{dt.kind}{dt.itemsize}"]
