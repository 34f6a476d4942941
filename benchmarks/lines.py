"""Feature lines against the true sharp edges, one table for all models and noise levels.

    python benchmarks/lines.py [--points 50000] [--models fandisk,block,...] [--noise 0,0.2,0.4]
                               [--tolerance 1] [--sampling poisson|uniform]

Each model of ../shared/data (and two random convex polyhedra) is sampled (Poisson-disk, noise
along the normal in mean spacings), detected with method='robust' at default parameters, and
fastfeat.lines.feature_lines turns the feature points into polylines. Scored with
fastfeat.metrics.line_scores: precision (the lines' length within --tolerance mean spacings of
a true sharp edge), recall (the true edges' length within it of a line), F1, and the Chamfer
distance (mean of both mean distances, in mean spacings); the lines' count and seconds too.
With --sampling uniform the samples are i.i.d. (not Poisson-disk), and the tolerance is in the
mean spacing of a Poisson-disk sample of the same size (an i.i.d. sample's own is 0.65 of it).
"""
from __future__ import annotations

import argparse
import statistics
import time

import fastfeat
from fastfeat import datasets
from fastfeat.lines import feature_lines
from fastfeat.metrics import line_scores

from quality import MODELS, load_model


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=50_000)
    ap.add_argument("--models", default=",".join(m for m in MODELS if m != "bumpy-cube"))
    ap.add_argument("--noise", default="0,0.2,0.4")
    ap.add_argument("--tolerance", type=float, default=1.0)
    ap.add_argument("--sampling", choices=("poisson", "uniform"), default="poisson")
    args = ap.parse_args()
    noises = [float(x) for x in args.noise.split(",")]
    rows = []
    for model in (m for m in args.models.split(",") if m):
        mesh = load_model(model, args.points)
        if mesh is None:
            continue
        v, f = mesh
        e = datasets.sharp_edges(v, f)
        even_spacing = datasets.sample_mesh(v, f, args.points, seed=1).spacing if args.sampling != "poisson" else None
        for noise in noises:
            s = datasets.sample_mesh(v, f, args.points, seed=1, noise=noise, sampling=args.sampling)
            unit = s.spacing if args.sampling == "poisson" else even_spacing
            res = fastfeat.detect(s.points)
            t = time.perf_counter()
            lines = feature_lines(s.points, res.is_feature, res.spacing)
            sec = time.perf_counter() - t
            sc = line_scores(lines.vertices, lines.edges, v[e[:, 0]], v[e[:, 1]], args.tolerance * unit)
            rows.append((model, noise, dict(sc, chamfer=sc["chamfer"] / unit)))
            print(f"{model:>12} noise {noise:<4} P {sc['precision']:.3f} R {sc['recall']:.3f} F1 {sc['f1']:.3f} "
                  f"chamfer {rows[-1][2]['chamfer']:.2f} sp  {len(lines.polylines)} polylines  {sec:.2f} s",
                  flush=True)
    print(f"\nmedian over models, tolerance {args.tolerance} spacings: precision / recall / F1 / Chamfer (spacings)")
    print("| noise | " + " | ".join(map(str, noises)) + " |")
    print("|---|" + "---:|" * len(noises))
    cells = []
    for n in noises:
        sel = [r[2] for r in rows if r[1] == n]
        cells.append(" / ".join(f"{statistics.median(x[k] for x in sel):.3f}"
                                for k in ("precision", "recall", "f1", "chamfer")) if sel else "-")
    print("| lines | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
