"""XYZ/TXT/CSV/PTS text: columns x y z first, extra columns kept (named by a header line if any)."""
from __future__ import annotations

import numpy as np

from fastfeat.io.base import InputError, PointFile


def _delimiter(path, first):
    return "," if str(path).lower().endswith(".csv") or "," in first else None


def read(path) -> PointFile:
    with open(path) as fh:
        first = fh.readline()
    delim = _delimiter(path, first)
    tokens = [t.strip() for t in (first.split(delim) if delim else first.split())]
    try:
        [float(t) for t in tokens]
        header = None
    except ValueError:
        header = tokens
    data = np.loadtxt(path, delimiter=delim, skiprows=1 if header else 0, ndmin=2, dtype=np.float64)
    if data.shape[1] < 3:
        raise InputError(f"{path}: needs at least 3 columns (x y z), found {data.shape[1]}")
    names = header if header and len(header) == data.shape[1] else \
        ["x", "y", "z"] + [f"column_{i}" for i in range(3, data.shape[1])]
    fields = {names[i]: data[:, i] for i in range(3, data.shape[1])}
    return PointFile(np.ascontiguousarray(data[:, :3]), fields, str(path),
                     {"header": header, "delimiter": delim, "names": names})


def check(path, cloud: PointFile) -> None:
    """The header line names the columns: a field name must be one word without the delimiter."""
    for name in cloud.fields:
        if not name or any(c.isspace() or c == "," for c in name):
            raise InputError(f"{path}: field name {name!r} cannot head a text column (one word without "
                             "spaces or commas); rename it")


def write(tmp, cloud: PointFile, fields: dict, metadata: dict | None = None) -> None:
    """``metadata`` is not stored: the format has no header to hold it."""
    src = cloud.source or {"header": None, "delimiter": None, "names": ["x", "y", "z"]}
    names = list(src["names"][:3]) + [n for n in cloud.fields if n not in fields] + list(fields)
    cols = [cloud.xyz[:, 0], cloud.xyz[:, 1], cloud.xyz[:, 2]]
    cols += [cloud.fields[n] for n in cloud.fields if n not in fields] + [fields[n] for n in fields]
    delim = "," if str(tmp).lower().endswith(".csv") else (src["delimiter"] or " ")  # as read() reads it
    fmt = ["%.17g" if np.asarray(c).dtype.kind == "f" else "%d" for c in cols]
    with open(tmp, "w") as fh:
        fh.write(delim.join(names) + "\n")
        np.savetxt(fh, np.column_stack([np.asarray(c, dtype=np.float64) for c in cols]), fmt=fmt,
                   delimiter=delim)
