"""What every format module shares: the PointFile type and atomic output."""
from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np


class InputError(ValueError):
    """A point file cannot be read or written as asked (the message names the file)."""


@dataclass
class PointFile:
    """A point file in memory: coordinates plus named per-point fields.

    Attributes
    ----------
    xyz : (N, 3) float64
        Coordinates in the file's units (LAS scale and offset applied).
    fields : dict of str -> (N,) array
        Every other per-point field, under the file's own names.
    path : str or None
        Where it was read from.
    source : object
        Format-specific original (laspy ``LasData``, plyfile ``PlyData``, text
        header ...) used to write the file back without losing anything.
    """

    xyz: np.ndarray
    fields: dict = field(default_factory=dict)
    path: str | None = None
    source: object = None

    def __len__(self):
        return int(self.xyz.shape[0])

    @classmethod
    def from_xyz(cls, xyz, **fields):
        """A PointFile from an (N, 3) array and optional named fields."""
        return cls(np.asarray(xyz, dtype=np.float64), dict(fields))


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# read once, at import: setting it to read it is not thread-safe (it is one per process)
_UMASK = _read_umask()


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path``; rename it over ``path`` on success only.

    On any exception (including KeyboardInterrupt) the temporary file is
    removed and ``path`` is untouched. The result gets the permissions of the
    file it replaces, else those a new file gets (0666 less the umask), not
    the temporary file's private 0600.
    """
    folder, name = os.path.split(os.path.abspath(path))
    stem, ext = os.path.splitext(name)
    fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=f".part{ext}", dir=folder)
    os.close(fd)
    try:
        yield tmp
        try:
            mode = os.stat(path).st_mode & 0o7777
        except FileNotFoundError:
            mode = 0o666 & ~_UMASK
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def check_numeric_fields(path, fields: dict, fmt: str) -> None:
    """Refuse fields a binary point format stores no type for: each must be numbers (or flags), one
    per point; the InputError names ``path``, the field and what it is."""
    for name, arr in fields.items():
        arr = np.asarray(arr)
        if arr.dtype.kind not in "biuf" or arr.ndim != 1:
            raise InputError(f"{path}: field {name!r} ({arr.dtype}, shape {arr.shape}) has no {fmt} type; "
                             "write NPY")


def own_type(dtype) -> str:
    """File type code of a field the input already had: its own (flags in one byte)."""
    dt = np.dtype(dtype)
    return "u1" if dt.kind == "b" else dt.str.lstrip("<>=|")


def stored_type(name: str, dtype) -> str:
    """File type code of a new per-point field, the same in every format.

    Normals (``nx``/``feature_nx`` ...) are stored as float32, flags and small
    codes (bool, uint8) in one byte, other integers in four, floats as float64.
    """
    dt = np.dtype(dtype)
    if name.endswith(("nx", "ny", "nz")):
        return "f4"
    if dt.kind == "b" or dt == np.uint8:
        return "u1"
    return {"i": "i4", "u": "u4", "f": "f8"}[dt.kind]
