"""Large clouds: points per second and peak RSS in memory, and a tiled run from a LAZ file.

    python benchmarks/large.py [--sizes 1,3,10] [--tiled 30] [--tiled-format laz|npy] [--budget 2GB] [--threads 2]

The cloud is a "town": copies of a sampled box-with-cylinder building (1M points
each, uniform by area, random point order) laid on a grid, so every size is
the same kind of surface.  Each in-memory run is a fresh process that loads
the saved points and runs ``fastfeat.detect``; peak RSS is its VmHWM (input
included).  The tiled run writes the town as a LAZ (or NPY) file first (streamed, never
held whole) and runs ``fastfeat detect FILE --memory-limit BUDGET`` in a fresh
process, writing the same format; its peak RSS is measured the same way.  Prints one table.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

CHILD_MEMORY = """
import sys, time, json, numpy as np, fastfeat
pts = np.load(sys.argv[1])
fastfeat.detect(pts[:20000], threads=int(sys.argv[2]))  # JIT cache warm-up, not timed
t = time.perf_counter()
res = fastfeat.detect(pts, threads=int(sys.argv[2]))
sec = time.perf_counter() - t
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")][0] * 1024
print(json.dumps({"points": len(pts), "seconds": sec, "peak": hwm, "features": res.n_features,
                  "stages": {k: round(w, 2) for k, (w, c) in res.timings.items()}}))
"""

CHILD_TILED = """
import sys, time, json
from fastfeat.cli import main
t = time.perf_counter()
rc = main(json.loads(sys.argv[1]))
sec = time.perf_counter() - t
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")][0] * 1024
print(json.dumps({"seconds": sec, "peak": hwm, "rc": rc}))
"""


def building(n=1_000_000, seed=0):
    from fastfeat import datasets

    v, f = datasets.box_cylinder_mesh()
    return datasets.sample_mesh(v, f, n, sampling="uniform", seed=seed).points


def town_chunks(copies, seed=0):
    """Yield the town one building at a time (offset on a grid with 3-unit pitch)."""
    base = building(seed=seed)
    cols = int(np.ceil(np.sqrt(copies)))
    rng = np.random.default_rng(seed)
    for c in range(copies):
        off = np.array([3.0 * (c % cols), 3.0 * (c // cols), 0.0])
        yield (base + off)[rng.permutation(len(base))]


def run_memory(copies, threads, folder):
    path = os.path.join(folder, f"town{copies}.npy")
    pts = np.concatenate(list(town_chunks(copies)))
    pts = pts[np.random.default_rng(1).permutation(len(pts))]
    np.save(path, pts)
    del pts
    out = subprocess.run([sys.executable, "-c", CHILD_MEMORY, path, str(threads)], check=True,
                         capture_output=True, text=True)
    os.remove(path)
    return json.loads(out.stdout.strip().splitlines()[-1])


def write_town_laz(path, copies):
    import laspy

    header = laspy.LasHeader(point_format=6, version="1.4")
    header.offsets = [0.0, 0.0, 0.0]
    header.scales = [1e-4, 1e-4, 1e-4]
    with laspy.open(path, mode="w", header=header, do_compress=True) as w:
        for pts in town_chunks(copies):
            rec = laspy.ScaleAwarePointRecord.zeros(len(pts), header=header)
            rec.x, rec.y, rec.z = pts[:, 0], pts[:, 1], pts[:, 2]
            w.write_points(rec)


def write_town_npy(path, copies):
    out = np.lib.format.open_memmap(path, mode="w+", dtype=np.float64, shape=(copies * 1_000_000, 3))
    for c, pts in enumerate(town_chunks(copies)):
        out[c * len(pts):(c + 1) * len(pts)] = pts
    out.flush()
    del out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,3,10", help="in-memory sizes in millions of points")
    ap.add_argument("--tiled", type=int, default=30, help="tiled run size in millions (0: skip)")
    ap.add_argument("--tiled-format", choices=["laz", "npy"], default="laz", help="file format of the tiled run")
    ap.add_argument("--budget", default="2GB", help="--memory-limit of the tiled run")
    ap.add_argument("--tile-points", default="auto", help="force a tile size (default: from the budget)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for m in [int(s) for s in args.sizes.split(",") if s]:
            r = run_memory(m, args.threads, folder)
            note = ", ".join(f"{k} {v:.1f}" for k, v in r["stages"].items() if v >= 0.05)
            rows.append((f"in memory {r['points'] / 1e6:.0f}M", r["points"], r["seconds"], r["peak"], note))
            print(rows[-1], file=sys.stderr, flush=True)
        if args.tiled:
            ext = args.tiled_format
            src = os.path.join(folder, f"town.{ext}")
            t = time.perf_counter()
            (write_town_laz if ext == "laz" else write_town_npy)(src, args.tiled)
            print(f"wrote {src} ({os.path.getsize(src) / 2**20:.0f} MB) in {time.perf_counter() - t:.0f} s",
                  file=sys.stderr, flush=True)
            summ = os.path.join(folder, "summary.json")
            argv = ["detect", src, "-o", os.path.join(folder, f"out.{ext}"), "--memory-limit", args.budget,
                    "--threads", str(args.threads), "--summary", summ, "--quiet"]
            if args.tile_points != "auto":
                argv += ["--tile-points", args.tile_points]
            out = subprocess.run([sys.executable, "-c", CHILD_TILED, json.dumps(argv)], check=True,
                                 capture_output=True, text=True)
            r = json.loads(out.stdout.strip().splitlines()[-1])
            s = json.load(open(summ))
            note = (f"{s['tiles']} tiles, loaded x{s['loaded_per_point']:.3f}, budget {args.budget}; "
                    + ", ".join(f"{k} {v:.0f}s" for k, v in s["seconds"].items()))
            rows.append((f"tiled {ext.upper()} {s['points'] / 1e6:.0f}M", s["points"], r["seconds"], r["peak"], note))
    base = rows[0]
    print(f"\n{'run':18s} {'points':>12s} {'seconds':>9s} {'Mpts/s':>7s} {'x 1st':>6s} {'peak RSS':>9s}  notes")
    for name, n, sec, peak, note in rows:
        print(f"{name:18s} {n:12,d} {sec:9.2f} {n / sec / 1e6:7.3f} {sec / base[2]:6.2f} {peak / 2**20:7.0f} MB  {note}")
    print(f"\n{os.cpu_count()} CPUs, threads={args.threads}; 'x 1st' = time relative to the first row "
          "(linear scaling: the ratio equals the size ratio)")


if __name__ == "__main__":
    main()
