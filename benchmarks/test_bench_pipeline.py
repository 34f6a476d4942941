"""pytest-benchmark suite: every stage and the whole pipeline at 100k and 1M points, 2 threads.

Run and save (compare a later change with ``--benchmark-compare``)::

    .venv/bin/python -m pytest benchmarks/test_bench_pipeline.py --benchmark-autosave
"""
import numpy as np
import pytest

import fastfeat

THREADS = 2


@pytest.fixture(scope="module", autouse=True)
def warm():
    fastfeat.detect(np.random.default_rng(0).random((2000, 3)), threads=THREADS)


def test_neighbors(benchmark, cloud):
    benchmark.pedantic(fastfeat.neighbors, args=(cloud, 16), kwargs={"threads": THREADS}, rounds=3)


def test_distance_field(benchmark, cloud):
    benchmark.pedantic(fastfeat.distance_field, args=(cloud,), kwargs={"threads": THREADS}, rounds=3)


def test_bilateral_filter(benchmark, cloud):
    vals = np.random.default_rng(1).random(len(cloud))
    benchmark.pedantic(fastfeat.bilateral_filter, args=(cloud, vals), kwargs={"threads": THREADS}, rounds=3)


def test_detect(benchmark, cloud):
    res = benchmark.pedantic(fastfeat.detect, args=(cloud,), kwargs={"threads": THREADS}, rounds=3)
    benchmark.extra_info["stages"] = {k: w for k, (w, _) in res.timings.items()}
    benchmark.extra_info["cpu_over_wall"] = {k: (c / w if w else 0) for k, (w, c) in res.timings.items()}


def test_feature_lines(benchmark, cloud):
    res = fastfeat.detect(cloud, threads=THREADS)
    lines = benchmark.pedantic(fastfeat.feature_lines, args=(cloud, res.is_feature, res.spacing),
                               kwargs={"threads": THREADS}, rounds=3)
    benchmark.extra_info["feature_points"] = res.n_features
    benchmark.extra_info["polylines"] = len(lines.polylines)
