"""Point files in and out: LAS/LAZ, PLY, XYZ/TXT/CSV, NPY/NPZ.

Every reader returns a :class:`PointFile` (coordinates as float64 plus every
per-point field under its name, laspy-style); :func:`write_points` writes the
same file back with new fields added, atomically (temporary file in the target
folder, then rename), never over the input and never over an existing file
unless asked.
"""
from __future__ import annotations

import os

from fastfeat.io.base import InputError, PointFile, atomic_output
from fastfeat.io import las, npy, ply, text

_FORMATS = {
    ".las": las, ".laz": las,
    ".ply": ply,
    ".xyz": text, ".txt": text, ".csv": text, ".pts": text,
    ".npy": npy, ".npz": npy,
}

__all__ = ["read_points", "write_points", "check_output", "check_storable", "rename_normals", "PointFile", "InputError", "FORMATS"]
FORMATS = tuple(sorted(_FORMATS))


def _module(path):
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in _FORMATS:
        raise InputError(f"{path}: unsupported extension {ext!r}; use one of {', '.join(FORMATS)}")
    return _FORMATS[ext]


def read_points(path) -> PointFile:
    """Read a point file; the format is chosen by the extension.

    Parameters
    ----------
    path : str or os.PathLike
        .las/.laz (laspy + lazrs), .ply (plyfile), .xyz/.txt/.csv/.pts (x y z
        first, extra columns kept), .npy/.npz.

    Returns
    -------
    PointFile

    Raises
    ------
    InputError
        Missing, unreadable, truncated or corrupt file, or an unknown extension;
        the message names the file.
    """
    path = os.fspath(path)
    mod = _module(path)
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    if os.path.isdir(path):
        raise InputError(f"{path}: is a folder, not a point file")
    if not os.access(path, os.R_OK):
        raise InputError(f"{path}: permission denied")
    try:
        return mod.read(path)
    except InputError:
        raise
    except ImportError as exc:
        raise InputError(f"{path}: reading this format needs an optional package: {exc} "
                         "(pip install 'fastfeat[io]')") from exc
    except Exception as exc:  # corrupt or truncated input: one clear line
        raise InputError(f"{path}: cannot read as {os.path.splitext(path)[1]} file: {exc}") from exc


def rename_normals(fields: dict, existing) -> dict:
    """``fields`` with nx/ny/nz renamed feature_nx/... where ``existing`` names already have them
    (normals the file already has are the user's: ours go in beside them)."""
    return {(f"feature_{k}" if k in ("nx", "ny", "nz") and k in existing else k): v for k, v in fields.items()}


def check_output(path, input_path=None, overwrite: bool = False) -> None:
    """Refuse an output that is the input, exists (unless ``overwrite``) or has no folder."""
    path = os.fspath(path)
    if input_path and os.path.exists(path) and os.path.samefile(path, input_path):
        raise InputError(f"{path}: refusing to overwrite the input file; choose another output")
    if os.path.exists(path) and not overwrite:
        raise InputError(f"{path}: exists; pass overwrite=True (--overwrite) to replace it")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(f"{path}: output folder {folder} does not exist")


def check_storable(path, cloud: PointFile) -> None:
    """Raise an InputError naming ``path`` if its format cannot hold ``cloud`` (a new LAS/LAZ header:
    no NaN or infinite coordinates; a new LAS/LAZ or PLY file: numeric fields only), so a caller can
    ask before any work whose result would be lost (:func:`write_points` asks too)."""
    check = getattr(_module(path), "check", None)
    if check is not None:
        check(os.fspath(path), _in_format_of(path, cloud))


def same_format(path, other) -> bool:
    """Whether ``other`` (a path or None) is a file of ``path``'s format (LAS/LAZ, PLY, text or NPY/NPZ)."""
    return other is not None and _module(other) is _module(path)


def _in_format_of(path, cloud: PointFile) -> PointFile:
    """``cloud`` as ``path``'s format writes it: its format-specific original (header, VLRs, other
    elements) only where that is the same format; from another, a new file of the points and fields."""
    if cloud.source is not None and not same_format(path, cloud.path):
        return PointFile(cloud.xyz, cloud.fields, cloud.path, None)
    return cloud


def write_points(path, cloud: PointFile, fields: dict, *, overwrite: bool = False,
                 metadata: dict | None = None) -> None:
    """Write ``cloud`` with extra per-point ``fields`` to ``path`` (format by extension).

    Parameters
    ----------
    path : str or os.PathLike
        Output file.  Written to a temporary file in the same folder, then
        renamed, so an interrupted run leaves no partial file.
    cloud : PointFile
        What :func:`read_points` returned (or ``PointFile.from_xyz``).
    fields : dict of str -> (N,) array
        New fields (e.g. ``FeatureResult.fields()``); an existing field of the
        same name is replaced, except normals: where the file already has
        ``nx``/``ny``/``nz`` they are kept and the new ones are written as
        ``feature_nx``/``feature_ny``/``feature_nz``.
    overwrite : bool, default False
        Replace an existing output file.  The input file itself is never
        overwritten.
    metadata : dict, optional
        The detection's global quantities (:func:`fastfeat.io.metadata.detection_metadata`),
        stored where the format has a header for them (LAS/LAZ VLR, PLY comment; replacing an
        earlier fastfeat record) and read back by :func:`fastfeat.io.metadata.read_metadata`.
    """
    path = os.fspath(path)
    mod = _module(path)
    check_output(path, cloud.path, overwrite)
    cloud = _in_format_of(path, cloud)
    check_storable(path, cloud)
    n = len(cloud)
    fields = rename_normals(fields, cloud.fields)
    for name, arr in fields.items():
        if len(arr) != n:
            raise ValueError(f"field {name!r} has {len(arr)} values for {n} points")
    with atomic_output(path) as tmp:
        mod.write(tmp, cloud, fields, metadata)
