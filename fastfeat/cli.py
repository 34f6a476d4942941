"""Command line: ``fastfeat demo`` (more sub-commands build on the same parser)."""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def _demo(args) -> int:
    import fastfeat
    from fastfeat import datasets

    v, f = datasets.generated_mesh(args.shape)
    t0 = time.perf_counter()
    sample = datasets.sample_mesh(v, f, args.points, seed=0)
    t1 = time.perf_counter()
    res = fastfeat.detect(sample.points, threads=args.threads)
    t2 = time.perf_counter()
    truth = sample.edge_distance <= 2 * sample.spacing
    tp = int(np.count_nonzero(res.is_feature & truth))
    f1 = 2 * tp / max(res.n_features + int(truth.sum()), 1)
    summary = {
        "shape": args.shape,
        "points": int(len(sample.points)),
        "features": res.n_features,
        "f1_vs_2_spacings": round(f1, 4),
        "mean_spacing": res.spacing,
        "sample_seconds": round(t1 - t0, 3),
        "detect_seconds": round(t2 - t1, 3),
        "stages": {k: round(w, 3) for k, (w, _) in res.timings.items()},
    }
    print(json.dumps(summary, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fastfeat", description="Sharp features on 3-D point clouds.")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="sample a generated CAD model, detect its edges, print a summary")
    d.add_argument("--shape", default="box_cylinder", choices=["box_cylinder", "cube"])
    d.add_argument("--points", type=int, default=100_000)
    d.add_argument("--threads", type=int, default=None)
    d.set_defaults(func=_demo)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
