"""JIT cost: a process's first detect() on 10,000 points against the work itself.

Run twice: the first run after an install compiles and caches the kernels
(cold compile), the second shows the warm-cache start-up cost::

    python benchmarks/jit_startup.py; python benchmarks/jit_startup.py
"""
import resource
import time

import numpy as np

t0 = time.perf_counter()
import fastfeat  # noqa: E402

t1 = time.perf_counter()
pts = np.random.default_rng(0).random((10_000, 3))
fastfeat.detect(pts)
t2 = time.perf_counter()
fastfeat.detect(pts)
t3 = time.perf_counter()
print(f"import {t1 - t0:.2f} s, first detect {t2 - t1:.2f} s, second detect {t3 - t2:.3f} s, "
      f"start-up overhead {t2 - t1 - (t3 - t2):.2f} s, peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
