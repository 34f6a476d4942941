"""Side-by-side timing of fastfeat and its peers on one generated cloud, in one run.

Usage::

    python benchmarks/compare.py [--points 1000000] [--k 64] [--repeat 3] [--threads 2]

Prints a table of medians and ratios (peer time / fastfeat time).  A peer that
is not installed (pip install -e ".[bench]") is skipped with a line saying so.
The cloud: a box with a cylinder (fastfeat.datasets), uniform samples in
random point order.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np


def _median(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--k", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--naive-subset", type=int, default=300)
    args = ap.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    # pykdtree (and other peers) bring their own OpenMP runtime, whose threads otherwise spin for
    # a while after each parallel region and steal both cores from whatever is timed next
    # (measured: the growth kernel 0.34 s right after pykdtree queries, 0.23 s a second later)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    import numba

    import fastfeat
    from fastfeat import datasets
    from fastfeat.knn import CHUNK
    from fastfeat.kernels.grow import grow
    from fastfeat.knn import NeighborSearch
    from fastfeat.knn import sorted_search
    from fastfeat.threads import using_threads

    v, f = datasets.box_cylinder_mesh()
    s = datasets.sample_mesh(v, f, args.points, sampling="uniform", seed=0)
    pts = s.points[np.random.default_rng(0).permutation(len(s.points))]
    n, k = len(pts), args.k
    print(f"cloud: box+cylinder, {n:,} points, random order; k = {k}; threads = {args.threads}; "
          f"median of {args.repeat}; cpu count {os.cpu_count()}")
    fastfeat.detect(pts[:20000], k_max=k, threads=args.threads)  # JIT warm-up (cache)
    rows = []

    def add(name, what, sec, extra=""):
        rows.append((name, what, sec, extra))
        print(f"  measured {name:<34} {sec:8.3f} s  {extra}", flush=True)

    t_detect, res = _median(lambda: fastfeat.detect(pts, k_max=k, threads=args.threads), args.repeat)
    steps = int(res.k_stop.sum())
    add("fastfeat detect()", "kNN + noise estimate + growing PCA k=8..64 + plane estimate + filter + threshold", t_detect,
        "; ".join(f"{st} {w:.2f}s cpu/wall {c / w if w else 0:.2f}" for st, (w, c) in res.timings.items()))

    with using_threads(args.threads):
        spts, perm, search = sorted_search(pts, k)  # the grid detect() builds

        def knn_only():
            for start in range(0, n, CHUNK):
                search.rows(np.arange(start, min(n, start + CHUNK)), k)
        t_knn, _ = _median(knn_only, args.repeat)
        add("fastfeat kNN alone (chunked)", "Morton grid, exact rows (kd-tree fallback)", t_knn,
            f"whole pipeline = {t_detect / t_knn:.2f} x kNN alone; "
            f"kd-tree fallback rows {search.fallback_rows / args.repeat / n:.1%}")
        tree_search = NeighborSearch(spts)

        def knn_tree():
            for start in range(0, n, CHUNK):
                tree_search.rows(np.arange(start, min(n, start + CHUNK)), k)
        t_tree, _ = _median(knn_tree, 1)
        add("fastfeat kNN via pykdtree only", "Morton-sorted pykdtree + exact rows", t_tree)
        idx, d2, cnt = search.rows(np.arange(n), k)
        outs = (np.empty(n), np.empty(n, np.int32), np.empty(n, bool), np.empty((n, 3)), np.empty((n, 3)))
        q = np.arange(n)

        def grow_only():
            grow(spts, q, idx, d2, cnt, 8, k, 1, 0.1, 0, False, 0.0, *outs, 0, 1.0, np.empty(0, bool))
        t_grow, _ = _median(grow_only, args.repeat)
        steps = int(outs[1].sum() - 0)  # neighbours added = k_stop per point
        add("fastfeat growing-PCA kernel alone", "every k from 8 to 64, early stop", t_grow,
            f"{t_grow * args.threads / steps * 1e9:.1f} ns per k-step per core ({steps:,} steps)")
    nn_flat = perm[idx].astype(np.uint32)  # neighbour table in the caller's order, for the peers
    table = np.empty_like(nn_flat)
    table[perm] = nn_flat
    idx = d2 = None  # the rows are done with (rebound, not deleted: the grow_only closure above reads them)

    try:
        import pgeof

        xyz = pts.astype(np.float32)
        t_pk, (nn, _) = _median(lambda: pgeof.knn_search(xyz, xyz, k + 1), args.repeat)
        add("pgeof knn_search", f"k={k + 1} (self included)", t_pk)

        def conv():
            flat = np.ascontiguousarray(nn.astype(np.uint32)).reshape(-1)
            ptr = np.arange(0, (k + 1) * n + 1, k + 1, dtype=np.uint32)
            return flat, ptr
        t_conv, (flat, ptr) = _median(conv, args.repeat)
        add("pgeof input conversion", "to CSR uint32", t_conv)
        scales = [8, 16, 24, 32, 40, 48, 56, 64]
        t_ms, _ = _median(lambda: pgeof.compute_features_multiscale(xyz, flat, ptr, scales), args.repeat)
        add("pgeof compute_features_multiscale", "8 scales", t_ms)
        t_opt, _ = _median(lambda: pgeof.compute_features_optimal(xyz, flat, ptr, k_min=8, k_step=1,
                                                                     k_min_search=8), max(1, args.repeat // 3))
        add("pgeof compute_features_optimal", "every k from 8 to 64", t_opt)
        rows.append(("pgeof knn + conversion + multiscale", "sum", t_pk + t_conv + t_ms, ""))
    except ImportError:
        print("  skipped pgeof: not installed (pip install pgeof)")

    try:
        import open3d as o3d

        def o3d_normals():
            pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
            pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(k))
            return pc
        t_o3d, _ = _median(o3d_normals, args.repeat)
        add("Open3D estimate_normals", f"KNN({k}), one PCA per point", t_o3d)
    except ImportError:
        print("  skipped Open3D: not installed (pip install open3d)")
    except OSError as exc:
        print(f"  skipped Open3D: cannot load ({exc})")

    try:
        from scipy.spatial import cKDTree

        def scipy_numpy():
            tree = cKDTree(pts)
            for start in range(0, n, 100_000):
                q = pts[start:start + 100_000]
                _, ii = tree.query(q, k=k + 1, workers=args.threads)
                d = pts[ii[:, 1:]] - q[:, None, :]
                outer = np.einsum("nki,nkj->nkij", d, d).cumsum(axis=1)
                cov = outer[:, [7, 15, 23, 31, 39, 47, 55, 63]]
                np.linalg.eigvalsh(cov)
        t_sp, _ = _median(scipy_numpy, 1)
        add("scipy cKDTree + numpy", "kNN workers=2 + cumsum PCA at 8 scales", t_sp)
    except ImportError:
        print("  skipped scipy: not installed")

    sub = min(args.naive_subset, n)
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    import naive

    def naive_loop():
        ii = table[:sub].astype(np.int64)
        for i in range(sub):
            for kk in range(8, k + 1):
                d = pts[ii[i, :kk]] - pts[i]
                np.linalg.eigvalsh(d.T @ d)
    t_nv, _ = _median(naive_loop, 1)
    add("naive numpy loop (extrapolated)", f"eigvalsh per k, {sub} points x {n // sub}", t_nv * n / sub)
    del naive

    print()
    print("| tool | what | median s | ratio to fastfeat detect() |")
    print("|---|---|---:|---:|")
    for name, what, sec, _ in rows:
        print(f"| {name} | {what} | {sec:.2f} | {sec / t_detect:.2f} |")
    grow_rows = [r for r in rows if r[0].startswith("pgeof compute")]
    for name, _, sec, _ in grow_rows:
        print(f"growing-PCA kernel vs {name}: {sec / t_grow:.1f}x faster")
    print(f"numba {numba.__version__}, threading layer {numba.threading_layer()}, "
          f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}")


if __name__ == "__main__":
    main()
