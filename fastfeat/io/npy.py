"""NPY/NPZ: an (N, 3+) array, a structured array with x y z, or an NPZ with 'points' or x/y/z."""
from __future__ import annotations

import numpy as np

from fastfeat.io.base import InputError, PointFile


XYZ = ("x", "y", "z")


def field_names(path, arr) -> tuple:
    """The per-point fields of ``arr`` besides x y z (a structured array's other fields, an
    (N, 3+) array's further columns as ``column_<i>``); an InputError naming ``path`` if it
    holds no points."""
    if arr.dtype.names:
        for c in XYZ:
            if c not in arr.dtype.names:
                raise InputError(f"{path}: structured array has no '{c}' field")
        return tuple(n for n in arr.dtype.names if n not in XYZ)
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise InputError(f"{path}: expected an (N, 3) array, got shape {arr.shape}")
    return tuple(f"column_{i}" for i in range(3, arr.shape[1]))


def _from_array(path, arr):
    names = field_names(path, arr)
    if arr.dtype.names:
        xyz = np.column_stack([arr["x"], arr["y"], arr["z"]]).astype(np.float64)
        return xyz, {n: np.asarray(arr[n]) for n in names}
    return arr[:, :3].astype(np.float64), {n: arr[:, 3 + i] for i, n in enumerate(names)}


def read(path) -> PointFile:
    if str(path).lower().endswith(".npz"):
        with np.load(path, allow_pickle=False) as z:
            if "points" in z:
                xyz, fields = _from_array(path, z["points"])
                fields.update({k: z[k] for k in z.files if k != "points"})
            elif all(c in z for c in "xyz"):
                xyz = np.column_stack([z["x"], z["y"], z["z"]]).astype(np.float64)
                fields = {k: z[k] for k in z.files if k not in XYZ}
            else:
                raise InputError(f"{path}: NPZ needs a 'points' array or 'x', 'y', 'z' arrays")
    else:
        xyz, fields = _from_array(path, np.load(path, allow_pickle=False))
    return PointFile(np.ascontiguousarray(xyz), fields, str(path))


def write(tmp, cloud: PointFile, fields: dict, metadata: dict | None = None) -> None:
    """``metadata`` is not stored: the format has no header to hold it."""
    allf = {**cloud.fields, **fields}
    if str(tmp).lower().endswith(".npz"):
        with open(tmp, "wb") as fh:
            np.savez(fh, points=cloud.xyz, **allf)
        return
    dtype = [("x", "f8"), ("y", "f8"), ("z", "f8")] + [(k, np.asarray(v).dtype) for k, v in allf.items()]
    out = np.empty(len(cloud), dtype=dtype)
    for i, c in enumerate("xyz"):
        out[c] = cloud.xyz[:, i]
    for k, v in allf.items():
        out[k] = v
    with open(tmp, "wb") as fh:
        np.save(fh, out)
