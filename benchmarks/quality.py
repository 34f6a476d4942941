"""Feature-detection quality against ground truth, one table for all models and noise levels.

    python benchmarks/quality.py [--points 50000] [--band 2] [--models fandisk,block,...|held-out|filleted]
                                 [--noise 0,0.1,...] [--density-ratio 1]
                                 [--noise-model normal|isotropic|range|wavy] [--wavelength 20]
                                 [--sampling poisson|uniform|scanlines] [--line-ratio 3]
                                 [--noise-distribution gaussian|laplace|student-t] [--quantize 0]
                                 [--misregister 0]

For the CAD models of ../shared/data (fandisk, block, casting, joint, sharp_sphere,
bumpy-cube, crank, rocker-arm) and two random convex polyhedra (Poisson-disk samples, noise along the normal in
mean spacings, unless --sampling / --noise-model say otherwise) and four detectors — the paper's method at default parameters,
method='robust', Pauly et al.'s multi-scale surface variation (mean over
k = 8..64) and a single-scale surface variation (k = 16), the last two from
fastfeat.surface_variation — plus method='robust' with each distance estimate forced
('radius' or 'plane' everywhere; the default 'auto' takes the plane on clean clouds and
where the noise reads alike at every sample, as Gaussian noise does) — it prints F1 at
default parameters (baselines: threshold 0.05), F1 at the best threshold, and for the distance functions the RMSE against the
true edge distance over points within their own k_max radius of an edge (both
truncated there, in mean spacings). Then median and pooled F1, the models where the
default is more than 0.03 below its best threshold, and the median RMSE over models.
Truth: "within --band mean spacings of a sharp edge (dihedral > 30 deg)"; fastfeat's detectors are
told the band (``feature_band``: the default threshold it chooses for that convention).

``--quantize Q`` rounds every coordinate to a multiple of Q mean spacings after the noise, as LAS
files store coordinates (integers times a scale); the truth stays that of the unrounded samples.
``--misregister D`` shifts a random half of the points by D mean spacings along one random direction
(the same for every model), as two overlapping scans registered D apart; the truth stays that of the
unshifted samples.

``--models held-out`` scores generated parts no default was fitted on instead: eight random turned
parts (``lathe-<seed>``: fastfeat.datasets.lathe_mesh) and four random prisms (``prism-<seed>``:
fastfeat.datasets.prism_mesh). ``--models fresh`` scores 20 more random parts of the three
families (lathe seeds 8-15, prism 4-9, convex 3-8), seeds no setting was chosen on.
``--models open`` scores the nine models cut open (``open-<model>``: fastfeat.datasets.cut_open, the
triangles above three quarters of the height removed), whose cut is an open boundary, an edge of
the truth; ``--open-boundaries`` adds method='robust' with ``open_boundaries=True`` (the row
"robust+boundaries"), which finds such edges too.
``--models filleted`` scores the four held-out prisms with their vertical edges
rounded (``rounded<R>-<seed>``: fillets of R = 2, 4, 8 mean spacings, prism_mesh's ``fillet``), whose
only sharp edges are the rims: how much of a curved face a few spacings across reads as a crease.
"""
from __future__ import annotations

import argparse
import os
import statistics

import numpy as np

import fastfeat
from fastfeat import datasets
from fastfeat.metrics import best_threshold, distance_rmse, mask_scores

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data")
MODELS = ["fandisk", "block", "casting", "joint", "sharp_sphere", "bumpy-cube", "crank", "rocker-arm",
          "convex-1", "convex-2"]
# "convex-<seed>", "lathe-<seed>", "prism-<seed>": fastfeat.datasets.generated_mesh(family, seed), no file
HELD_OUT = [f"lathe-{seed}" for seed in range(8)] + [f"prism-{seed}" for seed in range(4)]
# "rounded<R>-<seed>": prism <seed> with every vertical edge a fillet of R mean spacings (of a Poisson-disk
# sample of --points points: 0.77 sqrt(area / points)), so its sharp edges are the rims alone
FILLETED = [f"rounded{r}-{seed}" for r in (2, 4, 8) for seed in range(4)]
POISSON_SPACING = 0.77  # a Poisson-disk sample's mean spacing over sqrt(area / points) (datasets.sample_mesh)
# fresh seeds of the three random families, none looked at before session 28's run of them
FRESH = [f"lathe-{seed}" for seed in range(8, 16)] + [f"prism-{seed}" for seed in range(4, 10)] + [
    f"convex-{seed}" for seed in range(3, 9)]
OPEN = [f"open-{m}" for m in MODELS if m != "bumpy-cube"]  # "open-<model>": datasets.cut_open of it
GROUPS = {"held-out": HELD_OUT, "filleted": FILLETED, "fresh": FRESH, "open": OPEN}
NOISE = [0.0, 0.1, 0.2, 0.4, 0.6]
BASELINE_T = 0.05


