"""F1 of method='paper' and method='robust' on fandisk with noise along the normal.

    python benchmarks/noise_table.py [--points 100000]
"""
import argparse
import os

import fastfeat
from fastfeat import datasets
from fastfeat.metrics import f1_score

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--points", type=int, default=100_000)
ap.add_argument("--mesh", default=os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "fandisk.off"))
args = ap.parse_args()
v, f = datasets.load_mesh(args.mesh)
levels = [0.0, 0.2, 0.4, 0.6]
rows = {"paper": [], "robust": []}
for noise in levels:
    s = datasets.sample_mesh(v, f, args.points, seed=1, noise=noise)
    truth = s.edge_distance <= 2 * s.spacing
    for m in rows:
        rows[m].append(f1_score(fastfeat.detect(s.points, method=m).is_feature, truth))
print("| noise | " + " | ".join(map(str, levels)) + " |")
print("|---|" + "---:|" * len(levels))
for m, vals in rows.items():
    print(f"| `method=\"{m}\"` | " + " | ".join(f"{x:.3f}" for x in vals) + " |")
