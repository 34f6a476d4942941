"""False positives on smooth and organic models: how much each detector flags where there is no crease.

    python benchmarks/smooth_models.py [--points 50000] [--noise 0,0.2,0.4] [--seed 1]

The quality benchmark scores models whose truth is their sharp edges; this one asks the other
question a user of scans of statues, terrain or castings asks: on surfaces with no sharp edge, or
few, how many points does each detector flag anyway? Models: a generated torus
(``fastfeat.datasets.torus_mesh``: no sharp edge, curvature of both signs, tube radius about 25
mean spacings at 50,000 points) and, from ../shared/data, bumpy-cube (a cube with rounded edges
and bumpy faces: no edge above 30 degrees), the Stanford bunny (the paper's own second model: a
scan with holes in its base, whose rims are open boundaries) and the decimated Armadillo (organic:
fingers, claws and ears a few spacings across). Poisson-disk samples, Gaussian noise along the
normal in mean spacings.

Per model, noise level and detector (the paper's method and method='robust' at default
parameters; Pauly et al.'s multi-scale surface variation and the single-scale k = 16 one, both
thresholded at 0.05 as in benchmarks/quality.py) it prints the share of points flagged and the
share flagged more than 4 mean spacings from every edge sharper than 30 degrees and every open
boundary ("far": no definition of a feature band reaches them; the torus's and bumpy-cube's flags
are all far). For the scanned meshes the 30-degree truth is the tessellation's: the bunny's and
armadillo's triangles meet at more than 30 degrees along its scanned detail and noise, so "near"
flags there are not all right, but "far" ones are all wrong.
"""
from __future__ import annotations

import argparse

import fastfeat
from fastfeat import datasets

from quality import BASELINE_T, shared_mesh  # the baselines' threshold; a model file of ../shared/data

MODELS = ["torus", "bumpy-cube", "stanford-bunny", "armadillo"]
FAR = 4.0  # mean spacings from every sharp edge and open boundary
DETECTORS = ("paper", "robust", "pauly_multiscale", "single_scale_k16")


def load(model):
    """(vertices, faces) of a model, or None with the reason printed where its file is missing."""
    return datasets.torus_mesh() if model == "torus" else shared_mesh(model)


def flagged(sample):
    """Feature mask of every detector (DETECTORS) on one sample."""
    out = {m: fastfeat.detect(sample.points, method=m).is_feature for m in ("paper", "robust")}
    sv = fastfeat.surface_variation(sample.points)
    out["pauly_multiscale"] = sv.mean(axis=1) >= BASELINE_T
    out["single_scale_k16"] = sv[:, 1] >= BASELINE_T
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=50_000)
    ap.add_argument("--noise", default="0,0.2,0.4", help="comma-separated, in mean spacings")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--models", default=",".join(MODELS))
    args = ap.parse_args()
    noises = [float(x) for x in args.noise.split(",")]
    print(f"{args.points:,} Poisson-disk points; cells: % flagged / % flagged > {FAR:g} spacings from "
          "every 30-degree edge and open boundary")
    head = f"{'model':15s} {'noise':>5s} {'near':>6s} " + " ".join(f"{d:>17s}" for d in DETECTORS)
    print(head)
    for model in args.models.split(","):
        mesh = load(model)
        if mesh is None:
            continue
        for noise in noises:
            s = datasets.sample_mesh(*mesh, args.points, seed=args.seed, noise=noise)
            far = s.edge_distance > FAR * s.spacing
            masks = flagged(s)
            cells = [f"{100 * m.mean():7.2f} / {100 * (m & far).mean():6.2f}" for m in masks.values()]
            print(f"{model:15s} {noise:5.2f} {100 * (~far).mean():5.1f}% " + " ".join(f"{c:>17s}" for c in cells),
                  flush=True)


if __name__ == "__main__":
    main()
