"""The detection's global quantities stored in the point files it writes.

A detect output's per-point fields say which points are features, but the
lengths they are in (the mean spacing) and the threshold are one number per
cloud: without them a later ``fastfeat lines`` had to measure the spacing again
over every point.  LAS/LAZ keep them in a VLR (user id ``fastfeat``, record 1),
PLY in a header comment ``fastfeat {...}``; both hold one JSON object.  NPY and
text files have no header to hold it.
"""
from __future__ import annotations

import json
import os

USER_ID = "fastfeat"  # LAS VLR user id (at most 16 bytes) and PLY comment prefix
RECORD_ID = 1
KEYS = ("spacing", "threshold", "max_distance", "noise_sigma", "denoise_neighbors", "distance_estimate")


def detection_metadata(*, spacing, threshold, max_distance, noise_sigma, denoise_neighbors,
                       distance_estimate) -> dict:
    """The global quantities of a detection as a JSON-able dict (lengths in input units, as in
    :class:`fastfeat.FeatureResult`), plus the fastfeat version that wrote them."""
    from fastfeat import __version__

    return {"version": __version__, "spacing": float(spacing), "threshold": float(threshold),
            "max_distance": float(max_distance), "noise_sigma": float(noise_sigma),
            "denoise_neighbors": int(denoise_neighbors), "distance_estimate": str(distance_estimate)}


def result_metadata(run) -> dict:
    """:func:`detection_metadata` of a :class:`fastfeat.FeatureResult` (or anything with its
    attributes of those names)."""
    return detection_metadata(**{k: getattr(run, k) for k in KEYS})


def _encode(meta: dict) -> str:
    return json.dumps(meta, sort_keys=True, separators=(",", ":"))


def las_vlrs(vlrs, meta: dict) -> list:
    """``vlrs`` without any earlier fastfeat record, plus one holding ``meta``."""
    import laspy

    kept = [v for v in vlrs if not (v.user_id == USER_ID and v.record_id == RECORD_ID)]
    return kept + [laspy.VLR(user_id=USER_ID, record_id=RECORD_ID, description="fastfeat detection",
                             record_data=_encode(meta).encode("utf-8"))]


def ply_comments(comments, meta: dict) -> list:
    """``comments`` without any earlier fastfeat comment, plus one holding ``meta``."""
    return [c for c in comments if not c.startswith(USER_ID + " ")] + [f"{USER_ID} {_encode(meta)}"]


def read_metadata(path) -> dict | None:
    """The stored detection quantities of a LAS/LAZ or PLY file (its header only is read), or
    None where the file has none (not a detect output, an older one, another format) or they do
    not parse."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    text = None
    if ext in (".las", ".laz"):
        import laspy

        with laspy.open(path) as reader:
            for v in reader.header.vlrs:
                if v.user_id == USER_ID and v.record_id == RECORD_ID:
                    text = bytes(v.record_data).decode("utf-8", "replace")
    elif ext == ".ply":
        with open(path, "rb") as fh:
            for raw in fh:
                line = raw.decode("ascii", "replace").strip()
                if line == "end_header":
                    break
                if line.startswith(f"comment {USER_ID} "):
                    text = line[len(f"comment {USER_ID} "):]
    if text is None:
        return None
    try:
        meta = json.loads(text)
    except ValueError:
        return None
    return meta if isinstance(meta, dict) else None
