"""Flagged fractions on the real scans of ../shared/data/scans, overall and per LAS class.

    python benchmarks/real_scans.py [--methods paper,robust] [--min-points 10000]

For every LAS/LAZ file with at least --min-points points: points, mean spacing, estimated
noise (robust), which distance estimate h is, the fraction flagged as features, and for the
classified files the fraction flagged per class (ASPRS: 1 unclassified - mostly vegetation in AHN, 2 ground, 5 high
vegetation, 6 building, 9 water, 26 reserved/bridges in AHN).  Volumetric scatter
(vegetation) is not a sharp edge, so a high fraction there is a false positive; points whose
neighbourhood is volumetric (feature_type 2, "scatter", never flagged) are counted apart.
"""
import argparse
import glob
import os

import numpy as np

SCANS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "scans")


def scans(min_points):
    """``(path, PointFile)`` of every LAS/LAZ file of SCANS with at least ``min_points`` points,
    each cloud once (las/laz copies of the same points are skipped)."""
    from fastfeat.io import read_points

    seen = set()
    for path in sorted(glob.glob(os.path.join(SCANS, "*.la[sz]"))):
        c = read_points(path)
        key = (len(c), float(c.xyz[:, 0].sum()))
        if len(c) >= min_points and key not in seen:
            seen.add(key)
            yield path, c


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="paper,robust")
    ap.add_argument("--min-points", type=int, default=10_000)
    args = ap.parse_args()
    import fastfeat

    found = False
    for path, c in scans(args.min_points):
        found = True
        cls = np.asarray(c.fields.get("classification", np.zeros(len(c), np.uint8)))
        for method in args.methods.split(","):
            r = fastfeat.detect(c.xyz, method=method, nonfinite="drop")
            scatter = r.feature_type == 2
            per = ", ".join(f"class {int(k)} ({np.mean(cls == k):.0%} of points): {r.is_feature[cls == k].mean():.1%}"
                            f" (+{scatter[cls == k].mean():.0%} scatter)"
                            for k in np.unique(cls) if np.mean(cls == k) >= 0.01)
            print(f"{os.path.basename(path):28s} {len(c):8,d} pts  {method:6s} spacing {r.spacing:.3g}  "
                  f"noise {r.noise_sigma / r.spacing:.2f} sp  h {r.distance_estimate}  flagged {r.is_feature.mean():.1%} "
                  f"(+{scatter.mean():.0%} scatter)  | {per}", flush=True)
    if not found:
        print(f"skipped: no scans of {args.min_points:,} points or more in {SCANS}")


if __name__ == "__main__":
    main()
