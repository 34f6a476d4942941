"""Wall time of method='robust' against method='paper' (the issue's bound: at most 2x), by noise.

    python benchmarks/method_cost.py [--points 1000000] [--noise 0,0.2,0.4,0.6] [--repeat 3]
                                     [--mesh ../shared/data/fandisk.off] [--threads 2]
                                     [--sampling uniform|poisson] [--noise-model normal|isotropic|range]
    python benchmarks/method_cost.py --scans [--repeat 7]

Samples the mesh (uniformly by default, i.i.d.: fast to make at a million points; ``--sampling
poisson`` for the quality benchmarks' Poisson-disk samples, e.g. the issue's fandisk at 100,000
points) with Gaussian noise along the normal (``--noise-model``: or isotropic, or along a scanner's
rays, which reads differently face to face), in mean spacings, warms both methods' kernels up on a small cut, then times
``detect()`` with each method alternately, ``--repeat`` times (more where the paper's run is
short: until the paper's runs add up to ``--min-seconds``, so a cloud of a few milliseconds gets
enough runs for a stable median), and prints the medians, their ratio and robust's stages
(median seconds). One process, one cloud per noise level: the ratio
within a row is what to compare on a shared machine.

``--scans`` times the real scans of ../shared/data/scans instead (every LAS/LAZ file of at least
2,000 points, las/laz copies once, non-finite points dropped; the ~1,000-point files are laspy's
format samples): small clouds, where fixed costs such as the noise sample weigh most.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

import fastfeat
from fastfeat import datasets
from real_scans import SCANS, scans  # the same scans, each cloud once

MESH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "fandisk.off")
MIN_SCAN_POINTS = 2_000
METHODS = ("paper", "robust")


def time_methods(points, repeat, threads):
    """{method: (wall seconds per run, {stage: seconds per run})}, the methods run alternately."""
    out = {m: ([], {}) for m in METHODS}
    for _ in range(repeat):
        for m in METHODS:
            t = time.perf_counter()
            r = fastfeat.detect(points, method=m, threads=threads)
            walls, stages = out[m]
            walls.append(time.perf_counter() - t)
            for name, (seconds, _cpu) in r.timings.items():
                stages.setdefault(name, []).append(seconds)
    return out


MAX_RUNS = 400


def runs_for(seconds, repeat, min_seconds):
    """Runs per method: ``repeat``, or enough that runs of ``seconds`` add up to ``min_seconds``
    (at most MAX_RUNS)."""
    return max(repeat, min(MAX_RUNS, math.ceil(min_seconds / max(seconds, 1e-6))))


def _report(label, points, repeat, threads, min_seconds):
    """Warm both methods up on a cut of ``points``, time them and print one table row."""
    for m in METHODS:  # compile (or load) every kernel either method runs on this cloud
        fastfeat.detect(points[:20_000], method=m, threads=threads)
    t = time.perf_counter()
    fastfeat.detect(points, method="paper", threads=threads)
    repeat = runs_for(time.perf_counter() - t, repeat, min_seconds)
    res = time_methods(points, repeat, threads)
    paper, robust = (statistics.median(res[m][0]) for m in METHODS)
    stages = ", ".join(f"{k} {statistics.median(v):.3f}" for k, v in res["robust"][1].items())
    print(f"| {label} | {repeat} | {paper:.3f} | {robust:.3f} | {robust / paper:.2f} | {stages} |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--noise", default="0,0.2,0.4,0.6", help="comma-separated, in mean spacings")
    ap.add_argument("--repeat", type=int, default=3, help="least runs of each method")
    ap.add_argument("--min-seconds", type=float, default=1.0,
                    help="run each method until the paper's runs add up to this (default 1 s), at most 400 times")
    ap.add_argument("--mesh", default=MESH)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--sampling", choices=("uniform", "poisson"), default="uniform")
    ap.add_argument("--noise-model", choices=datasets.NOISE_MODELS, default="normal")
    ap.add_argument("--scans", action="store_true", help="time the real scans of ../shared/data/scans instead")
    args = ap.parse_args()
    if args.scans:
        print(f"real scans, {args.threads} threads, medians of at least {args.repeat} runs")
        print("| scan (points) | runs | paper s | robust s | robust / paper | robust's stages (s) |")
        print("|---|---:|---:|---:|---:|---|")
        found = False
        for path, cloud in scans(MIN_SCAN_POINTS):
            found = True
            xyz = cloud.xyz[np.isfinite(cloud.xyz).all(axis=1)]
            _report(f"{os.path.basename(path)} ({len(xyz):,})", xyz, args.repeat, args.threads, args.min_seconds)
        if not found:
            print(f"skipped: no scans of {MIN_SCAN_POINTS:,} points or more in {SCANS}")
        return
    if not os.path.exists(args.mesh):
        raise SystemExit(f"mesh not found: {args.mesh} (../shared/data beside the checkout)")
    v, f = datasets.load_mesh(args.mesh)
    kind = "i.i.d." if args.sampling == "uniform" else "Poisson-disk"
    print(f"{os.path.basename(args.mesh)}, {args.points:,} {kind} points, {args.noise_model} noise, "
          f"{args.threads} threads, medians of at least {args.repeat} runs")
    print("| noise | runs | paper s | robust s | robust / paper | robust's stages (s) |")
    print("|---:|---:|---:|---:|---:|---|")
    for noise in (float(x) for x in args.noise.split(",") if x):
        s = datasets.sample_mesh(v, f, args.points, seed=1, noise=noise, sampling=args.sampling,
                                 noise_model=args.noise_model)
        _report(f"{noise:g}", s.points, args.repeat, args.threads, args.min_seconds)


if __name__ == "__main__":
    main()
