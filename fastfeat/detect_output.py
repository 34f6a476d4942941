"""A detect output read back a chunk at a time: its feature points and a random sample of the
rest, for feature lines and pictures of clouds larger than memory (LAS/LAZ, PLY, NPY)."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from fastfeat.sources import STREAMED, open_source

CHUNK = 1_000_000  # points read at a time
FIELDS = ("feature_distance_filtered", "is_feature")  # what makes a file a detect output


@dataclass
class StreamedOutput:
    """What :func:`read_streamed` kept of a detect output.

    Attributes
    ----------
    count : int
        Points in the file.
    features : (F, 3) float64
        Every feature point (``is_feature`` set, not volumetric scatter, finite coordinates).
    xyz, filtered, is_feature, scatter : arrays or None
        The sampled points (finite coordinates), their ``feature_distance_filtered``, feature
        flag and scatter flag (``feature_type`` 2); None where no sample was asked for.
    """

    count: int
    features: np.ndarray
    xyz: np.ndarray | None = None
    filtered: np.ndarray | None = None
    is_feature: np.ndarray | None = None
    scatter: np.ndarray | None = None


def streamable_source(path):
    """The chunked source of ``path`` if it is a LAS/LAZ/PLY/NPY file with a detect output's fields
    (its header only read), else None."""
    if os.path.splitext(str(path))[1].lower() not in STREAMED:
        return None
    src = open_source(path)
    return src if set(FIELDS) <= set(src.field_names) else None


def read_streamed(path, sample: int = 0, seed: int = 0) -> StreamedOutput:
    """Read a LAS/LAZ/PLY/NPY detect output chunk by chunk, holding only its feature points and, with
    ``sample``, about that many of its finite points picked at random (every one where the file
    has no more).

    Parameters
    ----------
    path : str, os.PathLike or source
        A detect output, or its source (:func:`streamable_source`).
    sample : int, default 0
        Expected number of points sampled for drawing (0: none).
    seed : int, default 0
        Seed of the sample.

    Returns
    -------
    StreamedOutput
    """
    src = open_source(path)
    typed = "feature_type" in src.field_names
    names = FIELDS + (("feature_type",) if typed else ())
    keep_p = min(1.0, sample / src.count) if sample and src.count else 0.0
    rng = np.random.default_rng(seed)
    feats, parts = [np.zeros((0, 3))], []
    for _, xyz, f in src.chunks_with(CHUNK, names):
        finite = np.isfinite(xyz).all(axis=1)
        flag = np.asarray(f["is_feature"]).astype(bool)
        scatter = np.asarray(f["feature_type"]) == 2 if typed else np.zeros(flag.shape, bool)
        feats.append(xyz[flag & ~scatter & finite])
        if keep_p:
            take = finite & (rng.random(xyz.shape[0]) < keep_p) if keep_p < 1.0 else finite
            parts.append((xyz[take], np.asarray(f["feature_distance_filtered"], np.float64)[take], flag[take],
                          scatter[take]))
    out = StreamedOutput(src.count, np.concatenate(feats))
    if parts:  # a file with points has at least one chunk
        out.xyz, out.filtered, out.is_feature, out.scatter = (np.concatenate([p[i] for p in parts]) for i in range(4))
    return out