# detectors: name -> detect() keywords (method named explicitly: "paper" must stay the paper's test;
# the default Th follows the estimate: 3.25 spacings for the radius, about 2.15 for the plane,
# lowered under noise)
DETECTORS = {"paper": {"method": "paper"}, "robust": {"method": "robust"},
             "robust+radius": {"method": "robust", "distance_estimate": "radius"},
             "robust+plane": {"method": "robust", "distance_estimate": "plane"}}


def evaluate(sample, band, open_boundaries=False):
    truth = sample.edge_distance <= band * sample.spacing
    out = {}
    cap = fastfeat.neighbors(sample.points, 64)[1][:, -1]  # each point's k_max radius
    detectors = dict(DETECTORS)
    if open_boundaries:
        detectors["robust+boundaries"] = {"method": "robust", "open_boundaries": True}
    for name, kw in detectors.items():
        r = fastfeat.detect(sample.points, feature_band=band, **kw)
        f1b, _ = best_threshold(np.where(r.feature_type == 2, np.inf, r.filtered), truth)  # scatter never flagged
        rmse = distance_rmse(np.where(r.distance <= 0, 0, r.distance), sample.edge_distance, cap) / sample.spacing
        out[name] = (mask_scores(r.is_feature, truth), f1b, rmse)
    sv = fastfeat.surface_variation(sample.points)
    for name, score in (("pauly_multiscale", sv.mean(axis=1)), ("single_scale_k16", sv[:, 1])):
        f1b, _ = best_threshold(-score, truth)  # larger variation = more feature-like
        out[name] = (mask_scores(score >= BASELINE_T, truth), f1b, float("nan"))
    return out


def shared_mesh(model):
    """(vertices, faces) of ``model``.off / .obj / .ply in ../shared/data, or None, with the
    reason printed, where none is there."""
    paths = [os.path.join(DATA, model + ext) for ext in (".off", ".obj", ".ply")]
    path = next((p for p in paths if os.path.exists(p)), None)
    if path is None:
        print(f"skipped {model}: none of {', '.join(paths)} found")
        return None
    return datasets.load_mesh(path)


def load_model(model, points):
    """(vertices, faces) of a model name (a file of ../shared/data, or a generated family's
    "convex-<seed>", "lathe-<seed>", "prism-<seed>", "rounded<R>-<seed>" with fillets of R mean
    spacings of ``points`` Poisson-disk samples; "open-<model>": that model cut open), or None,
    with the reason printed, where it is missing or has no sharp edge."""
    family, _, seed = model.partition("-")
    if family == "open" and seed:
        mesh = load_model(seed, points)
        return None if mesh is None else datasets.cut_open(*mesh)
    if family in ("convex", "lathe", "prism") and seed.isdigit():
        return datasets.generated_mesh(family, int(seed))
    fillet = family[len("rounded"):]
    if family.startswith("rounded") and seed.isdigit() and fillet.replace(".", "", 1).isdigit():
        area = datasets.face_normals(*datasets.prism_mesh(int(seed)))[1].sum()
        spacing = POISSON_SPACING * np.sqrt(area / points)
        return datasets.prism_mesh(int(seed), fillet=float(fillet) * spacing)
    mesh = shared_mesh(model)
    if mesh is None:
        return None
    v, f = mesh
    if len(datasets.sharp_edges(v, f)) == 0:
        print(f"skipped {model}: no edge has a dihedral angle above 30 degrees (its creases are "
              "tessellated into many shallow edges), so the truth is empty")
        return None
    return v, f


