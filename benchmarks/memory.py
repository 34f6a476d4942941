"""Peak RSS of detect() on a generated cloud, input included, in a fresh process.

    python benchmarks/memory.py [--points 1000000] [--k 64] [--noise 0] [--noise-model normal]

The cloud is generated and saved first; a child process then loads it and runs
detect(), so the figure holds only what detect() needs (plus the interpreter
and the loaded points). ``--noise`` (mean spacings) and ``--noise-model``: as in
``datasets.sample_mesh``; a scanner's range noise reads differently face to face, so the
denoising keeps every point's rows for its local crease test.
"""
import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

# VmHWM, not ru_maxrss: on Linux ru_maxrss survives exec and would include the parent's peak
CHILD = """
import sys, time, numpy as np, fastfeat
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM"):
            return int(line.split()[1]) / 1024
pts = np.load(sys.argv[1]); t = time.perf_counter()
res = fastfeat.detect(pts, k_max=int(sys.argv[2]), threads=2)
print(f"{len(pts):,} points (denoised K = {res.denoise_neighbors}, local noise {res.local_noise}): "
      f"detect {time.perf_counter() - t:.2f} s, "
      f"peak RSS {hwm():.0f} MB (input {pts.nbytes / 2**20:.0f} MB)")
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--k", type=int, default=64)
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--noise-model", default="normal")
    args = ap.parse_args()
    from fastfeat import datasets

    v, f = datasets.box_cylinder_mesh()
    pts = datasets.sample_mesh(v, f, args.points, sampling="uniform", seed=0, noise=args.noise,
                               noise_model=args.noise_model).points
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "cloud.npy")
        np.save(path, pts[np.random.default_rng(0).permutation(len(pts))])
        del pts
        subprocess.run([sys.executable, "-c", CHILD, path, str(args.k)], check=True)


if __name__ == "__main__":
    main()
