import inspect
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

import fastfeat.datasets as ds

settings.register_profile("ci", max_examples=60, deadline=None)
settings.register_profile("dev", max_examples=30, deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def full_call(kernel, *args, **kwargs):
    """Call a Numba kernel with every argument given: its defaults filled in, a float default
    as a float.

    Numba compiles a kernel once per set of omitted arguments, so tests that each leave out
    different ones compiled ``plane_distance`` 14 times in one cold run (50 s); the pipeline
    passes them all, and a test called this way reuses its compiled code.
    """
    sig = inspect.signature(kernel.py_func)
    bound = sig.bind(*args, **kwargs)
    bound.apply_defaults()
    return kernel(*(float(v) if isinstance(p.default, float) and type(v) is int else v
                    for v, p in zip(bound.args, sig.parameters.values())))


def shared_file(name):
    """Path of a file in ../shared/data, or skip the test with the reason."""
    path = SHARED / name
    if not path.exists():
        pytest.skip(f"{path} is absent (tests read real meshes and scans from ../shared/data)")
    return path


@pytest.fixture(scope="session")
def cube_sample():
    v, f = ds.cube_mesh()
    return ds.sample_mesh(v, f, 20000, seed=3)


@pytest.fixture(scope="session")
def fandisk_sample():
    v, f = ds.load_mesh(shared_file("fandisk.off"))
    return ds.sample_mesh(v, f, 40000, seed=3)


def small_clouds():
    """Small clouds for the naive references: volume, surface with edges, grid, noisy."""
    rng = np.random.default_rng(7)
    v, f = ds.cube_mesh()
    cube = ds.sample_mesh(v, f, 900, seed=1).points
    v, f = ds.box_cylinder_mesh()
    boxcyl = ds.sample_mesh(v, f, 900, seed=2, noise=0.3).points
    g = np.arange(30) * 0.25
    grid = np.array([[x, y, 0.0] for x in g for y in g])  # exact ties everywhere
    grid[:, 2] = 0.05 * np.sin(grid[:, 0]) * np.cos(grid[:, 1])
    return {
        "volume": rng.random((700, 3)),
        "cube": cube,
        "box_cylinder_noisy": boxcyl,
        "wavy_grid": grid,
    }
