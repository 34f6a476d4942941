"""Cost of the growing-PCA kernel alone, in ns per k-step per core, on clean and noisy clouds.

    python benchmarks/grow_cost.py [--points 1000000] [--threads 2] [--repeat 3]

The neighbour rows (k_max = 64) are computed once per cloud; only the kernel is timed
(median of --repeat).  A k-step is one neighbour added to a neighbourhood (k_stop
per point in total).  Noise is Gaussian along the normal, in mean spacings; "robust"
grows on the cloud as method='robust' denoises it (the paper's test on projected points).
"""
import argparse
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    import fastfeat
    from fastfeat import datasets
    from fastfeat.kernels.grow import grow
    from fastfeat.knn import sorted_search
    from fastfeat.denoise import denoise_points
    from fastfeat.estimates import sample_estimates
    from fastfeat.threads import using_threads

    v, f = datasets.box_cylinder_mesh()
    print(f"box+cylinder, {args.points:,} points, k 8..64, threads {args.threads}")
    print(f"{'noise':>6} {'test':>7} {'steps/pt':>9} {'median s':>9} {'ns/step/core':>13}")
    for noise in (0.0, 0.2, 0.4):
        pts = datasets.sample_mesh(v, f, args.points, sampling="uniform", seed=0, noise=noise).points
        with using_threads(args.threads):
            spts, _, search = sorted_search(pts, 64)
            n = len(spts)
            q = np.arange(n)
            idx, d2, cnt = search.rows(q, 64)
            p = fastfeat.Parameters(method="robust")
            est = sample_estimates(spts, search.rows, p)
            k_denoise, sigma = est.denoise_k, est.noise_sigma
            disp = denoise_points(spts, search.rows, k_denoise, sigma)[0] if k_denoise else None
            outs = (np.empty(n), np.empty(n, np.int32), np.empty(n, bool), np.empty((n, 3)), np.empty((n, 3)))
            for name, g in (("paper", None), ("robust", disp)):
                grow(spts, q[:1000], idx[:1000], d2[:1000], cnt[:1000], 8, 64, 1, 0.1, 0, False, 0.0,
                     *(o[:1000] for o in outs), 0, 1.0, np.empty(0, bool), g)
                times = []
                for _ in range(args.repeat):
                    t = time.perf_counter()
                    grow(spts, q, idx, d2, cnt, 8, 64, 1, 0.1, 0, False, 0.0, *outs, 0, 1.0, np.empty(0, bool), g)
                    times.append(time.perf_counter() - t)
                sec = float(np.median(times))
                steps = int(outs[1].sum())
                print(f"{noise:6.1f} {name:>7} {steps / n:9.1f} {sec:9.3f} {sec * args.threads / steps * 1e9:13.1f}",
                      flush=True)


if __name__ == "__main__":
    main()