def misregister(points, shift):
    """Shift a random half of ``points`` (in place) by ``shift`` (input units) along one random
    direction, the same for every cloud: two overlapping scans registered that far apart."""
    direction = np.random.default_rng(5).normal(size=3)
    half = np.random.default_rng(1).random(points.shape[0]) < 0.5
    points[half] += shift * direction / np.linalg.norm(direction)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=50_000)
    ap.add_argument("--band", type=float, default=2.0)
    ap.add_argument("--models", default=",".join(MODELS),
                    help="comma-separated; 'held-out' stands for the generated parts no default was fitted on, "
                         "'filleted' for four prisms with fillets of 2, 4 and 8 spacings")
    ap.add_argument("--noise", default=",".join(map(str, NOISE)))
    ap.add_argument("--density-ratio", type=float, default=1.0,
                    help="non-uniform density (datasets.sample_mesh): this many times sparser at one end")
    ap.add_argument("--noise-model", default="normal", choices=datasets.NOISE_MODELS,
                    help="noise along the normal, isotropic, along a scanner's rays or a smooth field along "
                         "the normal ('wavy', correlated over --wavelength; datasets.sample_mesh)")
    ap.add_argument("--wavelength", type=float, default=20.0,
                    help="the 'wavy' noise's wavelength in mean spacings")
    ap.add_argument("--noise-distribution", default="gaussian", choices=datasets.NOISE_DISTRIBUTIONS,
                    help="the noise's distribution, at the same standard deviation (datasets.sample_mesh)")
    ap.add_argument("--sampling", default="poisson", choices=datasets.SAMPLINGS,
                    help="Poisson-disk, i.i.d. uniform or scan-line samples (datasets.sample_mesh)")
    ap.add_argument("--line-ratio", type=float, default=None,
                    help="with --sampling scanlines: line spacing over along-line spacing (default 3)")
    ap.add_argument("--outliers", type=float, default=0.0,
                    help="fraction of points thrown uniformly into the bounding box (datasets.sample_mesh; "
                         "scored where they land)")
    ap.add_argument("--open-boundaries", action="store_true",
                    help="also score method='robust' with open_boundaries=True (row robust+boundaries)")
    ap.add_argument("--quantize", type=float, default=0.0,
                    help="round coordinates to multiples of this many mean spacings (LAS-style; 0: off)")
    ap.add_argument("--misregister", type=float, default=0.0,
                    help="shift a random half of the points by this many mean spacings (two scans "
                         "registered apart; 0: off)")
    args = ap.parse_args()
    if not (args.quantize >= 0.0):
        ap.error(f"--quantize must be >= 0, got {args.quantize}")
    if not (args.misregister >= 0.0):
        ap.error(f"--misregister must be >= 0, got {args.misregister}")
    if not (0.0 <= args.outliers <= 1.0):
        ap.error(f"--outliers must be a fraction in [0, 1], got {args.outliers}")
    models = [x for m in args.models.split(",") if m for x in GROUPS.get(m, [m])]
    noises = [float(x) for x in args.noise.split(",")]
    rows = []
    for model in models:
        mesh = load_model(model, args.points)
        if mesh is None:
            continue
        v, f = mesh
        for noise in noises:
            s = datasets.sample_mesh(v, f, args.points, seed=1, noise=noise, density_ratio=args.density_ratio,
                                     noise_model=args.noise_model, sampling=args.sampling, outliers=args.outliers,
                                     noise_distribution=args.noise_distribution, wavelength=args.wavelength,
                                     line_ratio=args.line_ratio)
            if args.quantize > 0.0:
                step = args.quantize * s.spacing
                s.points[:] = np.round(s.points / step) * step
            if args.misregister > 0.0:
                misregister(s.points, args.misregister * s.spacing)
            for method, (sc, f1b, rmse) in evaluate(s, args.band, args.open_boundaries).items():
                rows.append((model, noise, method, sc, f1b, rmse))
                print(f"{model:>12} noise {noise:<4} {method:<17} F1 {sc['f1']:.3f}  best {f1b:.3f}  "
                      f"RMSE {rmse:.2f}", flush=True)
    methods = list(dict.fromkeys(r[2] for r in rows))
    evaluated = len(dict.fromkeys(r[0] for r in rows))
    print(f"\nmedian F1 at default parameters / median at the best threshold / pooled F1 (default), over "
          f"{evaluated} models; truth = within {args.band} spacings")
    print("| method | " + " | ".join(f"noise {n}" for n in noises) + " |")
    print("|---|" + "---|" * len(noises))
    for m in methods:
        cells = []
        for n in noises:
            sel = [r for r in rows if r[2] == m and r[1] == n]
            if not sel:
                cells.append("-")
                continue
            med = statistics.median(r[3]["f1"] for r in sel)
            medb = statistics.median(r[4] for r in sel)
            tp = sum(r[3]["tp"] for r in sel)
            fp = sum(r[3]["fp"] for r in sel)
            fn = sum(r[3]["fn"] for r in sel)
            pooled = 2 * tp / max(2 * tp + fp + fn, 1)
            cells.append(f"{med:.3f} / {medb:.3f} / {pooled:.3f}")
        print(f"| {m} | " + " | ".join(cells) + " |")
    print("\nmodels where 'robust' at default parameters is more than 0.03 below its best threshold")
    for n in noises:
        off = [f"{r[0]} {r[3]['f1']:.3f}/{r[4]:.3f}" for r in rows if r[2] == "robust" and r[1] == n
               and r[3]["f1"] < r[4] - 0.03]
        print(f"noise {n}: " + (", ".join(off) if off else "none"))
    print("\nmedian distance RMSE over models (mean spacings)")
    print("| method | " + " | ".join(f"noise {n}" for n in noises) + " |")
    print("|---|" + "---|" * len(noises))
    for m in methods:
        vals = [statistics.median(r[5] for r in rows if r[2] == m and r[1] == n) if any(
            r[2] == m and r[1] == n for r in rows) else float("nan") for n in noises]
        if all(np.isnan(vals)):
            continue
        print(f"| {m} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")


if __name__ == "__main__":
    main()
