"""Which creases are found: the flagged share of the points beside an edge, by its dihedral angle.

    python benchmarks/crease_angles.py [--points 50000] [--solids 6] [--noise 0,0.2,0.4] [--band 2]

The samples are random convex polyhedra with 20 faces whose normals are at least 15 degrees
apart (fastfeat.datasets.convex_polyhedron_mesh, seeds 0 .. --solids - 1): their edges turn by
15 to 120 degrees, about a third of them between 30 and 45, so every crease angle is sampled
(the quality table's models are mostly right angles). Poisson-disk samples, noise along the
normal in mean spacings. The truth is quality.py's: within --band mean spacings of an edge
sharper than 30 degrees (fastfeat.datasets' default). Each point within --band spacings of an
edge of more than 10 degrees is binned by that edge's angle (``Sample.edge_angle``); per bin the
table gives the share flagged -- recall at 30 degrees and above, and below 30 the share of a
gentler bend that the truth leaves out but a detector reads as a crease. "flat" is the share
flagged of the points more than 2 --band spacings from any edge of 10 degrees or more.

Detectors: method='robust' and method='paper' at default parameters, the single-scale surface
variation (k = 16) and Pauly et al.'s multi-scale one at the threshold that gives each its best
F1 over all the solids at that noise (an oracle's choice: no single setting reaches it).
"""
from __future__ import annotations

import argparse

import numpy as np

import fastfeat
from fastfeat import datasets
from fastfeat.metrics import best_threshold, mask_scores

FACES = 20
MIN_ANGLE = 15.0  # degrees between face normals: edges from 15 degrees up
BEND = 10.0  # edges of more than this many degrees are binned (the truth counts those over 30)
BINS = [10, 20, 30, 36, 42, 50, 60, 90, 180]


def sample_solid(seed, points, noise):
    """A convex polyhedron's sample with its edges over BEND degrees as ``edge_distance`` /
    ``edge_angle``, and the same sample's truth distance (edges over 30 degrees)."""
    v, f = datasets.convex_polyhedron_mesh(faces=FACES, seed=seed, min_angle=MIN_ANGLE)
    s = datasets.sample_mesh(v, f, points, angle=BEND, noise=noise, seed=seed + 1)
    truth = datasets.sample_mesh(v, f, points, noise=noise, seed=seed + 1)  # the same points
    assert np.array_equal(s.points, truth.points)
    return s, truth.edge_distance


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=50_000)
    ap.add_argument("--solids", type=int, default=6)
    ap.add_argument("--noise", default="0,0.2,0.4")
    ap.add_argument("--band", type=float, default=2.0)
    args = ap.parse_args()
    names = ["robust", "paper", "single_scale_k16*", "pauly_multiscale*"]
    head = "".join(f"{f'{lo}-{hi}':>8}" for lo, hi in zip(BINS[:-1], BINS[1:]))
    print(f"flagged share of the points within {args.band} spacings of an edge, by its dihedral angle "
          f"(degrees); {args.solids} convex polyhedra, {FACES} faces, {args.points} points each; "
          f"* = at its best threshold")
    for noise in (float(x) for x in args.noise.split(",")):
        cols = {name: [] for name in names}
        truth_all, angle_all, far_all = [], [], []
        for seed in range(args.solids):
            s, truth_distance = sample_solid(seed, args.points, noise)
            band = args.band * s.spacing
            truth_all.append(truth_distance <= band)
            angle_all.append(np.where(s.edge_distance <= band, s.edge_angle, np.nan))
            far_all.append(s.edge_distance > 2 * band)
            r = fastfeat.detect(s.points, method="robust", feature_band=args.band)
            p = fastfeat.detect(s.points, method="paper", feature_band=args.band)
            sv = fastfeat.surface_variation(s.points)
            cols["robust"].append(r.is_feature)
            cols["paper"].append(p.is_feature)
            cols["single_scale_k16*"].append(sv[:, 1])
            cols["pauly_multiscale*"].append(sv.mean(axis=1))
        truth, angle, far = (np.concatenate(x) for x in (truth_all, angle_all, far_all))
        print(f"\nnoise {noise:g} spacings{'':<12}{head}{'flat':>8}{'F1':>8}")
        for name in names:
            got = np.concatenate(cols[name])
            if got.dtype != bool:  # a score: flag at the threshold of its best F1
                _, cut = best_threshold(-got, truth)
                got = -got <= cut
            rates = []
            for lo, hi in zip(BINS[:-1], BINS[1:]):
                sel = (angle > lo) & (angle <= hi)
                rates.append(f"{got[sel].mean():8.3f}" if sel.any() else f"{'-':>8}")
            print(f"{name:<30}{''.join(rates)}{got[far].mean():8.3f}{mask_scores(got, truth)['f1']:8.3f}")
        counts = [int(((angle > lo) & (angle <= hi)).sum()) for lo, hi in zip(BINS[:-1], BINS[1:])]
        print(f"{'points':<30}{''.join(f'{c:8d}' for c in counts)}{int(far.sum()):8d}")


if __name__ == "__main__":
    main()
