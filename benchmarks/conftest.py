import numpy as np
import pytest

from fastfeat import datasets


@pytest.fixture(scope="session", params=[100_000, 1_000_000], ids=["100k", "1M"])
def cloud(request):
    v, f = datasets.box_cylinder_mesh()
    s = datasets.sample_mesh(v, f, request.param, sampling="uniform", seed=0)
    return s.points[np.random.default_rng(0).permutation(len(s.points))]
